"""Normalised four-quadrant speed-torque characteristic of the assist motor (paper Fig. 4a).

Rig :func:`plant.rigs.motor_rig` (speed imposed). With the current target at
``+-i_max``, the steady shaft torque is ``k_t i_max`` up to the corner speed; above
it the voltage saturates, ``E_cmd = V(i) = eta_drv (V_bat - R_supply |i|)`` and
``i = (V(i) - k_bemf omega) / R_m`` falls linearly to zero at the no-load speed.
Closed forms (metrics are checked against them in the tests):

    omega_0 = eta_drv V_bat / k_bemf                       no-load speed [rad/s]
    T_stall = k_t i_max                                    stall torque [N m]
    omega_c = (eta_drv (V_bat - R_supply i_max) - R_m i_max) / k_bemf   corner [rad/s]

Measured: ``omega_0`` by interpolating the zero crossing of the ``+i_max`` curve,
``T_stall`` at ``omega = 0``, ``omega_c`` by intersecting a line fitted to the falling
branch (``fit_low T_stall < T < fit_high T_stall``) with ``T = T_stall``.
Axes are normalised by the closed-form ``omega_0`` and ``T_stall``; the closed-form points are
drawn (circles) beside the measured ones (crosses). Beyond ``|omega| > omega_0`` the back-EMF
exceeds what the bridge supplies: the current target cannot be held, the motor brakes as a
generator through the bridge and ``|i_m|`` passes ``i_max``; that part is shaded and drawn
dotted where ``|i_m| > (1 + limit_tolerance) i_max``.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np

from ceps_ctrl.params import int_param, param
from studies.standard._gear_efficiency import SteadyRun
from studies.standard._motor import MotorCase, steady_torque
from studies.standard._rigsim import RigIntegration, run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table

OVERSPEED_NOTE = (
    "grey: beyond the no-load speed the back-EMF exceeds the supply: the bridge can no longer hold the "
    "current target, the motor brakes as a generator and |i_m| rises past i_max = {i_max:g} A (dotted)"
)


@dataclass(frozen=True)
class MotorQuadrantsScenario:
    span: float = param("1", "speed range as a multiple of the no-load speed", gt=0)
    speeds: int = int_param("speed points", ge=5)
    fit_low: float = param("1", "falling-branch fit: lower torque fraction", gt=0, lt=1)
    fit_high: float = param("1", "falling-branch fit: upper torque fraction", gt=0, lt=1)
    limit_tolerance: float = param("1", "|i_m| above (1 + this) i_max is drawn as beyond the limit", ge=0)
    steady: SteadyRun
    integration: RigIntegration


def closed_forms(plant) -> dict[str, float]:
    """``omega_0`` [rad/s], ``T_stall`` [N m], ``omega_c`` [rad/s] (module docstring)."""
    m, ps = plant.motor, plant.power_stage
    return {
        "omega_0": ps.eta_drv * ps.V_bat / m.k_bemf,
        "T_stall": m.k_t * ps.i_max,
        "omega_c": (ps.eta_drv * (ps.V_bat - ps.R_supply * ps.i_max) - m.R_m * ps.i_max) / m.k_bemf,
    }


def _case(args: tuple) -> dict[str, float]:
    case, fraction = args
    return steady_torque(case, fraction)


def sweep(plant, sc: MotorQuadrantsScenario, jobs: int = 1, show: bool = True) -> dict[str, np.ndarray]:
    cf = closed_forms(plant)
    w = np.linspace(-sc.span, sc.span, sc.speeds) * cf["omega_0"]
    t = tuple(np.linspace(0.0, sc.steady.duration, sc.steady.samples))
    i_max = plant.power_stage.i_max
    cases = [
        (MotorCase(plant, sgn * i_max, float(om), t, sc.integration), sc.steady.fraction)
        for sgn in (1.0, -1.0)
        for om in w
    ]
    res = run_cases(_case, cases, jobs, "motor-quadrants", show)
    n = len(w)
    return {
        "omega_m": w,
        "T_pos": np.array([r["T_shaft"] for r in res[:n]]),
        "T_neg": np.array([r["T_shaft"] for r in res[n:]]),
        "P_bat_pos": np.array([r["P_bat"] for r in res[:n]]),
        "P_bat_neg": np.array([r["P_bat"] for r in res[n:]]),
        "i_pos": np.array([r["i_m"] for r in res[:n]]),
        "i_neg": np.array([r["i_m"] for r in res[n:]]),
    }


def characteristic_points(d: dict[str, np.ndarray], sc: MotorQuadrantsScenario) -> dict[str, float]:
    """No-load speed, stall torque and corner speed measured on the ``+i_max`` curve."""
    w, T = d["omega_m"], d["T_pos"]
    T_stall = float(np.interp(0.0, w, T))
    pos = w > 0
    wp, Tp = w[pos], T[pos]
    k = int(np.argmax(Tp <= 0))
    omega_0 = float(wp[k - 1] - Tp[k - 1] * (wp[k] - wp[k - 1]) / (Tp[k] - Tp[k - 1]))
    sel = (Tp > sc.fit_low * T_stall) & (Tp < sc.fit_high * T_stall)
    slope, icpt = np.polyfit(wp[sel], Tp[sel], 1)
    omega_c = float((T_stall - icpt) / slope)
    return {"omega_0": omega_0, "T_stall": T_stall, "omega_c": omega_c}


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    d = sweep(ctx.plant, sc, ctx.jobs, ctx.progress)
    cf = closed_forms(ctx.plant)
    pts = characteristic_points(d, sc)
    fig, ax = plt.subplots(figsize=(7.5, 5.8))
    wn = d["omega_m"] / cf["omega_0"]
    i_max = ctx.plant.power_stage.i_max
    for key, sgn, label in (("pos", "+", "current target +i_max"), ("neg", "-", "current target -i_max")):
        y = d[f"T_{key}"] / cf["T_stall"]
        over = np.abs(d[f"i_{key}"]) > i_max * (1 + sc.limit_tolerance)
        joined = over | np.roll(over, 1) | np.roll(over, -1)  # the dotted part meets the solid one
        (line,) = ax.plot(wn, np.where(over, np.nan, y), "-", label=label)
        ax.plot(wn, np.where(joined, y, np.nan), ":", color=line.get_color(), lw=2,
                label=f"{sgn}i_max target, |i_m| above i_max (up to {np.max(np.abs(d[f'i_{key}'])):.0f} A)")
    beyond = np.abs(wn) > 1.0
    if np.any(beyond):
        for side in (-1, 1):
            ax.axvspan(side * 1.0, side * float(np.max(np.abs(wn))), color="0.85", zorder=0)
        ax.text(0.99, 0.02, textwrap.fill(OVERSPEED_NOTE.format(i_max=i_max), 48), transform=ax.transAxes,
                ha="right", va="bottom", fontsize=7, color="0.25")  # fmt: skip
    # the closed forms (markers) beside the points measured on the +i_max curve (crosses)
    marks = (((0.0, 1.0), "stall torque k_t i_max"), ((1.0, 0.0), "no-load speed eta V_bat / k_bemf"),
             ((cf["omega_c"] / cf["omega_0"], 1.0), "corner speed (closed form)"))
    for ((x, y), text), dy in zip(marks, (6, 6, -14), strict=True):
        ax.plot([x], [y], "o", mfc="none", mec="k", ms=8)
        ax.annotate(text, (x, y), xytext=(6, dy), textcoords="offset points", fontsize=7)
    ax.plot([pts["omega_0"] / cf["omega_0"], 0.0, pts["omega_c"] / cf["omega_0"]],
            [0.0, pts["T_stall"] / cf["T_stall"], 1.0], "k+", ms=10, label="measured on the +i_max curve")
    ax.plot([], [], "o", mfc="none", mec="k", label="closed forms (module docstring)")
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("motor speed / no-load speed eta V_bat / k_bemf [1]")
    ax.set_ylabel("shaft torque / stall torque k_t i_max [1]")
    ax.set_title("Paper Fig. 4a: assist motor four-quadrant speed-torque characteristic (normalised)",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    units = {"omega_m": "rad/s", "T_pos": "N*m", "T_neg": "N*m", "P_bat_pos": "W", "P_bat_neg": "W",
             "i_pos": "A", "i_neg": "A"}
    metrics = {
        "no_load_speed": Metric(pts["omega_0"], "rad/s", "zero crossing of the +i_max curve"),
        "stall_torque": Metric(pts["T_stall"], "N*m", "shaft torque at zero speed"),
        "corner_speed": Metric(pts["omega_c"], "rad/s", "onset of voltage saturation (line fit)"),
        "no_load_speed_closed_form": Metric(cf["omega_0"], "rad/s", "eta_drv V_bat / k_bemf"),
        "stall_torque_closed_form": Metric(cf["T_stall"], "N*m", "k_t i_max"),
        "corner_speed_closed_form": Metric(
            cf["omega_c"], "rad/s", "(eta (V_bat - R_s i_max) - R_m i_max) / k_bemf"
        ),
        "peak_current": Metric(float(max(np.max(np.abs(d["i_pos"])), np.max(np.abs(d["i_neg"])))), "A",
                               "largest |i_m| of the sweep (above i_max beyond the no-load speed)"),
    }
    return StudyResult(
        figures={"quadrants": fig}, tables={"quadrants": Table(d, units)}, metrics=metrics,
        notes=["speed imposed as an input (ideal dynamometer); torque is the shaft torque k_t i_m - T_f,m"],
    )


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("no_load_speed", "no_load_speed_closed_form", "stall_torque", "stall_torque_closed_form",
            "corner_speed", "corner_speed_closed_form")

def metric_names(sc: MotorQuadrantsScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["no_load_speed", "stall_torque", "corner_speed", "no_load_speed_closed_form",
            "stall_torque_closed_form", "corner_speed_closed_form", "peak_current"]


STUDY = Study(
    name="motor-quadrants",
    title="Assist motor normalised four-quadrant speed-torque characteristic (paper Fig. 4a)",
    scenario_cls=MotorQuadrantsScenario,
    scenario_file="motor-quadrants.toml",
    run=run,
    metric_names=metric_names,
)
