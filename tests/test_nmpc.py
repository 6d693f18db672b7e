"""NMPC assist law (controllers.nmpc) and its RTI solver (ceps_ctrl.rti) against independent references.

* the split step's bristle update against the exact LuGre relaxation (:func:`ceps_ctrl.lugre.relax_exact`);
* the prediction's mechanics against the frictionless design model's own equations;
* the RTI against CasADi ``nlpsol``/ipopt converged on the problems of a closed-loop run;
* the condensed QP solved by daqp, qrqp and OSQP alike;
* constraints met on the full plant when they are active; the fallback to the map on a forced
  QP failure; bad tunings refused naming the key.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl import lugre
from ceps_ctrl import params as param_sets
from ceps_ctrl.codegen import compiled
from ceps_ctrl.errors import CepsError, ParameterError
from ceps_ctrl.rti import RTI, SOLVERS, QPSettings, split_step
from controllers import design as bench_design
from controllers import nmpc, standard_map
from plant.ceps import design_model, load_params
from plant.friction import frictionless
from studies.runner import simulate

NOISE = {
    "sensors.T_tb.noise_std": 0.01, "sensors.T_tb.quant": 0.005,
    "sensors.i_m.noise_std": 0.05, "sensors.i_m.quant": 0.02,
    "sensors.theta_m.quant": 2 * math.pi / 4096, "sensors.theta_sw.quant": math.radians(0.1),
}  # fmt: skip
K_BENCH = 5e6  # the comparison's Lissajous rack spring [N/m]


@pytest.fixture(scope="module")
def plant():
    return param_sets.replace(load_params(), **NOISE)


@pytest.fixture(scope="module")
def params(plant):
    """The NMPC's parameters as its design builds them (without the margin search)."""
    params, _ = nmpc.design_params(plant, bench_design.load_options(), nmpc.load_tuning())
    return params


def _with(params, **changes):
    return dataclasses.replace(params, tuning=param_sets.replace(params.tuning, **changes))


def _lissajous(plant, law, duration, amplitude=3.0, f=1.0):
    pp = param_sets.replace(plant, **{"rack_port.k_ld": K_BENCH, "rack_port.c_ld": 0.0})
    w = 2 * math.pi * f
    return simulate(
        pp, law, duration, lambda t: {"T_drv": amplitude * np.sin(w * t), "F_ld": 0 * t, "v_veh": 0 * t}
    )


@pytest.fixture(scope="module")
def run(plant, params):
    law = nmpc.law(params)
    return law, _lissajous(plant, law, 0.6)


def test_split_step_bristle_update_is_the_exact_lugre_relaxation():
    """With the slip speed held (an input), the split step's exponential update of a LuGre bristle
    equals ``relax_exact`` (the closed-form solution) to 1e-12 relative, at speeds where the bristle
    time constant is far below the step (explicit RK4 would be unstable there: sigma0 |v| h / g >> 2.8)."""
    el = lugre.LuGre(mu_c=0.05, mu_ba=0.07, v_sb=5e-3, sigma0=1e4, sigma1=0.0, v_d=1e-3, sigma2=0.0)
    eps = 1e-12  # smooth |v| far below every tested speed: the element is the exact one
    phi = split_step(lambda x, u, q: lugre.bristle_rate(x[0], u[0], el, eps), 1, 1, 0, [0], 1e-3, 1)
    for v in (-0.3, -1e-3, 2e-4, 0.05, 1.0):
        for p0 in (-7e-6, 0.0, 3e-6):
            got = float(phi([p0], [v], []))
            want = lugre.relax_exact(p0, v, 1e-3, el)
            assert abs(got - want) <= 1e-12 * max(abs(want), 1e-6)
    with pytest.raises(ValueError, match="not affine"):
        split_step(lambda x, u, q: x[0] ** 2, 1, 1, 0, [0], 1e-3, 1)


