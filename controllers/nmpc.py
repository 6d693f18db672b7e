"""NMPC friction-compensating assist: Gauss-Newton RTI on the design model with a LuGre column state.

**Prediction model** (at the ECU rate, :func:`prediction`). States
``x = [theta_sw, omega_sw, theta_ww, omega_ww, i_m, z]``, input ``i_tgt``:

* the mechanics and current loop are the two-inertia design model
  (:func:`plant.ceps.design_model`, torque port, current lag) made frictionless like the
  comparison's reference (:func:`plant.friction.frictionless`: every friction force times
  ``frictionless_scale``; the bristle states held at 0). That model is linear (springs,
  inertias, rigid gear ratios, the lag), so its exact Jacobians at rest are the model:
  ``x_m' = A x_m + B [T_drv, i_tgt, F]``, ``T_tb = C_T x_m``, ``E_cmd = C_E x_m + D_E i_tgt``
  (built from the law's plant parameters inside the law, not stored);
* the column's friction is the lumped LuGre element of the design procedure (Stribeck and
  load fit to the design model's sliding friction, presliding spring from its contacts;
  :func:`controllers.design.column_friction`, :func:`controllers.design.presliding`) in torque
  form on the column speed ``w = omega_ww``::

      z'  = w - sigma0 |w| z / g(w)
      T_f = sigma0 z + sigma1(w) z' + b w + L(T_a, w, zeta) zeta,   T_a = r_m k_t i_m

  entering the column as the rack force ``F = F_hat + k_rack G (theta_ww - theta_ww,0) +
  kappa_pred T_f / G`` (``G`` the rack's ratio to the column, so ``G F`` is the column torque;
  the estimated force locally a spring whose stiffness ``k_rack`` is the parameter set's vehicle
  in steady cornering at the measured speed, :func:`plant.components.vehicle.rack_stiffness`,
  not a test bench's spring; ``kappa_pred`` the share of the friction predicted, and so
  compensated);
* discretised by :func:`ceps_ctrl.rti.split_step`: ``z`` and ``i_m`` (rates affine in
  themselves) exactly over each sub-step with the others held, RK4 on the mechanics.

**Estimated state** (sensor signals only): the EKF of :mod:`controllers.ekf_law` (column
angle and speed, current, every bristle state and the rack force ``F_hat``) corrected with the
motor angle and current; the wheel from the torque sensor, ``theta_sw = theta_ww + (T_tb_s -
c_tb w_tw) / k_tb``, ``omega_sw = omega_ww + w_tw`` with the twist rate ``w_tw`` the low-passed
difference of ``T_tb_s / k_tb``; the driver torque held at ``T_tb_s`` (the wheel in balance);
``z`` so that the lumped element gives the EKF's column friction ``T_f_hat`` (its quasi-static
part, clipped to ``+-g(w)/sigma0``).

**Objective**: the torsion-bar torque follows the steering feel of the frictionless reference
system (the map on the frictionless plant) from the estimated rack force and steering state:
that system, the prediction's mechanics without the lumped friction and the standard map in
the loop as the ECU runs it (lead, boost, filtered motor-speed damping), is simulated over the
horizon from the same initial state (:func:`reference_trajectory`), giving per stage the torque
``T_ref,k+1`` it would have and the current ``i_ref,k`` it would draw (plus ``kappa_ff`` times
the EKF's friction, at the map's calibration). Stage residuals ``sqrt(w_T) (T_tb,k+1 -
T_ref,k+1)``, ``sqrt(w_i) (u_k - i_ref,k)``, ``sqrt(w_di) (u_k - u_k-1)``. The prediction and
the reference share the estimated rack force, so an error in it (the EKF cannot tell rack force
from friction while the column sticks) moves both alike and leaves the tracking error, which is
the friction the prediction carries (``kappa_pred`` times the lumped element) and what the
current does about it. (A quasi-static target, ``T_ref + B(T_ref) = G F_hat + damping``, asks
the torque at once: it takes the column's inertia out of the feel and puts the rack-force
estimate's error straight into the target; on this plant that loop cycled.) Constraints:
``|u_k| <= i_max``, ``|u_k - u_k-1| <= di_max T_s``, ``|E_cmd,k| <= V_max`` (voltage with
back-EMF; ``V_max`` of the design model at the estimated current).

**Solver**: :class:`ceps_ctrl.rti.RTI` (one linearise-condense-QP-update per sample, the
guess the shifted last solution). **Safety**: if the QP check fails (solver failure,
non-finite values, iteration budget) the sample's current is the standard map's
(:func:`controllers.standard_map.update`, whose states run every sample), the guess restarts
from it and the fallback counter ``n_fallback`` counts up. The estimator's innovation monitor
(:func:`controllers.estimator.monitor_statistic`, as the EKF law's) trips a blend to the map
over ``monitor.T_blend`` when the estimate diverges from the sensors (:mod:`controllers.degrade`),
and the command is slewed within the map's ``di_max`` from the current applied last sample
(:func:`controllers.standard_map.slewed`), so a fallback never steps the current faster than the
power stage follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import choice, int_param, param
from ceps_ctrl.rti import RTI, SOLVERS, QPSettings, split_step
from controllers import degrade, estimator, standard_map
from controllers import design as bench_design
from controllers.base import SENSOR_CHANNELS, AssistLaw, Counter, Estimate, LawSpec, Tuning
from controllers.estimator import EKFNoise, EstimatorDesign, MonitorDesign, MonitorModel
from plant import lumped_column
from plant.ceps import design_model
from plant.components.vehicle import rack_stiffness
from plant.friction import frictionless
from plant.lumped_column import ColumnFriction, Presliding
from plant.parameters import CepsParams

MECH = ("theta_sw", "omega_sw", "theta_ww", "omega_ww", "i_m")  # design-model states predicted
PRED_STATES = MECH + ("z",)
PRED_INPUTS = ("T_drv", "i_tgt", "F_ld")  # design-model inputs the prediction drives


# ------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class Horizon:
    N: int = int_param("prediction horizon [ECU samples]", ge=1, le=400)
    n_sub: int = int_param("sub-steps of the prediction per ECU sample", ge=1, le=50)


@dataclass(frozen=True)
class Weights:
    w_T: float = param("1/(N*m)^2", "torsion-bar torque tracking weight", gt=0, typical=(1e-3, 1e6))
    w_i: float = param("1/A^2", "weight of the current's deviation from the reference system's", ge=0)
    w_di: float = param("1/A^2", "weight of the current change per sample", ge=0)


@dataclass(frozen=True)
class Limits:
    i_max: float = param("A", "current limit", gt=0, typical=(5.0, 200.0))
    di_max: float = param("A/s", "current-rate limit", gt=0, typical=(1e2, 1e7))


@dataclass(frozen=True)
class QP:
    solver: str = choice("QP solver of the condensed problem", SOLVERS)
    max_iter: int = int_param("iteration budget of the QP solver", ge=1, le=100000)
    tol_primal: float = param("A", "largest bound violation of an accepted QP solution", gt=0)
    tol_dual: float = param("1", "largest relative stationarity residual of an accepted solution", gt=0)
    reg: float = param("1/A^2", "regularisation added to the Gauss-Newton Hessian", ge=0)
    osqp_eps: float = param("1", "OSQP's absolute and relative tolerance", gt=0, lt=1)


@dataclass(frozen=True)
class Estimation:
    f_twist: float = param("Hz", "cut-off of the torsion-bar twist-rate filter", gt=0, typical=(1.0, 400.0))
    frictionless_scale: float = param("1", "friction of the prediction's mechanics, times", gt=0, lt=1)
    omega_eps: float = param("rad/s", "smooth |w| of the lumped element", gt=0, typical=(1e-7, 1e-2))
    kappa_ff: float = param(
        "1", "share of the EKF's friction in the current the penalty centres on", ge=0, le=1.5
    )
    kappa_pred: float = param("1", "share of the lumped friction the prediction applies", ge=0, le=1.5)
    zeta: float = param(
        "1",
        "damping ratio of the lumped element's presliding spring on the column inertia",
        ge=0,
        typical=(0.1, 2.0),
    )


@dataclass(frozen=True)
class NMPCTuning:
    """The NMPC's tuning (``controllers/params/nmpc.toml``): horizon, weights, limits, QP, estimation."""

    horizon: Horizon
    weights: Weights
    limits: Limits
    qp: QP
    estimation: Estimation
    estimator: EstimatorDesign
    monitor: MonitorDesign

    def validate(self) -> list[str]:
        w = self.weights
        if w.w_i == 0 and w.w_di == 0 and self.qp.reg == 0:
            return ["weights.w_i, weights.w_di, qp.reg: one must be > 0 (else the QP Hessian is singular)"]
        return []


