"""Motor torque steps with the shaft locked (paper Fig. 4b).

Rig :func:`plant.rigs.locked_motor_rig`: the motor with its power stage (PI current loop,
back-EMF feedforward, voltage limit ``V_max``) and bearing; the rotor ``J_m`` is free on
the motor-worm coupling (``k``, ``c``) whose worm side is locked. What a locked-shaft test
measures is the reaction torque on the locked shaft, the coupling torque ``T_ml`` [N m],
not the electromagnetic torque ``k_t i_m``.

The torque command ``T_step`` is issued at ``t = 0``; the ECU takes it at its next
sample and its current target ``i_tgt = T_step / k_t`` [A] reaches the power stage
through the sample-and-hold, one ECU period ``T_s`` later (``T_s`` of the assist law in
the loop). The unsaturated current loop is then first order,
``i_m / i_cmd = omega_c / (s + omega_c)`` (10-90 % rise ``ln(9) / omega_c``), and drives
the rotor on the coupling: the reaction torque rings at

    f_0 = sqrt(k / J_m) / (2 pi),    zeta_0 = c / (2 sqrt(k J_m))          [Hz, 1]

(hand values of the linear rotor on the coupling, reported), with the bearing's
Coulomb friction adding an amplitude-dependent part (more damping for smaller steps).

Per step: settled reaction torque (tail mean) [N m], rise time of the reaction torque from
the command [s], overshoot [1], and the damping of the free ringing after the current
loop has settled (``free_after`` [s] after the target arrives): peaks ``A_0 .. A_n`` of
the deviation from the settled value over ``n`` full cycles,

    delta = ln(A_0 / A_n) / n,   zeta = delta / sqrt(4 pi^2 + delta^2),   f_ring = n / (t_n - t_0)

and the voltage use ``max |E_cmd| / V_max`` [1] (1: the voltage limit is reached).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ceps_ctrl.params import array_param, int_param, param
from plant import rigs
from plant.ceps import state_scales
from studies.standard._rigsim import RigIntegration, RigRun, run_cases, simulate_rig
from studies.standard._steps import vertex
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class MotorStepsScenario:
    steps: tuple = array_param("N*m", "torque step heights")
    duration: float = param("s", "simulated time per step", gt=0)
    samples: int = int_param("output samples per step", ge=10)
    rise_low: float = param("1", "rise-time lower fraction", gt=0, lt=1)
    rise_high: float = param("1", "rise-time upper fraction", gt=0, lt=1)
    free_after: float = param("s", "ringing counted as free this long after the target arrives", ge=0)
    zoom: float = param("s", "time span of the second panel (the rise)", gt=0)
    tail: float = param("1", "trailing fraction of the run averaged for the settled value", gt=0, lt=1)
    integration: RigIntegration


@dataclass(frozen=True)
class LockedStep:
    """One locked-shaft step: torque command [N m], ECU period [s], grid ``t`` [s]."""

    plant: Any
    T_step: float
    T_s: float
    t: tuple
    tol: RigIntegration


def step_metrics(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Rise time [s] between fractions ``lo`` and ``hi`` of the final value, overshoot [1].

    :func:`control.step_info` on the response from rest (final value: the last sample).
    """
    info = ct.step_info(y, t, final_output=float(y[-1]), RiseTimeLimits=(lo, hi))
    return float(info["RiseTime"]), float(info["Overshoot"]) / 100.0


def target(case: LockedStep) -> np.ndarray:
    """The held current target on the grid [A]: 0 until the first ECU sample after the command."""
    t = np.asarray(case.t)
    return np.where(t >= case.T_s * (1 - 1e-9), case.T_step / case.plant.motor.k_t, 0.0)


def run_step(case: LockedStep) -> RigRun:
    """Simulate one step on the locked-shaft rig (module-level: picklable for :func:`run_cases`)."""
    model = rigs.locked_motor_rig()
    return simulate_rig(model, case.plant, np.asarray(case.t), {"i_tgt": target(case)}, None,
                        state_scales(case.plant, model), case.tol)


def coupling_mode(plant: Any) -> tuple[float, float]:
    """Hand ``(f_0 [Hz], zeta_0 [1])`` of the rotor on the locked coupling (module docstring)."""
    k, c, J = plant.motor_coupling.k, plant.motor_coupling.c, plant.motor.J_m
    return float(np.sqrt(k / J) / (2 * np.pi)), float(c / (2 * np.sqrt(k * J)))


