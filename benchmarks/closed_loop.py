"""Benchmark: 10 s closed loop (sine driver torque 3 N m at 1 Hz, standard map at 1 kHz, rack on a spring).

Runs the same scenario several ways in one process and compares them with a
tight-tolerance reference (CVODES, rtol 1e-10, restarted at every sample):

1. ceps-ctrl: the compiled adaptive Rosenbrock closed loop (``ClosedLoop.run``), with the
   scenario's ``[integration]`` method and tolerance (the default configuration) and
   with every further ``--configs`` entry (``method:rtol``);
2. CVODES through CasADi, restarted at every controller sample (rtol 1e-6);
3. scipy ``solve_ivp`` (BDF, rtol 1e-6) on a plain-Python right-hand side (the
   plant equations evaluated with floats, ``Model.evaluate``), restarted at every
   sample, with the controller stepped in Python: what a Python user would write.

Prints a table of wall time (median of ``--repeat`` runs after an untimed warm-up), accepted / rejected
steps, time per attempted step and maximum steering-angle error for each ceps-ctrl
configuration, the build time of each compiled library (``--fresh-cache`` builds
them in an empty cache, so the time is code generation plus gcc), and the baselines.
The last line is, for the default configuration,
``RESULT speedup_vs_scipy_bdf=<x> realtime_factor=<s/s> max_angle_error_rad=<e>``.
``--quick`` runs 2 s instead of 10 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from controllers import standard_map
from controllers.standard_map import load_params as load_map
from plant.ceps import load_params, state_scales
from studies import scenario as sim_scenario
from studies.runner import closed_loop_for

SCENARIO = "studies/scenarios/sine_steer.toml"
# the configuration used before RODAS5P (rodas3 at the tolerance that met 1e-4 rad), and
# neighbours of the default, for the table
OTHER_CONFIGS = "rodas3:3e-7,rodas4:1e-4,rodas5p:1e-4,rodas5p:3e-3"
ANGLE_ERROR_GOAL = 1e-4  # rad, against the reference


def scipy_baseline(
    cl, plant_p, ctrl_p, duration: float, profiles, rtol: float, scale: np.ndarray
) -> np.ndarray:
    """Closed loop with solve_ivp(BDF) per sample on the plain-Python plant equations."""
    m, ctl = cl.plant, cl.controller
    Ts = ctl.Ts
    n = int(round(duration / Ts))
    t = np.arange(n) * Ts
    prof = profiles(t)
    x = np.zeros(m.nx)
    xc = dict.fromkeys(ctl.state_names, 0.0)
    names = m.state_names
    theta = np.empty(n)

    def rhs(_t: float, xv: np.ndarray, u: dict) -> np.ndarray:
        xd, _ = m.evaluate(dict(zip(names, xv, strict=True)), u, plant_p)
        return np.array([xd[k] for k in names])

    for k in range(n):
        u = {"T_drv": prof["T_drv"][k], "F_ld": prof["F_ld"][k], "v_veh": prof["v_veh"][k], "i_tgt": 0.0}
        _, y = m.evaluate(dict(zip(names, x, strict=True)), u, plant_p)
        theta[k] = y["theta_sw"]
        meas = {"T_tb_s": y["T_tb"], "theta_m_s": y["theta_m"], "v_veh_s": y["v_veh"]}
        xc, cy = ctl.step(xc, meas, ctrl_p)
        u["i_tgt"] = cy["i_tgt"]
        sol = solve_ivp(rhs, (0.0, Ts), x, method="BDF", rtol=rtol, atol=rtol * scale, args=(u,))
        if not sol.success:
            raise RuntimeError(f"scipy BDF failed at t = {k * Ts:.3f} s: {sol.message}")
        x = sol.y[:, -1]
    return theta


def _configs(default: tuple[str, float], extra: str) -> list[tuple[str, float]]:
    out = [default]
    for item in filter(None, extra.split(",")):
        method, _, rtol = item.partition(":")
        cfg = (method.strip(), float(rtol))
        if cfg not in out:
            out.append(cfg)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s instead of 10 s")
    ap.add_argument("--configs", default=OTHER_CONFIGS, help="further method:rtol pairs, comma separated")
    ap.add_argument("--repeat", type=int, default=3, help="runs per ceps-ctrl configuration (median)")
    ap.add_argument("--fresh-cache", action="store_true", help="build the libraries in an empty cache")
    ap.add_argument("--no-scipy", action="store_true", help="skip the (slow, ~100 s) scipy baseline")
    args = ap.parse_args()
    if not args.fresh_cache:
        run(args)
        return
    fresh = tempfile.mkdtemp(prefix="ceps-bench-")
    os.environ["CEPS_CTRL_CACHE"] = fresh
    try:
        run(args)
    finally:
        shutil.rmtree(fresh, ignore_errors=True)


def run(args: argparse.Namespace) -> None:
    sc = sim_scenario.load(SCENARIO)
    duration = 2.0 if args.quick else sc.duration
    plant_p = param_sets.replace(
        load_params(), **{"rack_port.k_ld": sc.rack.k_ld, "rack_port.c_ld": sc.rack.c_ld}
    )
    ctrl_p = load_map()
    noisy = [
        n
        for n, _, v in param_sets.leaves(plant_p.sensors)
        if n.split(".")[-1] in ("noise_std", "quant") and v
    ]
    if noisy:
        raise SystemExit(f"the scipy baseline assumes ideal sensors; these are not: {noisy}")
    profiles = sim_scenario.profiles(sc)
    default = (sc.integration.method, sc.integration.rtol)
    configs = _configs(default, args.configs)
    loops, build = {}, {}
    for method, rtol in configs:
        opts = SimOptions(method=method, rtol=rtol, max_steps=sc.integration.max_steps)
        loop = closed_loop_for(plant_p, standard_map.law(ctrl_p), "torque", opts)
        t0 = time.perf_counter()
        loop.compile()  # outside the timing of the runs
        build[(method, rtol)] = time.perf_counter() - t0
        loops[(method, rtol)] = loop
    cl = loops[default]
    m = cl.plant
    p, pc = m.pvec(plant_p), cl.controller.pvec(ctrl_p)
    scale = m.vector("state", state_scales(plant_p))
    print(f"scenario {SCENARIO}, {duration:g} s, ECU {1 / cl.controller.Ts:g} Hz")

    t0 = time.perf_counter()
    ref = cl.run_reference(duration, profiles, p, pc, x_scale=scale, rtol=1e-10)
    print(f"reference CVODES rtol 1e-10 restarted per sample: {time.perf_counter() - t0:8.2f} s")

    rows = {}
    for cfg, loop in loops.items():
        loop.run(min(duration, 1.0), profiles, p, pc, x_scale=scale)  # warm-up, untimed
        walls = []
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            ts = loop.run(duration, profiles, p, pc, x_scale=scale)
            walls.append(time.perf_counter() - t0)
        it = ts.meta["integrator"]
        err = float(np.max(np.abs(ts["theta_sw"] - ref["theta_sw"])))
        di = float(np.max(np.abs(ts["i_m"] - ref["i_m"])) / np.ptp(ref["i_m"]))
        rows[cfg] = (float(np.median(walls)), it["steps_accepted"], it["steps_rejected"], err, di)

    t0 = time.perf_counter()
    cv = cl.run_reference(duration, profiles, p, pc, x_scale=scale, rtol=1e-6)
    t_cv = time.perf_counter() - t0
    t_scipy = th_scipy = None
    if not args.no_scipy:
        t0 = time.perf_counter()
        th_scipy = scipy_baseline(cl, plant_p, ctrl_p, duration, profiles, 1e-6, scale)
        t_scipy = time.perf_counter() - t0

    print(
        f"{'method':8s} {'rtol':>7s} {'wall [s]':>9s} {'accepted':>9s} {'rejected':>9s} {'us/step':>8s} "
        f"{'max|dtheta| [rad]':>18s} {'max|di_m|/range':>16s} {'build [s]':>10s}"
    )
    for (method, rtol), (wall, acc, rej, err, di) in rows.items():
        mark = "  <- default" if (method, rtol) == default else ""
        print(
            f"{method:8s} {rtol:7.0e} {wall:9.3f} {acc:9d} {rej:9d} {1e6 * wall / (acc + rej):8.2f} "
            f"{err:18.2e} {di:16.1e} {build[(method, rtol)]:10.1f}{mark}"
        )
    print(f"CVODES rtol 1e-6 restarted per sample {t_cv:8.2f} s   max |theta_sw - ref| = "
          f"{np.max(np.abs(cv['theta_sw'] - ref['theta_sw'])):.2e} rad")  # fmt: skip
    if th_scipy is not None:
        print(f"scipy solve_ivp BDF + Python RHS      {t_scipy:8.2f} s   max |theta_sw - ref| = "
              f"{np.max(np.abs(th_scipy - ref['theta_sw'])):.2e} rad")  # fmt: skip
    wall, _, _, err, _ = rows[default]
    if err > ANGLE_ERROR_GOAL:
        print(f"warning: the default configuration misses the {ANGLE_ERROR_GOAL:g} rad goal")
    speedup = f"{t_scipy / wall:.1f}" if t_scipy is not None else "nan"
    print(
        f"RESULT speedup_vs_scipy_bdf={speedup} realtime_factor={duration / wall:.1f} "
        f"max_angle_error_rad={err:.2e}"
    )


if __name__ == "__main__":
    main()