@dataclass(frozen=True)
class NMPCParams:
    map: standard_map.StandardMapParams
    model: CepsParams
    noise: EKFNoise
    friction: ColumnFriction
    presliding: Presliding
    tuning: NMPCTuning
    fallback: degrade.Fallback
    monitor: MonitorModel


def default_tuning_path() -> Path:
    return Path(str(resources.files("controllers") / "params" / "nmpc.toml"))


def load_tuning(path: str | Path | None = None) -> NMPCTuning:
    """The NMPC tuning from ``path`` (the shipped ``nmpc.toml`` when None); bad keys name themselves."""
    return param_sets.load_toml(NMPCTuning, path or default_tuning_path())


def settings(t: NMPCTuning, solver: str | None = None) -> QPSettings:
    q = t.qp
    return QPSettings(
        solver=solver or q.solver, max_iter=q.max_iter, tol_primal=q.tol_primal, tol_dual=q.tol_dual,
        reg=q.reg, osqp_eps=q.osqp_eps,
    )  # fmt: skip


# ---------------------------------------------------------------------- stage data
class _Pack:
    """Named slices of one stage-data vector ``q`` (built in order, read by name)."""

    def __init__(self) -> None:
        self.names: list[tuple[str, int, tuple[int, int]]] = []
        self.n = 0

    def add(self, name: str, rows: int, cols: int = 1) -> None:
        self.names.append((name, self.n, (rows, cols)))
        self.n += rows * cols

    def view(self, q: Any) -> dict[str, Any]:
        out = {}
        for name, i0, (r, c) in self.names:
            out[name] = ca.reshape(q[i0 : i0 + r * c], r, c) if c > 1 else q[i0 : i0 + r]
        return out


# --------------------------------------------------------------------- prediction model
@cache
def _design() -> Any:
    return design_model("two_inertia", "torque", "lag")


