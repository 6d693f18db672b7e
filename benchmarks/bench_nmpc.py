"""Benchmark of the NMPC step: the same closed-loop NMPC problem solved four ways.

For each horizon N in (10, 20, 40), Ts = 1 ms, the default parameter set with the comparison's
nominal sensor noise: a closed-loop run (1 Hz, 3 N m Lissajous on the 5 MN/m rack spring, the
compiled loop) records, per ECU sample, the problem the NMPC solves (its initial state, guess,
last current and stage data, :func:`controllers.nmpc.problem_fn`). On those problems:

1. **python**: the RTI step (linearise, condense, QP, update; a CasADi Function) called from
   Python, one call per sample;
2. **C**: the same step generated to C and called in a C loop over the recorded problems, the
   guess carried from call to call (:mod:`ceps_ctrl.replay`), no Python per sample;
3. **ipopt**: the same optimal control problem (single shooting on the same discretisation,
   residuals and constraints) solved by CasADi ``nlpsol``/ipopt to convergence (tol 1e-10);
4. **do-mpc** (the ``bench`` extra) with its defaults (orthogonal collocation, ipopt) on the
   same continuous prediction model, objective and constraints.

At N = 20 a 10 s closed-loop run with the NMPC on the full plant is timed (wall), and the
compiled step is also timed with each QP solver of the condensed problem (daqp,
qrqp, osqp) on the same problems, with its failed checks and its distance to the default's
currents. Prints median, p99 and max per step and the ratios; the last line is
``RESULT nmpc_median_ms_python=<..> nmpc_median_us_c=<..> speedup_vs_dompc=<..>`` for N = 20
(``speedup_vs_dompc`` = do-mpc's median over the C step's median).

Run: ``python benchmarks/bench_nmpc.py [--samples K] [--every K] [--repeat K]``; the Python and C timings
keep the pass with the lowest median of ``--repeat`` (default 3): the shared machine only adds noise.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import casadi as ca
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.replay import replay
from controllers import design as bench_design
from controllers import nmpc
from plant.ceps import load_params
from studies.compare.compare import STUDY
from studies.compare.scenario import with_noise
from studies.runner import simulate

HORIZONS = (10, 20, 40)
K_BENCH = 5e6  # rack spring of the comparison's Lissajous [N/m]


def stats(t: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(t)), float(np.percentile(t, 99)), float(np.max(t))


def build(N: int):
    plant = with_noise(load_params(), STUDY.scenario({}).sensors)
    tun = param_sets.replace(nmpc.load_tuning(), **{"horizon.N": N})
    params, _ = nmpc.design_params(plant, bench_design.load_options(), tun)
    return plant, params


def problems(plant, params, samples: int):
    """The problems (x0, U, u_prev, q) of the first ``samples`` ECU samples of the closed-loop run."""
    law = nmpc.law(params)
    m = law.model
    pp = param_sets.replace(plant, **{"rack_port.k_ld": K_BENCH, "rack_port.c_ld": 0.0})
    ts = simulate(pp, law, samples * m.Ts, lambda t: {"T_drv": 3 * np.sin(2 * math.pi * t), "F_ld": 0 * t,
                                                      "v_veh": 0 * t})  # fmt: skip
    prob = nmpc.problem_fn(params)
    M = np.vstack([ts[n] for n in m.input_names])
    xv, out = law.xc0(), []
    for k in range(M.shape[1]):
        out.append([np.array(v).ravel() for v in prob(xv, M[:, k], law.pc)])
        xv = np.array(m.F(xv, M[:, k], law.pc)[0]).ravel()
    return out, float(ts["ctrl.n_fallback"][-1])


def wall_10s(plant, params, repeat: int = 3) -> float:
    """Best wall time [s] of a 10 s closed-loop run (the recorded run's input) with the NMPC in the
    compiled loop, after one run that compiles it."""
    law = nmpc.law(params)
    pp = param_sets.replace(plant, **{"rack_port.k_ld": K_BENCH, "rack_port.c_ld": 0.0})
    prof = lambda t: {"T_drv": 3 * np.sin(2 * math.pi * t), "F_ld": 0 * t, "v_veh": 0 * t}  # noqa: E731
    simulate(pp, law, 0.01, prof)
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(pp, law, 10.0, prof)
        best = min(best, time.perf_counter() - t0)
    return best


def bench_python(R, probs, repeat: int) -> np.ndarray:
    """Per-call times [s] of the step from Python; of ``repeat`` passes the lowest median."""
    runs = []
    for _ in range(repeat):
        t = np.empty(len(probs))
        for k, (x0, U, up, q) in enumerate(probs):
            t0 = time.perf_counter()
            R.step(x0, U, up, q)
            t[k] = time.perf_counter() - t0
        runs.append(t)
    return min(runs, key=lambda t: float(np.median(t)))


def replay_c(R, probs, repeat: int = 1):
    """The step in C: state = the guess U, input row = (x0, u_prev, q); outputs (u0, ok). Of
    ``repeat`` replays the one with the lowest median (the shared machine's noise only adds)."""
    nx, N = R.nx, R.N
    U = ca.SX.sym("U", N)
    row = ca.SX.sym("row", nx + 1 + R.nq)
    u0, U_next, ok, _, _ = R.step(row[:nx], U, row[nx], row[nx + 1 :])
    F = ca.Function(f"bench_{R.name}_N{N}", [U, row, ca.SX.sym("pc", 0)], [U_next, ca.vertcat(u0, ok)])
    M = np.array([np.concatenate([x0, up, q]) for x0, _, up, q in probs])
    replay(F, probs[0][1], M[:2], np.zeros(0))  # compile and warm up
    runs = [replay(F, probs[0][1], M, np.zeros(0)) for _ in range(repeat)]
    return min(runs, key=lambda r: float(np.median(r.times)))


def bench_c(R, probs, repeat: int) -> np.ndarray:
    return replay_c(R, probs, repeat).times


def bench_qp_solvers(params, probs, repeat: int) -> None:
    """The compiled C step with each QP solver of the condensed problem on the same problems:
    time per step, failed checks (each a fallback to the map) and the largest current difference
    to the default solver's [A]. The default (``qp.solver`` in nmpc.toml) should be the fastest."""
    st = nmpc.structure(tuple(nmpc.friction_mask(params.model)))
    Ts, t = 1.0 / params.map.sample_rate, params.tuning
    out = {}
    for solver in ("daqp", "qrqp", "osqp"):
        R = nmpc.rti(t.horizon.N, t.horizon.n_sub, Ts, nmpc.settings(t, solver), st)
        out[solver] = replay_c(R, probs, repeat)
    ref = out[t.qp.solver].y[:, 0]
    print(f"QP solvers, compiled step, N = {t.horizon.N} (default {t.qp.solver}):")
    for solver, rep in out.items():
        Y = rep.y
        med, p99, mx = stats(rep.times)
        print(f"  {solver:5s} median {1e6 * med:8.1f} us   p99 {1e6 * p99:8.1f} us   max {1e6 * mx:8.1f} us"
              f"   failed checks {int(np.sum(Y[:, 1] < 0.5))}   max |u0 - u0_default| "
              f"{np.max(np.abs(Y[:, 0] - ref)):.2e} A")  # fmt: skip


def ipopt_solver(R):
    N, nq = R.N, R.nq
    U, x0, up0, q = ca.MX.sym("U", N), ca.MX.sym("x0", R.nx), ca.MX.sym("up", 1), ca.MX.sym("q", nq)
    x, up, J, g = x0, up0, 0, []
    qc = R.common(q)
    for k in range(N):
        g.append(R.constraint(x, U[k], up, qc))
        x = R.phi(x, U[k], qc)
        J += 0.5 * ca.sumsqr(R.stage_residual(k, x, U[k], up, q))
        up = U[k]
    nlp = {"x": U, "p": ca.vertcat(x0, up0, q), "f": J, "g": ca.vertcat(*g)}
    opts = {"ipopt.tol": 1e-10, "ipopt.print_level": 0, "print_time": False}
    S = ca.nlpsol("ipopt_ref", "ipopt", nlp, opts)
    qs = ca.SX.sym("q", nq)
    bnd = ca.Function("bnd", [qs], [ca.SX(e) for e in R.bounds(R.common(qs))])
    return S, bnd


def bench_ipopt(R, probs, every: int) -> np.ndarray:
    S, bnd = ipopt_solver(R)
    t = []
    for x0, U, up, q in probs[::every]:
        lbu, ubu, lbc, ubc = bnd(q)
        args = {"x0": U, "p": np.concatenate([x0, up, q]), "lbx": float(lbu), "ubx": float(ubu),
                "lbg": ca.repmat(lbc, R.N, 1), "ubg": ca.repmat(ubc, R.N, 1)}  # fmt: skip
        t0 = time.perf_counter()
        S(**args)
        t.append(time.perf_counter() - t0)
    return np.array(t)


def bench_dompc(params, probs, N: int, every: int) -> np.ndarray | None:
    """do-mpc with its defaults on the continuous prediction model (stage data as parameters)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import do_mpc
    except ImportError:
        return None
    st = nmpc.structure(tuple(nmpc.friction_mask(params.model)))
    pk = nmpc._stage_pack(st)
    model = do_mpc.model.Model("continuous")
    x = model.set_variable("_x", "x", (6, 1))
    u = model.set_variable("_u", "u", (1, 1))
    q = model.set_variable("_tvp", "q", (pk.n, 1))
    ns = len(nmpc.STAGE)
    sk = model.set_variable("_tvp", "s", (ns, 1))  # the stage's reference (T_ref, i_ref)
    model.set_rhs("x", nmpc.prediction_rhs(st, x, u, q))
    v = pk.view(q)
    T = ca.mtimes(nmpc.matrix(st, "C_T", v["C_T"]), x[:5])
    E = ca.mtimes(nmpc.matrix(st, "C_E", v["C_E"]), x[:5]) + nmpc.matrix(st, "D_E", v["D_E"]) * u
    model.set_expression("track", 0.5 * (v["sw"][0] * (T - sk[0])) ** 2
                         + 0.5 * (v["sw"][1] * (u - sk[1])) ** 2)  # fmt: skip
    model.set_expression("E_hi", E - v["V_max"])
    model.set_expression("E_lo", -E - v["V_max"])
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = 1.0 / params.map.sample_rate
    mpc.settings.supress_ipopt_output()
    mpc.set_objective(lterm=model.aux["track"], mterm=ca.DM(0))
    w = params.tuning.weights
    mpc.set_rterm(u=0.5 * w.w_di)
    lim = params.tuning.limits
    mpc.bounds["lower", "_u", "u"] = -lim.i_max
    mpc.bounds["upper", "_u", "u"] = lim.i_max
    cur = {"q": probs[0][3]}
    tvp = mpc.get_tvp_template()

    def tvp_fun(_t):
        qq = cur["q"]
        for k in range(N + 1):
            tvp["_tvp", k, "q"] = qq[: pk.n]
            j = pk.n + ns * min(k, N - 1)
            tvp["_tvp", k, "s"] = qq[j : j + ns]
        return tvp

    mpc.set_tvp_fun(tvp_fun)
    mpc.set_nl_cons("E_hi", model.aux["E_hi"], ub=0.0)
    mpc.set_nl_cons("E_lo", model.aux["E_lo"], ub=0.0)
    with warnings.catch_warnings():
        # do-mpc's own setup calls numpy on casadi values (casadi issue #2959); not ours to fix
        warnings.simplefilter("ignore", FutureWarning)
        mpc.setup()
    t = []
    for k, (x0, _U, _up, qq) in enumerate(probs[::every]):
        cur["q"] = qq
        if k == 0:
            mpc.x0 = x0
            mpc.set_initial_guess()
        t0 = time.perf_counter()
        mpc.make_step(x0.reshape(-1, 1))
        t.append(time.perf_counter() - t0)
    return np.array(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1500, help="ECU samples of the recorded run")
    ap.add_argument("--every", type=int, default=25, help="ipopt and do-mpc on every k-th problem")
    ap.add_argument("--repeat", type=int, default=3, help="passes of the Python and C timings")
    a = ap.parse_args()
    res = {}
    for N in HORIZONS:
        plant, params = build(N)
        probs, fb = problems(plant, params, a.samples)
        st = nmpc.structure(tuple(nmpc.friction_mask(params.model)))
        Ts = 1.0 / params.map.sample_rate
        R = nmpc.rti(N, params.tuning.horizon.n_sub, Ts, nmpc.settings(params.tuning), st)
        r = {"python": bench_python(R, probs, a.repeat), "c": bench_c(R, probs, a.repeat)}
        r["ipopt"] = bench_ipopt(R, probs, a.every)
        d = bench_dompc(params, probs, N, a.every)
        if d is not None:
            r["do-mpc"] = d
        res[N] = r
        if N == 20:
            bench_qp_solvers(params, probs, a.repeat)
            wall = wall_10s(plant, params)
            print(f"10 s closed-loop run, NMPC N = 20, full plant: {wall:.2f} s wall (best of 3)")
        print(f"N = {N} ({len(probs)} problems of the closed-loop run, fallbacks in the run: {fb:.0f}; "
              f"QP {params.tuning.qp.solver})")  # fmt: skip
        for k, t in r.items():
            med, p99, mx = stats(t)
            print(f"  {k:7s} median {1e6 * med:10.1f} us   p99 {1e6 * p99:10.1f} us   max {1e6 * mx:10.1f} us"
                  f"   ({t.size} steps)")  # fmt: skip
        mc = np.median(r["c"])
        ratios = ", ".join(f"{k} {np.median(t) / mc:.1f}x" for k, t in r.items())
        print("  ratios to the C step's median: " + ratios)
    r = res[20]
    sp = np.median(r["do-mpc"]) / np.median(r["c"]) if "do-mpc" in r else float("nan")
    print(f"RESULT nmpc_median_ms_python={1e3 * np.median(r['python']):.3f} "
          f"nmpc_median_us_c={1e6 * np.median(r['c']):.1f} speedup_vs_dompc={sp:.0f}")  # fmt: skip


if __name__ == "__main__":
    main()
