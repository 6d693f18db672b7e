"""Lissajous curves: steering-wheel torque vs angle under sine torque (paper Fig. 12).

Full plant (:func:`plant.ceps.ceps_model`, torque port, with its steering wheel) with the
standard map, ``T_sw = A sin(2 pi f t)``, rack on a spring ``k_ld``. The paper's
frequencies (0.5, 1, 1.5, 2 Hz) are drawn in one panel, the higher ones (3, 5 Hz) in a
second. Beside each loop of the law in the loop: the frictionless reference (every
friction force x ``frictionless_scale``, :func:`plant.friction.frictionless`, same law)
and the unassisted column (:func:`controllers.standard_map.no_assist`).

Over the last full period ``[t_e - 1/f, t_e]``, after ``settle`` seconds and ``periods``
periods (``theta`` measured from its period mean ``theta_bar``), :func:`loop_metrics` gives the
loop metrics of :data:`studies.loops.METRICS` (each defined there once, with its sign)::

    torque_width_at_zero_angle     T_sw(theta = theta_bar, rising) - T_sw(theta = theta_bar, falling)  [N m]
    angle_width_at_zero_torque     theta(T_sw = 0, falling) - theta(T_sw = 0, rising)               [rad]
        (both positive for the loop friction draws, negative when the loop crosses itself)
    torque_range_in_centre_window  max T_sw - min T_sw over the samples with |theta - theta_bar| <= delta
                                                                                                  [N m]
        (the torque the driver can apply, either way, before the wheel leaves the centre
        window ``delta = deadband_angle``)
    loop_stiffness                 (max T_sw - min T_sw) / (max theta - min theta)                [N m/rad]
    mean_torque_width              oint T_sw dtheta / (max theta - min theta)  (signed)           [N m]
    loop_area                      |oint T_sw dtheta|  (energy dissipated per cycle)              [J]
    peak_angle                     (max theta - min theta) / 2                                    [rad]
    loop_closure                   max |theta(t) - theta(t - 1/f)| / peak angle over the last period  [1]

``loop_closure`` tests the periodic steady state.

Why a loop can cross itself near the centre (``angle_width_at_zero_torque < 0``; the 0.5 Hz loop
at a stiff rack spring, 5 MN/m): when the torque falls into the map's deadband
(``|T_tb| < 0.8 N m``) the assist that held the column against the compressed rack
spring vanishes and the spring throws the column back towards the centre; the steering
wheel is dragged along through the torsion bar, its inertia reaction ``J_sw theta_sw''``
twists the torsion bar, the torque sensor reads that as driver torque beyond the
deadband and the map assists the swing. Damped only by the motor-speed damping and by
friction, the wheel overshoots the centre at about zero torque and comes back against
the rising applied torque. (Checks in ``tests/test_studies_lissajous.py``: more
motor-speed damping or a map without deadband remove the crossing, a light wheel all but
removes it, no motor-speed damping enlarges it, and the frictionless plant still shows it.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from ceps_ctrl.params import array_param, int_param, param
from ceps_ctrl.results import TimeSeries
from ceps_ctrl.units import format_si
from controllers import standard_map
from controllers.base import AssistLaw
from plant.friction import frictionless
from studies import loops
from studies.runner import simulate
from studies.scenario import Integration
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table

# variant -> (legend text, line style)
VARIANTS = {
    "law": ("assist law in the loop", "-"),
    "frictionless": ("frictionless reference (same law)", "--"),
    "no_assist": ("unassisted column", ":"),
}
# metric -> (unit in metrics.json, factor from loop_metrics' SI value, meaning)
REPORTED = {
    "torque_width_at_zero_angle": ("N*m", 1.0),
    "angle_width_at_zero_torque": ("deg", 180.0 / np.pi),
    "torque_range_in_centre_window": ("N*m", 1.0),
    "loop_stiffness": ("N*m/deg", np.pi / 180.0),
    "mean_torque_width": ("N*m", 1.0),
    "loop_area": ("J", 1.0),
    "peak_angle": ("deg", 180.0 / np.pi),
    "loop_closure": ("1", 1.0),
}

# the metrics also reported of the frictionless and unassisted variants
FRICTIONLESS_REPORTED = ("torque_width_at_zero_angle", "angle_width_at_zero_torque", "peak_angle")


@dataclass(frozen=True)
class BenchLoad:
    """The bench's rack load: a spring and damper at the rack port, and the speed the sensors report."""

    k_ld: float = param("N/m", "rack spring", ge=0)
    c_ld: float = param("N*s/m", "rack damping", ge=0)
    vehicle_speed: float = param("m/s", "vehicle speed the sensors report", ge=0)


def bench_plant(p: Any, load: BenchLoad) -> Any:
    """Plant ``p`` with the bench's rack spring and damper ``load`` at the rack port."""
    return param_sets.replace(p, **{"rack_port.k_ld": load.k_ld, "rack_port.c_ld": load.c_ld})