def friction_mask(p: CepsParams) -> np.ndarray:
    """1 where :func:`plant.friction.frictionless` scales a parameter of the design model, else 0."""
    m = _design()
    half = m.pvec(frictionless(p, 0.5))
    return (np.abs(half - m.pvec(p)) > 0).astype(float)


@lru_cache(maxsize=8)
def _linear_fn(mask: tuple[float, ...]) -> ca.Function:
    """``(pv, k) -> (A, B, C_T, C_E, D_E, G, r_m, k_t, k_tb, c_tb, J_sw)``: the frictionless design model
    at rest, exact Jacobians (module docstring), from the plant parameter vector ``pv``."""
    m = _design()
    pv, k = ca.SX.sym("pv", len(m.param_names)), ca.SX.sym("k")
    msk = ca.DM(mask)
    pf = pv * (1 + msk * (k - 1))
    x, u = ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu)
    f, h = m.f(x, u, pf), m.h(x, u, pf)
    si = [m.index("state", n) for n in MECH]
    ui = [m.index("input", n) for n in PRED_INPUTS]
    A = ca.jacobian(f[si], x)[:, si]
    B = ca.jacobian(f[si], u)[:, ui]
    yT, yE = h[m.index("output", "T_tb")], h[m.index("output", "E_cmd")]
    C_T = ca.jacobian(yT, x)[:, si]
    C_E = ca.jacobian(yE, x)[:, si]
    D_E = ca.jacobian(yE, u)[:, m.index("input", "i_tgt")]
    at = ca.Function("at", [x, u, pv, k], [A, B, C_T, C_E, D_E])
    outs = list(at(ca.DM.zeros(m.nx), ca.DM.zeros(m.nu), pv, k))
    ps = param_sets.symbolic(CepsParams, pf)
    r = m.mechanism.ratios(ps)
    extra = [r["r"], r["m"], ps.motor.k_t, ps.torsion_bar.k_tb, ps.torsion_bar.c_tb, ps.steering_wheel.J_sw]
    outs = list(outs) + [ca.SX(e) for e in extra]
    return ca.Function("nmpc_linear", [pv, k], outs)


def voltage_fn() -> ca.Function:
    """``(i_m, pv) -> V_max`` [V]: the design model's available voltage at the current ``i_m`` [A]."""
    m = _design()
    pv, i = ca.SX.sym("pv", len(m.param_names)), ca.SX.sym("i")
    x = ca.SX.zeros(m.nx)
    x[m.index("state", "i_m")] = i
    V = m.h(x, ca.SX.zeros(m.nu), pv)[m.index("output", "V_max")]
    return ca.Function("nmpc_vmax", [i, pv], [V])


MATRICES = ("A", "B", "C_T", "C_E", "D_E")


@dataclass(frozen=True)
class Structure:
    """The prediction's matrices' structure: per matrix its sparsity and, per structural nonzero, a
    constant (e.g. the 1 of ``theta' = omega``) or None (a value carried in the stage data)."""

    patterns: tuple[tuple[int, int, tuple[int, ...], tuple[int, ...]], ...]  # (rows, cols, colind, row)
    constants: tuple[tuple[float | None, ...], ...]

    def sparsity(self, i: int) -> ca.Sparsity:
        r, c, colind, row = self.patterns[i]
        return ca.Sparsity(r, c, list(colind), list(row))


@lru_cache(maxsize=8)
def structure(mask: tuple[float, ...]) -> Structure:
    """The structure of :func:`_linear_fn`'s matrices (symbolic in the plant parameters)."""
    m = _design()
    pv = ca.SX.sym("pv", len(m.param_names))
    outs = _linear_fn(mask)(pv, ca.SX.sym("k"))[: len(MATRICES)]
    consts = tuple(
        tuple(float(o.nz[i]) if o.nz[i].is_constant() else None for i in range(o.nnz())) for o in outs
    )
    pats = tuple(
        (o.size1(), o.size2(), tuple(o.sparsity().colind()), tuple(o.sparsity().row())) for o in outs
    )
    return Structure(pats, consts)


def _stage_pack(st: Structure) -> _Pack:
    q = _Pack()
    for name, c in zip(MATRICES, st.constants, strict=True):
        q.add(name, sum(v is None for v in c))
    for name, r in (
        ("G", 1), ("r_m", 1), ("k_t", 1), ("T_drv", 1), ("F", 1), ("V_max", 1), ("lugre", 7),
        ("load", len(lumped_column.GEAR_FIELDS) + 1),
        ("w_eps", 1), ("sw", 3), ("lim", 2), ("k_rack", 1), ("theta0", 1), ("kappa_f", 1),
    ):  # fmt: skip
        q.add(name, r)
    return q


def matrix(st: Structure, name: str, values: Any) -> ca.SX:
    """Matrix ``name`` on its structural pattern: constants in place, the others from ``values``."""
    i = MATRICES.index(name)
    sp, cs = st.sparsity(i), st.constants[i]
    nz, k = [], 0
    for c in cs:
        if c is None:
            nz.append(values[k])
            k += 1
        else:
            nz.append(ca.SX(c))
    return ca.SX(sp, ca.vertcat(*nz)) if nz else ca.SX(sp)


