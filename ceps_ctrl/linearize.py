"""Exact linearisation of named models into python-control state-space systems.

Continuous plant ``x' = f(x, u, p)``, ``y = h(x, u, p)`` about ``(x0, u0)``::

    dx' = A dx + B du,   dy = C dx + D du
    A = df/dx, B = df/du, C = dh/dx, D = dh/du          (CasADi Jacobians, exact)

Discrete controller ``xc[k+1], y[k] = F(xc[k], m[k], pc)``: the same with the
Jacobians of ``F`` and ``dt = Ts``.

Closed loop (the recommended form, it matches :mod:`ceps_ctrl.closed_loop`): the
plant is discretised at the ECU period ``Ts`` with a zero-order hold on all its
inputs (matrix exponential of the augmented matrix)::

    expm([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]]

and interconnected with the discrete controller: sensors sample ``y_k = C x_k``,
the controller computes ``c_k`` from them in the same sample and the plant holds
``c_k`` over ``[t_k, t_k+1)`` -- exactly the simulator's timing. States, inputs
and outputs keep the model's names, so ``G['T_tb', 'T_drv']`` works; controller
states are prefixed ``ctrl_``.

Loop analysis: the assist loop is opened at one controller input (the torque
sensor ``T_tb_s``). With the controller's output fed to the plant and every other
sensor closed, ``P_open`` maps an injected ``T_tb_s`` to the sampled plant output
it is wired to; the loop transfer is ``L = -P_open`` (negative-feedback
convention: assist lowers the torsion-bar torque), ``S = 1/(1 + L)``,
``T = L/(1 + L)``. Margins come from :func:`control.stability_margins` (SISO; its
gain margin is a ratio, reported here also in dB).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control as ct
import numpy as np
import scipy.linalg as sla

from ceps_ctrl.errors import SignalError
from ceps_ctrl.model import DiscreteModel, Model

CTRL_PREFIX = "ctrl_"


def jacobians(fn_x: ca.SX, fn_u: ca.SX, exprs: Sequence[ca.SX]) -> list[ca.SX]:
    """Symbolic Jacobians of each expression with respect to ``fn_x`` and ``fn_u``."""
    out = []
    for e in exprs:
        out.append(ca.jacobian(e, fn_x))
        out.append(ca.jacobian(e, fn_u))
    return out


def plant_matrices(
    model: Model, x0: np.ndarray, u0: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact ``(A, B, C, D)`` of ``model`` at state ``x0`` [state units], input ``u0``, params ``p``."""
    fn = _plant_jac_function(model)
    A, B, C, D = (np.array(v, dtype=float) for v in fn(x0, u0, p))
    return A, B, C, D


_JAC_CACHE: dict[int, ca.Function] = {}


def _plant_jac_function(model: Model) -> ca.Function:
    key = id(model)
    if key not in _JAC_CACHE:
        x, u, p = model.x_sym, model.u_sym, model.p_sym
        A, B, C, D = jacobians(x, u, [model.xdot_sym, model.y_sym])
        _JAC_CACHE[key] = ca.Function(f"{model.name}_abcd", [x, u, p], [A, B, C, D])
    return _JAC_CACHE[key]


def linearize(model: Model, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, name: str = "") -> ct.StateSpace:
    """The continuous linearisation of ``model`` as a named :class:`control.StateSpace`.

    Args:
        x0: state vector [model state units]; u0: input vector; p: parameter vector.
    """
    A, B, C, D = plant_matrices(model, x0, u0, p)
    return ct.ss(
        A,
        B,
        C,
        D,
        states=model.state_names,
        inputs=model.input_names,
        outputs=model.output_names,
        name=name or f"{model.name}_lin",
    )