# the metrics reported per frequency for each variant (the references: the widths and the angle)
VARIANT_METRICS = {"law": tuple(REPORTED), "frictionless": FRICTIONLESS_REPORTED,
                   "no_assist": FRICTIONLESS_REPORTED}  # fmt: skip


@dataclass(frozen=True)
class LissajousScenario:
    frequencies: tuple = array_param("Hz", "sine frequencies", gt=0)
    paper_frequencies: tuple = array_param("Hz", "frequencies drawn in the first panel (the paper's)", gt=0)
    torque_amplitude: float = param("N*m", "steering-wheel torque amplitude", gt=0)
    settle: float = param("s", "time simulated before the analysed periods", ge=0)
    periods: int = int_param("periods simulated after settling (the last is analysed)", ge=2)
    deadband_angle: float = param("rad", "centre window of the torque range at the centre", gt=0)
    frictionless_scale: float = param("1", "friction-force factor of the frictionless reference", gt=0, lt=1)
    load: BenchLoad
    integration: Integration


@dataclass(frozen=True)
class LissCase:
    plant: Any
    freq: float
    sc: LissajousScenario
    law: AssistLaw | None = None  # None: the shipped standard map


def loop_metrics(
    t: np.ndarray, T: np.ndarray, th: np.ndarray, f: float, deadband_angle: float | None = None
) -> dict[str, float]:
    """The module-docstring metrics of the last full period of ``(T_sw [N m], theta [rad])`` at ``f`` [Hz].

    ``deadband_angle`` [rad] is the centre window of ``torque_range_in_centre_window`` (NaN without one).
    """
    period = 1.0 / f
    sel = t >= t[-1] - period
    prev = (t >= t[-1] - 2 * period) & (t < t[-1] - period)
    Ts_, ths = T[sel], th[sel]
    amp = 0.5 * (ths.max() - ths.min())
    th_bar = float(ths.mean())
    # crossings are searched over the last 1.5 periods (a crossing may sit on the window edge)
    wide = t >= t[-1] - 1.5 * period
    tw, Tw, thw = t[wide], T[wide], th[wide]
    dead = np.nan
    if deadband_angle is not None:
        inside = np.abs(ths - th_bar) <= deadband_angle
        dead = float(Ts_[inside].max() - Ts_[inside].min()) if np.any(inside) else 0.0
    n = min(int(sel.sum()), int(prev.sum()))
    return {
        "torque_width_at_zero_angle": loops.torque_width_at_zero_angle(tw, Tw, thw, th_bar, last=True),
        "angle_width_at_zero_torque": loops.angle_width_at_zero_torque(tw, Tw, thw, last=True),
        "torque_range_in_centre_window": float(dead),
        "loop_stiffness": float((Ts_.max() - Ts_.min()) / (2 * amp)),
        "mean_torque_width": float(np.trapezoid(Ts_, ths) / (2 * amp)),
        "loop_area": float(abs(np.trapezoid(Ts_, ths))),
        "peak_angle": float(amp),
        "loop_closure": float(np.max(np.abs(ths[-n:] - th[prev][-n:])) / amp) if n else np.nan,
    }


@dataclass
class Loop:
    """One Lissajous run: its loop metrics, the last period (``T`` [N m], ``theta`` [rad], ``phase`` [1]
    of the driver sine), the whole time series and the mask ``last`` of its last period's samples."""

    metrics: dict[str, float]
    T: np.ndarray
    theta: np.ndarray
    phase: np.ndarray
    ts: TimeSeries
    last: np.ndarray