def free_ringing(t: np.ndarray, e: np.ndarray, t_free: float) -> tuple[float, float]:
    """``(zeta [1], f_ring [Hz])`` from the peaks of ``e`` after ``t_free`` [s] (module docstring).

    Peak times are refined by a parabola through the three samples around each peak.
    NaN without two peaks.
    """
    k0 = int(np.searchsorted(t, t_free))
    pk = [k for k in range(max(k0, 1), len(e) - 1) if e[k] > e[k - 1] and e[k] >= e[k + 1] and e[k] > 0]
    if len(pk) < 2:
        return float("nan"), float("nan")
    n = len(pk) - 1
    delta = float(np.log(e[pk[0]] / e[pk[-1]]) / n)
    f_ring = n / (vertex(t, e, pk[-1]) - vertex(t, e, pk[0]))
    return float(delta / np.sqrt(4 * np.pi**2 + delta**2)), float(f_ring)


def evaluate(sc: MotorStepsScenario, T: float, T_s: float, r: RigRun) -> dict[str, float]:
    """Metrics of one step (module docstring)."""
    t, y = r.t, r.y["T_ml"]
    k_tail = min(len(t) - 1, int(len(t) * (1.0 - sc.tail)))
    y_f = float(np.mean(y[k_tail:]))
    info = ct.step_info(y / y_f, t, final_output=1.0, RiseTimeLimits=(sc.rise_low, sc.rise_high))
    zeta, f_ring = free_ringing(t, y - y_f, T_s + sc.free_after)
    return {
        "settled": y_f, "rise_time": float(info["RiseTime"]), "overshoot": float(info["Overshoot"]) / 100.0,
        "zeta": zeta, "f_ring": f_ring, "voltage_use": float(np.max(np.abs(r.y["E_cmd"]) / r.y["V_max"])),
    }


UNITS = {"settled": "N*m", "rise_time": "s", "overshoot": "1", "zeta": "1", "f_ring": "Hz",
         "voltage_use": "1"}
DOCS = {
    "settled": "settled reaction torque on the locked shaft (tail mean)",
    "rise_time": "rise time of the reaction torque (from the command, sample delay included)",
    "overshoot": "overshoot of the reaction torque",
    "zeta": "damping ratio of the free ringing (full-cycle log decrement after the current settles)",
    "f_ring": "ringing frequency of the reaction torque",
    "voltage_use": "max |E_cmd| / V_max (1: the voltage limit is reached)",
}


RING_NOTE = (
    "The ring is the rotor J_m on the motor-worm coupling k: sqrt(k / J_m) / 2 pi = {f0:.0f} Hz, damped by "
    "the coupling's c = {c:g} N m s/rad alone (zeta {z0:.3f}) and the bearing friction, so it decays over "
    "about {tau:.0f} ms. c is an ASSUMED value of the parameter set (no measurement of this coupling's "
    "damping was found to check it against); a larger c would end the ring sooner, the torque levels "
    "would not change."
)
FIXED_METRICS = ("coupling_mode_f", "coupling_mode_zeta", "ecu_delay", "rise_time_current_loop")


def step_tag(T: float) -> str:
    """The metric suffix of a step of ``T`` [N m]: ``p2``, ``m0_5`` (sign as p/m)."""
    return f"{T:+g}".replace("+", "p").replace("-", "m").replace(".", "_")


