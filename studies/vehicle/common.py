"""What the on-centre studies share: the vehicle run, the amplitude search and the harmonics.

Loop widths and slopes (crossings, ``width_at``, ``slope_at``) are those of :mod:`studies.loops`.
Harmonics of a periodic run (``y`` a signal on the grid ``t`` [s]):

    first_harmonic(t, y, f)     y_1 = 2/T_w int y e^{-j 2 pi f t} dt over the last whole periods T_w:
                                amplitude and phase
    lag(t, ref, y, f)           (phase(ref) - phase(y)) / (2 pi f), wrapped to half a period [s]

Reference lines (frictionless, unassisted, rigid column, steady state; the single-track
formulas of :mod:`plant.components.vehicle`): the steady lateral acceleration per
steering-wheel angle ``a_y / theta_sw = u^2 / ((l + K u^2) i_s)`` and the steering-wheel
torque the front axle's moment needs without assist ``T_man = G F_veh`` with
``F_veh = (k_z (t_p + t_m) F_yf + k_w delta) / l_sa``, ``F_yf = m a_y l_r / l``,
``delta = delta_w / k_z``, ``delta_w = (l + K u^2) a_y / u^2``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ceps_ctrl.closed_loop import SimOptions
from ceps_ctrl.results import TimeSeries
from ceps_ctrl.units import to_si
from controllers.base import AssistLaw
from plant.components import vehicle
from plant.parameters import CepsParams
from studies.runner import simulate

# fraction of a period by which a window may fall short and still count as whole periods
PERIOD_SLACK = 0.01


def in_unit(value: float, si_unit: str, unit: str) -> float:
    """``value`` [si_unit] expressed in ``unit`` (e.g. rad -> deg, m/s^2 -> g_n)."""
    return value / to_si(f"1 {unit}", si_unit)


# ----------------------------------------------------------------------- the vehicle's reference lines
def steady_gain(p: CepsParams, speed: float) -> float:
    """Steady lateral acceleration per steering-wheel angle ``u^2 / ((l + K u^2) i_s)`` [m/s^2/rad]."""
    veh = p.vehicle
    i_s = vehicle.steering_ratio(veh, p.rack_pinion.G)
    return speed * speed / ((veh.wheelbase + veh.understeer_gradient * speed * speed) * i_s)


def manual_torque(p: CepsParams, speed: float, a_y: np.ndarray) -> np.ndarray:
    """Steady steering-wheel torque without assist and friction at lateral acceleration ``a_y`` [N m].

    ``T_man = G F_veh`` (module docstring); ``a_y`` in m/s^2.
    """
    veh, geo = p.vehicle, p.vehicle.steering
    kz = vehicle.axis_vertical(geo)
    a = np.asarray(a_y, float)
    F_yf = veh.m * a * veh.l_r / veh.wheelbase
    delta = (veh.wheelbase + veh.understeer_gradient * speed * speed) * a / (speed * speed) / kz
    F_veh = (kz * (geo.t_p + geo.t_m) * F_yf + vehicle.centring_stiffness(veh) * delta) / geo.l_sa
    return p.rack_pinion.G * F_veh


# ----------------------------------------------------------------------------------------- running
@dataclass(frozen=True)
class AngleInput:
    """A steering-wheel angle profile ``theta(t)`` [rad] and its rate [rad/s] for the angle rig."""

    theta: Callable[[np.ndarray], np.ndarray]
    omega: Callable[[np.ndarray], np.ndarray]


def run_angle(
    p: CepsParams,
    law: AssistLaw,
    speed: float,
    duration: float,
    steer: AngleInput,
    options: SimOptions,
    label: str,
) -> TimeSeries:
    """Closed loop with the vehicle on the rack, the wheel on the angle rig, at ``speed`` [m/s]."""

    def profiles(t: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "theta_ref": steer.theta(t),
            "omega_ref": steer.omega(t),
            "F_ld": 0 * t,
            "v_veh": speed + 0 * t,
        }

    return simulate(p, law, duration, profiles, "angle", options, label, rack_port="vehicle")


def run_torque(
    p: CepsParams,
    law: AssistLaw,
    speed: float,
    duration: float,
    torque: Callable[[np.ndarray], np.ndarray],
    options: SimOptions,
    label: str,
) -> TimeSeries:
    """Closed loop with the vehicle on the rack and the driver torque ``torque(t)`` [N m]."""

    def profiles(t: np.ndarray) -> dict[str, np.ndarray]:
        return {"T_drv": torque(t), "F_ld": 0 * t, "v_veh": speed + 0 * t}

    return simulate(p, law, duration, profiles, "torque", options, label, rack_port="vehicle")


@dataclass
class AmplitudeSearch:
    """Result of :func:`find_amplitude`: the run at the last amplitude and how it was reached."""

    amplitude: float  # steering-wheel angle amplitude [rad]
    peak: float  # lateral acceleration reached [m/s^2]
    run: TimeSeries
    history: list[tuple[float, float]]  # (amplitude [rad], peak [m/s^2]) per run
    converged: bool


def find_amplitude(
    target: float,
    first: float,
    run: Callable[[float], tuple[TimeSeries, float]],
    tolerance: float,
    iterations: int,
) -> AmplitudeSearch:
    """Steering amplitude whose run reaches the peak lateral acceleration ``target`` [m/s^2].

    Starts at ``first`` [rad]; each next amplitude is ``A (target / peak)`` (the response
    is nearly proportional to the amplitude). Stops when ``|peak / target - 1| <= tolerance``
    or after ``iterations`` runs. ``run(A) -> (time series, peak [m/s^2])``.
    """
    A, history = first, []
    ts, peak = run(A)
    history.append((A, peak))
    while abs(peak / target - 1.0) > tolerance and len(history) < iterations:
        A = A * target / peak
        ts, peak = run(A)
        history.append((A, peak))
    return AmplitudeSearch(A, peak, ts, history, abs(peak / target - 1.0) <= tolerance)


# ------------------------------------------------------------------------------------ harmonics
def first_harmonic(t: np.ndarray, y: np.ndarray, f: float) -> tuple[float, float]:
    """Amplitude [unit of y] and phase [rad] of ``y``'s component at ``f`` [Hz] (whole periods of ``t``)."""
    # whole periods; a grid that ends one sample short of the last period still counts it
    n_per = max(1, int(math.floor((t[-1] - t[0]) * f + PERIOD_SLACK)))
    sel = t >= t[-1] - n_per / f
    ts, ys = t[sel], np.asarray(y, float)[sel]
    c = np.trapezoid(ys * np.exp(-2j * math.pi * f * ts), ts) * 2.0 / (ts[-1] - ts[0])
    return float(abs(c)), float(np.angle(c))


