"""The closed-loop scenario of ``ceps-ctrl simulate``: inputs, rack port, duration, controller, output.

The ``[output]`` table sets ``decimate``: only every k-th ECU sample is kept in
the written time series (1 keeps all), so a long run fits in memory and on disk;
the simulation itself is unchanged (:class:`ceps_ctrl.closed_loop.SimOptions`).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from ceps_ctrl.errors import ParameterError
from ceps_ctrl.integrators import TABLEAUX, rtol_problem
from ceps_ctrl.params import choice, int_param, param
from ceps_ctrl.units import format_si
from studies import profiles as prof


@dataclass(frozen=True)
class Integration:
    method: str = choice("Rosenbrock method", tuple(TABLEAUX))
    rtol: float = param("1", "relative tolerance", gt=0, lt=1)
    max_steps: int = int_param("attempted steps per ECU sample at most", ge=1, le=10_000_000)

    def options(self, progress: bool = False) -> SimOptions:
        return SimOptions(method=self.method, rtol=self.rtol, max_steps=self.max_steps, progress=progress)

    def validate(self) -> list[str]:
        why = rtol_problem(self.rtol)
        return [why] if why else []


@dataclass(frozen=True)
class RackLoad:
    k_ld: float = param("N/m", "rack spring stiffness", ge=0)
    c_ld: float = param("N*s/m", "rack damping", ge=0)
    force: prof.RackForce


@dataclass(frozen=True)
class Output:
    decimate: int = int_param("keep every k-th ECU sample in the time series (1 keeps all)", ge=1)


@dataclass(frozen=True)
class Scenario:
    duration: float = param("s", "simulated time", gt=0)
    driver_port: str = choice("driver port", ("torque", "angle"))
    driver_torque: prof.DriverTorque
    driver_angle: prof.DriverAngle
    vehicle_speed: prof.VehicleSpeed
    rack: RackLoad
    integration: Integration
    output: Output


def load(path: str | Path) -> Scenario:
    return param_sets.load_toml(Scenario, path)


PROFILE_FIELDS = ("driver_torque", "driver_angle", "vehicle_speed", "rack.force")


def check_inputs(sc: Scenario, ecu_rate: float, source: str = "") -> None:
    """Refuse what the ECU's sampling makes meaningless; warn for an input that never applies.

    Refused (``ParameterError``, one line per field): input profiles with content at or above
    the ECU's Nyquist frequency ``ecu_rate / 2``; a ``duration`` shorter than one ECU sample
    (the series would hold the t = 0 row alone); a ``decimate`` larger than the run's samples
    (it would keep that row alone). Warned (``UserWarning``): a profile whose amplitude starts
    (``t_start``) at or after the end of the run, which therefore never applies.

    Args:
        ecu_rate: the controller's sample rate [Hz] (``1 / Ts``); the plant's
            exogenous inputs are sampled and held at this rate.
    Raises:
        ParameterError: one line per offending field (dotted key, value, allowed range).
    """
    problems = []
    for name in PROFILE_FIELDS:
        problems += [f"{name}.{msg}" for msg in prof.nyquist_problems(_profile(sc, name), ecu_rate)]
    Ts = 1.0 / ecu_rate
    samples = int(np.floor(sc.duration / Ts * (1 + 1e-12)))  # ECU samples after t = 0
    if samples < 1:
        step = format_si(Ts, "s")
        problems.append(f"duration: {format_si(sc.duration, 's')} is shorter than one ECU sample ({step}): "
                        f"the run would hold the t = 0 row alone; allowed duration >= {step}")  # fmt: skip
    elif sc.output.decimate > samples:
        problems.append(f"output.decimate: {sc.output.decimate} is more than the run's {samples} ECU "
                        f"samples: the series would keep the t = 0 row alone; allowed decimate <= "
                        f"{samples}")  # fmt: skip
    if problems:
        raise ParameterError(problems, source)
    active = {"driver_torque": sc.driver_port == "torque", "driver_angle": sc.driver_port == "angle"}
    head = f"{source}: " if source else ""
    for name in PROFILE_FIELDS:
        p = _profile(sc, name)
        if active.get(name, True) and p.amplitude != 0 and p.t_start >= sc.duration:
            warnings.warn(f"{head}{name}.t_start: the {p.kind} starts at {format_si(p.t_start, 's')}, at or "
                          f"after the end of the run ({format_si(sc.duration, 's')}): it never applies",
                          stacklevel=2)  # fmt: skip


def _profile(sc: Scenario, name: str):
    obj = sc
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def sim_options(sc: Scenario, progress: bool = False) -> SimOptions:
    """The simulation settings of ``sc``: its ``[integration]`` and ``[output]`` tables."""
    return dataclasses.replace(sc.integration.options(progress=progress), decimate=sc.output.decimate)


def _rate(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``dx/dt`` [unit of x / s] by central differences ``(x_k+1 - x_k-1) / (t_k+1 - t_k-1)``,
    one-sided at the ends (as ``np.gradient``, but each value from its neighbours alone, so a
    chunk of the grid evaluated with one sample of overlap gives the values of the whole grid)."""
    if len(t) < 2:
        return np.zeros_like(t)
    v = np.empty_like(x)
    v[1:-1] = (x[2:] - x[:-2]) / (t[2:] - t[:-2])
    v[0] = (x[1] - x[0]) / (t[1] - t[0])
    v[-1] = (x[-1] - x[-2]) / (t[-1] - t[-2])
    return v


def profiles(sc: Scenario):
    """``t -> {input: values}`` for the plant's exogenous inputs under ``sc``."""

    def f(t: np.ndarray) -> dict[str, np.ndarray]:
        out = {"F_ld": prof.evaluate(sc.rack.force, t), "v_veh": prof.evaluate(sc.vehicle_speed, t)}
        if sc.driver_port == "torque":
            out["T_drv"] = prof.evaluate(sc.driver_torque, t)
        else:
            th = prof.evaluate(sc.driver_angle, t)
            out["theta_ref"] = th
            out["omega_ref"] = _rate(th, t)
        return out

    return f
