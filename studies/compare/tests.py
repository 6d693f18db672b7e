"""The closed-loop tests of the comparison that the standard studies do not have: hands-off and hold.

Both on the full plant with the torque port, the rack on a spring ``k_ld`` (it centres
the wheel), one assist law in the loop (:func:`studies.runner.simulate`).

**Hands-off return**: the driver torque rises smoothly (half-cosine over ``t_ramp``) to
``T_hold`` and is held until ``t_release``, then it is zero: the rack spring returns the
wheel. From the angle ``theta_0`` at the release, over the run's remainder::

    overshoot  = max(0, -min theta) / theta_0                   past centre [1]
    settling   = first time after which |theta - theta_end| <= band theta_0 stays [s]
    residual   = median swing between speed reversals over the last ``tail`` [rad]
    offset     = theta_end, the angle friction holds the wheel at [rad]

**Ramp and hold through centre**: from rest the driver torque falls (half-cosine over
``t_pre``) to ``-T_ramp`` and is held for ``t_pre`` so the wheel settles, then ramps
linearly to ``+T_ramp`` over ``t_ramp`` (through centre, where the map's deadband and the
stick-slip act; this part is analysed), then back down to ``T_small`` (inside the map's
deadband) and holds it. Over the hold's last ``tail`` seconds: the wheel-speed reversals
per second and the median swing. From the ramp up: the torque deadband, the width in
driver torque over which the wheel angle stays within ``band_angle`` of its value at zero
torque [N m].

A **limit cycle** is a self-sustained oscillation under constant input: after the
release, or in the hold, the angle's median swing between speed reversals over the last
``tail`` is more than ``lc_angle`` and keeps more than ``decay`` of the swing of the
``tail`` before (:mod:`ceps_ctrl.oscillation`: a lightly damped mode that rings down, a
single slip or a creep is not one). The residual oscillation reported is that median swing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import oscillation
from ceps_ctrl import params as P
from ceps_ctrl.params import param
from studies.runner import simulate
from studies.scenario import Integration


@dataclass(frozen=True)
class HandsOff:
    T_hold: float = param("N*m", "driver torque held before the release", gt=0)
    t_ramp: float = param("s", "half-cosine rise of the held torque", gt=0)
    t_release: float = param("s", "release time", gt=0)
    duration: float = param("s", "run length", gt=0)
    band: float = param("1", "settling band, fraction of the release angle", gt=0, lt=1)
    tail: float = param("s", "trailing time of the residual oscillation", gt=0)

    def validate(self) -> list[str]:
        out = []
        if self.t_release <= self.t_ramp:
            out.append("t_release: must come after the torque has risen (t_ramp)")
        if self.duration <= self.t_release + self.tail:
            out.append("duration: must leave at least the tail after the release")
        return out


@dataclass(frozen=True)
class RampHold:
    T_ramp: float = param("N*m", "driver torque at the ends of the ramp", gt=0)
    t_pre: float = param("s", "fall to -T_ramp, and the settling hold after it", gt=0)
    t_ramp: float = param("s", "ramp time from -T_ramp to +T_ramp", gt=0)
    T_small: float = param("N*m", "driver torque held after the ramp (inside the map's deadband)")
    t_down: float = param("s", "time from +T_ramp down to T_small", gt=0)
    t_hold: float = param("s", "hold time", gt=0)
    band_angle: float = param("rad", "angle band of the torque deadband", gt=0)
    tail: float = param("s", "trailing time of the hold analysed", gt=0)

    def validate(self) -> list[str]:
        return [] if self.tail < self.t_hold else ["tail: must be shorter than the hold (t_hold)"]


@dataclass(frozen=True)
class LimitCycle:
    lc_angle: float = param("rad", "median swing of a sustained oscillation (ceps_ctrl.oscillation)", gt=0)
    decay: float = param("1", "share of the swing a sustained oscillation keeps over one tail", gt=0, lt=1)


def sustained(
    t: np.ndarray, th: np.ndarray, om: np.ndarray, end: float, tail: float, lc: LimitCycle
) -> tuple[float, float, bool]:
    """``(amplitude [rad], reversals [1/s], limit cycle)`` of the window ``[end - tail, end]``
    (:func:`ceps_ctrl.oscillation.sustained`)."""
    o = oscillation.sustained(t, th, om, end, tail, lc.lc_angle, lc.decay)
    return o.amplitude, o.reversals, o.sustained


@dataclass(frozen=True)
class BenchLoad:
    k_ld: float = param("N/m", "rack spring", ge=0)
    c_ld: float = param("N*s/m", "rack damping", ge=0)
    vehicle_speed: float = param("m/s", "vehicle speed the sensors report", ge=0)


def bench_plant(p: Any, load: BenchLoad) -> Any:
    """Plant ``p`` with the bench's rack spring and damper ``load`` at the rack port."""
    return P.replace(p, **{"rack_port.k_ld": load.k_ld, "rack_port.c_ld": load.c_ld})