def matrix_values(st: Structure, name: str, M: ca.SX) -> ca.SX:
    """The stage-data entries of matrix ``M`` (its non-constant structural nonzeros)."""
    i = MATRICES.index(name)
    M = ca.SX(M)
    assert M.sparsity() == st.sparsity(i), name
    return ca.vertcat(*[M.nz[k] for k, c in enumerate(st.constants[i]) if c is None])


def _element(v: Any) -> tuple[ColumnFriction, Presliding, Any]:
    """The lumped column element (:mod:`plant.lumped_column`) and its load term's smoothing [N m] from
    the ``q`` view."""
    L, ld = v["lugre"], v["load"]
    n = len(lumped_column.GEAR_FIELDS)
    fr = ColumnFriction(T_c=L[0], T_s=L[1], omega_s=L[2], b=L[6], gear=lumped_column.gear_of(ld[:n]))
    return fr, Presliding(sigma0=L[3], sigma1=L[4], omega_d=L[5]), ld[n]


def lumped_friction(z: Any, w: Any, i_m: Any, v: dict[str, Any]) -> tuple[Any, Any]:
    """``(z' [rad/s], T_f [N m])`` of the lumped element at the assist ``T_a = r_m k_t i_m`` (module
    docstring; :func:`plant.lumped_column.bristle_rate`, :func:`plant.lumped_column.torque`)."""
    fr, pre, eps = _element(v)
    zd = lumped_column.bristle_rate(z, w, fr, pre, v["w_eps"])
    return zd, lumped_column.torque(z, zd, w, v["r_m"] * v["k_t"] * i_m, fr, pre, eps)


def prediction_rhs(st: Structure, x: Any, u: Any, q: Any) -> Any:
    """``x' = f(x, i_tgt, q)`` of the prediction model (module docstring), ``q`` the stage data."""
    v = _stage_pack(st).view(q)
    xm, z = x[:5], x[5]
    zd, T_f = lumped_friction(z, xm[3], xm[4], v)
    F = v["F"] + v["k_rack"] * v["G"] * (xm[2] - v["theta0"])  # the rack force, locally a spring
    uu = ca.vertcat(v["T_drv"], u[0], F + v["kappa_f"] * T_f / v["G"])
    A, B = matrix(st, "A", v["A"]), matrix(st, "B", v["B"])
    return ca.vertcat(ca.mtimes(A, xm) + ca.mtimes(B, uu), zd)


STAGE = ("T_ref", "i_ref")  # the per-stage data: reference torque at k+1 [N m], reference current [A]


def torque(st: Structure, x: Any, q: Any) -> Any:
    """The torsion-bar torque ``T_tb = C_T x_m`` [N m] of a prediction state ``x``."""
    v = _stage_pack(st).view(q)
    return ca.mtimes(matrix(st, "C_T", v["C_T"]), x[:5])


def residual(st: Structure, xn: Any, u: Any, up: Any, q: Any, s: Any) -> Any:
    """Stage residuals (module docstring); ``s = (T_ref,k+1, i_ref,k)`` the stage's reference."""
    sw = _stage_pack(st).view(q)["sw"]  # sqrt of w_T, w_i, w_di
    T = torque(st, xn, q)
    return ca.vertcat(sw[0] * (T - s[0]), sw[1] * (u[0] - s[1]), sw[2] * (u[0] - up[0]))


def constraint(st: Structure, x: Any, u: Any, up: Any, q: Any) -> Any:
    """``[u_k - u_k-1 [A], E_cmd,k [V]]`` (module docstring)."""
    v = _stage_pack(st).view(q)
    E = ca.mtimes(matrix(st, "C_E", v["C_E"]), x[:5]) + matrix(st, "D_E", v["D_E"]) * u[0]
    return ca.vertcat(u[0] - up[0], E)


@lru_cache(maxsize=16)
def rti(N: int, n_sub: int, Ts: float, qs: QPSettings, st: Structure) -> RTI:
    """The RTI of the NMPC for horizon ``N``, ``n_sub`` sub-steps, period ``Ts`` [s], QP settings and
    the prediction's structure."""
    pk = _stage_pack(st)
    phi = split_step(
        lambda x, u, q: prediction_rhs(st, x, u, q), len(PRED_STATES), 1, pk.n,
        fast=[PRED_STATES.index("z")], h=Ts, n_sub=n_sub, name="nmpc_phi",
    )  # fmt: skip
    x, u, up, q = ca.SX.sym("x", 6), ca.SX.sym("u", 1), ca.SX.sym("up", 1), ca.SX.sym("q", pk.n)
    s = ca.SX.sym("s", len(STAGE))
    res = ca.Function("nmpc_res", [x, u, up, q, s], [residual(st, x, u, up, q, s)])
    con = ca.Function("nmpc_con", [x, u, up, q], [constraint(st, x, u, up, q)])

    def bounds(q: Any) -> tuple[Any, Any, Any, Any]:
        v = pk.view(q)
        i_max, du = v["lim"][0], v["lim"][1]
        V = v["V_max"]
        return -i_max, i_max, ca.vertcat(-du, -V), ca.vertcat(du, V)

    return RTI(phi, res, con, bounds, N, qs, name=f"nmpc_{qs.solver}", ns=len(STAGE))