def linearize_discrete(
    dm: DiscreteModel, xc0: np.ndarray, m0: np.ndarray, pc: np.ndarray, name: str = ""
) -> ct.StateSpace:
    """The linearisation of a discrete controller, ``dt = Ts`` [s], states prefixed ``ctrl_``."""
    xc, m, p = (
        ca.SX.sym("xc", len(dm.states)),
        ca.SX.sym("m", len(dm.inputs)),
        ca.SX.sym("p", len(dm.param_names)),
    )
    nxt, y = dm.F(xc, m, p)
    A, B, C, D = jacobians(xc, m, [nxt, y])
    fn = ca.Function(f"{dm.name}_abcd", [xc, m, p], [A, B, C, D])
    A, B, C, D = (np.array(v, dtype=float) for v in fn(xc0, m0, pc))
    return ct.ss(
        A,
        B,
        C,
        D,
        dm.Ts,
        states=[CTRL_PREFIX + n for n in dm.state_names],
        inputs=dm.input_names,
        outputs=dm.output_names,
        name=name or f"{dm.name}_lin",
    )


def names(sys: ct.StateSpace, kind: str) -> list[str]:
    """Signal names of ``kind`` ("state", "input", "output") of a python-control system."""
    return list({"state": sys.state_labels, "input": sys.input_labels, "output": sys.output_labels}[kind])


def select(sys: ct.StateSpace, outputs: str | Sequence[str], inputs: str | Sequence[str]) -> ct.StateSpace:
    """The subsystem from ``inputs`` to ``outputs`` (names); unknown names raise SignalError."""
    outs = [outputs] if isinstance(outputs, str) else list(outputs)
    ins = [inputs] if isinstance(inputs, str) else list(inputs)
    for kind, want in (("output", outs), ("input", ins)):
        have = names(sys, kind)
        for n in want:
            if n not in have:
                raise SignalError(n, f"{kind} of {sys.name}", have)
    return sys[outs, ins]


def zoh(sys: ct.StateSpace, Ts: float) -> ct.StateSpace:
    """Zero-order-hold discretisation at period ``Ts`` [s] by the augmented matrix exponential.

    ``expm([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]]``; ``C``, ``D`` unchanged. Names kept.
    """
    A, B = np.asarray(sys.A), np.asarray(sys.B)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * Ts)
    return ct.ss(
        E[:n, :n],
        E[:n, n:],
        sys.C,
        sys.D,
        Ts,
        states=names(sys, "state"),
        inputs=names(sys, "input"),
        outputs=names(sys, "output"),
        name=f"{sys.name}_zoh",
    )


def residualize(sys: ct.StateSpace, fast: Sequence[str]) -> ct.StateSpace:
    """Quasi-static elimination of the states ``fast`` (set their derivatives to zero).

    With ``x = [s; f]``: ``0 = A_fs s + A_ff f + B_f u`` gives ``f = -A_ff^-1 (A_fs s + B_f u)``
    and the reduced ``(A_ss - A_sf A_ff^-1 A_fs, ...)``. For sliding LuGre bristle states
    this replaces the bristle dynamics by the slope of the steady-state curve
    ``d mu_ss/dv`` (continuous systems only).
    """
    st = names(sys, "state")
    for n in fast:
        if n not in st:
            raise SignalError(n, f"state of {sys.name}", st)
    fi = [st.index(n) for n in fast]
    si = [i for i in range(len(st)) if i not in fi]
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    Aff = A[np.ix_(fi, fi)]
    X = np.linalg.solve(Aff, np.hstack([A[np.ix_(fi, si)], B[fi, :]]))
    Xs, Xu = X[:, : len(si)], X[:, len(si) :]
    Ar = A[np.ix_(si, si)] - A[np.ix_(si, fi)] @ Xs
    Br = B[si, :] - A[np.ix_(si, fi)] @ Xu
    Cr = C[:, si] - C[:, fi] @ Xs
    Dr = D - C[:, fi] @ Xu
    return ct.ss(
        Ar,
        Br,
        Cr,
        Dr,
        states=[st[i] for i in si],
        inputs=names(sys, "input"),
        outputs=names(sys, "output"),
        name=f"{sys.name}_qs",
    )