def metric_names(sc: MotorStepsScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc``: the fixed ones and :data:`UNITS` per step."""
    return [*FIXED_METRICS, *(f"{k}_{step_tag(float(T))}" for T in sc.steps for k in UNITS)]


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc, plant = ctx.scenario, ctx.plant
    T_s = float(ctx.law.model.Ts)
    t = np.linspace(0.0, sc.duration, sc.samples)
    cases = [LockedStep(plant, float(T), T_s, tuple(t), sc.integration) for T in sc.steps]
    runs = run_cases(run_step, cases, ctx.jobs, "motor-steps", ctx.progress)
    f0, z0 = coupling_mode(plant)
    fig, ax = plt.subplots(2, 1, figsize=(8.5, 7.8))
    cols: dict[str, np.ndarray] = {"t": t}
    units = {"t": "s"}
    metrics = {
        "coupling_mode_f": Metric(f0, "Hz", "hand: rotor on the locked coupling sqrt(k / J_m) / 2 pi"),
        "coupling_mode_zeta": Metric(z0, "1", "hand: coupling damping alone c / (2 sqrt(k J_m))"),
        "ecu_delay": Metric(T_s, "s", "ECU sample-and-hold: the target arrives one period after the command"),
        "rise_time_current_loop": Metric(
            float(np.log((1 - sc.rise_low) / (1 - sc.rise_high)) / plant.current_controller.omega_c), "s",
            "first-order current loop: ln((1-lo)/(1-hi)) / omega_c (current only, no sample delay)",
        ),
    }
    for i, (c, r) in enumerate(zip(cases, runs, strict=True)):
        T = c.T_step
        tag = step_tag(T)
        ax[0].plot(t * 1e3, r.y["T_ml"], color=f"C{i}", lw=1, label=f"step {T:+g} N m")
        ax[0].plot(t * 1e3, target(c) * plant.motor.k_t, color=f"C{i}", ls="--", lw=0.8,
                   label=f"step {T:+g} N m, held command k_t i_tgt")
        ax[1].plot(t * 1e3, r.y["T_ml"] / T, color=f"C{i}", lw=1, label=f"step {T:+g} N m")
        cols[f"T_ml_{tag}"], units[f"T_ml_{tag}"] = r.y["T_ml"], "N*m"
        cols[f"T_m_{tag}"], units[f"T_m_{tag}"] = r.y["T_m"], "N*m"
        for k, v in evaluate(sc, T, T_s, r).items():
            metrics[f"{k}_{tag}"] = Metric(v, UNITS[k], f"{DOCS[k]}, {T:+g} N m step")
    ax[0].set_ylabel("reaction torque on the locked shaft [N m]")
    ax[1].set_ylabel("reaction torque / step [1]")
    ax[0].set_xlabel("time after the torque command [ms]")
    ax[1].set_xlabel("time after the torque command [ms] (the first ones: the rise)")
    ax[1].set_xlim(0.0, min(sc.duration, sc.zoom) * 1e3)
    # the hand envelope of the ring: 1 +- its first swing decaying as exp(-zeta_0 omega_0 t)
    tau = 1.0 / (z0 * 2 * np.pi * f0) if z0 > 0 else np.inf
    for c, r in zip(cases, runs, strict=True):
        k0 = int(np.searchsorted(t, T_s + sc.free_after))
        y = r.y["T_ml"] / c.T_step
        swing = float(np.max(np.abs(y[k0:] - 1.0))) if k0 < len(t) else 0.0
        env = 1.0 + swing * np.exp(-(t - t[k0]) / tau)
        ax[1].plot(t[k0:] * 1e3, env[k0:], color="k", lw=0.6, ls=":")
        ax[1].plot(t[k0:] * 1e3, 2.0 - env[k0:], color="k", lw=0.6, ls=":")
        break  # one envelope: the normalised steps coincide
    ax[1].plot([], [], color="k", lw=0.6, ls=":", label=f"hand decay exp(-t / {tau * 1e3:.0f} ms)")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.axvline(T_s * 1e3, color="0.6", lw=0.6)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f"C{i}", label=f"step {c.T_step:+g} N m") for i, c in enumerate(cases)]
    handles += [Line2D([], [], color="k", lw=1, label="reaction torque T_ml"),
                Line2D([], [], color="k", ls="--", lw=0.8, label="held command k_t i_tgt")]
    ax[0].legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax[0].set_title(
        "Paper Fig. 4b: motor torque steps, shaft locked through the motor-worm coupling\n"
        f"command at 0, target through the ECU sample-and-hold at {T_s * 1e3:g} ms (grey line)\n"
        f"PI current loop with voltage limit; rotor on the coupling {f0:.0f} Hz, zeta {z0:.3f} (hand)",
        fontsize=9,
    )
    fig.text(0.01, 0.005, textwrap.fill(RING_NOTE.format(f0=f0, z0=z0, tau=tau * 1e3,
                                                         c=plant.motor_coupling.c), 130),
             fontsize=7, va="bottom")  # fmt: skip
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    notes = [
        "reaction torque: the coupling torque T_ml on the locked worm side (what a locked-shaft test sees)",
        f"the current target reaches the power stage one ECU period ({T_s * 1e3:g} ms) after the command; "
        "the PI current loop runs under the voltage limit V_max (see voltage_use)",
        "zeta of the free ringing from the full-cycle log decrement of its peaks after the current has "
        f"settled ({sc.free_after * 1e3:g} ms after the target arrives); the bearing's Coulomb friction "
        "makes it amplitude dependent",
    ]
    return StudyResult(figures={"steps": fig}, tables={"steps": Table(cols, units)}, metrics=metrics,
                       notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("coupling_mode_f", "coupling_mode_zeta", "f_ring_*", "zeta_*", "voltage_use_*")

STUDY = Study(
    name="motor-steps",
    title="Motor torque steps, shaft locked through the coupling (paper Fig. 4b)",
    scenario_cls=MotorStepsScenario,
    scenario_file="motor-steps.toml",
    run=run,
    metric_names=metric_names,
)
