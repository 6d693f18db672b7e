"""Transition test (after ISO 13674-2): slow ramp steering through centre, and the return to centre.

Full plant with the single-track vehicle on the rack (``rack_port="vehicle"``) at ``v_veh``,
the assist law of the context in the loop. Two runs per friction scale
(:func:`plant.friction.scale_friction`):

1. **Ramp** (angle rig): the steering-wheel angle ramps at the constant ``rate`` from 0 to
   ``A``, then ``cycles`` times down to ``-A`` and back up (a triangle wave). ``A`` is found
   (:func:`studies.vehicle.common.find_amplitude`) so that the peak lateral acceleration over
   the cycles is ``lateral_acceleration``. Over the cycles, with ``T`` the hands' torque
   (:func:`studies.vehicle.common.hand_torque`):

       stiffness_at_centre                  mean slope dT/dtheta_sw of both branches,
                                            |theta_sw| < angle_window                             [N m/deg]
       torque_width_at_zero_angle           T with theta_sw rising through 0 minus falling        [N m]
       angle_width_at_zero_torque           theta_sw with T falling through 0 minus rising        [deg]
       torque_at_zero_lateral_acceleration  half of T with a_y rising through 0 minus falling     [N m]

   (the widths as :data:`studies.loops.METRICS` defines them: signed, positive for the loop friction
   draws; ISO 13674-2 calls the first two the torque deadband and the torque hysteresis)

2. **Return to centre** (torque port): the driver torque ramps in the ramp's time to
   ``T_hold``, the hands' torque of the ramp's first (loading) branch at ``release_angle``,
   holds it for ``hold`` seconds and is released (``T_drv = 0``) for ``after_release``
   seconds. The wheel settles where ``T_hold`` holds it, which is beyond ``release_angle``
   by what the ramp's rate-dependent torque (damping) added: the release angle is measured.
   With ``theta_0`` the angle at release and ``theta_res`` the mean over the last ``tail``
   seconds:

       release angle        theta_0                                                   [deg]
       residual angle       theta_res (friction holds the wheel off centre)           [deg]
       returnability        1 - theta_res / theta_0                                   [1]
       return time          first time after release with |theta - theta_res| <= 0.1 |theta_0 - theta_res|
                                                                                  [s]
       overshoot            largest angle past centre, opposite to theta_0 (0 if none)  [deg]
       residual yaw rate    mean yaw rate over the tail                               [deg/s]

Metrics of friction scale 1 carry the plain names, others ``<name>_friction_x<k>``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.params import array_param, int_param, param
from controllers.base import AssistLaw
from plant.friction import scale_friction
from studies import loops
from studies.scenario import Integration
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table
from studies.vehicle import common as vehicle_common


@dataclass(frozen=True)
class TransitionScenario:
    v_veh: float = param("m/s", "vehicle speed", gt=0)
    rate: float = param("rad/s", "steering-wheel rate of the ramps", gt=0)
    lateral_acceleration: float = param("m/s^2", "peak lateral acceleration of the ramps", gt=0)
    cycles: int = int_param("triangle cycles analysed after the first ramp", ge=1)
    angle_window: float = param("rad", "half-width of the stiffness fit around centre", gt=0)
    amplitude_tolerance: float = param("1", "relative tolerance on the peak lateral acceleration", gt=0, lt=1)
    amplitude_iterations: int = int_param("runs of the amplitude search at most", ge=1)
    release_angle: float = param("rad", "steering-wheel angle at which the wheel is released", gt=0)
    hold: float = param("s", "time the holding torque is kept before the release", ge=0)
    after_release: float = param("s", "time simulated after the release", gt=0)
    tail: float = param("s", "final stretch over which the residual angle is averaged", gt=0)
    friction_scales: tuple = array_param("1", "friction scales (mu_c, mu_ba of every contact)", gt=0, ndim=1)
    integration: Integration

    def validate(self) -> list[str]:
        out = []
        if not self.tail < self.after_release:
            out.append("tail: must be shorter than after_release")
        return out


METRICS = {
    "stiffness_at_centre": ("N*m/rad", "N*m/deg", "steering stiffness at centre (mean of both branches)"),
    "torque_width_at_zero_angle": ("N*m", "N*m", loops.METRICS["torque_width_at_zero_angle"].meaning),
    "angle_width_at_zero_torque": ("rad", "deg", loops.METRICS["angle_width_at_zero_torque"].meaning),
    "torque_at_zero_lateral_acceleration": (
        "N*m",
        "N*m",
        loops.METRICS["torque_at_zero_lateral_acceleration"].meaning,
    ),
    "peak_lateral_acceleration": ("m/s^2", "g_n", "peak lateral acceleration of the ramps"),
    "steering_amplitude": ("rad", "deg", "steering-wheel angle amplitude found"),
    "holding_torque": ("N*m", "N*m", "driver torque held before the release"),
    "release_angle": ("rad", "deg", "steering-wheel angle at the release"),
    "residual_angle": ("rad", "deg", "steering-wheel angle left after the return"),
    "returnability": ("1", "1", "1 - residual angle / release angle"),
    "return_time": ("s", "s", "time to cover 90 % of the return"),
    "overshoot": ("rad", "deg", "largest angle past centre after the release"),
    "residual_yaw_rate": ("rad/s", "deg/s", "yaw rate left after the return"),
}


def triangle(A: float, rate: float) -> vehicle_common.AngleInput:
    """Ramp 0 -> A, then A -> -A -> A ... at ``rate`` [rad/s]: ``theta = A tri(rate t / A)`` [rad]."""

    def phase(t: np.ndarray) -> np.ndarray:
        return np.mod(np.asarray(t, float) * rate / A + 1.0, 4.0)  # 1 at t = 0, in [0, 4)

    def theta(t: np.ndarray) -> np.ndarray:
        s = phase(t)
        return A * np.where(s < 2.0, s - 1.0, 3.0 - s)

    def omega(t: np.ndarray) -> np.ndarray:
        return np.where(phase(t) < 2.0, rate, -rate)

    return vehicle_common.AngleInput(theta, omega)


@dataclass(frozen=True)
class TransitionCase:
    plant: Any
    sc: TransitionScenario
    law: AssistLaw
    friction: float


def ramp_metrics(w: dict[str, np.ndarray], sc: TransitionScenario) -> dict[str, float]:
    """Stiffness, deadband, hysteresis and torque at 0 g of the ramp cycles ``w`` [SI]."""
    t, th, T, a = w["t"], w["theta"], w["T"], w["a_y"]
    return {
        "stiffness_at_centre": loops.slope_at(t, th, 0.0, sc.angle_window, th, T),
        "torque_width_at_zero_angle": loops.torque_width_at_zero_angle(t, T, th),
        "angle_width_at_zero_torque": loops.angle_width_at_zero_torque(t, T, th),
        "torque_at_zero_lateral_acceleration": loops.torque_at_zero_lateral_acceleration(t, T, a),
        "peak_lateral_acceleration": 0.5 * float(np.ptp(a)),
        "steering_amplitude": 0.5 * float(np.ptp(th)),
    }


def return_metrics(
    t: np.ndarray, th: np.ndarray, r: np.ndarray, t_rel: float, tail: float
) -> dict[str, float]:
    """Return-to-centre metrics (module docstring) of ``theta_sw(t)``, ``omega_z(t)`` after ``t_rel`` [SI]."""
    after = t >= t_rel
    ta, tha = t[after], th[after]
    th0 = float(np.interp(t_rel, t, th))
    end = ta >= ta[-1] - tail
    th_res = float(np.mean(tha[end]))
    sign = 1.0 if th0 >= 0 else -1.0
    close = np.abs(tha - th_res) <= 0.1 * abs(th0 - th_res)
    return {
        "release_angle": th0,
        "residual_angle": th_res,
        "returnability": 1.0 - th_res / th0 if th0 != 0 else math.nan,
        "return_time": float(ta[np.argmax(close)] - t_rel) if close.any() else math.nan,
        "overshoot": max(0.0, -sign * float(np.min(sign * tha))),
        "residual_yaw_rate": float(np.mean(r[after][end])),
    }


def run_case(case: TransitionCase) -> dict[str, Any]:
    """Ramp cycles (amplitude search included) and the return to centre at one friction scale."""
    sc, k = case.sc, case.friction
    p = scale_friction(case.plant, k)
    opts = sc.integration.options()

    def t_first(A: float) -> float:
        return A / sc.rate

    def run(A: float):
        duration = t_first(A) + sc.cycles * 4.0 * A / sc.rate
        ts = vehicle_common.run_angle(
            p,
            case.law,
            sc.v_veh,
            duration,
            triangle(A, sc.rate),
            opts,
            f"transition friction x{k:g}, amplitude {math.degrees(A):.3g} deg",
        )
        return ts, 0.5 * float(np.ptp(ts["a_y"][ts.t >= t_first(A)]))

    first = sc.lateral_acceleration / vehicle_common.steady_gain(p, sc.v_veh)
    search = vehicle_common.find_amplitude(
        sc.lateral_acceleration, first, run, sc.amplitude_tolerance, sc.amplitude_iterations
    )
    ts, A = search.run, search.amplitude
    T_all = vehicle_common.hand_torque(ts, p)
    names = {"theta": "theta_sw", "a_y": "a_y", "omega_z": "omega_z"}
    w = vehicle_common.window(ts, t_first(A), names)
    w["T"] = T_all[ts.t >= t_first(A) - 1e-12]
    metrics = ramp_metrics(w, sc)
    # the loading branch: the first ramp from centre, up to the release angle
    load = ts.t <= t_first(A)
    up, _ = loops.values_at(ts.t[load], ts["theta_sw"][load], sc.release_angle, T_all[load])
    T_hold = float(up[0]) if up.size else math.nan
    t_ramp = sc.release_angle / sc.rate
    t_rel = t_ramp + sc.hold
    ret = None
    if math.isfinite(T_hold):

        def torque(t: np.ndarray) -> np.ndarray:
            return np.where(t < t_rel, T_hold * np.minimum(t / t_ramp, 1.0), 0.0)

        ret = vehicle_common.run_torque(
            p, case.law, sc.v_veh, t_rel + sc.after_release, torque, opts, f"return to centre friction x{k:g}"
        )
        metrics.update(return_metrics(ret.t, ret["theta_sw"], ret["omega_z"], t_rel, sc.tail))
        ret = vehicle_common.window(
            ret, 0.0, {"theta": "theta_sw", "omega_z": "omega_z", "T_drv": "T_sw", "a_y": "a_y"}
        )
    metrics["holding_torque"] = T_hold
    return {
        "metrics": metrics,
        "window": w,
        "return": ret,
        "t_release": t_rel,
        "friction": k,
        "converged": search.converged,
        "history": search.history,
    }


def _plot(res: list[dict[str, Any]], ctx: StudyContext) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    sc, p = ctx.scenario, ctx.plant
    cond = (
        f"{vehicle_common.in_unit(sc.v_veh, 'm/s', 'km/h'):.0f} km/h, {math.degrees(sc.rate):.3g} deg/s, "
        f"{vehicle_common.in_unit(sc.lateral_acceleration, 'm/s^2', 'g_n'):.2g} g, law {ctx.law.name}"
    )
    fig, ax = plt.subplots(figsize=(7, 5))
    for r in res:
        w = r["window"]
        ax.plot(np.degrees(w["theta"]), w["T"], lw=1.2, label=f"friction x{r['friction']:g}")
    th_max = max(float(np.max(np.abs(r["window"]["theta"]))) for r in res)
    th_ref = np.linspace(-th_max, th_max, 101)
    T_ref = vehicle_common.manual_torque(p, sc.v_veh, vehicle_common.steady_gain(p, sc.v_veh) * th_ref)
    ax.plot(np.degrees(th_ref), T_ref, "k--", lw=1, label="steady state, no assist, no friction")
    lim = 1.15 * max(float(np.max(np.abs(r["window"]["T"]))) for r in res)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("steering-wheel angle [deg]")
    ax.set_ylabel("steering-wheel torque [N m]")
    ax.set_title(f"ISO 13674-2 transition test: steering-wheel torque vs angle\n({cond})", fontsize=10)
    ax.axhline(0, color="0.5", lw=0.6)
    ax.axvline(0, color="0.5", lw=0.6)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    figs = {"torque_vs_angle": fig}
    fig2, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for r in res:
        ret = r["return"]
        if ret is None:
            continue
        tt = ret["t"] - r["t_release"]
        sel = tt >= -1.0
        a1.plot(tt[sel], np.degrees(ret["theta"][sel]), lw=1.2, label=f"friction x{r['friction']:g}")
        a2.plot(tt[sel], np.degrees(ret["omega_z"][sel]), lw=1.2)
    a1.set_ylabel("steering-wheel angle [deg]")
    a2.set_ylabel("yaw rate [deg/s]")
    a2.set_xlabel("time after release [s]")
    # the fast ringing after the release: the steering wheel on the torsion bar, sqrt(k_tb / J_sw)
    p = ctx.plant
    f_sw = math.sqrt(p.torsion_bar.k_tb / p.steering_wheel.J_sw) / (2 * math.pi)
    a1.set_title(
        f"Return to centre, hands off after the release at "
        f"{math.degrees(sc.release_angle):.3g} deg\n({cond}; the ringing at about {f_sw:.2g} Hz "
        "is the steering wheel on the torsion bar)",
        fontsize=10,
    )
    for a in (a1, a2):
        a.axhline(0, color="0.5", lw=0.6)
        a.axvline(0, color="0.5", lw=0.6)
        a.grid(True, alpha=0.3)
    a1.legend(fontsize=8)
    fig2.tight_layout()
    figs["return_to_centre"] = fig2
    return figs


def run(ctx: StudyContext) -> StudyResult:
    sc = ctx.scenario
    cases = [TransitionCase(ctx.plant, sc, ctx.law, float(k)) for k in sc.friction_scales]
    res = run_cases(run_case, cases, ctx.jobs, "transition", ctx.progress)
    metrics: dict[str, Metric] = {}
    notes: list[str] = []
    tables: dict[str, Table] = {}
    for r in res:
        k, tag = r["friction"], vehicle_common.friction_tag(r["friction"])
        for name, value in r["metrics"].items():
            si, shown, doc = METRICS[name]
            metrics[name + tag] = Metric(
                vehicle_common.in_unit(value, si, shown), shown, f"{doc}, friction x{k:g}"
            )
        if not r["converged"]:
            notes.append(vehicle_common.search_note(k, r["history"]))
        if r["return"] is None:
            notes.append(f"friction x{k:g}: the ramp did not reach the release angle; no return run")
        sfx = f"x{k:g}".replace(".", "_")
        w = r["window"]
        tables[f"ramp_{sfx}"] = Table(
            {"t": w["t"], "theta_sw": w["theta"], "T_sw": w["T"], "a_y": w["a_y"], "omega_z": w["omega_z"]},
            {"t": "s", "theta_sw": "rad", "T_sw": "N*m", "a_y": "m/s^2", "omega_z": "rad/s"},
        )
        if r["return"] is not None:
            ret = r["return"]
            tables[f"return_{sfx}"] = Table(
                {"t": ret["t"], "theta_sw": ret["theta"], "T_drv": ret["T_drv"], "omega_z": ret["omega_z"]},
                {"t": "s", "theta_sw": "rad", "T_drv": "N*m", "omega_z": "rad/s"},
            )
    return StudyResult(figures=_plot(res, ctx), tables=tables, metrics=metrics, notes=notes)


STUDY = Study(
    name="transition",
    title="Transition (ISO 13674-2 style): torque vs angle through centre and the return to centre",
    scenario_cls=TransitionScenario,
    scenario_file="transition.toml",
    run=run,
)