def drop_conserved(sys: ct.StateSpace, tol: float = 1e-9) -> ct.StateSpace:
    """Remove the conserved state combinations ``w^T x`` (``w^T A = 0``, ``w^T B = 0``).

    Such a combination never changes, whatever the input: an uncontrollable
    eigenvalue at 0 (e.g. a LuGre bristle state at rest minus the slip it
    integrates). With ``N`` an orthonormal basis of those ``w`` and ``Q`` one of its
    complement, ``x = Q xi`` and ``xi' = Q^T A Q xi + Q^T B u``, ``y = C Q xi + D u``.
    ``tol`` is relative to the largest singular value of the row-equilibrated ``[A B]``. The reduced
    states are named ``xi0, xi1, ...``. Continuous systems only.
    """
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    M = np.hstack([A, B])
    rn = np.linalg.norm(M, axis=1)
    rn[rn == 0] = 1.0
    U, s, _ = np.linalg.svd(M / rn[:, None])  # rows equilibrated: the rank test is scale-free
    rank = int(np.sum(s > tol * s[0]))
    if rank == A.shape[0]:
        return sys
    Q = sla.orth(rn[:, None] * U[:, :rank])  # range of [A B] itself
    return ct.ss(
        Q.T @ A @ Q,
        Q.T @ B,
        C @ Q,
        D,
        states=[f"xi{i}" for i in range(rank)],
        inputs=names(sys, "input"),
        outputs=names(sys, "output"),
        name=f"{sys.name}_min",
    )


def _check_names(want: Sequence[str], have: Sequence[str], kind: str) -> None:
    for n in want:
        if n not in have:
            raise SignalError(n, kind, list(have))


