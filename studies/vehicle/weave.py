"""On-centre weave test (ISO 13674-1; Norman, SAE 840069, 1984) on the plant with the vehicle.

Full plant with the single-track vehicle on the rack (``rack_port="vehicle"``), the wheel on
the angle rig (driver port "angle"), the assist law of the context in the loop, at speed
``v_veh``: ``theta_sw = A sin(2 pi f t)``. The amplitude ``A`` is found (proportional
correction from the steady single-track gain, :func:`studies.vehicle.common.find_amplitude`)
so that the peak lateral acceleration ``(max a_y - min a_y) / 2`` over the analysed periods is
``lateral_acceleration``. After ``settle`` seconds, ``periods`` whole periods are analysed
(:mod:`studies.loops`: crossings by linear interpolation, slopes by least squares
over ``|a_y - level| < slope_window``; g = g_n = 9.80665 m/s^2), after Norman (1984), with
``T_sw`` the hands' torque on the wheel ``T_tb + J_sw omega_sw'``
(:func:`studies.vehicle.common.hand_torque`; the rig's sampled reaction torque carries a
sampling artefact):

    torque at 0 g            |width of T_sw at a_y = 0| / 2                    [N m]
    torque gradient at 0 g   mean slope dT_sw/da_y of both branches at a_y = 0   [N m/g]
    torque gradient at 0.1 g mean slope of both branches at a_y = +-gradient_level  [N m/g]
    lat. acc. deadband       |width of a_y at T_sw = 0|                          [g]
    torque deadband          |width of T_sw at theta_sw = 0|                     [N m]
    torque hysteresis        |width of theta_sw at T_sw = 0|                     [deg]
    steering sensitivity     mean slope da_y/dtheta_sw at a_y = +-gradient_level  [g/100 deg]
    angle deadband           |width of theta_sw at a_y = 0|                      [deg]
    yaw-rate lag             phase lag of omega_z behind theta_sw at f / (2 pi f)  [s]

Each friction scale of ``friction_scales`` (:func:`plant.friction.scale_friction`, ``mu_c``
and ``mu_ba`` of every contact) is one run; metrics of scale 1 carry the plain names, the
others ``<name>_friction_x<k>``. A scale at which the parameter set is not valid (the worm
would lock: a set whose worm friction is already raised, scaled x2) is not run: the metric
``ran_friction_x<k>`` is 0, and the figures and notes say why; the other scales run.

Reference: the same law on the frictionless plant (:func:`plant.friction.frictionless`, every
friction force x ``frictionless_scale``), metrics ``<name>_frictionless``, drawn dashed black;
the notes give each run's torque at 0 g, torque deadband and hysteresis beside the
reference's (the part friction adds). The steady-state single-track line (no assist, no
friction) is drawn dotted. Published passenger-car bands are not used: none could be checked
against its source here.

Ripples after each reversal of the loops: the column (its inertia mostly the motor's reflected
``n_w^2 J_m``) rings against the rack and the tyres, at about 11 Hz at the default set, set off
as the steering turns and the friction breaks away (the frictionless reference shows it too,
smaller). It follows ``J_m`` (x2 lowers it by about 1/sqrt(2)); ``k_tb`` and ``J_sw`` do not move
it: it is not the steering-wheel mode, the rig holds the wheel. The frequency is measured per
run (:func:`reversal_ring`, metric ``reversal_ring_f``) and named in the torque figures.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.errors import ParameterError
from ceps_ctrl.params import array_param, int_param, param
from controllers.base import AssistLaw
from plant.friction import frictionless, scale_friction
from studies.loops import slope_at, width_at
from studies.scenario import Integration
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table
from studies.vehicle import common as vehicle_common


@dataclass(frozen=True)
class WeaveScenario:
    v_veh: float = param("m/s", "vehicle speed", gt=0)
    frequency: float = param("Hz", "weave (steering) frequency", gt=0)
    lateral_acceleration: float = param("m/s^2", "peak lateral acceleration to reach", gt=0)
    gradient_level: float = param(
        "m/s^2", "lateral acceleration of the second gradient and sensitivity", gt=0
    )
    slope_window: float = param("m/s^2", "half-width of the slope fits in lateral acceleration", gt=0)
    settle: float = param("s", "time simulated before the analysed periods", ge=0)
    periods: int = int_param("whole periods analysed", ge=1)
    amplitude_tolerance: float = param("1", "relative tolerance on the peak lateral acceleration", gt=0, lt=1)
    amplitude_iterations: int = int_param("runs of the amplitude search at most", ge=1)
    friction_scales: tuple = array_param("1", "friction scales (mu_c, mu_ba of every contact)", gt=0, ndim=1)
    frictionless_scale: float = param("1", "every friction force of the reference times this", gt=0, lt=1)
    integration: Integration

    def validate(self) -> list[str]:
        out = []
        if not self.slope_window < self.gradient_level:
            out.append(
                "slope_window: must be smaller than gradient_level (the 0 g and 0.1 g fits would overlap)"
            )
        if not self.gradient_level + self.slope_window < self.lateral_acceleration:
            out.append(
                "gradient_level: gradient_level + slope_window must stay below lateral_acceleration "
                "(the fit would reach the loop's ends)"
            )
        return out


# metric name -> (SI unit, display unit, meaning)
METRICS = {
    "torque_at_0g": ("N*m", "N*m", "steering-wheel torque at 0 g (half the loop width)"),
    "torque_gradient_0g": ("N*s^2", "N*m/g_n", "torque gradient at 0 g"),
    "torque_gradient_01g": ("N*s^2", "N*m/g_n", "torque gradient at the gradient level (0.1 g)"),
    "lateral_acceleration_deadband": ("m/s^2", "g_n", "lateral-acceleration width at zero torque"),
    "torque_deadband": ("N*m", "N*m", "torque width at zero steering-wheel angle"),
    "torque_hysteresis": ("rad", "deg", "steering-wheel angle width at zero torque"),
    "steering_sensitivity": ("m/(s^2*rad)", "g_n/(100*deg)", "steering sensitivity at the gradient level"),
    "angle_deadband": ("rad", "deg", "steering-wheel angle width at 0 g"),
    "yaw_rate_lag": ("s", "s", "time lag of the yaw rate behind the steering-wheel angle"),
    "peak_lateral_acceleration": ("m/s^2", "g_n", "peak lateral acceleration reached"),
    "steering_amplitude": ("rad", "deg", "steering-wheel angle amplitude found"),
    "peak_torque": ("N*m", "N*m", "peak steering-wheel torque"),
}


def weave_metrics(w: dict[str, np.ndarray], f: float, sc: WeaveScenario) -> dict[str, float]:
    """The module-docstring metrics [SI] of the analysed window ``w`` (t, theta, T, a_y, omega_z)."""
    t, th, T, a, r = w["t"], w["theta"], w["T"], w["a_y"], w["omega_z"]
    L, win = sc.gradient_level, sc.slope_window
    return {
        "torque_at_0g": 0.5 * abs(width_at(t, a, 0.0, T)),
        "torque_gradient_0g": slope_at(t, a, 0.0, win, a, T),
        "torque_gradient_01g": 0.5 * (slope_at(t, a, L, win, a, T) + slope_at(t, a, -L, win, a, T)),
        "lateral_acceleration_deadband": abs(width_at(t, T, 0.0, a)),
        "torque_deadband": abs(width_at(t, th, 0.0, T)),
        "torque_hysteresis": abs(width_at(t, T, 0.0, th)),
        "steering_sensitivity": 0.5 * (slope_at(t, a, L, win, th, a) + slope_at(t, a, -L, win, th, a)),
        "angle_deadband": abs(width_at(t, a, 0.0, th)),
        "yaw_rate_lag": vehicle_common.lag(t, th, r, f),
        "peak_lateral_acceleration": 0.5 * float(np.ptp(a)),
        "steering_amplitude": 0.5 * float(np.ptp(th)),
        "peak_torque": 0.5 * float(np.ptp(T)),
    }


@dataclass(frozen=True)
class WeaveCase:
    plant: Any
    sc: WeaveScenario
    law: AssistLaw
    friction: float
    label: str = ""  # the run's name in figures ("" : friction x<friction>)


def run_case(case: WeaveCase) -> dict[str, Any]:
    """One weave (amplitude search included) at one friction scale: metrics, analysed window, search."""
    sc, f = case.sc, case.sc.frequency
    p = scale_friction(case.plant, case.friction)
    w_rad = 2.0 * math.pi * f
    t_from = sc.settle

    def run(A: float):
        steer = vehicle_common.AngleInput(
            lambda t: A * np.sin(w_rad * t), lambda t: A * w_rad * np.cos(w_rad * t)
        )
        ts = vehicle_common.run_angle(
            p,
            case.law,
            sc.v_veh,
            sc.settle + sc.periods / f,
            steer,
            sc.integration.options(),
            f"weave friction x{case.friction:g}, amplitude {math.degrees(A):.3g} deg",
        )
        a = ts["a_y"][ts.t >= t_from]
        return ts, 0.5 * float(np.ptp(a))

    first = sc.lateral_acceleration / vehicle_common.steady_gain(p, sc.v_veh)
    search = vehicle_common.find_amplitude(
        sc.lateral_acceleration, first, run, sc.amplitude_tolerance, sc.amplitude_iterations
    )
    w = vehicle_common.window(
        search.run,
        t_from,
        {
            "theta": "theta_sw",
            "a_y": "a_y",
            "omega_z": "omega_z",
            "delta_w": "delta_w",
            "T_tb": "T_tb",
            "T_m": "T_m",
            "F_load": "F_load",
        },
    )
    w["T"] = vehicle_common.hand_torque(search.run, p)[search.run.t >= t_from - 1e-12]
    return {
        "metrics": weave_metrics(w, f, sc),
        "window": w,
        "history": search.history,
        "converged": search.converged,
        "friction": case.friction,
        "label": case.label or f"friction x{case.friction:g}",
        "ring": reversal_ring(w),
        "meta": {k: search.run.meta[k] for k in ("envelope", "counters")},
    }


CAPTION_WIDTH = 120  # characters per line of a figure's caption
RING_WINDOW = (0.15, 0.65)  # [s] after a steering reversal where the column's ring is read
RING_SMOOTH = 0.15  # [s] span of the quadratic smoothing removed before the ring is read
RING_PROMINENCE = 0.02  # extrema of the ring count from this share of its window's range


def reversal_ring(w: dict[str, np.ndarray]) -> float:
    """Frequency [Hz] of the ripple of the motor torque after the largest steering angle (module
    docstring): half periods between the extrema of ``T_m`` less its smooth part, read over
    ``RING_WINDOW`` after the reversal; NaN where fewer than four extrema are found."""
    from scipy.signal import find_peaks, savgol_filter

    t, y = w["t"], w["T_m"]
    k = int(np.argmax(w["theta"]))
    sel = (t > t[k] + RING_WINDOW[0]) & (t < t[k] + RING_WINDOW[1])
    n = int(sel.sum())
    span = int(RING_SMOOTH / max(float(np.median(np.diff(t))), 1e-12)) | 1
    if n < 2 * span:
        return float("nan")
    yy = y[sel] - savgol_filter(y[sel], span, 2)
    prom = RING_PROMINENCE * max(float(np.ptp(yy)), 1e-300)
    ex = np.sort(np.concatenate([t[sel][find_peaks(yy, prominence=prom)[0]],
                                 t[sel][find_peaks(-yy, prominence=prom)[0]]]))  # fmt: skip
    if len(ex) < 4:
        return float("nan")
    return float(0.5 / np.median(np.diff(ex)[:4]))


def feasible(plant: Any, k: float) -> str | None:
    """Why the set cannot run at friction x``k`` (the scaled set is not valid), else None."""
    try:
        scale_friction(plant, k)
    except ParameterError as exc:
        return "; ".join(exc.problems)
    return None


def _plot(res: list[dict[str, Any]], ref: dict[str, Any], skipped: dict[float, str],
          ctx: StudyContext) -> dict[str, Any]:  # fmt: skip
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    sc, p = ctx.scenario, ctx.plant
    speed_kmh = vehicle_common.in_unit(sc.v_veh, "m/s", "km/h")
    cond = (
        f"{speed_kmh:.0f} km/h, {sc.frequency:g} Hz, "
        f"{vehicle_common.in_unit(sc.lateral_acceleration, 'm/s^2', 'g_n'):.2g} g, law {ctx.law.name}"
    )
    rings = [r["ring"] for r in res if np.isfinite(r["ring"])]
    ring = (
        (
            f"Ripples after each reversal: the column (its inertia mostly the motor's n_w^2 J_m) rings "
            f"against rack and tyres at about {np.median(rings):.0f} Hz, set off as the friction breaks away "
            "and the steering turns; not the steering-wheel mode (the rig holds the wheel)."
        )
        if rings
        else ""
    )
    figs = {}
    specs = (
        ("torque_vs_lateral_acceleration", "a_y", "T", "lateral acceleration [g]",
         "steering-wheel torque [N m]", "steering-wheel torque vs lateral acceleration"),
        ("torque_vs_angle", "theta", "T", "steering-wheel angle [deg]", "steering-wheel torque [N m]",
         "steering-wheel torque vs steering-wheel angle"),
        ("lateral_acceleration_vs_angle", "theta", "a_y", "steering-wheel angle [deg]",
         "lateral acceleration [g]", "lateral acceleration vs steering-wheel angle"),
    )  # fmt: skip
    conv = {"a_y": lambda v: vehicle_common.in_unit(v, "m/s^2", "g_n"), "theta": np.degrees, "T": lambda v: v}
    for name, xs, ys, xl, yl, what in specs:
        fig, ax = plt.subplots(figsize=(7.5, 5.4))
        for r in res:
            w = r["window"]
            ax.plot(conv[xs](w[xs]), conv[ys](w[ys]), lw=1.2, label=r["label"])
        w = ref["window"]
        ax.plot(
            conv[xs](w[xs]),
            conv[ys](w[ys]),
            "k--",
            lw=1.1,
            label=f"frictionless reference (same law; friction x{sc.frictionless_scale:g})",
        )
        # steady state, frictionless, unassisted, rigid column (studies.vehicle.common)
        a_max = max(float(np.max(np.abs(r["window"]["a_y"]))) for r in [*res, ref])
        a_ref = np.linspace(-a_max, a_max, 101)
        th_ref = a_ref / vehicle_common.steady_gain(p, sc.v_veh)
        steady = {"a_y": a_ref, "theta": th_ref, "T": vehicle_common.manual_torque(p, sc.v_veh, a_ref)}
        label = ("steady state, rigid column, no friction" if ys == "a_y"
                 else "steady state, no assist, no friction")  # fmt: skip
        ax.plot(conv[xs](steady[xs]), conv[ys](steady[ys]), color="0.45", ls=":", lw=1, label=label)
        handles, labels = ax.get_legend_handles_labels()
        for k, why in skipped.items():
            handles.append(Line2D([], [], color="C3", marker="x", ls="none"))
            labels.append(f"friction x{k:g}: NOT RUN, the set is not valid there:\n"
                          + textwrap.fill(why.split("; ")[0], CAPTION_WIDTH // 2))  # fmt: skip
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(f"ISO 13674-1 weave test: {what}\n({cond})", fontsize=10)
        if ring and ys == "T":
            fig.text(0.01, 0.005, textwrap.fill(ring, CAPTION_WIDTH), fontsize=7.5, va="bottom")
        ax.grid(True, alpha=0.3)
        ax.axhline(0, color="0.5", lw=0.6)
        ax.axvline(0, color="0.5", lw=0.6)
        ax.legend(handles, labels, fontsize=7, loc="upper left")
        if ys == "T":  # keep the loops readable: the no-assist line may run far above them
            lim = 1.15 * max(float(np.max(np.abs(r["window"]["T"]))) for r in [*res, ref])
            ax.set_ylim(-lim, lim)
        fig.tight_layout(rect=(0, 0.06 if ring and ys == "T" else 0, 1, 1))
        figs[name] = fig
    return figs


COMPARED = ("torque_at_0g", "torque_deadband", "torque_hysteresis")  # friction's part named in the notes
TABLE_COLUMNS = (("t", "s", "t"), ("theta_sw", "rad", "theta"), ("T_sw", "N*m", "T"), ("a_y", "m/s^2", "a_y"),
                 ("omega_z", "rad/s", "omega_z"), ("delta_w", "rad", "delta_w"), ("T_tb", "N*m", "T_tb"),
                 ("T_m", "N*m", "T_m"), ("F_load", "N", "F_load"))  # fmt: skip


def _shown(name: str, value: float) -> str:
    si, shown, _ = METRICS[name]
    return f"{vehicle_common.in_unit(value, si, shown):.3g} {shown}"


def run(ctx: StudyContext) -> StudyResult:
    sc = ctx.scenario
    scales = [float(k) for k in sc.friction_scales]
    skipped = {k: why for k in scales if (why := feasible(ctx.plant, k)) is not None}
    cases = [WeaveCase(ctx.plant, sc, ctx.law, k) for k in scales if k not in skipped]
    ref_case = WeaveCase(frictionless(ctx.plant, sc.frictionless_scale), sc, ctx.law, 1.0, "frictionless")
    *res, ref = run_cases(run_case, [*cases, ref_case], ctx.jobs, "weave", ctx.progress)
    metrics: dict[str, Metric] = {}
    notes: list[str] = []
    cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for k in scales:
        tag = vehicle_common.friction_tag(k)
        why = skipped.get(k)
        ran = f"1 = the weave at friction x{k:g} ran" + (f"; not run: {why}" if why else "")
        metrics[f"ran{tag or '_friction_x1'}"] = Metric(0.0 if why else 1.0, "1", ran)
        if why:
            notes.append(f"friction x{k:g}: not run: the set is not valid at this friction ({why})")
            for name, (_, shown, doc) in METRICS.items():  # NaN, said why: a sweep still finds the name
                metrics[name + tag] = Metric(float("nan"), shown, f"{doc}, friction x{k:g}: not run ({why})")
            metrics["reversal_ring_f" + tag] = Metric(float("nan"), "Hz", f"friction x{k:g}: not run ({why})")
    for r in [*res, ref]:
        k = r["friction"]
        tag = "_frictionless" if r is ref else vehicle_common.friction_tag(k)
        what = "frictionless reference" if r is ref else f"friction x{k:g}"
        for name, value in r["metrics"].items():
            si, shown, doc = METRICS[name]
            metrics[name + tag] = Metric(vehicle_common.in_unit(value, si, shown), shown, f"{doc}, {what}")
        metrics["reversal_ring_f" + tag] = Metric(r["ring"], "Hz", f"column ring after a reversal, {what}")
        if not r["converged"]:
            notes.append(vehicle_common.search_note(k, r["history"]))
        if r is not ref:
            parts = [f"{n} {_shown(n, r['metrics'][n])} (frictionless {_shown(n, ref['metrics'][n])})"
                     for n in COMPARED]  # fmt: skip
            notes.append(f"friction x{k:g}: " + ", ".join(parts))
        w = r["window"]
        if cols and len(w["t"]) != len(next(iter(cols.values()))):
            continue  # equal grids for every run (same duration); a mismatch is left out of the CSV
        sfx = "_frictionless" if r is ref else f"_x{k:g}".replace(".", "_")
        for key, unit, src in TABLE_COLUMNS:
            cols[f"{key}{sfx}"], units[f"{key}{sfx}"] = w[src], unit
    notes.append("reference: the same law on the frictionless plant (every friction force x "
                 f"{sc.frictionless_scale:g}); no published passenger-car bands are used (none was checked "
                 "against its source)")  # fmt: skip
    return StudyResult(figures=_plot(res, ref, skipped, ctx), tables={"weave": Table(cols, units)},
                       metrics=metrics, notes=notes)  # fmt: skip


def metric_names(sc: WeaveScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc`` (NaN at a scale that could not run)."""
    out = []
    for tag in [vehicle_common.friction_tag(float(k)) for k in sc.friction_scales]:
        out.append(f"ran{tag or '_friction_x1'}")
        out += [f"{n}{tag}" for n in (*METRICS, "reversal_ring_f")]
    return out + [f"{n}_frictionless" for n in (*METRICS, "reversal_ring_f")]


STUDY = Study(
    name="weave",
    title="On-centre weave (ISO 13674-1): steering torque vs lateral acceleration and angle",
    scenario_cls=WeaveScenario,
    scenario_file="weave.toml",
    run=run,
    metric_names=metric_names,
)
