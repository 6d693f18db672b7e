"""Input profiles of scenarios: constant, sine, step, ramp, chirp (each a parameter class per unit)."""

from __future__ import annotations

from dataclasses import make_dataclass
from typing import Any

import numpy as np

from ceps_ctrl.params import choice, param

KINDS = ("constant", "sine", "step", "ramp", "chirp")


def profile_class(name: str, unit: str) -> type:
    """A frozen parameter class for a profile of a signal in ``unit``.

    ``value(t) = offset + A s(t)`` with ``s`` by kind, zero before ``t_start``:
    constant 1; sine ``sin(2 pi f (t - t_start))``; step 1; ramp ``f (t - t_start)``
    (f in 1/s); chirp a sine whose frequency grows linearly from ``f`` to ``f_end``
    over ``t_end - t_start``.
    """
    fields = [
        ("kind", str, choice("profile shape", KINDS)),
        ("amplitude", float, param(unit, "amplitude")),
        ("offset", float, param(unit, "offset")),
        ("frequency", float, param("Hz", "frequency (sine, chirp start) or ramp rate", ge=0)),
        ("f_end", float, param("Hz", "chirp end frequency", ge=0)),
        ("t_start", float, param("s", "start time", ge=0)),
        ("t_end", float, param("s", "chirp end time", ge=0)),
    ]
    return make_dataclass(name, fields, frozen=True)


def evaluate(prof: Any, t: np.ndarray) -> np.ndarray:
    """The profile's values at times ``t`` [s] (unit of the profile)."""
    tau = np.maximum(t - prof.t_start, 0.0)
    on = (t >= prof.t_start).astype(float)
    if prof.kind == "constant":
        s = np.ones_like(t)
    elif prof.kind == "sine":
        s = np.sin(2 * np.pi * prof.frequency * tau) * on
    elif prof.kind == "step":
        s = on
    elif prof.kind == "ramp":
        s = prof.frequency * tau * on
    else:  # chirp
        T = max(prof.t_end - prof.t_start, 1e-12)
        k = (prof.f_end - prof.frequency) / T
        tc = np.minimum(tau, T)
        phase = 2 * np.pi * (prof.frequency * tc + 0.5 * k * tc**2)
        s = np.sin(phase) * on * (t <= prof.t_end)
    return prof.offset + prof.amplitude * s


DriverTorque = profile_class("DriverTorque", "N*m")
DriverAngle = profile_class("DriverAngle", "rad")
RackForce = profile_class("RackForce", "N")
VehicleSpeed = profile_class("VehicleSpeed", "m/s")