def lag(t: np.ndarray, ref: np.ndarray, y: np.ndarray, f: float) -> float:
    """Time by which ``y`` lags ``ref`` at ``f`` [Hz] from their first harmonics [s]."""
    dphi = first_harmonic(t, ref, f)[1] - first_harmonic(t, y, f)[1]
    dphi = (dphi + math.pi) % (2.0 * math.pi) - math.pi
    return dphi / (2.0 * math.pi * f)


def hand_torque(ts: TimeSeries, p: CepsParams) -> np.ndarray:
    """Torque of the hands on the steering wheel ``T_tb + J_sw omega_sw'`` [N m] (wheel's equation of motion).

    With the angle rig the output ``T_sw`` is the rig's torque sampled at the ECU instants,
    just after its held reference stepped: it carries ``k_rig omega_sw T_s / 2`` more than the
    mean over the sample (1.1 N m at 0.2 rad/s with the shipped rig), a sampling artefact, not a
    torque the wheel feels. The torsion-bar torque plus the wheel's inertia torque is the mean.
    """
    return np.asarray(ts["T_tb"]) + p.steering_wheel.J_sw * np.gradient(np.asarray(ts["omega_sw"]), ts.t)


def window(ts: TimeSeries, t_from: float, names: Mapping[str, str]) -> dict[str, np.ndarray]:
    """Signals ``names`` (new name -> signal) of ``ts`` from ``t_from`` [s] on, with ``t``."""
    sel = ts.t >= t_from - 1e-12
    out = {"t": ts.t[sel]}
    out.update({new: np.asarray(ts[old])[sel] for new, old in names.items()})
    return out


def friction_tag(k: float) -> str:
    """Metric-name suffix of a run at friction times ``k`` (none at 1)."""
    return "" if k == 1.0 else f"_friction_x{k:g}".replace(".", "_")


def search_note(k: float, history: list) -> str:
    """The note of an amplitude search that stopped unconverged (``history``: (amplitude [rad], peak
    lateral acceleration [m/s^2]) per run)."""
    A, peak = history[-1]
    return (
        f"friction x{k:g}: amplitude search stopped after {len(history)} runs at "
        f"{math.degrees(A):.3g} deg, peak {in_unit(peak, 'm/s^2', 'g_n'):.3g} g"
    )
