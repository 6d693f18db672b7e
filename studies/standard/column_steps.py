"""Power-column torque steps from its three ports into a spring load (paper Fig. 8).

Rig :func:`plant.rigs.column_step_rig`: the bench's input shaft on the torsion bar
(a fixture body of inertia ``bench.J_in``, torque-driven; not the steering wheel, whose
``J_sw`` on ``k_tb`` would ring at about 9.5 Hz at 1 % damping and hide the column),
motor (power stage, current target) and output shaft (worm wheel) all free. A torque
step is applied at the driven port (``drive``) while the load port (``load``) is held
by a spring ``k_load`` [N m/rad] to ground; the other ports are free (the motor's
current target is 0, so its current loop holds ``i_m = 0``). Each case runs twice
from the end state of the previous run: step *up* (0 -> ``step``) from rest, then
step *down* (``step`` -> 0). The response is the load-spring torque
``T_load = k_load theta_load + c_load omega_load`` [N m].

Ideal static transfer (no friction, all free ports unloaded):
``T_load = G T_step`` with ``G = n_w`` when the motor drives (its step is the
motor torque ``k_t i_tgt`` [N m]) and ``G = 1`` between the two shafts (the
torsion bar carries the torque; the free worm and motor only add the reflected
inertia ``n_w^2 (J_m + J_wg)`` to the output shaft).

Per case and direction (:func:`step_metrics`): settled value (mean over the last
``tail`` of the run) [N m], rise time (``rise_low`` to ``rise_high`` of the change)
[s], overshoot (peak past the settled value / change) [1], the half-cycle logarithmic
decrement ``delta = ln(e_1 / |e_2|)`` of the first two extrema of the deviation from
the settled value [1], the ringing frequency of that half cycle [Hz] and the damping
ratio ``zeta = delta / sqrt(pi^2 + delta^2)`` [1] where a viscously damped ring explains
the decay; where friction arrests the motion, ``friction_arrested = 1`` and ``zeta`` is
NaN (:mod:`studies.standard._steps`). The up/down difference of a case is
``OS_down - OS_up`` (and ``zeta_down - zeta_up`` where both apply).

Bench fixture mode (reported, hand): the input shaft on the torsion bar against the
output shaft and the reflected motor and worm, ``J_o = J_ww + n_w^2 (J_m + J_wg)``,

    f_fix = sqrt(k_tb (1/J_in + 1/J_o)) / (2 pi),   zeta_fix = c_tb / (2 sqrt(k_tb J_red)),
    J_red = J_in J_o / (J_in + J_o)                                            [Hz, 1]

Friction bands drawn beside each response (static, breakaway ``mu_ba``):

* motor -> output: the worm gear carries the load, ``[eta_fwd, 1 / eta_back] x ideal``
  with the constant-mu closed forms at the mesh's ``mu_ba``
  (:func:`plant.components.mesh.efficiency_closed_form`);
* shaft -> shaft: no gear in the load path (the torsion bar carries it); the free worm
  stage hanging on the output shaft holds up to its preload breakaway at the wheel,
  ``T_pre = n_w T_s`` with ``T_s`` the lumped breakaway at the motor shaft (mesh and
  bearings, :func:`studies.standard.column_friction.lumped_breakaway`), so the band is
  ``ideal +- T_pre``;
* after the step down every case ends inside ``+- T_pre``.

The step machinery is :mod:`studies.standard._steps`, shared with :mod:`studies.standard.rack_steps`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.params import choice, int_param, param
from plant import rigs
from plant.components.mesh import efficiency_closed_form, worm_geometry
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
class BenchFixture:
    """The bench's input-shaft fixture (scenario table ``[bench]``)."""

    J_in: float = param("kg*m^2", "inertia of the bench input shaft (shaft, transducer, drive)", gt=0,
                        typical=(1e-5, 5e-3))


@dataclass(frozen=True)
class ColumnStepsScenario:
    bench: BenchFixture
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
    J_in: float  # bench input-shaft inertia [kg m^2]


def fixture_mode(plant: Any, J_in: float) -> tuple[float, float]:
    """Hand frequency [Hz] and damping ratio [1] of the bench input shaft on the torsion bar (module doc)."""
    w, tb = plant.worm, plant.torsion_bar
    J_o = w.J_ww + w.n_w**2 * (plant.motor.J_m + w.J_wg)
    J_red = J_in * J_o / (J_in + J_o)
    return float(np.sqrt(tb.k_tb / J_red) / (2 * np.pi)), float(tb.c_tb / (2 * np.sqrt(tb.k_tb * J_red)))


def preload_hold(plant: Any) -> float:
    """``T_pre = n_w T_s`` [N m]: the breakaway the free worm stage holds at the wheel (module docstring)."""
    from studies.standard.column_friction import lumped_breakaway

    return float(plant.worm.n_w * lumped_breakaway(plant))


