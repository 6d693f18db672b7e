"""``step-linear``: step of input torque into the linearised closed loop on the column bench.

The input shaft is the bench's fixture, not the steering wheel: a torque source drives
a body of inertia ``bench.J_in`` [kg m^2] on the torsion bar (the plant's steering-wheel
body with ``J_sw`` set to ``J_in``; the wheel, ``J_sw = 0.04 kg m^2`` on ``k_tb``, rings at
about 9.5 Hz at 1 % damping for seconds and hides the column). Plant ZOH-discretised at
the ECU rate with the discrete standard map, linearised in the scenario's friction regime
with the rack on the spring ``rack_load`` (:func:`studies.linear._rack_load.loaded_point`:
in sliding, steering steadily through the centre, where the spring force vanishes).

Outputs for a unit step of the input torque ``T_drv`` [per N m], computed with
:func:`control.step_response`: torsion-bar torque ``T_tb`` [N m/N m], input-shaft angle
``theta_sw`` [rad/N m] and rack travel ``x_r`` [m/N m]; metrics: final value, 10-90 %
rise time [s], overshoot [%], and the static gain ``H(z -> 1)`` (evaluated at
``f_static`` [Hz], far below every mode, so the conserved bristle modes at ``z = 1``
cancel) that the final value tends to.

Hand values: at any steady state the input shaft does not accelerate,
``J_in theta'' = T_drv - T_tb = 0``, so the static ``T_tb / T_drv`` is 1; the fixture's
mode on the torsion bar is ``sqrt(k_tb / J_in) / (2 pi)`` (reported), far above the
column's. A closed loop with an eigenvalue outside the unit circle has no step
response to speak of: it is reported unstable (``stable = 0``, the response metrics
NaN) and the figure says so instead of drawing a diverging curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.linearize import select
from ceps_ctrl.params import param
from ceps_ctrl.units import format_si
from studies.linear._rack_load import loaded_point
from studies.linear.common import OperatingPointSpec, assist_loop, attach_figure, regime_text, response
from studies.standard.column_steps import BenchFixture
from studies.study import Metric, Study, StudyContext, StudyResult

# output -> (physical name, SI unit per N m, plot scale, plot unit per N m)
OUTPUTS = {
    "T_tb": ("torsion-bar torque", "N*m/(N*m)", 1.0, "N m/N m"),
    "theta_sw": ("input-shaft angle", "rad/(N*m)", 180.0 / np.pi, "deg/N m"),
    "x_r": ("rack travel", "m/(N*m)", 1e3, "mm/N m"),
}


@dataclass(frozen=True)
class StepScenario:
    duration: float = param("s", "response length", gt=0)
    f_static: float = param("Hz", "frequency standing in for 0 in the static gain", gt=0)
    rack_load: float = param("N/m", "rack spring load (in sliding: passing through the centre)", ge=0)
    bench: BenchFixture
    op: OperatingPointSpec


def on_bench(p, sc: StepScenario):
    """The plant on the bench: the fixture's inertia ``J_in`` in place of the steering wheel's ``J_sw``."""
    return param_sets.replace(p, **{"steering_wheel.J_sw": sc.bench.J_in})


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: StepScenario = ctx.scenario
    pt = loaded_point(on_bench(ctx.plant, sc), sc.op, sc.rack_load, ctx.law)
    pp, op = pt.plant, pt.op
    al = assist_loop(pp, ctx.law, op, sc.op.driver_port, n_settle=sc.op.n_settle)
    closed, stable = al.closed, bool(al.loop.stable)
    t = np.arange(0.0, sc.duration, closed.dt)
    tb = pp.torsion_bar
    f_fix = float(np.sqrt(tb.k_tb / sc.bench.J_in) / (2 * np.pi))
    res = StudyResult()
    res.metrics["stable"] = Metric(float(stable), "1", "1 = closed loop stable (all |z| < 1)")
    res.metrics["rho"] = Metric(float(al.loop.rho), "1", "largest closed-loop eigenvalue magnitude |z|")
    res.metrics["fixture_mode_f"] = Metric(f_fix, "Hz", "fixture on the torsion bar, sqrt(k_tb/J_in)/2pi")
    res.metrics["spring_force_at_point"] = Metric(
        pt.spring_force, "N", "rack-spring force k x_r at the point (rest: static load; sliding: residual)"
    )
    fig, ax = plt.subplots(len(OUTPUTS), 1, figsize=(7.5, 7.5), sharex=True)
    cols, units = {"t": t}, {"t": "s"}
    for k, (out, (name, unit, scale, plot_unit)) in enumerate(OUTPUTS.items()):
        ax[k].set_ylabel(f"{name}\n[{plot_unit}]")
        ax[k].grid(True, alpha=0.3)
        H0 = response(closed, out, "T_drv", np.array([sc.f_static]))[0]
        if not stable:
            y = np.full_like(t, np.nan)
            ax[k].text(0.5, 0.5, f"closed loop UNSTABLE (|z|max = {al.loop.rho:.4f}): no step response",
                       transform=ax[k].transAxes, ha="center", va="center", color="C3")
            info = {"RiseTime": np.nan, "Overshoot": np.nan}
        else:
            r = ct.step_response(select(closed, out, "T_drv"), T=t)
            y = np.asarray(r.outputs).ravel()
            ax[k].plot(t, y * scale, label="linearised closed loop")
            ax[k].axhline(float(H0.real) * scale, color="k", ls="--", lw=0.8, label="static gain H(z -> 1)")
            ax[k].legend(fontsize=7, loc="lower right")
            info = ct.step_info(y, t)
        cols[out], units[out] = y, unit
        res.metrics[f"{out}_final"] = Metric(float(y[-1]), unit, f"{name}: value at the end")
        res.metrics[f"{out}_static"] = Metric(float(H0.real), unit, f"{name}: static gain H(z -> 1)")
        res.metrics[f"{out}_rise_time"] = Metric(float(info["RiseTime"]), "s", f"{name}: 10-90 % rise")
        res.metrics[f"{out}_overshoot"] = Metric(float(info["Overshoot"]), "%", f"{name}: overshoot")
    ax[-1].set_xlabel("time after the input-torque step [s]")
    regime = regime_text(sc.op)
    ax[0].set_title(
        "Unit step of input torque, linearised closed loop "
        f"(cf. paper Fig. 8, input port; law '{ctx.law.name}')\n"
        f"bench input shaft J_in = {sc.bench.J_in:g} kg m^2, torque-driven (fixture mode {f_fix:.0f} Hz); "
        f"rack spring {format_si(sc.rack_load, 'N/m')} (the paper Fig. 12 load)\n{regime}, driver torque "
        f"{sc.op.T_drv:g} N m, ZOH at the ECU rate",
        fontsize=9,
    )
    attach_figure(res, "step", fig, cols, units, op)
    res.notes.append(
        f"input shaft: bench fixture J_in = {sc.bench.J_in:g} kg m^2 in place of the steering wheel "
        f"(torque-driven); its mode on the torsion bar is {f_fix:.0f} Hz"
    )
    if not stable:
        res.notes.append(f"closed loop UNSTABLE at the operating point (largest |z| = {al.loop.rho:.6f})")
    return res


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("stable", "fixture_mode_f", "T_tb_static", "theta_sw_static", "x_r_static", "x_r_rise_time",
            "x_r_overshoot")

def metric_names(sc: StepScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["stable", "rho", "fixture_mode_f", "spring_force_at_point",
            *(f"{o}_{k}" for o in OUTPUTS for k in ("final", "static", "rise_time", "overshoot"))]


STUDY = Study(
    "step-linear",
    "Step of input torque on the column bench, linearised closed loop (cf. paper Fig. 8, input port)",
    StepScenario,
    "step-linear.toml",
    run,
    metric_names=metric_names,
)