# ------------------------------------------------------------------------- reference
def reference_trajectory(
    R: RTI,
    st: Structure,
    mp: standard_map.StandardMapParams,
    x0: Any,
    q_ref: Any,
    mt: standard_map.MapTerms,
    v_veh: Any,
    T_f: Any,
    kappa_ff: Any,
    r_m: Any,
) -> tuple[Any, Any]:
    """The frictionless reference system over the horizon: ``(S, i_ref_0)``.

    From the prediction's initial state ``x0`` (the estimated steering state and rack force),
    the design model without friction (``q_ref``: the stage data with the lumped friction off)
    runs with the standard map in the loop, sample by sample as the ECU runs it: at stage 0 the
    map's own terms ``mt`` of this sample; at stage k >= 1 the map's step
    (:func:`controllers.standard_map.map_terms`) on the predicted torque ``T_k = C_T x_k`` [N m],
    the predicted motor angle ``r_m theta_ww,k`` [rad] (the map differences it as it does the
    sensor; stage 0's angle is the estimate's, so the first difference is the predicted motion,
    not the sensor's offset from the estimate) and the speed ``v_veh`` [m/s]. Per stage ``S``
    holds ``T_ref,k+1 = C_T x_ref,k+1`` [N m] (the torque that system gives) and the current the
    penalty centres on, the reference's current plus ``kappa_ff`` times the estimated column
    friction ``T_f`` [N m] (at the map's calibration). The reference shares the prediction's
    rack force and mechanics, so an error of the estimated rack force moves both alike.
    """
    x, xm = x0, {**mt.nxt, "theta_m_prev": r_m * x0[2]}
    T_col = mt.T_boost + mt.T_damp
    S, i_first, T_k = [], None, None
    for k in range(R.N):
        if k > 0:  # T_k: the torque of this stage's state, the last stage's T_ref
            sensed = Vars({"T_tb_s": T_k, "theta_m_s": r_m * x[2], "v_veh_s": v_veh})
            terms = standard_map.map_terms(Vars(xm), sensed, mp)
            T_col, xm = terms.T_boost + terms.T_damp, terms.nxt
        x = R.phi(x, standard_map.command(T_col, mp)["i_tgt"], q_ref)
        i_c = standard_map.command(T_col + kappa_ff * T_f, mp)["i_tgt"]
        T_k = torque(st, x, q_ref)
        S += [T_k, i_c]
        i_first = i_c if i_first is None else i_first
    return ca.vertcat(*S), i_first


# ------------------------------------------------------------------------------- law
NMPC_STATES = (
    Signal("w_tw", "rad/s", "filtered torsion-bar twist rate"),
    Signal("i_prev", "A", "current target applied last sample"),
    Signal("n_fallback", "1", "samples that fell back to the standard map"),
)
OUTPUTS = (
    standard_map.OUTPUTS
    + degrade.OUTPUTS
    + (
        Signal(
            "T_ref", "N*m", "reference torsion-bar torque at the next sample (frictionless steering feel)"
        ),
        Signal("i_ref", "A", "the current the penalty centres on at this sample"),
        Signal("T_f_hat", "N*m", "EKF column friction"),
        Signal("F_r_hat", "N", "estimated rack force"),
        Signal("i_nmpc", "A", "the NMPC's current (before the fallback choice)"),
        Signal("i_map", "A", "the standard map's current"),
        Signal("qp_ok", "1", "1 when the QP solution passed its check"),
        Signal("fallback", "1", "1 when this sample fell back to the map"),
        Signal("n_fallback", "1", "fallbacks so far"),
        Signal("kkt_primal", "A", "largest bound violation of the QP solution"),
        Signal("kkt_dual", "1", "relative stationarity residual of the QP solution"),
    )
)
INPUTS = tuple(s for s in SENSOR_CHANNELS if s.name in estimator.SENSORS)


def _u_names(N: int) -> list[str]:
    return [f"U_{k}" for k in range(N)]


def state_signals(params: NMPCParams) -> tuple[Signal, ...]:
    out = standard_map.STATES + estimator.states(1.0 / params.map.sample_rate) + NMPC_STATES + degrade.STATES
    out += tuple(
        Signal(n, "A", "current guess of the horizon (shifted last solution)")
        for n in _u_names(params.tuning.horizon.N)
    )
    return out


def stage_data(
    p: NMPCParams,
    st: Structure,
    lin: list[Any],
    T_drv: Any,
    F: Any,
    V: Any,
    theta0: Any,
    kappa_f: Any,
    k_rack: Any,
) -> Any:
    """The common stage-data vector ``q_c`` (:func:`_stage_pack` order); ``kappa_f`` [1] the share
    of the lumped friction the dynamics apply, ``k_rack`` [N/m] the rack load's stiffness."""
    G, r_m, k_t = lin[5:8]
    f, pre, t = p.friction, p.presliding, p.tuning
    w = t.weights
    parts = [matrix_values(st, n, lin[i]) for i, n in enumerate(MATRICES)]
    parts += [
        G, r_m, k_t, T_drv, F, V,
        ca.vertcat(f.T_c, f.T_s, f.omega_s, pre.sigma0, pre.sigma1, pre.omega_d, f.b),
        ca.vertcat(*lumped_column.gear_values(f.gear), t.estimation.omega_eps * f.T_c),
        t.estimation.omega_eps,
        ca.vertcat(ca.sqrt(w.w_T), ca.sqrt(w.w_i), ca.sqrt(w.w_di)),
        ca.vertcat(t.limits.i_max, t.limits.di_max / p.map.sample_rate),
        k_rack, theta0, kappa_f,
    ]  # fmt: skip
    return ca.vertcat(*parts)


