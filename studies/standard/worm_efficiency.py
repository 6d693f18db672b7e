"""Worm-gear efficiency vs load torque in both power-flow directions (paper Fig. 7).

Rig :func:`plant.rigs.worm_rig`: wheel speed imposed (15 rpm), constant torque
``T_wg = +-T_L / n_w`` on the free worm. Forward (worm drives, ``T_wg > 0``)
``eta_fwd = -T_ww omega_ww / (T_wg omega_wg)``; backward (wheel drives)
``eta_back = -T_wg omega_wg / (T_ww omega_ww)`` [1]. Beside them the constant-mu
closed forms ``eta_fwd = (cos b - mu tan g) / (cos b + mu cot g)``,
``eta_back = (cos b - mu cot g) / (cos b + mu tan g)`` at ``mu = mu_ss(v_s)``.
The x axis is the measured wheel-side torque ``|T_ww|`` [N m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ceps_ctrl.params import array_param, param
from plant.components.mesh import worm_geometry
from studies.standard._gear_efficiency import EffCase, SteadyRun, closed_form, run_case
from studies.standard._rigsim import RigIntegration, run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class WormEfficiencyScenario:
    wheel_speed: float = param("rad/s", "imposed worm-wheel speed", gt=0)
    loads: tuple = array_param("N*m", "wheel-side load torques", gt=0)
    compare_above: float = param("N*m", "loads compared with the closed forms start here", ge=0)
    steady: SteadyRun
    integration: RigIntegration


def sweep(plant, sc: WormEfficiencyScenario, jobs: int = 1, show: bool = True) -> dict[str, np.ndarray]:
    """Run both directions over ``sc.loads``; arrays of wheel torque [N m] and efficiency [1]."""
    loads = np.asarray(sc.loads, float)
    n_w = plant.worm.n_w
    cases = [
        EffCase(plant, "worm", sc.wheel_speed, sgn * T / n_w, sc.steady, sc.integration)
        for sgn in (1.0, -1.0)
        for T in loads
    ]
    res = run_cases(run_case, cases, jobs, "worm-efficiency", show)
    n = len(loads)
    fwd, back = res[:n], res[n:]
    geo = worm_geometry(plant.worm.gamma)
    cf = [closed_form(geo, plant.worm.mesh, r["v_s"]) for r in res]
    return {
        "load": loads,
        "T_wheel_fwd": np.array([abs(r["T_dyn"]) for r in fwd]),
        "eta_fwd": np.array([r["eta"] for r in fwd]),
        "eta_fwd_cf": np.array([c[0] for c in cf[:n]]),
        "T_wheel_back": np.array([abs(r["T_dyn"]) for r in back]),
        "eta_back": np.array([r["eta"] for r in back]),
        "eta_back_cf": np.array([c[1] for c in cf[n:]]),
        "driver_fwd": np.array([float(r["P_ext"] > 0) for r in fwd]),
        "driver_back": np.array([float(r["P_dyn"] > 0) for r in back]),
    }


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    d = sweep(ctx.plant, sc, ctx.jobs, ctx.progress)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(d["T_wheel_fwd"], d["eta_fwd"], "o-", label="forward (worm drives), model")
    ax.plot(d["T_wheel_back"], d["eta_back"], "s-", label="backward (wheel drives), model")
    ax.plot(d["T_wheel_fwd"], d["eta_fwd_cf"], "k--", lw=1, label="forward, constant-mu closed form")
    ax.plot(d["T_wheel_back"], d["eta_back_cf"], "k:", lw=1, label="backward, constant-mu closed form")
    ax.set_xlabel("wheel-side torque |T_ww| [N m]")
    ax.set_ylabel("efficiency [1]")
    ax.set_title(f"Worm gear efficiency, wheel at {sc.wheel_speed * 60 / (2 * np.pi):.3g} rpm")
    ax.set_ylim(0, 1)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    hi = d["load"] >= sc.compare_above
    dev_f = np.abs(d["eta_fwd"] / d["eta_fwd_cf"] - 1)[hi]
    dev_b = np.abs(d["eta_back"] / d["eta_back_cf"] - 1)[hi]
    units = {k: ("N*m" if k.startswith("T_") or k == "load" else "1") for k in d}
    metrics = {
        "eta_fwd_max_load": Metric(float(d["eta_fwd"][-1]), "1", "forward efficiency at the largest load"),
        "eta_back_max_load": Metric(float(d["eta_back"][-1]), "1", "backward efficiency at the largest load"),
        "eta_fwd_closed_form": Metric(float(d["eta_fwd_cf"][-1]), "1", "constant-mu closed form, forward"),
        "eta_back_closed_form": Metric(float(d["eta_back_cf"][-1]), "1", "constant-mu closed form, backward"),
        "max_rel_dev_fwd": Metric(float(dev_f.max()) if dev_f.size else float("nan"), "1",
                                  "largest |eta/eta_cf - 1| forward at loads >= compare_above"),
        "max_rel_dev_back": Metric(float(dev_b.max()) if dev_b.size else float("nan"), "1",
                                   "largest |eta/eta_cf - 1| backward at loads >= compare_above"),
    }
    return StudyResult(figures={"efficiency": fig}, tables={"efficiency": Table(d, units)}, metrics=metrics)


STUDY = Study(
    name="worm-efficiency",
    title="Worm gear efficiency vs load, both power-flow directions",
    scenario_cls=WormEfficiencyScenario,
    scenario_file="worm-efficiency.toml",
    run=run,
)
