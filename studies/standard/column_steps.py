"""Power-column torque steps from its three ports into a spring load (paper Fig. 8).

Rig :func:`plant.rigs.column_step_rig`: input shaft (steering-wheel side of the
torsion bar), motor (power stage, current target) and output shaft (worm wheel)
all free. A torque step is applied at the driven port (``drive``) while the load
port (``load``) is held by a spring ``k_load`` [N m/rad] to ground; the other ports
are free (the motor's current target is 0, so its current loop holds ``i_m = 0``).
Each case runs twice from the end state of the previous run: step *up*
(0 -> ``step``) from rest, then step *down* (``step`` -> 0). The response is the
load-spring torque ``T_load = k_load theta_load + c_load omega_load`` [N m].

Ideal static transfer (no friction, all free ports unloaded):
``T_load = G T_step`` with ``G = n_w`` when the motor drives (its step is the
motor torque ``k_t i_tgt`` [N m]) and ``G = 1`` between the two shafts (the
torsion bar carries the torque; the free worm and motor only add the reflected
inertia ``n_w^2 (J_m + J_wg)`` to the output shaft).

Per case and direction (:func:`step_metrics`): settled value (mean over the last
``tail`` of the run) [N m], rise time (``rise_low`` to ``rise_high`` of the change)
[s], overshoot (peak past the settled value / change) [1], the equivalent damping
ratio from the overshoot ``zeta = -ln(OS) / sqrt(pi^2 + ln(OS)^2)`` [1] (1 without
overshoot, 0 when ``OS >= 1``, which one mode cannot produce), the
half-cycle logarithmic decrement ``delta = ln(e_1 / |e_2|)`` of the first two
extrema of the deviation from the settled value [1], and the dominant ringing
frequency of that deviation [Hz]. The up/down damping difference of a case is
``zeta_down - zeta_up`` and ``OS_down - OS_up``.

The step machinery is :mod:`studies.standard._steps`, shared with :mod:`studies.standard.rack_steps`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.params import choice, int_param, param
from plant import rigs
from studies.standard._rigsim import RigIntegration, run_cases
from studies.standard._steps import (
    StepMetricsSpec,
    UpDown,
    case_metrics,
    plot_updown,
    simulate_up_down,
    updown_table,
)
from studies.study import Metric, Study, StudyContext, StudyResult, Table

# ---------------------------------------------------------------- the power column

PORT_NAMES = {"input": "input shaft", "motor": "assist motor", "output": "output shaft"}


@dataclass(frozen=True)
class ColumnStepCase:
    """One column step case: torque step at ``drive``, spring at ``load``."""

    drive: str = choice("driven port", ("input", "motor", "output"))
    load: str = choice("port held by the load spring", ("input", "output"))
    step: float = param("N*m", "step height at the driven port (motor: k_t i_tgt)")
    k_load: float = param("N*m/rad", "load-spring stiffness", gt=0)
    c_load: float = param("N*m*s/rad", "load-spring damping", ge=0)
    duration: float = param("s", "simulated time per direction (up, then down)", gt=0)
    samples: int = int_param("output samples per direction", ge=16)

    def validate(self) -> list[str]:
        if self.drive == self.load:
            return [f"load: the driven port {self.drive!r} cannot also be the loaded port"]
        if self.step == 0.0:
            return ["step: must be non-zero"]
        return []


@dataclass(frozen=True)
class ColumnStepsScenario:
    input: ColumnStepCase
    motor: ColumnStepCase
    output: ColumnStepCase
    metrics: StepMetricsSpec
    integration: RigIntegration


CASE_NAMES = ("input", "motor", "output")


@dataclass(frozen=True)
class ColumnRun:
    plant: Any
    case: ColumnStepCase
    tol: RigIntegration


def ideal_ratio(plant: Any, case: ColumnStepCase) -> float:
    """Frictionless static ``T_load / T_step`` [1]: ``n_w`` from the motor, 1 between the shafts."""
    return float(plant.worm.n_w) if case.drive == "motor" else 1.0


def load_output(case: ColumnStepCase) -> str:
    return "T_spring_out" if case.load == "output" else "T_spring_in"


def rig_inputs(plant: Any, case: ColumnStepCase) -> tuple[dict[str, float], dict[str, float]]:
    """``(fixed inputs, step inputs)`` of :func:`plant.rigs.column_step_rig` for a case."""
    fixed = {"k_in": 0.0, "k_out": 0.0, "c_in": 0.0, "c_out": 0.0}
    port = {"input": "in", "output": "out"}[case.load]
    fixed[f"k_{port}"], fixed[f"c_{port}"] = case.k_load, case.c_load
    key = {"input": "T_in", "output": "T_out", "motor": "i_tgt"}[case.drive]
    value = case.step / plant.motor.k_t if case.drive == "motor" else case.step
    return fixed, {key: value}


def run_case(c: ColumnRun) -> UpDown:
    """Simulate one case up and down (module-level: picklable for :func:`run_cases`)."""
    t = np.linspace(0.0, c.case.duration, c.case.samples)
    fixed, step = rig_inputs(c.plant, c.case)
    return simulate_up_down(rigs.column_step_rig(), c.plant, t, fixed, step, c.tol)


def simulate(plant: Any, sc: ColumnStepsScenario, jobs: int = 1, show: bool = True) -> dict[str, UpDown]:
    """All three cases, by case name."""
    cases = [ColumnRun(plant, getattr(sc, n), sc.integration) for n in CASE_NAMES]
    return dict(zip(CASE_NAMES, run_cases(run_case, cases, jobs, "column-steps", show), strict=True))


def evaluate(plant: Any, sc: ColumnStepsScenario, runs: dict[str, UpDown]) -> dict[str, Metric]:
    """The metrics of every case and direction (:func:`case_metrics`)."""
    metrics: dict[str, Metric] = {}
    for n in CASE_NAMES:
        c = getattr(sc, n)
        what = f"{PORT_NAMES[c.drive]} to {PORT_NAMES[c.load]}"
        metrics.update(case_metrics(n, what, runs[n], load_output(c), "N*m", ideal_ratio(plant, c) * c.step,
                                    sc.metrics))
    return metrics


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc, plant = ctx.scenario, ctx.plant
    runs = simulate(plant, sc, ctx.jobs, ctx.progress)
    metrics = evaluate(plant, sc, runs)
    fig, axes = plt.subplots(len(CASE_NAMES), 1, figsize=(8, 3.2 * len(CASE_NAMES)))
    cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for ax, n in zip(axes, CASE_NAMES, strict=True):
        c = getattr(sc, n)
        out = load_output(c)
        step = f"{c.step:g} N m" + (" motor torque" if c.drive == "motor" else "")
        title = (f"{PORT_NAMES[c.drive]} -> {PORT_NAMES[c.load]} spring ({c.k_load:g} N m/rad), "
                 f"step {step}")
        plot_updown(ax, runs[n], out, ideal_ratio(plant, c) * c.step, 1.0,
                    f"{PORT_NAMES[c.load]} spring torque [N m]", title)
        updown_table(cols, units, n, runs[n], out, "N*m")
    fig.suptitle("Power column torque steps (up, then down)")
    fig.tight_layout()
    notes = [
        "motor case: overshoot_down >> overshoot_up because the step up is driven forward through the worm "
        "(eta_fwd) while the released spring back-drives it on the step down (eta_back); see zeta_difference",
    ]
    tables = {n: Table({k: v for k, v in cols.items() if k.startswith(n + "_")},
                       {k: v for k, v in units.items() if k.startswith(n + "_")}) for n in CASE_NAMES}
    return StudyResult(figures={"column_steps": fig}, tables=tables, metrics=metrics, notes=notes)


STUDY = Study(
    name="column-steps",
    title="Power column torque steps from its three ports into a spring load",
    scenario_cls=ColumnStepsScenario,
    scenario_file="column-steps.toml",
    run=run,
)