def initial_bristle(T_f: Any, w: Any, i_m: Any, v: dict[str, Any]) -> Any:
    """``z`` [rad] whose quasi-static lumped friction is ``T_f`` [N m]
    (:func:`plant.lumped_column.quasi_static_bristle`)."""
    fr, pre, eps = _element(v)
    return lumped_column.quasi_static_bristle(T_f, w, v["r_m"] * v["k_t"] * i_m, fr, pre, eps)


def _core(params: NMPCParams, solver: str) -> ca.Function:
    """The law's whole step as one Function ``(xc, m, pc) -> (xc_next, y)`` (module docstring)."""
    return _build(params, solver)[0]


def problem_fn(params: NMPCParams) -> ca.Function:
    """``(xc, m, pc) -> (x0, U, u_prev, q)``: the optimal control problem the law solves at a sample
    (the prediction's initial state, the guess, the last current and the stage data), for checks
    against other solvers."""
    return _build(params, params.tuning.qp.solver)[1]


@lru_cache(maxsize=8)
def _build(params: NMPCParams, solver: str) -> tuple[ca.Function, ca.Function]:
    Ts = 1.0 / params.map.sample_rate
    states = state_signals(params)
    names = [s.name for s in states]
    pcs = ca.SX.sym("pc", len(param_sets.float_leaves(NMPCParams, params)))
    p = param_sets.symbolic(NMPCParams, pcs, params)
    xcs, ms = ca.SX.sym("xc", len(states)), ca.SX.sym("m", len(INPUTS))
    xc = Vars({n: xcs[i] for i, n in enumerate(names)})
    m = Vars({s.name: ms[i] for i, s in enumerate(INPUTS)})
    t = p.tuning
    N = params.tuning.horizon.N
    # map (the fallback), its states run every sample
    mt = standard_map.map_terms(xc, m, p.map)
    cmd_map = standard_map.command(mt.T_boost + mt.T_damp, p.map)
    # the column estimator's correction (controllers.estimator)
    est = estimator.correct(xc, m, p.model, p.noise, Ts)
    T_f_hat, F_hat, pv = est.T_f, est.F_r, est.model_vector
    th_c, w_c, i_c = est.theta_c, est.omega_c, est.i_m
    # prediction model at rest (frictionless design model), wheel from the torque sensor
    mask = tuple(friction_mask(params.model))
    st = structure(mask)
    lin = _linear_fn(mask)(pv, t.estimation.frictionless_scale)
    r_m, k_tb, c_tb = lin[6], lin[8], lin[9]
    l_tw = standard_map.first_order_gain(t.estimation.f_twist, Ts)
    w_tw = xc.w_tw + l_tw * ((m.T_tb_s - xc.T_prev) / (Ts * k_tb) - xc.w_tw)
    x0 = ca.vertcat(th_c + (m.T_tb_s - c_tb * w_tw) / k_tb, w_c + w_tw, th_c, w_c, i_c, 0.0)
    mp = p.map
    V = voltage_fn()(i_c, pv)
    k_rack = rack_stiffness(p.model.vehicle, m.v_veh_s)
    q = stage_data(p, st, list(lin), m.T_tb_s, F_hat, V, th_c, t.estimation.kappa_pred, k_rack)
    v = _stage_pack(st).view(q)
    x0[5] = initial_bristle(T_f_hat, w_c, i_c, v)
    R = rti(N, params.tuning.horizon.n_sub, Ts, settings(params.tuning, solver), st)
    # reference feel: the frictionless reference system over the horizon from the same state
    q_ref = stage_data(p, st, list(lin), m.T_tb_s, F_hat, V, th_c, 0.0, k_rack)
    S, i_ref = reference_trajectory(R, st, mp, x0, q_ref, mt, m.v_veh_s, T_f_hat, t.estimation.kappa_ff, r_m)
    q = ca.vertcat(q, S)
    # the RTI step
    U = ca.vertcat(*[xc[n] for n in _u_names(N)])
    u0, U_next, ok, _, kkt = R.step(x0, U, xc.i_prev, q)
    i_map = cmd_map["i_tgt"]
    fb = 1.0 - ok
    i_law = ca.if_else(ok > 0.5, u0, i_map)
    U_next = ca.if_else(ok > 0.5, U_next, ca.repmat(i_map, N, 1))
    # the estimator's innovation monitor and the blend to the map, as the EKF law's
    r = estimator.monitor_statistic(est, m, p.monitor, p.model.torsion_bar.k_tb)
    deg, deg_out, i_blend = degrade.step(xc, r, 0.0, i_law, i_map, p.fallback, mp.di_max, Ts)
    # within the power stage's current-rate limit from the current applied last sample
    i_tgt = standard_map.slewed({"i_tgt": i_blend}, Vars({"i_sent": xc.i_prev}), mp)[0]["i_tgt"]
    # the estimator's prediction with the current applied
    nxt = {**mt.nxt, **deg, **estimator.predict(est, m, i_tgt, p.noise)}
    nxt.update({"w_tw": w_tw, "i_prev": i_tgt, "n_fallback": xc.n_fallback + fb})
    nxt.update({n: U_next[k] for k, n in enumerate(_u_names(N))})
    y = {
        "i_tgt": i_tgt, "T_assist": i_tgt * mp.n_w * mp.k_t, "T_ref": S[0], "i_ref": i_ref,
        "T_f_hat": T_f_hat, "F_r_hat": F_hat, "i_nmpc": u0, "i_map": i_map, "qp_ok": ok, "fallback": fb,
        "n_fallback": xc.n_fallback + fb, "kkt_primal": kkt[0], "kkt_dual": kkt[1], **deg_out,
    }  # fmt: skip
    core = ca.Function(
        f"nmpc_core_{solver}", [xcs, ms, pcs],
        [ca.vertcat(*[nxt[n] for n in names]), ca.vertcat(*[y[s.name] for s in OUTPUTS])],
        ["xc", "m", "pc"], ["xc_next", "y"],
    )  # fmt: skip
    prob = ca.Function(
        "nmpc_problem", [xcs, ms, pcs], [x0, U, xc.i_prev, q], ["xc", "m", "pc"], ["x0", "U", "u_prev", "q"]
    )
    return core, prob