def run_loop(
    plant: Any, law: AssistLaw, amplitude: float, f: float, settle: float, periods: int, load: BenchLoad,
    options: SimOptions, label: str, deadband_angle: float | None = None, xc0: np.ndarray | None = None,
) -> Loop:
    """The Lissajous test: ``T_drv = A sin(2 pi f t)`` [N m] for ``settle + periods / f`` [s] with ``law`` on
    ``plant`` on the bench ``load``; the loop metrics of the last period (:func:`loop_metrics`)."""
    w, v = 2 * np.pi * f, load.vehicle_speed
    ts = simulate(
        bench_plant(plant, load), law, settle + periods / f,
        lambda t: {"T_drv": amplitude * np.sin(w * t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        "torque", options, label=label, xc0=xc0,
    )  # fmt: skip
    t, T, th = ts.t, ts["T_sw"], ts["theta_sw"]
    sel = t >= t[-1] - 1.0 / f
    return Loop(loop_metrics(t, T, th, f, deadband_angle), T[sel], th[sel], (t[sel] - t[sel][0]) * f, ts, sel)


def run_case(case: LissCase) -> dict[str, Any]:
    """One loop of the study (:func:`run_loop` with the scenario's test): metrics and the last period."""
    sc = case.sc
    r = run_loop(
        case.plant, case.law or standard_map.law(), sc.torque_amplitude, case.freq, sc.settle, sc.periods,
        sc.load, sc.integration.options(), f"lissajous {case.freq:g} Hz", sc.deadband_angle,
    )  # fmt: skip
    return {"metrics": r.metrics, "T": r.T, "theta": r.theta, "phase": r.phase}


def run_all(
    plant, sc: LissajousScenario, jobs: int = 1, show: bool = True, law: AssistLaw | None = None
) -> list[dict[str, Any]]:
    """One loop per scenario frequency with ``law`` (None: the shipped map), in order."""
    cases = [LissCase(plant, float(f), sc, law) for f in sc.frequencies]
    return run_cases(run_case, cases, jobs, "lissajous", show)


def run_variants(
    plant, sc: LissajousScenario, jobs: int = 1, show: bool = True, law: AssistLaw | None = None
) -> dict[str, list[dict[str, Any]]]:
    """Loops of ``law``, of the frictionless reference with ``law`` and of the unassisted column.

    One batch of cases (so ``jobs`` processes share all of them); by variant, then frequency.
    """
    plants = {"law": plant, "frictionless": frictionless(plant, sc.frictionless_scale), "no_assist": plant}
    laws = {"law": law, "frictionless": law, "no_assist": standard_map.no_assist()}
    cases = [LissCase(plants[v], float(f), sc, laws[v]) for v in VARIANTS for f in sc.frequencies]
    res = run_cases(run_case, cases, jobs, "lissajous", show)
    n = len(sc.frequencies)
    return {v: res[i * n : (i + 1) * n] for i, v in enumerate(VARIANTS)}


def tag_of(f: float) -> str:
    return f"{f:g}Hz".replace(".", "_")


def metric_name(key: str, f: float, variant: str) -> str:
    """The name of metric ``key`` of ``variant`` at ``f`` [Hz] (``peak_angle_1Hz_frictionless``)."""
    return f"{key}_{tag_of(f)}" + ("" if variant == "law" else f"_{variant}")


def metric_names(sc: LissajousScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc``: :data:`VARIANT_METRICS` at each frequency."""
    return [metric_name(k, float(f), v) for f in sc.frequencies for v in VARIANTS for k in VARIANT_METRICS[v]]


PANELS_PER_ROW = 3  # frequency panels per row of the figure
STYLE = {"law": {"color": "C0", "lw": 1.5}, "frictionless": {"color": "k", "ls": "--", "lw": 1.0},
         "no_assist": {"color": "C2", "ls": ":", "lw": 1.2}}  # fmt: skip


def _axes_labels(ax: Any) -> None:
    ax.set_xlabel("steering-wheel angle [deg]")
    ax.set_ylabel("steering-wheel torque [N m]")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.axvline(0, color="0.5", lw=0.5)
    ax.grid(True, alpha=0.3)


def _figure(sc: LissajousScenario, runs: dict[str, list[dict[str, Any]]], paper: list[float]) -> Any:
    """One panel per frequency (the law, its frictionless reference, the unassisted column), and a
    last row with the unassisted loops at their own angle scale (a sliver beside the assisted ones)."""
    import matplotlib.pyplot as plt

    freqs = [float(f) for f in sc.frequencies]
    ncol = min(len(freqs), PANELS_PER_ROW)
    nrow = -(-len(freqs) // ncol)
    groups = [("paper Fig. 12 frequencies", [f for f in freqs if f in paper]),
              ("higher frequencies", [f for f in freqs if f not in paper])]  # fmt: skip
    groups = [g for g in groups if g[1]]
    fig = plt.figure(figsize=(4.8 * max(ncol, len(groups)), 3.9 * (nrow + 1)))
    gs = fig.add_gridspec(nrow + 1, max(ncol, len(groups)) * len(groups))
    width = max(ncol, len(groups))
    for i, f in enumerate(freqs):
        r, c = divmod(i, ncol)
        ax = fig.add_subplot(gs[r, c * len(groups):(c + 1) * len(groups)])
        for v, (text, _) in VARIANTS.items():
            run = runs[v][i]
            ax.plot(np.degrees(run["theta"]), run["T"], label=f"{f:g} Hz, {text}", **STYLE[v])
        _axes_labels(ax)
        where = "paper Fig. 12" if f in paper else "above the paper's"
        ax.set_title(f"{f:g} Hz ({where})", fontsize=9)
        if i == 0:
            ax.legend(fontsize=7, loc="upper left")
    for j, (what, fs) in enumerate(groups):
        ax = fig.add_subplot(gs[nrow, j * width:(j + 1) * width])
        for f in fs:
            run = runs["no_assist"][freqs.index(f)]
            ax.plot(np.degrees(run["theta"]), run["T"], lw=1.2, label=f"{f:g} Hz, unassisted column")
        _axes_labels(ax)
        ax.set_title(f"unassisted column, {what}: its own angle scale", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    return fig


CROSSING_CAUSE = (
    "Cause of a crossing near the centre (the 0.5 Hz loop at a stiff rack spring, e.g. 5 MN/m): when the "
    "torque falls into the map's deadband the assist that held the column against the compressed rack spring "
    "vanishes and the spring throws the column back towards the centre; the steering wheel is dragged along "
    "through the torsion bar, its inertia reaction J_sw theta_sw'' twists the torsion bar, the torque sensor "
    "reads it as driver torque beyond the deadband and the map assists the swing; damped only by the "
    "motor-speed damping and friction, the wheel overshoots the centre at about zero torque and comes back "
    "against the rising applied torque. More motor-speed damping or a map without deadband remove it, a "
    "light wheel all but removes it, no motor-speed damping enlarges it; the frictionless plant shows it too "
    "(friction is not the cause)."
)


def crossing_note(sc: LissajousScenario, runs: dict[str, list[dict[str, Any]]]) -> str:
    """Which loops cross themselves near the centre (angle hysteresis < 0), and why (module docstring)."""
    crossed = [f"{f:g} Hz ({VARIANTS[v][0]})" for v, res in runs.items()
               for f, r in zip(sc.frequencies, res, strict=True)
               if r["metrics"]["angle_width_at_zero_torque"] < 0]
    which = ("loops crossing themselves near the centre (angle hysteresis < 0): " + ", ".join(crossed)
             if crossed else "no loop crosses itself at this rack load")
    return f"{which}. {CROSSING_CAUSE}"


def run(ctx: StudyContext) -> StudyResult:

    sc = ctx.scenario
    runs = run_variants(ctx.plant, sc, ctx.jobs, ctx.progress, ctx.law)
    paper = [float(f) for f in sc.frequencies if any(abs(f - g) < 1e-9 for g in sc.paper_frequencies)]
    fig = _figure(sc, runs, paper)
    fig.suptitle(
        f"Paper Fig. 12: steering-wheel torque vs angle, sine torque {sc.torque_amplitude:g} N m, "
        f"assist law '{ctx.law.name}' in the loop\nrack spring {format_si(sc.load.k_ld, 'N/m')} (the "
        "paper Fig. 12 load), "
        f"v = {sc.load.vehicle_speed * 3.6:g} km/h, last period of each run; frictionless reference: every "
        f"friction force x {sc.frictionless_scale:g}",
        fontsize=10,
    )
    fig.tight_layout()
    metrics: dict[str, Metric] = {}
    n = min(len(r["T"]) for rs in runs.values() for r in rs)
    cols: dict[str, np.ndarray] = {"period_fraction": np.linspace(0, 1, n)}
    units = {"period_fraction": "1"}
    for i, f in enumerate(sc.frequencies):
        tag = tag_of(f)
        for v in VARIANTS:
            r = runs[v][i]
            suffix = "" if v == "law" else f"_{v}"
            grid = np.linspace(0, r["phase"][-1], n)
            cols[f"T_sw_{tag}{suffix}"] = np.interp(grid, r["phase"], r["T"])
            cols[f"theta_sw_{tag}{suffix}"] = np.interp(grid, r["phase"], r["theta"])
            units[f"T_sw_{tag}{suffix}"], units[f"theta_sw_{tag}{suffix}"] = "N*m", "rad"
            for k in VARIANT_METRICS[v]:
                unit, scale = REPORTED[k]
                doc = loops.METRICS[k].meaning
                what = f"{doc}, {f:g} Hz" + ("" if v == "law" else f", {VARIANTS[v][0]}")
                metrics[metric_name(k, f, v)] = Metric(r["metrics"][k] * scale, unit, what)
    notes = [
        crossing_note(sc, runs),
        f"torque deadband window: +-{np.degrees(sc.deadband_angle):g} deg around the period-mean angle",
        f"frictionless reference: plant.friction.frictionless(p, {sc.frictionless_scale:g}) with the same "
        "law; unassisted: controllers.standard_map.no_assist()",
    ]
    return StudyResult(figures={"lissajous": fig}, tables={"lissajous": Table(cols, units)}, metrics=metrics,
                       notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("torque_width_at_zero_angle_*Hz", "torque_width_at_zero_angle_*Hz_frictionless",
            "angle_width_at_zero_torque_*Hz", "peak_angle_*Hz")

STUDY = Study(
    name="lissajous",
    title="Lissajous: steering-wheel torque vs angle, sine torque, standard map (paper Fig. 12)",
    scenario_cls=LissajousScenario,
    scenario_file="lissajous.toml",
    run=run,
    metric_names=metric_names,
)