def bands(plant: Any, case: ColumnStepCase) -> tuple[Band, Band]:
    """Friction bands of the step up and the step down [N m] (module docstring)."""
    ideal = ideal_ratio(plant, case) * case.step
    T_pre = preload_hold(plant)
    down = Band(-T_pre, T_pre, f"preload hold +-{T_pre:.2g} N m")
    if case.drive == "motor":
        w = plant.worm
        eta_f, eta_b = (float(e) for e in efficiency_closed_form(worm_geometry(w.gamma), w.mesh.beta,
                                                                   w.mesh.friction.mu_ba))
        lo, hi = sorted((eta_f * ideal, ideal / eta_b))
        return Band(lo, hi, f"worm band eta_fwd..1/eta_back at mu_ba ({eta_f:.2f}, {eta_b:.2f})"), down
    return Band(ideal - T_pre, ideal + T_pre, f"ideal +- preload hold {T_pre:.2g} N m"), down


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
    return simulate_up_down(rigs.column_step_rig(c.J_in), c.plant, t, fixed, step, c.tol)


def simulate(plant: Any, sc: ColumnStepsScenario, jobs: int = 1, show: bool = True) -> dict[str, UpDown]:
    """All three cases, by case name."""
    cases = [ColumnRun(plant, getattr(sc, n), sc.integration, sc.bench.J_in) for n in CASE_NAMES]
    return dict(zip(CASE_NAMES, run_cases(run_case, cases, jobs, "column-steps", show), strict=True))


def evaluate(plant: Any, sc: ColumnStepsScenario, runs: dict[str, UpDown]) -> dict[str, Metric]:
    """The metrics of every case and direction (:func:`case_metrics`)."""
    f_fix, z_fix = fixture_mode(plant, sc.bench.J_in)
    metrics: dict[str, Metric] = {
        "fixture_mode_f": Metric(f_fix, "Hz", "bench input shaft on the torsion bar, sqrt(k_tb/J_red)/2pi"),
        "fixture_mode_zeta": Metric(z_fix, "1", "its damping ratio c_tb / (2 sqrt(k_tb J_red))"),
        "preload_hold": Metric(preload_hold(plant), "N*m", "breakaway of the free worm stage at the wheel"),
    }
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
    f_fix, z_fix = fixture_mode(plant, sc.bench.J_in)
    fig, axes = plt.subplots(len(CASE_NAMES), 1, figsize=(8.5, 3.4 * len(CASE_NAMES)))
    tables = {}
    for ax, n in zip(axes, CASE_NAMES, strict=True):
        c = getattr(sc, n)
        out = load_output(c)
        step = f"{c.step:g} N m" + (" motor torque k_t i_tgt" if c.drive == "motor" else "")
        title = (f"{PORT_NAMES[c.drive]} -> {PORT_NAMES[c.load]} spring ({c.k_load:g} N m/rad), step {step}\n"
                 + updown_text(metrics, n))
        up, down = bands(plant, c)
        plot_updown(ax, runs[n], out, ideal_ratio(plant, c) * c.step, 1.0,
                    f"{PORT_NAMES[c.load]} spring torque [N m]", title, up, down)
        tables[n] = updown_table(n, runs[n], out, "N*m")
    fig.suptitle(
        "Paper Fig. 8: power column torque steps (up, then down) into a spring load\n"
        f"bench input shaft J_in = {sc.bench.J_in:g} kg m^2, torque-driven (fixture mode {f_fix:.0f} Hz, "
        f"zeta {z_fix:.2f})\nOS overshoot, ring: frequency of the first half cycle, zeta from the "
        "half-cycle log decrement (friction-arrested: does not apply)",
        fontsize=10,
    )
    fig.tight_layout()
    notes = [
        f"input shaft: a bench fixture of J_in = {sc.bench.J_in:g} kg m^2 on the torsion bar, driven by a "
        f"torque source (no steering wheel); its mode on the torsion bar: {f_fix:.0f} Hz, zeta {z_fix:.2f}",
        ZETA_NOTE,
        "motor case: overshoot_down >> overshoot_up because the step up is driven forward through the worm "
        "(eta_fwd) while the released spring back-drives it on the step down (eta_back); see "
        "overshoot_difference",
    ]
    return StudyResult(figures={"column_steps": fig}, tables=tables, metrics=metrics, notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("fixture_mode_f", "*_up_settled_ratio", "*_up_overshoot", "*_up_f_ring", "*_up_zeta",
            "*_down_zeta", "*_friction_arrested", "motor_overshoot_difference")


def metric_names(sc: ColumnStepsScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["fixture_mode_f", "fixture_mode_zeta", "preload_hold",
            *(m for n in CASE_NAMES for m in case_metric_names(n))]

STUDY = Study(
    name="column-steps",
    title="Power column torque steps from its three ports into a spring load (paper Fig. 8)",
    scenario_cls=ColumnStepsScenario,
    scenario_file="column-steps.toml",
    run=run,
    metric_names=metric_names,
)