def _update(xc: Vars, m: Vars, p: NMPCParams, concrete: NMPCParams, solver: str) -> tuple[dict, dict]:
    """One ECU step (module docstring): the step Function on the law's state, sensors and parameters."""
    core = _core(concrete, solver)
    states = [s.name for s in state_signals(concrete)]
    sym = any(isinstance(xc[n], ca.SX) for n in states)
    cat = ca.vertcat if sym else (lambda *a: np.array([float(e) for e in a]))
    xv = cat(*[xc[n] for n in states])
    mv = cat(*[m[s.name] for s in INPUTS])
    pv = cat(*param_sets.flatten(p))
    xn, y = core(xv, mv, pv)
    if not sym:
        xn, y = np.array(xn).ravel(), np.array(y).ravel()
    return {n: xn[i] for i, n in enumerate(states)}, {s.name: y[i] for i, s in enumerate(OUTPUTS)}


def nmpc_law(params: NMPCParams, solver: str | None = None) -> DiscreteModel:
    """The NMPC as a DiscreteModel (``solver`` overrides the tuning's QP solver, e.g. "unconstrained")."""
    solver = solver or params.tuning.qp.solver
    Ts = 1.0 / params.map.sample_rate
    return DiscreteModel(
        name=f"nmpc_{solver}",
        states=state_signals(params),
        inputs=INPUTS,
        outputs=OUTPUTS,
        param_cls=NMPCParams,
        update=lambda xc, m, p: _update(xc, m, p, params, solver),
        Ts=Ts,
        structure={
            "table": repr(param_sets.array_shape(params.map.boost.T_assist)),
            "Ts": repr(Ts),
            "solver": solver,
            "N": str(params.tuning.horizon.N),
            "n_sub": str(params.tuning.horizon.n_sub),
        },  # fmt: skip
        concrete=params,
        frozen=tuple(estimator.covariance_names(Ts)),
    )


def unconstrained_law(params: NMPCParams) -> DiscreteModel:
    """The NMPC's unconstrained feedback (QP without inequalities): what its margins are taken of."""
    return nmpc_law(params, "unconstrained")


def initial_state(params: NMPCParams) -> dict[str, float]:
    """The estimator's initial state (:func:`controllers.estimator.initial`), the law in command
    (:func:`controllers.degrade.initial`); guess and counters 0."""
    return {**estimator.initial(1.0 / params.map.sample_rate, params.noise), **degrade.initial()}


def law(params: NMPCParams) -> AssistLaw:
    return SPEC.law(params)


def law_unconstrained(params: NMPCParams) -> AssistLaw:
    return SPEC.law(params, build=unconstrained_law)


# ----------------------------------------------------------------------------- checks
def check_feasible(p: CepsParams, params: NMPCParams, T_tb: float, v_veh: float) -> None:
    """Refuse a constraint set the map cannot live with at rest: the map's current at the design
    torque ``T_tb`` [N m] and speed ``v_veh`` [m/s] must lie within ``limits.i_max``, which must lie
    within the power stage's ``i_max``.

    Raises:
        CepsError: naming ``limits.i_max`` and the current needed.
    """
    mp, lim = params.map, params.tuning.limits
    need = float(standard_map.command(standard_map.boost(T_tb, v_veh, mp.boost), mp)["i_tgt"])
    if lim.i_max < need:
        raise CepsError(
            f"nmpc: limits.i_max = {lim.i_max:g} A is below the {need:.3g} A the standard map needs at "
            f"rest at {T_tb:g} N*m (the design points' largest torque, {v_veh:g} m/s): no feasible current"
        )
    if lim.i_max > p.power_stage.i_max:
        raise CepsError(
            f"nmpc: limits.i_max = {lim.i_max:g} A exceeds the power stage's current limit "
            f"power_stage.i_max = {p.power_stage.i_max:g} A"
        )
    if not math.isfinite(lim.di_max):
        raise CepsError("nmpc: limits.di_max must be finite")