def test_prediction_mechanics_are_the_frictionless_design_model(params):
    """The prediction's ``x_m' = A x_m + B [T_drv, i_tgt, F]`` equals the two-inertia design model's
    own right-hand side with every friction force x 1e-3 (plant.friction.frictionless) and the
    bristles at rest, at random states: to 2e-3 of the largest rate (what the scaled friction
    leaves); an error in the Jacobians' indexing or units shows as O(1)."""
    m = design_model("two_inertia", "torque", "lag")
    k = params.tuning.estimation.frictionless_scale
    lin = nmpc._linear_fn(tuple(nmpc.friction_mask(params.model)))(m.pvec(params.model), k)
    A, B = np.array(lin[0]), np.array(lin[1])
    pf = m.pvec(frictionless(params.model, k))
    rng = np.random.default_rng(7)
    si = [m.index("state", n) for n in nmpc.MECH]
    for _ in range(20):
        xm = rng.uniform(-1, 1, 5) * np.array([0.5, 5.0, 0.5, 5.0, 30.0])
        xm[0] = xm[2] + rng.uniform(-0.02, 0.02)  # a torsion-bar twist of at most ~3 N m
        u = np.array([rng.uniform(-3, 3), rng.uniform(-40, 40), rng.uniform(-3000, 3000)])
        x = np.zeros(m.nx)
        x[si] = xm
        uf = m.vector("input", {"T_drv": u[0], "i_tgt": u[1], "F_ld": u[2]})
        want = np.array(m.f(x, uf, pf)).ravel()[si]
        got = A @ xm + B @ u
        assert np.max(np.abs(got - want)) <= 2e-3 * np.max(np.abs(want))


