"""Rack-and-pinion step responses from its two ports (paper Fig. 11).

Rig :func:`plant.rigs.rack_step_rig`, both bodies free. Two cases, each stepped up
from rest and then down from its end state (:func:`studies.standard._steps.simulate_up_down`):

* ``pinion``: torque step ``T_p`` [N m] on the pinion, the rack held by a spring
  ``k_load`` [N/m]; response the rack-spring force ``F_spring_r`` [N].
* ``rack``: force step ``F_r`` [N] on the rack, the pinion held by a torsion spring
  ``k_load`` [N m/rad]; response the pinion-spring torque ``T_spring_p`` [N m].

Ideal static transfer (no friction): with ``G = v_r / omega_p = r_p cos(helix_p) /
cos(helix_r)`` [m/rad] (constant mesh approach), power balance gives
``F_spring_r = T_p / G`` and ``T_spring_p = G F_r``. Metrics as in
:func:`studies.standard._steps.step_metrics` (overshoot, ringing frequency, zeta from the
half-cycle log decrement where a viscous ring explains the decay, else "friction-arrested"),
per case and direction.

Friction band of the step up (static, every contact at its breakaway ``mu_ba``: mesh,
rack guide under the yoke, pinion bearing; :func:`studies.standard.rack_efficiency.breakaway_efficiency`
at the ideal load): the pinion drives, ``[eta_fwd, 1 / eta_back] x ideal``; the rack
drives, ``[eta_back, 1 / eta_fwd] x ideal``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.params import int_param, param
from plant import rigs
from studies.standard._rigsim import RigIntegration, run_cases
from studies.standard._steps import (
    ZETA_NOTE,
    Band,
    StepMetricsSpec,
    UpDown,
    case_metric_names,
    case_metrics,
    plot_updown,
    simulate_up_down,
    updown_table,
    updown_text,
)
from studies.study import Metric, Study, StudyContext, StudyResult


@dataclass(frozen=True)
class PinionStepCase:
    """Pinion torque step into a rack spring."""

    step: float = param("N*m", "pinion torque step")
    k_load: float = param("N/m", "rack spring stiffness", gt=0)
    c_load: float = param("N*s/m", "rack spring damping", ge=0)
    duration: float = param("s", "simulated time per direction (up, then down)", gt=0)
    samples: int = int_param("output samples per direction", ge=16)


@dataclass(frozen=True)
class RackStepCase:
    """Rack force step into a pinion torsion spring."""

    step: float = param("N", "rack force step")
    k_load: float = param("N*m/rad", "pinion torsion-spring stiffness", gt=0)
    c_load: float = param("N*m*s/rad", "pinion spring damping", ge=0)
    duration: float = param("s", "simulated time per direction (up, then down)", gt=0)
    samples: int = int_param("output samples per direction", ge=16)


@dataclass(frozen=True)
class RackStepsScenario:
    pinion: PinionStepCase
    rack: RackStepCase
    metrics: StepMetricsSpec
    integration: RigIntegration


CASE_NAMES = ("pinion", "rack")
# case -> (response output, its unit, panel y label)
RESPONSE = {
    "pinion": ("F_spring_r", "N", "rack spring force [kN]"),
    "rack": ("T_spring_p", "N*m", "pinion spring torque [N m]"),
}


@dataclass(frozen=True)
class RackRun:
    plant: Any
    name: str
    case: Any
    tol: RigIntegration


def ratio(plant: Any) -> float:
    """``G = r_p cos(helix_p) / cos(helix_r)`` [m/rad]: rack travel per pinion angle."""
    return float(plant.rack_pinion.G)


def ideal(plant: Any, name: str, case: Any) -> float:
    """Frictionless static response: ``T_p / G`` [N] or ``G F_r`` [N m]."""
    G = ratio(plant)
    return case.step / G if name == "pinion" else case.step * G


def band(plant: Any, name: str, case: Any) -> Band:
    """Static friction band of the step up [N or N m] (module docstring)."""
    from studies.standard.rack_efficiency import breakaway_efficiency

    y0 = ideal(plant, name, case)
    F = abs(y0) if name == "pinion" else abs(case.step)
    eta_f, eta_b = breakaway_efficiency(plant, F)
    lo, hi = (eta_f * y0, y0 / eta_b) if name == "pinion" else (eta_b * y0, y0 / eta_f)
    lo, hi = sorted((lo, hi))
    return Band(lo, hi, f"stick band at mu_ba: eta_fwd {eta_f:.2f}, eta_back {eta_b:.2f} (mesh+guide+brg)")


def rig_inputs(name: str, case: Any) -> tuple[dict[str, float], dict[str, float]]:
    """``(fixed inputs, step inputs)`` of :func:`plant.rigs.rack_step_rig` for a case."""
    if name == "pinion":
        return {"k_r": case.k_load, "c_r": case.c_load, "k_p": 0.0, "c_p": 0.0}, {"T_p": case.step}
    return {"k_p": case.k_load, "c_p": case.c_load, "k_r": 0.0, "c_r": 0.0}, {"F_r": case.step}


def run_case(c: RackRun) -> UpDown:
    """Simulate one case up and down (module-level: picklable for :func:`run_cases`)."""
    t = np.linspace(0.0, c.case.duration, c.case.samples)
    fixed, step = rig_inputs(c.name, c.case)
    return simulate_up_down(rigs.rack_step_rig(), c.plant, t, fixed, step, c.tol)


def simulate(plant: Any, sc: RackStepsScenario, jobs: int = 1, show: bool = True) -> dict[str, UpDown]:
    """Both cases, by case name."""
    cases = [RackRun(plant, n, getattr(sc, n), sc.integration) for n in CASE_NAMES]
    return dict(zip(CASE_NAMES, run_cases(run_case, cases, jobs, "rack-steps", show), strict=True))


WHAT = {"pinion": "pinion torque to rack spring", "rack": "rack force to pinion spring"}


def evaluate(plant: Any, sc: RackStepsScenario, runs: dict[str, UpDown]) -> dict[str, Metric]:
    """The metrics of both cases and directions."""
    metrics: dict[str, Metric] = {
        "G": Metric(ratio(plant), "m/rad", "kinematic ratio r_p cos(helix_p) / cos(helix_r)"),
    }
    for n in CASE_NAMES:
        out, unit, _ = RESPONSE[n]
        metrics.update(case_metrics(n, WHAT[n], runs[n], out, unit, ideal(plant, n, getattr(sc, n)),
                                    sc.metrics))
    return metrics


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc, plant = ctx.scenario, ctx.plant
    runs = simulate(plant, sc, ctx.jobs, ctx.progress)
    metrics = evaluate(plant, sc, runs)
    fig, axes = plt.subplots(len(CASE_NAMES), 1, figsize=(8, 3.4 * len(CASE_NAMES)))
    tables = {}
    for ax, n in zip(axes, CASE_NAMES, strict=True):
        c = getattr(sc, n)
        out, unit, ylabel = RESPONSE[n]
        scale = 1e-3 if unit == "N" else 1.0
        title = (f"pinion torque step {c.step:g} N m -> rack spring ({c.k_load:g} N/m)" if n == "pinion"
                 else f"rack force step {c.step:g} N -> pinion spring ({c.k_load:g} N m/rad)")
        title += f"\n{updown_text(metrics, n)}"
        plot_updown(ax, runs[n], out, ideal(plant, n, c), scale, ylabel, title, band(plant, n, c))
        tables[n] = updown_table(n, runs[n], out, unit)
    fig.suptitle("Paper Fig. 11: rack and pinion step responses from its two ports (up, then down)\n"
                 "OS overshoot, ring: frequency of the first half cycle, zeta from the half-cycle log "
                 "decrement (friction-arrested: does not apply)", fontsize=10)
    fig.tight_layout()
    notes = [
        ZETA_NOTE,
        "band: static stick band with every contact at mu_ba (mesh, rack guide, pinion bearing)",
    ]
    return StudyResult(figures={"rack_steps": fig}, tables=tables, metrics=metrics, notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("G", "*_up_settled_ratio", "*_up_overshoot", "*_up_f_ring", "*_up_zeta", "*_down_zeta",
            "*_friction_arrested")


def metric_names(sc: RackStepsScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["G", *(m for n in CASE_NAMES for m in case_metric_names(n))]

STUDY = Study(
    name="rack-steps",
    title="Rack and pinion step responses from its two ports (paper Fig. 11)",
    scenario_cls=RackStepsScenario,
    scenario_file="rack-steps.toml",
    run=run,
    metric_names=metric_names,
)
