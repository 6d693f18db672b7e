"""Recorded sensor sequences for checking an exported law: short closed-loop runs on the full plant.

Three runs of the comparison's kinds (``studies/scenarios/export-sequences.toml``), each a
closed loop of the full plant with one assist law (:func:`studies.runner.simulate`), the rack
on the bench spring:

* **hands-off**: the driver torque rises (half-cosine over ``t_ramp``) to ``T_hold``, is held,
  and is zero from ``t_release`` (the spring returns the wheel through centre);
* **lissajous**: ``T_drv = A sin(2 pi f t)`` at standstill;
* **weave**: the same at a small amplitude and highway speed.

What is recorded is every sensor channel as the ECU sampled it (``ts[channel]``: noise and
quantisation of the parameter set included) and the law's outputs (``ctrl.<name>``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.params import param
from studies.scenario import Integration

DEFAULT = Path(__file__).with_name("scenarios") / "export-sequences.toml"
NAMES = ("hands_off", "lissajous", "weave")


@dataclass(frozen=True)
class Bench:
    k_ld: float = param("N/m", "rack spring", ge=0)
    c_ld: float = param("N*s/m", "rack damping", ge=0)


@dataclass(frozen=True)
class HandsOff:
    T_hold: float = param("N*m", "driver torque held before the release", gt=0)
    t_ramp: float = param("s", "half-cosine rise of the torque", gt=0)
    t_release: float = param("s", "release time", gt=0)
    duration: float = param("s", "run length", gt=0)
    vehicle_speed: float = param("m/s", "vehicle speed", ge=0)

    def validate(self) -> list[str]:
        ok = self.t_ramp <= self.t_release < self.duration
        return [] if ok else ["t_ramp <= t_release < duration"]


@dataclass(frozen=True)
class Sine:
    amplitude: float = param("N*m", "driver torque amplitude", gt=0)
    frequency: float = param("Hz", "sine frequency", gt=0)
    duration: float = param("s", "run length", gt=0)
    vehicle_speed: float = param("m/s", "vehicle speed", ge=0)


@dataclass(frozen=True)
class Sequences:
    bench: Bench
    hands_off: HandsOff
    lissajous: Sine
    weave: Sine
    integration: Integration


def load(path: str | Path | None = None) -> Sequences:
    return param_sets.load_toml(Sequences, path or DEFAULT)


def driver_torque(sc: Sequences, name: str, t: np.ndarray) -> tuple[np.ndarray, float]:
    """``(T_drv(t) [N m], v_veh [m/s])`` of sequence ``name`` (module docstring)."""
    if name == "hands_off":
        h = sc.hands_off
        rise = h.T_hold * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / h.t_ramp, 0.0, 1.0)))
        return np.where(t < h.t_release, rise, 0.0), h.vehicle_speed
    s: Sine = getattr(sc, name)
    return s.amplitude * np.sin(2 * math.pi * s.frequency * t), s.vehicle_speed


def duration(sc: Sequences, name: str) -> float:
    return float(getattr(sc, name).duration)


def record(
    plant: Any, law: Any, sc: Sequences | None = None, names: tuple[str, ...] = NAMES
) -> dict[str, Any]:
    """The closed-loop runs ``names`` of ``law`` on ``plant`` (module docstring): name -> TimeSeries."""
    from studies.runner import simulate

    sc = sc or load()
    pp = param_sets.replace(plant, **{"rack_port.k_ld": sc.bench.k_ld, "rack_port.c_ld": sc.bench.c_ld})
    out = {}
    for n in names:

        def prof(t: np.ndarray, n: str = n) -> dict[str, np.ndarray]:
            T, v = driver_torque(sc, n, t)
            return {"T_drv": T, "F_ld": 0 * t, "v_veh": v + 0 * t}

        out[n] = simulate(
            pp, law, duration(sc, n), prof, options=sc.integration.options(), label=f"sequence {n}"
        )
    return out


def inputs(ts: Any, input_names: list[str]) -> np.ndarray:
    """The recorded samples of the channels ``input_names`` (one row per ECU sample)."""
    return np.column_stack([np.asarray(ts[n], dtype=float) for n in input_names])
