"""Worm-gear efficiency vs load torque in both power-flow directions (paper Fig. 7).

Rig :func:`plant.rigs.worm_rig`: wheel speed imposed (15 rpm), constant torque ``T_wg``
on the free worm. Forward (worm drives, ``T_wg > 0``)
``eta_fwd = -T_ww omega_ww / (T_wg omega_wg)``; backward (wheel drives)
``eta_back = -T_wg omega_wg / (T_ww omega_ww)`` [1]. Beside them the constant-mu
closed forms ``eta_fwd = (cos b - mu tan g) / (cos b + mu cot g)``,
``eta_back = (cos b - mu cot g) / (cos b + mu tan g)`` at ``mu = mu_ss(v_s)``.

Both directions cover the same wheel-side load range: for a nominal load ``T_L`` the
worm torque is ``T_L / (n_w eta_fwd)`` forward and ``-eta_back T_L / n_w`` backward
(the closed forms at the mesh's ``mu_c``), so that the wheel carries about ``T_L`` either
way; the x axis is the measured wheel-side torque ``|T_ww|`` [N m]. Where the intended
driver does not supply power (loads below the preload friction: the dynamometer drives
the friction too) there is no efficiency: those points are masked (NaN), listed in the
table (``valid_fwd``, ``valid_back``) and drawn as markers on the zero line at their
nominal load, not as negative efficiencies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ceps_ctrl.params import array_param, param
from plant.components.mesh import efficiency_closed_form, worm_geometry
from studies.standard._gear_efficiency import (
    MASKED_NOTE,
    EffCase,
    SteadyRun,
    closed_form,
    end_metrics,
    finish_efficiency_axis,
    masked_eta,
    masked_metrics,
    max_rel_dev,
    plot_efficiency,
    run_case,
)
from studies.standard._rigsim import RigIntegration, run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class WormEfficiencyScenario:
    wheel_speed: float = param("rad/s", "imposed worm-wheel speed", gt=0)
    loads: tuple = array_param("N*m", "nominal wheel-side load torques (both directions)", gt=0)
    compare_above: float = param("N*m", "loads compared with the closed forms start here", ge=0)
    steady: SteadyRun
    integration: RigIntegration


def worm_torques(plant, loads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Worm torques [N m] forward and backward that load the wheel by about ``loads`` [N m]."""
    w = plant.worm
    eta_f, eta_b = (float(e) for e in efficiency_closed_form(worm_geometry(w.gamma), w.mesh.beta,
                                                               w.mesh.friction.mu_c))
    return loads / (w.n_w * eta_f), -eta_b * loads / w.n_w


def sweep(plant, sc: WormEfficiencyScenario, jobs: int = 1, show: bool = True) -> dict[str, np.ndarray]:
    """Run both directions over ``sc.loads``; wheel torque [N m], efficiency [1] (NaN: masked)."""
    loads = np.asarray(sc.loads, float)
    T_fwd, T_back = worm_torques(plant, loads)
    cases = [EffCase(plant, "worm", sc.wheel_speed, float(T), sc.steady, sc.integration)
             for T in np.concatenate([T_fwd, T_back])]
    res = run_cases(run_case, cases, jobs, "worm-efficiency", show)
    n = len(loads)
    fwd, back = res[:n], res[n:]
    geo = worm_geometry(plant.worm.gamma)
    cf = [closed_form(geo, plant.worm.mesh, r["v_s"]) for r in res]
    eta_f, ok_f = masked_eta(fwd, "ext")  # forward: the worm's torque drives
    eta_b, ok_b = masked_eta(back, "dyn")  # backward: the wheel's dynamometer drives
    return {
        "load": loads,
        "T_wg_fwd": T_fwd,
        "T_wheel_fwd": np.array([abs(r["T_dyn"]) for r in fwd]),
        "eta_fwd": eta_f,
        "eta_fwd_cf": np.array([c[0] for c in cf[:n]]),
        "T_wg_back": T_back,
        "T_wheel_back": np.array([abs(r["T_dyn"]) for r in back]),
        "eta_back": eta_b,
        "eta_back_cf": np.array([c[1] for c in cf[n:]]),
        "valid_fwd": ok_f.astype(float),
        "valid_back": ok_b.astype(float),
    }


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    d = sweep(ctx.plant, sc, ctx.jobs, ctx.progress)
    ok_f, ok_b = d["valid_fwd"] > 0.5, d["valid_back"] > 0.5
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    plot_efficiency(ax, d["T_wheel_fwd"], d["eta_fwd"], ok_f, d["T_wheel_back"], d["eta_back"], ok_b,
                    ("forward (worm drives), model", "backward (wheel drives), model"), d["load"])
    ax.plot(np.where(ok_f, d["T_wheel_fwd"], np.nan), d["eta_fwd_cf"], "k--", lw=1,
            label="forward, constant-mu closed form")
    ax.plot(np.where(ok_b, d["T_wheel_back"], np.nan), d["eta_back_cf"], "k:", lw=1,
            label="backward, constant-mu closed form")
    ax.set_xlabel("wheel-side load torque |T_ww| [N m]")
    finish_efficiency_axis(ax, f"Paper Fig. 7: worm gear efficiency, both power-flow directions, wheel at "
                               f"{sc.wheel_speed * 60 / (2 * np.pi):.3g} rpm")
    hi = d["load"] >= sc.compare_above
    units = {k: ("N*m" if k.startswith("T_") or k == "load" else "1") for k in d}
    metrics = {
        **end_metrics(d),
        "eta_fwd_closed_form": Metric(float(d["eta_fwd_cf"][-1]), "1", "constant-mu closed form, forward"),
        "eta_back_closed_form": Metric(float(d["eta_back_cf"][-1]), "1", "constant-mu closed form, backward"),
        "max_rel_dev_fwd": Metric(max_rel_dev(d["eta_fwd"], d["eta_fwd_cf"], hi & ok_f), "1",
                                  "largest |eta/eta_cf - 1| forward at loads >= compare_above"),
        "max_rel_dev_back": Metric(max_rel_dev(d["eta_back"], d["eta_back_cf"], hi & ok_b), "1",
                                   "largest |eta/eta_cf - 1| backward at loads >= compare_above"),
        **masked_metrics(ok_f, ok_b),
    }
    notes = [MASKED_NOTE]
    return StudyResult(figures={"efficiency": fig}, tables={"efficiency": Table(d, units)}, metrics=metrics,
                       notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("eta_fwd_max_load", "eta_back_max_load", "eta_fwd_closed_form", "eta_back_closed_form",
            "max_rel_dev_*", "masked_*")

def metric_names(sc: WormEfficiencyScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["eta_fwd_max_load", "eta_back_max_load", "eta_fwd_closed_form", "eta_back_closed_form",
            "max_rel_dev_fwd", "max_rel_dev_back", "masked_fwd", "masked_back"]


STUDY = Study(
    name="worm-efficiency",
    title="Worm gear efficiency vs load, both power-flow directions (paper Fig. 7)",
    scenario_cls=WormEfficiencyScenario,
    scenario_file="worm-efficiency.toml",
    run=run,
    metric_names=metric_names,
)