def _ipopt_u0(R, x0, U0, u_prev, q):
    """The first current of the problem ``(x0, u_prev, q)`` solved by ipopt to convergence (single
    shooting on the same dynamics, residuals and constraints as the RTI)."""
    N = R.N
    U = ca.MX.sym("U", N)
    x, up, J, g = ca.MX(x0), ca.MX(u_prev), 0, []
    lbc, ubc = [], []
    qc = R.common(q)
    qs = ca.SX.sym("q", qc.numel())
    lbu, ubu, lb_c, ub_c = (ca.Function("bnd", [qs], [ca.SX(e)])(qc) for e in R.bounds(qs))
    for k in range(N):
        g.append(R.constraint(x, U[k], up, qc))
        lbc.append(lb_c)
        ubc.append(ub_c)
        x = R.phi(x, U[k], qc)
        r = R.stage_residual(k, x, U[k], up, q)
        J += 0.5 * ca.sumsqr(r)
        up = U[k]
    nlp = {"x": U, "f": J, "g": ca.vertcat(*g)}
    opts = {"ipopt.tol": 1e-12, "ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 500}
    S = ca.nlpsol("ref", "ipopt", nlp, opts)
    sol = S(x0=U0, lbx=float(lbu), ubx=float(ubu), lbg=ca.vertcat(*lbc), ubg=ca.vertcat(*ubc))
    assert S.stats()["success"]
    return np.array(sol["x"]).ravel()


def test_rti_applies_the_currents_of_the_converged_solution(run, params):
    """On the problems of a closed-loop run (0.6 s of the 1 Hz, 3 N m Lissajous on the 5 MN/m rack
    spring, noisy sensors), the RTI's current at each checked sample equals ipopt's converged first
    current to 0.05 A. Why that tolerance: one Gauss-Newton iteration per sample from the shifted guess
    leaves the error of linearising along a guess one sample old, which the next samples contract;
    where the guess is good the two agree to the QP's tolerance (1e-6 A). Measured worst 0.017 A
    (at a sign change of the current, where the guess is worst); 0.05 A is the current sensor's
    noise (1 sigma), below which the plant cannot tell the two apart. An RTI taking a wrong step (a
    sign, a wrong Jacobian, no shift) misses by amps."""
    law, ts = run
    m = law.model
    prob = nmpc.problem_fn(params)
    st = nmpc.structure(tuple(nmpc.friction_mask(params.model)))
    R = nmpc.rti(params.tuning.horizon.N, params.tuning.horizon.n_sub, m.Ts, nmpc.settings(params.tuning), st)
    xv = law.xc0()
    M = np.vstack([ts[n] for n in m.input_names])
    checked, worst = 0, 0.0
    for k in range(M.shape[1]):
        if k >= 100 and k % 50 == 0:
            x0, U, u_prev, q = prob(xv, M[:, k], law.pc)
            u_ref = _ipopt_u0(R, x0, U, u_prev, q)[0]
            u_rti = float(ts["ctrl.i_nmpc"][k])
            assert abs(u_rti - u_ref) <= 0.05, (k, u_rti, u_ref)
            worst = max(worst, abs(u_rti - u_ref))
            checked += 1
        xn, _ = m.F(xv, M[:, k], law.pc)
        xv = np.array(xn).ravel()
    assert checked >= 9
    assert float(ts["ctrl.n_fallback"][-1]) == 0.0


def test_qp_solvers_agree_on_the_condensed_problem(run, params):
    """daqp, qrqp and OSQP (the candidates; the default is daqp) give the same step on condensed QPs
    of the run, to 1e-4 A (OSQP at its tolerance 1e-6 and polished), and each passes the KKT check."""
    law, ts = run
    m = law.model
    prob = nmpc.problem_fn(params)
    st = nmpc.structure(tuple(nmpc.friction_mask(params.model)))
    N, ns = params.tuning.horizon.N, params.tuning.horizon.n_sub
    Rs = {s: nmpc.rti(N, ns, m.Ts, nmpc.settings(params.tuning, s), st) for s in ("daqp", "qrqp", "osqp")}
    xv = law.xc0()
    M = np.vstack([ts[n] for n in m.input_names])
    for k in range(M.shape[1]):
        if k in (150, 400):
            x0, U, u_prev, q = prob(xv, M[:, k], law.pc)
            steps = {}
            for s, R in Rs.items():
                _, _, ok, dU, _ = R.step(x0, U, u_prev, q)
                assert float(ok) == 1.0, s
                steps[s] = np.array(dU).ravel()
            assert np.max(np.abs(steps["qrqp"] - steps["daqp"])) <= 1e-4
            assert np.max(np.abs(steps["osqp"] - steps["daqp"])) <= 1e-4
        xn, _ = m.F(xv, M[:, k], law.pc)
        xv = np.array(xn).ravel()


def test_constraints_hold_on_the_full_plant_when_active(plant, params):
    """With a current limit of 20 A and a rate limit of 2000 A/s (both active in the 3 N m Lissajous:
    the unconstrained law asks up to ~40 A and its steps reach about 3.5 A per sample), the current target
    stays within the limits on the full plant (to the QP's 1e-6 A tolerance) and reaches them, with
    no fallback; the lag voltage it asks, ``L omega_c (i_tgt - i_m) + R i_m + k_e omega_m``, stays
    below the available voltage."""
    prm = _with(params, **{"limits.i_max": 20.0, "limits.di_max": 2000.0})
    ts = _lissajous(plant, nmpc.law(prm), 1.2)
    i = ts["ctrl.i_tgt"]
    du = 2000.0 * 1e-3
    assert np.max(np.abs(i)) <= 20.0 + 1e-5
    assert np.max(np.abs(i)) >= 19.9  # active
    assert np.max(np.abs(np.diff(i))) <= du + 1e-5
    assert np.max(np.abs(np.diff(i))) >= 0.99 * du  # active
    mo, cc = plant.motor, plant.current_controller
    E = mo.L_m * cc.omega_c * (i - ts["i_m"]) + mo.R_m * ts["i_m"] + mo.k_bemf * ts["omega_m"]
    assert np.max(np.abs(E) - ts["V_max"]) <= 0.0
    assert float(ts["ctrl.n_fallback"][-1]) == 0.0


def test_a_failing_qp_falls_back_to_the_map_and_is_counted(plant, params, run):
    """A forced QP failure: the last current ``i_prev`` set 10 A beyond the current limit with the
    rate limit at 1 A per sample makes the QP infeasible (no current within the box is reachable).

    In the compiled closed loop, started in that state: the command heads for the standard map's
    current at the power stage's rate limit (``di_max T_s`` per sample, the map's), ``fallback`` is 1
    from the first sample until the command is back within the QP's reach, then 0 for good, and
    ``n_fallback`` counts those samples. Through the law's function at samples of a nominal run,
    each forced sample slews from the bad current towards the map's (to 1e-12) and adds one to the
    counter."""
    prm = _with(params, **{"limits.di_max": 1000.0})
    law = nmpc.law(prm)
    m = law.model
    bad = prm.tuning.limits.i_max + 10.0
    xc0 = law.xc0()
    xc0[m.state_names.index("i_prev")] = bad
    pp = param_sets.replace(plant, **{"rack_port.k_ld": K_BENCH, "rack_port.c_ld": 0.0})
    ts = simulate(pp, law, 0.2, lambda t: {"T_drv": 3 * np.sin(2 * math.pi * t), "F_ld": 0 * t,
                                           "v_veh": 0 * t}, xc0=xc0)  # fmt: skip
    step = prm.map.di_max / prm.map.sample_rate
    fb, i_tgt = ts["ctrl.fallback"], ts["ctrl.i_tgt"]
    n_fb = int(fb.sum())
    assert fb[0] == 1.0 and np.all(fb[:n_fb] == 1.0) and fb[n_fb:].sum() == 0.0
    assert i_tgt[0] == pytest.approx(bad - step, rel=1e-12)  # the map's current is far below
    assert np.max(np.abs(np.diff(np.r_[bad, i_tgt]))) <= step * (1 + 1e-12)
    assert float(ts["ctrl.n_fallback"][-1]) == n_fb
    nominal, tsn = run
    M = np.vstack([tsn[n] for n in m.input_names])
    xv = nominal.xc0()
    out = {s.name: i for i, s in enumerate(m.outputs)}
    forced = 0
    for k in range(M.shape[1]):
        if k % 100 == 50:
            xf = xv.copy()
            xf[m.state_names.index("i_prev")] = bad
            n0 = xf[m.state_names.index("n_fallback")]
            _, y = m.F(xf, M[:, k], law.pc)
            y = np.array(y).ravel()
            assert y[out["fallback"]] == 1.0 and y[out["n_fallback"]] == n0 + 1
            slewed = bad + np.clip(y[out["i_map"]] - bad, -step, step)
            assert abs(y[out["i_tgt"]] - slewed) <= 1e-12
            forced += 1
        xn, _ = nominal.model.F(xv, M[:, k], nominal.pc)
        xv = np.array(xn).ravel()
    assert forced >= 5


def test_bad_tunings_are_refused_naming_the_key(params, plant, tmp_path):
    base = param_sets.to_tree(params.tuning)

    def load(path_key, value):
        tree = param_sets.to_tree(params.tuning)
        node = tree
        *head, last = path_key.split(".")
        for h in head:
            node = node[h]
        node[last] = value
        return param_sets.load(nmpc.NMPCTuning, tree)

    assert param_sets.load(nmpc.NMPCTuning, base) == params.tuning
    with pytest.raises(ParameterError, match="horizon.N"):
        load("horizon.N", 0)
    with pytest.raises(ParameterError, match="weights.w_T"):
        load("weights.w_T", -1.0)
    with pytest.raises(ParameterError, match="weights.w_di"):
        load("weights.w_di", [1e-3, 1e-3])
    with pytest.raises(ParameterError, match="w_i"):
        param_sets.replace(params.tuning, **{"weights.w_i": 0.0, "weights.w_di": 0.0, "qp.reg": 0.0})
    # a current limit below what the map needs at rest at the design torque
    opts = bench_design.load_options()
    need = float(
        standard_map.command(standard_map.boost(max(opts.points.T_tb), 0.0, params.map.boost), params.map)[
            "i_tgt"
        ]
    )
    low = _with(params, **{"limits.i_max": 0.5 * need})
    with pytest.raises(CepsError, match="limits.i_max"):
        nmpc.check_feasible(plant, low, max(opts.points.T_tb), 0.0)
    with pytest.raises(CepsError, match="limits.i_max"):
        nmpc.design(plant, opts, low.tuning)


def _toy_rti(solver: str, singular: bool = False):
    """A scalar integrator ``x+ = x + h u`` steered to ``x = 1`` over 5 samples (residuals
    ``x - 1`` and ``w u``), inputs in ``[-1, 1]`` and moving at most 0.1 per sample. ``singular``:
    the input moves nothing and is not weighted (``H = 0``)."""
    h, w = 0.1, 0.1
    x, u, up, q = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("up"), ca.SX.sym("q", 1)
    phi = ca.Function("phi", [x, u, q], [x + (0.0 if singular else h) * u])
    res = ca.Function("res", [x, u, up, q], [ca.vertcat(x - q[0], (0.0 if singular else w) * u)])
    con = ca.Function("con", [x, u, up, q], [u - up])
    qs = QPSettings(solver=solver, max_iter=4000 if solver == "osqp" else 100)
    R = RTI(phi, res, con, lambda qc: (-1.0, 1.0, -0.1, 0.1), 5, qs, name=f"toy{int(singular)}_{solver}")
    return R, h, w


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_qp_solver_fails_as_data_in_python_and_compiled(solver):
    """Each selectable solver on a toy problem, through the step in Python and compiled to C.

    Feasible (last input 0): the QP solvers give the rate-limited first input 0.1 (the target
    wants far more), the unconstrained solve the least-squares optimum of the residuals
    (numpy's lstsq on the stacked residuals), with ``ok = 1`` and return code 0. Failing
    (last input 5: no input within [-1, 1] is reachable; for the unconstrained solve, a
    singular ``H``): ``ok = 0``, the solver's return code is not 0 (each QP solver reports the
    failure), and the compiled step returns exactly what the Python step does, so the
    caller's fallback sees the same data in both."""
    R, h, w = _toy_rti(solver)
    C = compiled(R.step, verbose=False)
    U0 = np.zeros(5)
    outs = {}
    for name, fn in (("python", R.step), ("compiled", C)):
        outs[name] = [[np.array(o, float).ravel() for o in fn(0.0, U0, up, [1.0])] for up in (0.0, 5.0)]
    (u0, _, ok, _, kkt), (_, _, ok_bad, _, kkt_bad) = outs["python"]
    assert ok[0] == 1.0 and kkt[2] == 0.0
    if solver == "unconstrained":
        G = np.tril(np.ones((5, 5))) * h  # x_{k+1} = h sum_{j <= k} u_j
        A = np.vstack([G, w * np.eye(5)])
        b = np.concatenate([np.ones(5), np.zeros(5)])
        assert u0[0] == pytest.approx(np.linalg.lstsq(A, b, rcond=None)[0][0], rel=1e-9)
        Rs, _, _ = _toy_rti(solver, singular=True)
        Cs = compiled(Rs.step, verbose=False)
        py = [np.array(o, float).ravel() for o in Rs.step(0.0, U0, 0.0, [1.0])]
        cc = [np.array(o, float).ravel() for o in Cs(0.0, U0, 0.0, [1.0])]
        assert py[2][0] == 0.0 and not np.all(np.isfinite(py[3]))
        for a, b in zip(py, cc, strict=True):
            np.testing.assert_array_equal(a, b)
    else:
        assert u0[0] == pytest.approx(0.1, abs=1e-6)
        assert ok_bad[0] == 0.0 and kkt_bad[2] != 0.0
    for a, b in zip(sum(outs["python"], []), sum(outs["compiled"], []), strict=True):
        np.testing.assert_array_equal(a, b)