def hands_off(
    p: Any,
    law: Any,
    ho: HandsOff,
    load: BenchLoad,
    lc: LimitCycle,
    integ: Integration,
    label: str = "hands-off",
) -> dict[str, Any]:
    """One hands-off return (module docstring): metrics and the angle trace."""
    v = load.vehicle_speed

    def T(t: np.ndarray) -> np.ndarray:
        rise = ho.T_hold * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / ho.t_ramp, 0.0, 1.0)))
        return np.where(t < ho.t_release, rise, 0.0)

    ts = simulate(
        bench_plant(p, load),
        law,
        ho.duration,
        lambda t: {"T_drv": T(t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        options=integ.options(),
        label=label,
    )
    t, th, om = ts.t, ts["theta_sw"], ts["omega_sw"]
    after = t >= ho.t_release
    th0 = float(np.interp(ho.t_release, t, th))
    ta, tha = t[after] - ho.t_release, th[after]
    tail = ta >= ta[-1] - ho.tail
    th_end = float(np.mean(tha[tail]))
    outside = np.abs(tha - th_end) > ho.band * abs(th0)
    settle = float(ta[np.flatnonzero(outside)[-1]]) if outside.any() else 0.0
    residual, rev, lcyc = sustained(ta, tha, om[after], float(ta[-1]), ho.tail, lc)
    return {
        "theta_0": th0,
        "overshoot": max(0.0, -float(np.min(tha)) * np.sign(th0)) / abs(th0),
        "settling": settle,
        "residual": residual,
        "offset": th_end,
        "reversals": rev,
        "limit_cycle": lcyc,
        "t": ta,
        "theta": tha,
        "envelope_inside": bool(ts.meta["envelope"]["inside"]),
    }


def ramp_hold(
    p: Any,
    law: Any,
    rh: RampHold,
    load: BenchLoad,
    lc: LimitCycle,
    integ: Integration,
    label: str = "ramp-hold",
) -> dict[str, Any]:
    """One ramp through centre and hold (module docstring): metrics and traces."""
    v = load.vehicle_speed
    t0 = 2 * rh.t_pre
    t1 = t0 + rh.t_ramp
    t2 = t1 + rh.t_down
    duration = t2 + rh.t_hold

    def T(t: np.ndarray) -> np.ndarray:
        pre = -rh.T_ramp * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / rh.t_pre, 0.0, 1.0)))
        up = -rh.T_ramp + 2 * rh.T_ramp * (t - t0) / rh.t_ramp
        down = rh.T_ramp + (rh.T_small - rh.T_ramp) * (t - t1) / rh.t_down
        return np.where(t < t0, pre, np.where(t < t1, up, np.where(t < t2, down, rh.T_small)))

    ts = simulate(
        bench_plant(p, load),
        law,
        duration,
        lambda t: {"T_drv": T(t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        options=integ.options(),
        label=label,
    )
    t, th, om, Tsw = ts.t, ts["theta_sw"], ts["omega_sw"], ts["T_sw"]
    ramp = (t >= t0) & (t < t1)
    th_at_0 = float(np.interp(0.0, Tsw[ramp], th[ramp]))
    near = ramp & (np.abs(th - th_at_0) <= rh.band_angle)
    deadband = float(Tsw[near].max() - Tsw[near].min()) if near.any() else 0.0
    residual, rev, lcyc = sustained(t, th, om, float(t[-1]), rh.tail, lc)
    return {
        "deadband": deadband,
        "residual": residual,
        "reversals": rev,
        "limit_cycle": lcyc,
        "T_ramp": Tsw[ramp],
        "theta_ramp": th[ramp],
        "t_hold": t[t >= t2] - t2,
        "theta_hold": th[t >= t2],
        "envelope_inside": bool(ts.meta["envelope"]["inside"]),
    }