# ------------------------------------------------------------------------------ design
def design_params(
    p: CepsParams,
    bench: bench_design.DesignOptions,
    tuning: NMPCTuning,
    base: standard_map.StandardMapParams | None = None,
) -> tuple[NMPCParams, Any]:
    """The NMPC's parameters for plant ``p`` as :func:`design` derives them (its docstring), and the
    friction fit's data."""
    mp = base or standard_map.load_params()
    ff = bench.friction_fit
    friction, data = lumped_column.fit(p, ff.rates, ff.assist, ff.load_rate)
    pre = lumped_column.presliding(p, friction, tuning.estimation.zeta)
    nz = estimator.design_noise(p, mp, tuning.estimator)
    fb, mon = estimator.fallback(tuning.monitor), estimator.monitor_model(p, tuning.monitor)
    return NMPCParams(mp, estimator.model_params(p), nz, friction, pre, tuning, fb, mon), data


def design(
    p: CepsParams,
    bench: bench_design.DesignOptions,
    tuning: NMPCTuning,
    base: standard_map.StandardMapParams | None = None,
) -> Any:
    """Design the NMPC for plant ``p``.

    The prediction's friction element is the lumped column friction fitted to the design model's
    sliding friction and the presliding spring of its contacts (:func:`plant.lumped_column.fit`,
    :func:`plant.lumped_column.presliding`), the estimator's noise designed from the sensors
    (:func:`controllers.estimator.design_noise`), its plant the set without the rack port's spring
    and damper; horizon, weights, limits and the QP from ``tuning``
    (``controllers/params/nmpc.toml``). The constraint set is checked against what the map needs
    at rest (:func:`check_feasible`) before anything else. The margins are those of the NMPC's
    unconstrained feedback (the QP without inequalities) linearised at the design points
    (:func:`controllers.design.margins`).
    """
    gain = bench_design.gain
    params, data = design_params(p, bench, tuning, base)
    t, friction, pre = params.tuning, params.friction, params.presliding
    check_feasible(p, params, max(bench.points.T_tb), min(bench.points.v_veh))
    the_law = law(params)
    s = bench_design.checked(p, law_unconstrained(params), bench.points)
    s["of"] = "the NMPC's unconstrained feedback (QP without inequalities), linearised"
    w, lim, h, est = t.weights, t.limits, t.horizon, t.estimation
    gains = {
        **bench_design.friction_gains(friction),
        "sigma0": gain(pre.sigma0, "N*m/rad", "the contacts' presliding springs at the column"),
        "sigma1": gain(pre.sigma1, "N*m*s/rad", f"2 zeta sqrt(sigma0 J_c), zeta = {est.zeta:g}"),
        "omega_d": gain(pre.omega_d, "rad/s", "min(omega_s, passivity bound / 2)"),
        **estimator.noise_gains(params.noise),
        "N": gain(h.N, "1", "nmpc.toml horizon.N [ECU samples]"),
        "n_sub": gain(h.n_sub, "1", "nmpc.toml horizon.n_sub"),
        "w_T": gain(w.w_T, "1/(N*m)^2", "nmpc.toml weights.w_T"),
        "w_i": gain(w.w_i, "1/A^2", "nmpc.toml weights.w_i"),
        "w_di": gain(w.w_di, "1/A^2", "nmpc.toml weights.w_di"),
        "i_max": gain(lim.i_max, "A", "nmpc.toml limits.i_max (checked against the map at rest)"),
        "di_max": gain(lim.di_max, "A/s", "nmpc.toml limits.di_max"),
        "k_rack_0": gain(
            rack_stiffness(p.vehicle, 0.0),
            "N/m",
            "the vehicle's quasi-static rack stiffness at standstill "
            "(plant.components.vehicle.rack_stiffness; scheduled on the measured speed)",
        ),
        "k_rack_100kmh": gain(rack_stiffness(p.vehicle, 100 / 3.6), "N/m", "the same at 100 km/h"),
        "kappa_ff": gain(est.kappa_ff, "1", "nmpc.toml estimation.kappa_ff"),
        "kappa_pred": gain(est.kappa_pred, "1", "nmpc.toml estimation.kappa_pred"),
        **estimator.monitor_gains(params.fallback, params.monitor, t.monitor),
    }
    report = {
        "law": "nmpc", "gains": gains, "qp": {"solver": t.qp.solver, "max_iter": t.qp.max_iter},
        "tuned_on": bench_design.tuned_on(
            "controllers/params/nmpc.toml, whose weights and kappa_ff, kappa_pred were chosen by a sweep "
            "on the comparison's own Lissajous bench (3 N m, 1 Hz, 5 MN/m): that tuning is not held out; "
            "the prediction's rack load is the parameter set's vehicle (not the bench spring)"
        ),
        "friction_data": bench_design.friction_data(data), "margins": s,
    }  # fmt: skip
    return bench_design.Design(the_law, params, report, law_unconstrained(params))


SPEC = LawSpec(
    name="nmpc",
    title="NMPC: Gauss-Newton real-time iteration tracking the frictionless steering feel, on the EKF state",
    param_cls=NMPCParams,
    build=nmpc_law,
    design=design,
    sensors=estimator.SENSORS,
    tuning=Tuning(NMPCTuning, default_tuning_path),
    initial=initial_state,
    counters=(Counter("fallback", "1", "samples that fell back to the map", per_run="sum"), degrade.COUNTER),
    estimates=(Estimate("F_r_hat", "F_load", "N", "rack force"),),
)
