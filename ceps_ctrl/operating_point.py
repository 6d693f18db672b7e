"""Operating points: equilibria and steady (constant-rate) conditions of a named model.

A steady condition of ``x' = f(x, u, p)`` is found by solving, for the unknowns
``z = (states not held fixed, inputs declared free)``, the equations::

    f_i(x, u, p) = 0                       for the states in ``zero_rates``
    d/dt (sum_j w_j y_j) = (dh/dx f) w = 0  for each weighted output combination in
                                           ``steady_outputs`` (e.g. spring torques)
    x_i = value                            for the states in ``targets``

An equilibrium is the case with every rate zero. A *steady sliding* condition
keeps the positions moving at a set rate while forces, currents and friction
states stand still: its linearisation is time-invariant as long as the model
depends on absolute positions only through relative displacements (the Cardan
joints' ratio is the exception; it is evaluated at the angle where the point is
taken).

Friction regime (LuGre, :mod:`ceps_ctrl.lugre`): *at rest* the slip ``v = 0`` and
``p' = v - sigma0 |v| p / g(v)`` has ``dp'/dp = 0`` (the smooth ``|v|`` has zero
slope at 0), so each bristle state is an integrator of slip (an eigenvalue at 0)
and the friction ``mu = sigma0 p + sigma1 p' + sigma2 v`` linearises to the
presliding spring ``sigma0`` and damper ``sigma1 + sigma2``. At rest the bristle
states are not determined by the equations (any ``|sigma0 p| < mu_ba`` holds still):
the caller fixes them (``fixed_states``). *Sliding* at slip ``v``, the bristle state
relaxes with rate ``sigma0 |v| / g(v)`` towards ``g(v) sign(v) / sigma0``; eliminating
it quasi-statically (:func:`ceps_ctrl.linearize.residualize`) leaves the slope of
the steady-state curve ``d mu_ss / dv = g'(v) sign(v) + sigma2``; the full
linearisation keeps the fast bristle pole instead.

Controller in the loop: a discrete controller fed by sensors that sample plant
outputs ``m = y[src]`` is replaced by its *settled response to the sampled ramp*
``m_k = m0 + (k - N) Ts m'`` (``m' = dh/dx f``): the controller is unrolled
symbolically over ``N = n_settle`` samples from ``xc = 0``, its command output at
sample ``N`` drives the plant input of the same name, and ``xc_N`` is reported.
This is exact for controllers whose transients decay within ``N`` samples and
whose steady output is constant under ramping inputs (e.g. speed by difference).

The solver is Gauss-Newton with backtracking on scaled variables and residuals
(scales from the caller); a failure raises :class:`OperatingPointError` naming the
equation with the largest residual and where the search stopped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl import fncache
from ceps_ctrl.errors import CepsError
from ceps_ctrl.model import DiscreteModel, Model


class OperatingPointError(CepsError):
    """No operating point was found; the message says why and where the search stopped."""


@dataclass(frozen=True)
class ControllerLoop:
    """A discrete controller closed around the plant for the operating-point search.

    Attributes:
        model: the controller; pc: its parameter vector.
        sensors: controller input name -> plant output name it samples.
        n_settle: samples the controller is unrolled over (its transients must decay).
        xc0: the controller state the unrolling starts from (None: zeros).
    """

    model: DiscreteModel
    pc: np.ndarray
    sensors: Mapping[str, str]
    n_settle: int
    xc0: np.ndarray | None = None


@dataclass(frozen=True)
class SteadySpec:
    """What is held, what is free and which rates must vanish (module docstring).

    Attributes:
        fixed_states: state name -> value [state unit] held (not solved for).
        free_inputs: input names solved for (their value in ``u`` is the initial guess).
        zero_rates: states whose derivative must be zero.
        steady_outputs: weighted output combinations whose rate must be zero.
        targets: state name -> required value (an equation, the state stays free).
    """

    fixed_states: Mapping[str, float] = field(default_factory=dict)
    free_inputs: Sequence[str] = ()
    zero_rates: Sequence[str] = ()
    steady_outputs: Sequence[Mapping[str, float]] = ()
    targets: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class OperatingPoint:
    """A solved operating point.

    Attributes:
        x, u: plant state and input by name [SI]; xdot: their rates.
        xc: controller state by name (empty when open loop); c: controller outputs.
        residual: largest scaled residual at the solution [1]; iterations: Newton steps.
    """

    x: dict[str, float]
    u: dict[str, float]
    xdot: dict[str, float]
    xc: dict[str, float]
    c: dict[str, float]
    residual: float
    iterations: int
    regime: dict[str, str] = field(default_factory=dict)

    def x_vec(self, model: Model) -> np.ndarray:
        return model.vector("state", self.x)

    def u_vec(self, model: Model) -> np.ndarray:
        return model.vector("input", self.u)

    def xc_vec(self, dm: DiscreteModel) -> np.ndarray:
        return dm.vector("state", self.xc)

    def sensors(self, loop: ControllerLoop, y: Mapping[str, float]) -> np.ndarray:
        """Controller input vector at this point, from the plant outputs ``y``."""
        return np.array([y[loop.sensors[n]] for n in loop.model.input_names])


def settled_controller(loop: ControllerLoop, m0: Any, mdot: Any) -> tuple[Any, Any]:
    """``(xc_N, y_N)`` of the controller unrolled over the sampled ramp (module docstring).

    Symbolic ``m0``, ``mdot`` (SX) give expressions; numeric ones are evaluated by the unrolled
    Function of the controller (:func:`_unrolled`, built once per controller structure).
    """
    if not isinstance(m0, ca.SX) and not isinstance(mdot, ca.SX) and not fncache.is_rebuilding():
        xc0 = np.zeros(len(loop.model.states)) if loop.xc0 is None else np.asarray(loop.xc0, float)
        return _unrolled(loop.model, int(loop.n_settle))(xc0, m0, mdot, loop.pc)
    dm = loop.model
    Ts, N = dm.Ts, int(loop.n_settle)
    xc = ca.DM.zeros(len(dm.states)) if loop.xc0 is None else ca.DM(loop.xc0)
    y = None
    for k in range(N + 1):
        m = m0 + (k - N) * Ts * mdot
        xn, y = dm.F(xc, m, loop.pc)
        if k < N:
            xc = xn
    return xc, y


def _unrolled(dm: DiscreteModel, N: int) -> ca.Function:
    """``(xc0, m0, mdot, pc) -> (xc_N, y_N)``: ``F`` folded over the samples ``k = 0 .. N`` of the ramp
    ``m_k = m0 + (k - N) Ts mdot`` (:meth:`casadi.Function.mapaccum`, numeric evaluation per step)."""

    def build() -> ca.Function:
        nm = len(dm.inputs)
        xc0, m0, mdot = ca.MX.sym("xc0", len(dm.states)), ca.MX.sym("m0", nm), ca.MX.sym("mdot", nm)
        pc = ca.MX.sym("pc", dm.F.size1_in(2))
        ramp = ca.DM([[(k - N) * dm.Ts for k in range(N + 1)]])
        M = ca.repmat(m0, 1, N + 1) + ca.mtimes(mdot, ramp)
        X, Y = dm.F.mapaccum(f"{dm.name}_settle", N + 1)(xc0, M, ca.repmat(pc, 1, N + 1))
        return ca.Function(f"{dm.name}_settled", [xc0, m0, mdot, pc], [X[:, N - 1], Y[:, N]])

    return fncache.cached(dm, ("unrolled", N), build)


def _ydot_function(model: Model) -> ca.Function:
    """``y' = dh/dx f`` at constant inputs, as a Function of ``(x, u, p)`` (built once per model)."""

    def build() -> ca.Function:
        ydot = ca.mtimes(ca.jacobian(model.y_sym, model.x_sym), model.xdot_sym)
        return ca.Function(f"{model.name}_ydot", [model.x_sym, model.u_sym, model.p_sym], [ydot])

    return fncache.cached(model, "ydot", build)