def sampled_loop(
    plant_d: ct.StateSpace,
    ctrl: ct.StateSpace,
    sensors: Mapping[str, str],
    open_at: str | None = None,
    name: str = "closed_loop",
) -> ct.StateSpace:
    """Interconnect a ZOH-discretised plant with a discrete controller (same ``dt``).

    Args:
        plant_d: plant discretised at the controller period (:func:`zoh`).
        ctrl: discrete controller; its outputs that are plant inputs are commands.
        sensors: controller input name -> plant output name it samples.
        open_at: a controller input left unconnected: it becomes the system's input
            ``open_at`` and its sensor source the output ``open_at + '_return'``.

    The plant's remaining (exogenous) inputs stay inputs; outputs are all plant
    outputs plus the controller outputs prefixed ``ctrl_``. Sensor feed-through
    (``D`` from exogenous inputs to a sensed output) is kept; a command that
    feeds straight through to a sensed output would be an algebraic loop and is
    rejected (the simulator samples outputs before the command is applied).
    """
    if not (plant_d.isdtime() and ctrl.isdtime()) or abs(plant_d.dt - ctrl.dt) > 1e-15:
        raise ValueError("plant and controller must be discrete with the same sample period")
    p_in, p_out = names(plant_d, "input"), names(plant_d, "output")
    c_in, c_out = names(ctrl, "input"), names(ctrl, "output")
    _check_names(c_in, list(sensors), "sensor connection")
    _check_names(list(sensors.values()), p_out, "plant output")
    if open_at is not None:
        _check_names([open_at], c_in, "controller input")
    cmds = [n for n in c_out if n in p_in]
    exo = [n for n in p_in if n not in cmds]
    Ap, Bp, Cp, Dp = (np.asarray(M) for M in (plant_d.A, plant_d.B, plant_d.C, plant_d.D))
    Ac, Bc, Cc, Dc = (np.asarray(M) for M in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    ie = [p_in.index(n) for n in exo]
    ic = [p_in.index(n) for n in cmds]
    oc = [c_out.index(n) for n in cmds]
    if np.any(np.abs(Dp[:, ic][[p_out.index(s) for s in sensors.values()], :]) > 0):
        raise ValueError("a command feeds straight through to a sensed output (algebraic loop)")
    ext_names = list(exo) + ([open_at] if open_at else [])
    nx = Ap.shape[0]
    # sensor vector m = Mx x + Me e (+ Mo w for the opened channel)
    Mx = np.zeros((len(c_in), nx))
    Me = np.zeros((len(c_in), len(ext_names)))
    for i, cin in enumerate(c_in):
        if cin == open_at:
            Me[i, len(exo)] = 1.0
            continue
        j = p_out.index(sensors[cin])
        Mx[i] = Cp[j]
        Me[i, : len(exo)] = Dp[j, ie]
    # controller outputs c = Cc xc + Dc m
    Be = np.zeros((nx, len(ext_names)))
    Be[:, : len(exo)] = Bp[:, ie]
    Bcmd = Bp[:, ic]
    A = np.block(
        [
            [Ap + Bcmd @ Dc[oc] @ Mx, Bcmd @ Cc[oc]],
            [Bc @ Mx, Ac],
        ]
    )
    B = np.vstack([Be + Bcmd @ Dc[oc] @ Me, Bc @ Me])
    De = np.zeros((len(p_out), len(ext_names)))
    De[:, : len(exo)] = Dp[:, ie]
    Dcmd = Dp[:, ic]
    C_pl = np.hstack([Cp + Dcmd @ Dc[oc] @ Mx, Dcmd @ Cc[oc]])
    D_pl = De + Dcmd @ Dc[oc] @ Me
    C_ct = np.hstack([Dc @ Mx, Cc])
    D_ct = Dc @ Me
    C, D = np.vstack([C_pl, C_ct]), np.vstack([D_pl, D_ct])
    outs = list(p_out) + [CTRL_PREFIX + n for n in c_out]
    if open_at:
        j = p_out.index(sensors[open_at])
        C = np.vstack([C, C_pl[j]])
        D = np.vstack([D, D_pl[j]])
        outs.append(open_at + "_return")
    return ct.ss(
        A,
        B,
        C,
        D,
        plant_d.dt,
        states=names(plant_d, "state") + names(ctrl, "state"),
        inputs=ext_names,
        outputs=outs,
        name=name,
    )


@dataclass(frozen=True)
class LoopAnalysis:
    """Loop transfer ``L``, sensitivity ``S``, complementary sensitivity ``T`` and margins.

    Attributes:
        gm: upward gain margin as a ratio [1]: the smallest ``1/|L|`` at a -180 deg
            crossing where ``|L| < 1`` (inf when there is none).
        gm_db: the same in dB.
        gm_low_db: downward gain margin [dB]: the largest ``-20 log10 |L|`` at a -180 deg
            crossing where ``|L| > 1`` (a conditionally stable loop destabilises if its
            gain falls by that much; -inf when there is none).
        pm: phase margin [deg]; sm: stability (vector) margin, min |1 + L| [1].
        w_gm, w_pm: crossover frequencies [rad/s].
        stable: all closed-loop eigenvalues strictly inside the unit circle.
        rho: largest closed-loop eigenvalue magnitude [1].
    """

    L: ct.StateSpace
    S: ct.StateSpace
    T: ct.StateSpace
    gm: float
    gm_db: float
    gm_low_db: float
    pm: float
    sm: float
    w_gm: float
    w_pm: float
    stable: bool
    rho: float


def loop_analysis(open_loop: ct.StateSpace, channel: str, f_drift: float = 0.0) -> LoopAnalysis:
    """Analyse the loop opened at controller input ``channel`` (see :func:`sampled_loop`).

    ``L = -P_open`` with ``P_open`` from input ``channel`` to output ``channel + '_return'``.
    ``stable`` and ``rho`` disregard closed-loop modes whose natural frequency is
    below ``f_drift`` [Hz] (the slow drift of the absolute angle when nothing
    centres it; 0 keeps every mode).
    """
    P_open = select(open_loop, channel + "_return", channel)
    L = ct.ss(P_open.A, P_open.B, -P_open.C, -P_open.D, P_open.dt, name="L")
    one = ct.ss([], [], [], [[1.0]], P_open.dt)
    S = ct.feedback(one, L)
    T = ct.feedback(L, one)
    with warnings.catch_warnings():  # its fallback to the 'frd' method is the accurate path here
        warnings.simplefilter("ignore", UserWarning)
        gms, _, sms, w_gms, _, _ = ct.stability_margins(L, returnall=True)
    gms, w_gms = np.atleast_1d(gms).astype(float), np.atleast_1d(w_gms).astype(float)
    up = gms > 1.0  # -180 deg crossings below |L| = 1: the gain may rise by gm
    gm = float(np.min(gms[up])) if np.any(up) else float("inf")
    w_gm = float(w_gms[up][np.argmin(gms[up])]) if np.any(up) else float("nan")
    gm_low = float(np.max(gms[~up])) if np.any(~up) else 0.0
    sm = float(np.min(np.atleast_1d(sms))) if np.size(sms) else 1.0
    pm, w_pm = phase_margin(L)
    rho = 0.0
    if S.nstates:
        z = np.linalg.eigvals(np.asarray(S.A)).astype(complex)
        with np.errstate(divide="ignore"):
            f_n = np.abs(np.log(z) / S.dt) / (2 * np.pi)
        keep = np.abs(z[f_n >= f_drift])
        rho = float(np.max(keep)) if keep.size else 0.0
    gm = float(gm) if gm is not None else float("inf")
    gm_db = 20 * np.log10(gm) if np.isfinite(gm) and gm > 0 else float("inf")
    gm_low_db = 20 * np.log10(gm_low) if gm_low > 0 else -float("inf")
    return LoopAnalysis(
        L, S, T, gm, float(gm_db), float(gm_low_db), float(pm), sm, w_gm, float(w_pm), rho < 1.0, rho
    )


def phase_margin(L: ct.StateSpace, n_grid: int = 4000) -> tuple[float, float]:
    """Smallest phase margin over all gain crossovers ``|L| = 1`` and its frequency [deg, rad/s].

    At each crossover the margin is the angle between ``L`` and the critical point
    ``-1``: ``180 - |arg L|`` with ``arg`` in (-180, 180] (so a crossover at +99 deg
    has 81 deg, not the -81 that wrapping ``180 + arg L`` gives). Crossovers are
    bracketed on a log grid from ``1e-3`` rad/s to the Nyquist frequency and refined by
    bisection; ``(inf, nan)`` when ``|L|`` never crosses 1.
    """
    w_hi = np.pi / L.dt if L.isdtime() else 1e6
    w = np.geomspace(1e-3, w_hi * (1 - 1e-9), n_grid)
    mag = np.abs(np.asarray(L(np.exp(1j * w * L.dt) if L.isdtime() else 1j * w)).reshape(-1))
    f = np.log(mag)
    best, w_best = float("inf"), float("nan")
    for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        a, b = w[i], w[i + 1]
        for _ in range(60):
            c = np.sqrt(a * b)
            fc = np.log(abs(complex(L(np.exp(1j * c * L.dt) if L.isdtime() else 1j * c))))
            a, b = (c, b) if np.sign(fc) == np.sign(f[i]) else (a, c)
        wc = np.sqrt(a * b)
        Lc = complex(L(np.exp(1j * wc * L.dt) if L.isdtime() else 1j * wc))
        pm = 180.0 - abs(np.degrees(np.angle(Lc)))
        if pm < best:
            best, w_best = float(pm), float(wc)
    return best, w_best


@dataclass(frozen=True)
class Mode:
    """One eigenvalue: ``lam`` (continuous, 1/s), natural frequency [Hz], damping ratio [1]."""

    lam: complex
    f_n: float
    zeta: float


def modes(sys: ct.StateSpace) -> list[Mode]:
    """Eigenvalues with natural frequencies and damping ratios, sorted by frequency.

    Discrete eigenvalues ``z`` are mapped to ``lam = ln(z) / dt`` first;
    ``f_n = |lam| / (2 pi)``, ``zeta = -Re(lam) / |lam|`` (1 for ``lam = 0``).
    """
    ev = np.linalg.eigvals(np.asarray(sys.A))
    if sys.isdtime():
        with np.errstate(divide="ignore"):
            ev = np.log(ev.astype(complex)) / sys.dt
    out = []
    for lam in ev:
        w = abs(lam)
        out.append(Mode(complex(lam), float(w / (2 * np.pi)), float(-lam.real / w) if w > 0 else 1.0))
    return sorted(out, key=lambda m: m.f_n)


def as_dict(sys: ct.StateSpace) -> dict[str, Any]:
    """Matrices and names of ``sys`` as plain lists (for JSON)."""
    return {
        "A": np.asarray(sys.A).tolist(),
        "B": np.asarray(sys.B).tolist(),
        "C": np.asarray(sys.C).tolist(),
        "D": np.asarray(sys.D).tolist(),
        "states": names(sys, "state"),
        "inputs": names(sys, "input"),
        "outputs": names(sys, "output"),
        "dt": 0.0 if sys.isctime() else float(sys.dt),
    }