def _check_spec(model: Model, spec: SteadySpec) -> None:
    for n in spec.fixed_states:
        model.index("state", n)
    for n in spec.free_inputs:
        model.index("input", n)
    for n in list(spec.zero_rates) + list(spec.targets):
        model.index("state", n)
    for combo in spec.steady_outputs:
        for n in combo:
            model.index("output", n)


@dataclass(frozen=True)
class _Steady:
    """The residual of a steady condition as Functions of the unknowns and the values.

    ``res(z, x_fixed, u, targets, p) -> (r, dr/dz)`` and ``inputs(z, x_fixed, u, p) -> u_full``:
    ``x_fixed`` the held states' values (in ``fixed`` order), ``u`` the full input vector (the free
    entries are taken from ``z``), ``targets`` the required values (in ``targets`` order).
    """

    res: ca.Function
    inputs: ca.Function
    labels: list[str]  # of the equations before the targets
    free_x: list[str]
    free_u: list[str]
    fixed: list[str]
    targets: list[str]


def _steady_function(model: Model, spec: SteadySpec) -> _Steady:
    """The :class:`_Steady` of ``spec``'s structure on ``model`` (built once per structure)."""
    key = (
        "steady",
        tuple(spec.fixed_states),
        tuple(spec.free_inputs),
        tuple(spec.zero_rates),
        tuple(tuple(sorted(c.items())) for c in spec.steady_outputs),
        tuple(spec.targets),
    )
    return fncache.cached(model, key, lambda: _build_steady(model, spec))


def _build_steady(model: Model, spec: SteadySpec) -> _Steady:
    fixed, targets = list(spec.fixed_states), list(spec.targets)
    free_x = [n for n in model.state_names if n not in spec.fixed_states]
    free_u = list(spec.free_inputs)
    zs = ca.SX.sym("z", len(free_x) + len(free_u))
    xf, us = ca.SX.sym("x_fixed", len(fixed)), ca.SX.sym("u", model.nu)
    ts, ps = ca.SX.sym("targets", len(targets)), ca.SX.sym("p", len(model.param_names))
    x = ca.vertcat(*[zs[free_x.index(n)] if n in free_x else xf[fixed.index(n)] for n in model.state_names])
    uu = ca.vertcat(*[
        zs[len(free_x) + free_u.index(n)] if n in free_u else us[i] for i, n in enumerate(model.input_names)
    ])  # fmt: skip
    res, labels = _rate_equations(model, spec, x, uu, ps)
    for i, n in enumerate(targets):  # their labels carry the values (find_steady)
        res.append(x[model.index("state", n)] - ts[i])
    r = ca.vertcat(*res)
    _check_square(r, zs, free_x, free_u)
    rf = ca.Function(f"{model.name}_steady", [zs, xf, us, ts, ps], [r, ca.jacobian(r, zs)])
    uf = ca.Function(f"{model.name}_steady_u", [zs, xf, us, ps], [uu])
    return _Steady(rf, uf, labels, free_x, free_u, fixed, targets)


def find_steady(
    model: Model,
    x0: Mapping[str, float],
    u: Mapping[str, float],
    p: np.ndarray,
    spec: SteadySpec,
    x_scale: Mapping[str, float],
    u_scale: Mapping[str, float],
    controller: ControllerLoop | None = None,
    tol: float = 1e-10,
    max_iter: int = 60,
) -> OperatingPoint:
    """Solve the steady condition ``spec`` (module docstring).

    Args:
        x0: initial guess of the state by name [SI]; unnamed states start at 0.
        u: input values by name (fixed ones and guesses of the free ones) [SI].
        p: plant parameter vector.
        x_scale, u_scale: typical magnitude of each state / input (variable scaling).
        controller: closes the loop through a discrete controller (its commands
            replace the plant inputs of the same names), unrolled symbolically.
        tol: convergence threshold on the largest scaled residual [1].
    Raises:
        OperatingPointError: singular or non-converging search, with where it stopped.

    Without a controller the residual and its Jacobian are one Function per structure of
    ``spec`` (:func:`_steady_function`), the values its arguments.
    """
    _check_spec(model, spec)
    if controller is not None:
        return _find_steady_joint(model, x0, u, p, spec, x_scale, u_scale, controller, tol, max_iter)
    st = _steady_function(model, spec)
    pv = np.asarray(p, float)
    xfix = np.array([float(spec.fixed_states[n]) for n in st.fixed])
    uvec = np.array([float(u.get(n, 0.0)) for n in model.input_names])
    tv = np.array([float(spec.targets[n]) for n in st.targets])
    labels = st.labels + [f"{n} = {spec.targets[n]:g}" for n in st.targets]

    def rf(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, J = st.res(z, xfix, uvec, tv, pv)
        return np.array(r), np.array(J)

    z, err, it = _solve(rf, st.free_x, st.free_u, x0, u, x_scale, u_scale, labels, tol, max_iter)
    xv = _state_values(model, spec, st.free_x, z)
    uv_vec = np.array(st.inputs(z, xfix, uvec, pv)).ravel()
    uv = dict(zip(model.input_names, uv_vec.tolist(), strict=True))
    xd = np.array(model.f(model.vector("state", xv), uv_vec, pv)).ravel()
    return OperatingPoint(
        x=xv, u=uv, xdot=dict(zip(model.state_names, xd.tolist(), strict=True)), xc={}, c={},
        residual=err, iterations=it,
    )  # fmt: skip


def _rate_equations(
    model: Model, spec: SteadySpec, x: ca.SX, u: ca.SX, p: ca.SX | ca.DM
) -> tuple[list[ca.SX], list[str]]:
    """The rate conditions of ``spec`` at state ``x`` and input ``u`` [SI], with their labels.

    ``dx_i/dt = f_i(x, u, p) = 0`` for each of ``spec.zero_rates`` and
    ``d/dt(sum_k w_k y_k) = sum_k w_k dy_k/dt = 0`` for each combination of ``spec.steady_outputs``
    (``dy/dt = dh/dx f`` with held inputs, :func:`_ydot_function`).
    """
    xdot = model.f(x, u, p)
    res, labels = [], []
    for n in spec.zero_rates:
        res.append(xdot[model.index("state", n)])
        labels.append(f"d{n}/dt = 0")
    if spec.steady_outputs:
        ydot = _ydot_function(model)(x, u, p)
        for combo in spec.steady_outputs:
            res.append(sum(w * ydot[model.index("output", n)] for n, w in combo.items()))
            labels.append("d/dt(" + " + ".join(f"{w:g} {n}" for n, w in combo.items()) + ") = 0")
    return res, labels


def _check_square(r: ca.SX, z: ca.SX, free_x: list[str], free_u: list[str]) -> None:
    """Refuse a steady condition whose number of equations ``r`` differs from its unknowns ``z``."""
    if r.numel() != z.numel():
        raise OperatingPointError(
            f"{r.numel()} equations for {z.numel()} unknowns ({len(free_x)} states, free inputs {free_u}): "
            "fix states or free inputs so that they match"
        )


def _solve(
    rf: Any,
    free_x: list[str],
    free_u: list[str],
    x0: Mapping[str, float],
    u: Mapping[str, float],
    x_scale: Mapping[str, float],
    u_scale: Mapping[str, float],
    labels: list[str],
    tol: float,
    max_iter: int,
) -> tuple[np.ndarray, float, int]:
    """:func:`_newton` on the unknowns ``z = (free states, free inputs)`` from the guesses ``x0``, ``u`` [SI].

    Unnamed guesses start at 0, unnamed scales at 1.
    """
    zscale = np.array([x_scale.get(n, 1.0) for n in free_x] + [u_scale.get(n, 1.0) for n in free_u])
    z0 = np.array([float(x0.get(n, 0.0)) for n in free_x] + [float(u.get(n, 0.0)) for n in free_u])
    return _newton(rf, z0, zscale, labels, free_u, len(free_x), tol, max_iter)


def _state_values(model: Model, spec: SteadySpec, free_x: list[str], z: np.ndarray) -> dict[str, float]:
    """The state by name [SI]: the free states from the solution ``z``, the held ones from ``spec``."""
    return {
        n: float(z[free_x.index(n)]) if n in free_x else float(spec.fixed_states[n])
        for n in model.state_names
    }


def _newton(
    rf: Any,
    z: np.ndarray,
    zscale: np.ndarray,
    labels: list[str],
    free_u: list[str],
    nfx: int,
    tol: float,
    max_iter: int,
) -> tuple[np.ndarray, float, int]:
    """Gauss-Newton with backtracking on scaled variables and residuals (module docstring).

    ``rf(z) -> (r, dr/dz)``; returns ``(z, largest scaled residual, iterations)``.
    """
    r0, J0 = rf(z)
    row = np.max(np.abs(J0 * zscale[None, :]), axis=1)
    if np.any(row == 0):
        bad = [labels[i] for i in np.flatnonzero(row == 0)]
        raise OperatingPointError(f"equations do not depend on any unknown: {bad}")
    rscale = 1.0 / row
    it, err = 0, float(np.max(np.abs(r0.ravel() * rscale)))
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        rv, J = rf(z)
        rv = rv.ravel() * rscale
        err = float(np.max(np.abs(rv)))
        if err < tol:
            return z, err, it
        Js = J * rscale[:, None] * zscale[None, :]
        try:
            dz = -np.linalg.solve(Js, rv)
        except np.linalg.LinAlgError:
            raise OperatingPointError(  # noqa: B904 - the message says where it stopped
                _where("singular Jacobian", it, err, rv, labels, free_u, z, nfx)
            )
        t = 1.0
        while t > 1e-6:
            zn = z + t * dz * zscale
            rn = rf(zn)[0].ravel() * rscale
            if np.all(np.isfinite(rn)) and np.linalg.norm(rn) < (1 - 1e-4 * t) * np.linalg.norm(rv):
                break
            t *= 0.5
        else:
            raise OperatingPointError(
                _where("line search failed (no descent)", it, err, rv, labels, free_u, z, nfx)
            )
        z = zn
    rv = rf(z)[0].ravel() * rscale
    raise OperatingPointError(
        _where(f"no convergence in {max_iter} iterations", it, err, rv, labels, free_u, z, nfx)
    )


def _find_steady_joint(
    model: Model,
    x0: Mapping[str, float],
    u: Mapping[str, float],
    p: np.ndarray,
    spec: SteadySpec,
    x_scale: Mapping[str, float],
    u_scale: Mapping[str, float],
    controller: ControllerLoop,
    tol: float,
    max_iter: int,
) -> OperatingPoint:
    """:func:`find_steady` with the controller unrolled symbolically into the residual."""
    cmds = [n for n in controller.model.output_names if n in model.input_names]
    free_x = [n for n in model.state_names if n not in spec.fixed_states]
    free_u = list(spec.free_inputs)
    clash = [n for n in free_u if n in cmds]
    if clash:
        raise OperatingPointError(f"inputs {clash} are set by the controller and cannot also be free")
    zs = ca.SX.sym("z", len(free_x) + len(free_u))
    xs, us = [], []
    for n in model.state_names:
        xs.append(zs[free_x.index(n)] if n in free_x else ca.SX(float(spec.fixed_states[n])))
    for n in model.input_names:
        us.append(zs[len(free_x) + free_u.index(n)] if n in free_u else ca.SX(float(u.get(n, 0.0))))
    x, u_open = ca.vertcat(*xs), ca.vertcat(*us)
    pp = ca.DM(p)
    y_o = model.h(x, u_open, pp)
    ydot_o = _ydot_function(model)(x, u_open, pp)
    src = [model.index("output", controller.sensors[n]) for n in controller.model.input_names]
    m0 = ca.vertcat(*[y_o[i] for i in src])
    mdot = ca.vertcat(*[ydot_o[i] for i in src])
    xc_sym, c_sym = settled_controller(controller, m0, mdot)
    uu = ca.vertcat(*[
        c_sym[controller.model.output_names.index(n)] if n in cmds else u_open[model.index("input", n)]
        for n in model.input_names
    ])  # fmt: skip
    res, labels = _rate_equations(model, spec, x, uu, pp)
    for n, v in spec.targets.items():
        res.append(x[model.index("state", n)] - v)
        labels.append(f"{n} = {v:g}")
    r = ca.vertcat(*res)
    _check_square(r, zs, free_x, free_u)
    fn = ca.Function("op_res", [zs], [r, ca.jacobian(r, zs)])

    def rf(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rv, J = fn(z)
        return np.array(rv), np.array(J)

    z, err, it = _solve(rf, free_x, free_u, x0, u, x_scale, u_scale, labels, tol, max_iter)
    xv = _state_values(model, spec, free_x, z)
    out = [np.array(o).ravel() for o in ca.Function("op_out", [zs], [uu, xc_sym, c_sym])(z)]
    uv = dict(zip(model.input_names, out[0].tolist(), strict=True))
    xd = np.array(model.f(model.vector("state", xv), out[0], p)).ravel()
    return OperatingPoint(
        x=xv, u=uv, xdot=dict(zip(model.state_names, xd.tolist(), strict=True)),
        xc=dict(zip(controller.model.state_names, out[1].tolist(), strict=True)),
        c=dict(zip(controller.model.output_names, out[2].tolist(), strict=True)),
        residual=err, iterations=it,
    )  # fmt: skip


def _where(
    why: str,
    it: int,
    err: float,
    rv: np.ndarray,
    labels: list[str],
    free_u: list[str],
    z: np.ndarray,
    nfx: int,
) -> str:
    i = int(np.argmax(np.abs(rv)))
    fu = ", ".join(f"{n} = {z[nfx + k]:.6g}" for k, n in enumerate(free_u))
    return (
        f"operating point not found: {why} at iteration {it}; largest scaled residual {err:.3g} "
        f"in equation '{labels[i]}'" + (f"; free inputs stopped at {fu}" if fu else "")
    )


def find_steady_closed(
    model: Model,
    x0: Mapping[str, float],
    u: Mapping[str, float],
    p: np.ndarray,
    spec: SteadySpec,
    x_scale: Mapping[str, float],
    u_scale: Mapping[str, float],
    controller: ControllerLoop,
    cmd_tol: float = 1e-9,
    max_outer: int = 20,
    tol: float = 1e-10,
) -> OperatingPoint:
    """The steady condition ``spec`` with ``controller`` in the loop, solved on its commands.

    For held commands ``c`` the plant's steady condition is solved (:func:`find_steady`)
    and the controller is run numerically over the sampled ramp of its sensors at that
    point (:func:`settled_controller`), giving ``g(c)``; the loop is closed where
    ``g(c) = c``. One command: the root of ``g(c) - c`` is bracketed (the bracket grows
    from the guess until the sign changes) and found by Brent's method, which a saturating
    law cannot throw off; several: Newton's method with a finite-difference Jacobian
    (relative step ``sqrt(cmd_tol)``). The assist loop's gain is well above 1, so plain
    substitution would diverge. Equivalent to the joint solve of :func:`find_steady` with
    a controller, without unrolling the controller symbolically: a controller with many
    states (an observer) costs ``n_settle`` numeric steps per evaluation instead of an
    expression ``n_settle`` times its size.

    Raises:
        OperatingPointError: the commands do not settle within ``max_outer`` Newton steps.
    """
    dm = controller.model
    cmds = [n for n in dm.output_names if n in model.input_names]
    ydot_fn = _ydot_function(model)
    src = [model.index("output", controller.sensors[n]) for n in dm.input_names]
    guess = dict(x0)

    def g(c: np.ndarray) -> tuple[np.ndarray, OperatingPoint, Any, np.ndarray]:
        uu = dict(u) | dict(zip(cmds, c.tolist(), strict=True))
        op = find_steady(model, guess, uu, p, spec, x_scale, u_scale, None, tol)
        xv, uv = op.x_vec(model), op.u_vec(model)
        y = np.array(model.h(xv, uv, p)).ravel()
        yd = np.array(ydot_fn(xv, uv, p)).ravel()
        xc, out = settled_controller(controller, ca.DM(y[src]), ca.DM(yd[src]))
        out = np.array(out).ravel()
        return np.array([out[dm.output_names.index(n)] for n in cmds]), op, xc, out

    c = np.array([float(u.get(n, 0.0)) for n in cmds])
    if len(cmds) == 1:
        c = np.array([_bracketed_root(lambda v: float(g(np.array([v]))[0][0]) - v, float(c[0]), cmd_tol,
                                      max_outer)])
    r = np.inf
    for _ in range(max_outer):
        gc, op, xc, out = g(c)
        guess = op.x
        res = gc - c
        r = float(np.max(np.abs(res) / np.maximum(1.0, np.abs(gc))))
        if r < cmd_tol:
            xc_d = dict(zip(dm.state_names, np.array(xc).ravel().tolist(), strict=True))
            c_d = dict(zip(dm.output_names, out.tolist(), strict=True))
            return OperatingPoint(op.x, op.u, op.xdot, xc_d, c_d, op.residual, op.iterations)
        J = np.zeros((len(cmds), len(cmds)))
        for j in range(len(cmds)):
            dc = np.zeros(len(cmds))
            dc[j] = np.sqrt(cmd_tol) * max(1.0, abs(c[j]))
            J[:, j] = (g(c + dc)[0] - gc) / dc[j]
        try:
            c = c - np.linalg.solve(J - np.eye(len(cmds)), res)
        except np.linalg.LinAlgError:
            break
    raise OperatingPointError(
        f"operating point not found: the controller's commands {cmds} did not settle in {max_outer} "
        f"Newton steps (last relative residual {r:.3g})"
    )


def _bracketed_root(fn: Any, c0: float, tol: float, max_grow: int) -> float:
    """A root of the scalar ``fn`` near ``c0``: grow a bracket geometrically, then Brent's method."""
    from scipy.optimize import brentq

    f0 = fn(c0)
    if f0 == 0.0:
        return c0
    step = max(1.0, abs(c0))
    for _ in range(max_grow):
        c1 = c0 + (step if f0 > 0 else -step)
        f1 = fn(c1)
        if np.sign(f1) != np.sign(f0):
            lo, hi = sorted((c0, c1))
            return float(brentq(fn, lo, hi, xtol=tol * max(1.0, abs(c1)), rtol=4 * np.finfo(float).eps))
        c0, f0, step = c1, f1, 2.0 * step
    raise OperatingPointError(f"operating point not found: no sign change of g(c) - c up to c = {c0:.6g}")
