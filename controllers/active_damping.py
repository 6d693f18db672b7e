"""Active damping and active return: the damping a friction-compensating law gives back.

Friction is most of the damping of the hands-off return: a Coulomb torque ``T_c`` [N m] at the
column takes ``4 T_c A`` [J] per cycle from an oscillation of amplitude ``A`` [rad], the work of
a viscous damper ``c_eq = 4 T_c / (pi w A)`` [N m s/rad] at the frequency ``w`` [rad/s] (the
describing function of the Coulomb term). A law that compensates a share ``kappa`` of it takes
that damping away; this block gives it back, scheduled on the vehicle speed ``v`` [m/s], from the
column speed and angle the motor sensor gives (``omega_c = omega_m / n_w``, the map's filtered
motor speed, and ``theta_c = theta_m / n_w``)::

    T_ad = -K_ad(v) omega_c - K_ret(v) theta_c                                     [N m]

``K_ad`` [N m s/rad] and ``K_ret`` [N m/rad] are tables over speed, interpolated linearly and
held beyond their ends (:func:`ceps_ctrl.interp.linear_weights`).

**Design** (:func:`design`, the bench's ``[damping]`` table, :class:`ReturnCheck`). At each design
speed the wheel is held at ``T_hold`` and released on the design model carrying the parameter
set's single-track vehicle at that speed (:func:`plant.ceps.design_model` with the vehicle on
the rack port; a quasi-static spring misses the tyres' lag, with which the map overshoots at
speed where on the spring it stops short of centre), first with the standard map, then with the
law: the law's damping starts at the describing-function estimate of the friction it removes,
``kappa c_eq`` at the map's return (its measured half period and release angle; where the map
does not cross centre, at the law's own), and rises through the check's factors until the law's
overshoot is at most ``max((1 - reserve) OS_map, os_none)``.
Where the law then stops (it moves less than ``theta_res`` over the check's last ``window``) further
from centre than the map and than ``theta_res`` (little
aligning torque at low speed), the friction left holds it at ``theta_end`` against the vehicle's
centring stiffness at the column ``k_col`` (:func:`column_stiffness`), ``T_res = k_col
|theta_end|``; the active return adds the stiffness with which ``T_res`` holds it no further
than ``theta_res``: ``K_ret = k_col (|theta_end| / theta_res - 1)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ceps_ctrl import ops
from ceps_ctrl.interp import linear_weights
from ceps_ctrl.model import Signal
from ceps_ctrl.params import array_param, choice, param


@dataclass(frozen=True)
class ActiveDamping:
    """The tables of the block (module docstring)."""

    v_veh: tuple = array_param("m/s", "vehicle speeds of the tables", ge=0)
    K_ad: tuple = array_param("N*m*s/rad", "active damping at the column per speed", ge=0)
    K_ret: tuple = array_param("N*m/rad", "active return stiffness at the column per speed", ge=0)
    J_sw: float = param(
        "kg*m^2", "steering-wheel inertia of the driver-torque estimate", ge=0, typical=(0.0, 0.2)
    )
    k_tb: float = param(
        "N*m/rad", "torsion-bar stiffness of the driver-torque estimate", gt=0, typical=(50, 1e4)
    )
    T_window: float = param(
        "N*m", "driver torque below which the block acts (hands off or nearly)", gt=0, typical=(0.05, 2.0)
    )
    f_hands_off: float = param(
        "Hz",
        "cut-off of the hands-off confidence (how long the driver torque must stay inside the window)",
        gt=0,
        typical=(0.1, 50.0),
    )
    f_drv: float = param("Hz", "cut-off of the driver-torque estimate's filter", gt=0, typical=(1.0, 200.0))

    def validate(self) -> list[str]:
        out = []
        n = len(self.v_veh)
        if any(len(t) != n for t in (self.K_ad, self.K_ret)):
            out.append(f"K_ad and K_ret need one value per speed ({n})")
        if any(b <= a for a, b in zip(self.v_veh, self.v_veh[1:], strict=False)):
            out.append("v_veh: speeds must rise")
        return out


def off(p: Any) -> ActiveDamping:
    """The block switched off (zero gains), its estimate of the plant set ``p``'s wheel and torsion
    bar (unused while the gains are zero, but a file that holds it reads as that plant's)."""
    return ActiveDamping(
        v_veh=(0.0,), K_ad=(0.0,), K_ret=(0.0,), J_sw=p.steering_wheel.J_sw, k_tb=p.torsion_bar.k_tb,
        T_window=1.0, f_hands_off=1.0, f_drv=1.0,
    )  # fmt: skip


def gains(v: Any, ad: ActiveDamping) -> tuple[Any, Any]:
    """``(K_ad(v), K_ret(v))`` at the speed ``v`` [m/s], linear between the table's speeds."""
    if len(ad.v_veh) == 1:  # one speed: constant gains
        return ad.K_ad[0], ad.K_ret[0]
    w = linear_weights(ad.v_veh, v)
    return sum(wi * k for wi, k in zip(w, ad.K_ad, strict=True)), sum(
        wi * k for wi, k in zip(w, ad.K_ret, strict=True)
    )


STATES = (
    Signal("w_sw_f", "rad/s", "wheel-speed estimate through the driver-torque filter"),
    Signal("w_sw_fd", "rad/s^2", "its rate"),
    Signal("T_tb_f", "N*m", "torque sensor through the driver-torque filter"),
    Signal("T_tb_fd", "N*m/s", "its rate"),
    Signal("c_ho", "1", "hands-off confidence"),
)


def filter_step(y: Any, yd: Any, u: Any, f: float, Ts: float) -> tuple[Any, Any, Any]:
    """One sample of the critically damped second-order low-pass ``y'' = w^2 (u - y) - 2 w y'``
    (``w = 2 pi f``, ``f`` [Hz]) with ``u`` held over ``Ts`` [s], exactly (its matrix exponential,
    ``e^(-wT) [[1 + wT, T], [-w^2 T, 1 - wT]]``): ``(y[k+1], y'[k+1], y''[k+1])``, the last the
    filtered second derivative of ``u``."""
    w = 2.0 * math.pi * f
    e = ops.exp(-w * Ts)
    e_y = y - u  # the filter relaxes the offset from u
    y_n = u + e * ((1.0 + w * Ts) * e_y + Ts * yd)
    yd_n = e * (-(w * w) * Ts * e_y + (1.0 - w * Ts) * yd)
    return y_n, yd_n, w * w * (u - y_n) - 2.0 * w * yd_n


def step(
    xc: Any, T_tb: Any, dT_tb: Any, theta_c: Any, omega_c: Any, v: Any, ad: ActiveDamping, Ts: float
) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """One ECU sample of the block: ``(next states, outputs, T_ad [N m])``.

    The driver torque is estimated from the wheel's balance ``J_sw omega_sw' = T_drv - T_tb``,
    with the wheel speed ``omega_sw = omega_c + T_tb' / k_tb`` (column speed from the motor sensor
    plus the torsion bar's twist rate): ``T_drv = F(T_tb) + J_sw F'(omega_sw)`` with one filter
    ``F`` (:func:`filter_step`, cut-off ``f_drv``) on both terms, so that their lags match and the
    wheel's inertial torque cancels (speeds, not angles, are filtered: in steady sliding they
    settle). The hands-off confidence ``c = min(w, c + l (w - c))`` with
    ``w = exp(-(T_drv / T_window)^2)`` and ``l = 1 - exp(-2 pi f_hands_off T_s)`` rises towards 1
    only once the driver torque has stayed inside the window for a few ``1 / (2 pi f_hands_off)``
    (a torque that passes through zero while steering leaves it low) and falls at once with the
    window when the driver takes the wheel. ``T_ad = -c (K_ad(v) omega_c + K_ret(v) theta_c)``.
    ``T_tb`` [N m] and ``dT_tb`` [N m/s] the torque sensor and its sampled rate, ``theta_c``
    [rad], ``omega_c`` [rad/s] at the column, ``v`` [m/s].
    """
    w_sw = omega_c + dT_tb / ad.k_tb
    w_f, w_fd, _ = filter_step(xc.w_sw_f, xc.w_sw_fd, w_sw, ad.f_drv, Ts)
    T_f, T_fd, _ = filter_step(xc.T_tb_f, xc.T_tb_fd, T_tb, ad.f_drv, Ts)
    T_drv = T_f + ad.J_sw * w_fd
    w = ops.exp(-((T_drv / ad.T_window) ** 2))
    c = ops.fmin(w, xc.c_ho + (1.0 - ops.exp(-2.0 * math.pi * ad.f_hands_off * Ts)) * (w - xc.c_ho))
    K_ad, K_ret = gains(v, ad)
    T_ad = -c * (K_ad * omega_c + K_ret * theta_c)
    nxt = {"w_sw_f": w_f, "w_sw_fd": w_fd, "T_tb_f": T_f, "T_tb_fd": T_fd, "c_ho": c}
    return nxt, {"T_ad": T_ad, "hands_off": c, "T_drv_hat": T_drv}, T_ad


OUTPUTS = (
    Signal("T_ad", "N*m", "active damping and return at the column"),
    Signal("hands_off", "1", "hands-off confidence of the active damping"),
    Signal("T_drv_hat", "N*m", "driver-torque estimate of the active damping"),
)


# ---------------------------------------------------------------------------------- design
@dataclass(frozen=True)
class ReturnCheck:
    """The hands-off release on a design model that sizes the block (module docstring)."""

    model: str = choice("design model of the check", ("two_inertia", "three_inertia"))
    v_veh: tuple = array_param("m/s", "design speeds of the vehicle", ge=0)
    T_hold: tuple = array_param("N*m", "driver torques before the release (each a case)", gt=0)
    k_ld: float = param(
        "N/m",
        "rack spring of the standstill cases (a bench: the parked vehicle barely centres)",
        gt=0,
        typical=(1e4, 1e8),
    )
    t_rise: float = param("s", "rise time of the torque", gt=0, typical=(0.05, 5.0))
    t_release: float = param("s", "release time", gt=0, typical=(0.1, 10.0))
    duration: float = param("s", "end of the check", gt=0, typical=(1.0, 30.0))
    factors: tuple = array_param("1", "multiples of the describing-function damping tried, rising", gt=0)
    reserve: float = param("1", "share by which the law's overshoot stays below the map's", ge=0, lt=1)
    os_none: float = param("1", "overshoot the check counts as none", ge=0, lt=1, typical=(0.0, 0.1))
    window: float = param("s", "last stretch of the check in which a stopped wheel moves < theta_res", gt=0)
    T_window: float = param(
        "N*m", "driver torque below which the block acts (the law's T_window)", gt=0, typical=(0.05, 2.0)
    )
    f_hands_off: float = param("Hz", "cut-off of the law's hands-off confidence", gt=0, typical=(0.1, 50.0))
    f_drv: float = param("Hz", "cut-off of the law's driver-torque filter", gt=0, typical=(1.0, 200.0))
    theta_res: float = param(
        "rad", "largest distance from centre the wheel may stop at after a release", gt=0, typical=(1e-4, 0.1)
    )

    def validate(self) -> list[str]:
        out = []
        if not self.t_rise < self.t_release < self.duration:
            out.append("need t_rise < t_release < duration")
        if list(self.factors) != sorted(self.factors):
            out.append("factors: must rise")
        return out


@dataclass(frozen=True)
class Release:
    """One release on the design model: angle at the release [rad], overshoot past centre [1],
    the first return's half period [s] (NaN when the wheel does not cross centre), the angle it
    stops at [rad]."""

    theta_release: float
    overshoot: float
    half_period: float
    theta_end: float
    stuck: bool  # the wheel stopped: it moved less than theta_res over the last window


def release(p: Any, law: Any, chk: ReturnCheck, v: float, T_hold: float, spring: bool = False) -> Release:
    """The law released from ``T_hold`` [N m] on the check's design model carrying the vehicle at
    speed ``v`` [m/s], or (``spring``) on the rack spring ``k_ld`` at standstill (module docstring)."""
    from ceps_ctrl import params as param_sets
    from ceps_ctrl.closed_loop import SimOptions, cached_loop
    from plant.ceps import design_model, state_scales
    from plant.sensors import channels

    m = design_model(chk.model, "torque", "lag", "spring" if spring else "vehicle")
    pp = param_sets.replace(p, **{"rack_port.k_ld": chk.k_ld, "rack_port.c_ld": 0.0}) if spring else p
    cl = cached_loop(m, law.model, channels(pp), SimOptions(rtol=1e-4))

    def T_drv(t: np.ndarray) -> np.ndarray:
        rise = T_hold * 0.5 * (1 - np.cos(np.pi * np.clip(t / chk.t_rise, 0.0, 1.0)))
        return np.where(t < chk.t_release, rise, 0.0)

    ts = cl.run(
        chk.duration,
        lambda t: {"T_drv": T_drv(t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        m.pvec(pp),
        law.pc,
        xc0=law.xc0(),
        x_scale=m.vector("state", state_scales(pp, m)),
        label=f"return check {law.name} at {v * 3.6:.0f} km/h",
    )
    t, th = ts.t, ts["theta_sw"]
    after = t >= chk.t_release
    th0 = float(np.interp(chk.t_release, t, th))
    s = math.copysign(1.0, th0) if th0 else 1.0
    past = -s * th[after]
    crossed = np.flatnonzero(past > 0)
    half = float(t[after][crossed[0]] - chk.t_release) if crossed.size else math.nan
    stuck = abs(float(th[-1]) - float(np.interp(t[-1] - chk.window, t, th))) < chk.theta_res
    os = float(max(np.max(past), 0.0)) / abs(th0) if th0 else 0.0
    return Release(th0, os, half, float(th[-1]), bool(stuck))


@lru_cache(maxsize=256)
def _reference(p: Any, map_law: Any, chk: ReturnCheck, v: float, T_hold: float, spring: bool) -> Release:
    """:func:`release` of the map: the same for every law designed on one parameter set."""
    return release(p, map_law, chk, v, T_hold, spring)


def column_stiffness(p: Any, v: float) -> float:
    """The vehicle's rack stiffness at speed ``v`` [m/s] seen at the column, ``k_rack G^2``
    [N m/rad], ``G`` [m/rad] the rack travel per column angle of the design model."""
    from plant.ceps import design_model
    from plant.components.vehicle import rack_stiffness

    G = float(design_model("two_inertia").mechanism.ratios(p)["r"])
    return float(rack_stiffness(p.vehicle, v)) * G * G


def describing_damping(T_c: float, half_period: float, amplitude: float) -> float:
    """``c_eq = 4 T_c / (pi w A)`` [N m s/rad] with ``w = pi / half_period`` (module docstring)."""
    w = math.pi / half_period
    return 4.0 * T_c / (math.pi * w * max(abs(amplitude), 1e-12))


def design(
    p: Any,
    chk: ReturnCheck,
    map_law: Any,
    make: Callable[[ActiveDamping], Any],
    T_c_removed: float,
) -> tuple[ActiveDamping, dict[str, Any]]:
    """The block for the law ``make(tables)`` that removes the Coulomb torque ``T_c_removed`` [N m]
    at the column (module docstring); returns the tables and the report of every release tried.

    The speeds are sized one after the other, each with the tables found so far (the law at a
    speed sees only that speed's gains, so the order does not matter)."""
    v_all = tuple(float(v) for v in chk.v_veh)
    K_ad = [0.0] * len(v_all)
    K_ret = [0.0] * len(v_all)
    rows = []

    def table() -> ActiveDamping:
        return ActiveDamping(
            v_all,
            tuple(K_ad),
            tuple(K_ret),
            p.steering_wheel.J_sw,
            p.torsion_bar.k_tb,
            chk.T_window,
            chk.f_hands_off,
            chk.f_drv,
        )

    for i, v in enumerate(v_all):
        cases = [(float(T), False) for T in chk.T_hold] + (
            [(float(T), True) for T in chk.T_hold] if v == 0 else []
        )
        refs = [_reference(p, map_law, chk, v, T, spring) for T, spring in cases]
        law_now = make(table())
        own = [release(p, law_now, chk, v, T, spring) for T, spring in cases]
        targets = [max((1.0 - chk.reserve) * r.overshoot, chk.os_none) for r in refs]
        # the returns the friction damped: the map's where it crosses centre, else the law's own
        c_eqs = [
            describing_damping(T_c_removed, ret.half_period, ret.theta_release)
            for r, o in zip(refs, own, strict=True)
            for ret in (r if math.isfinite(r.half_period) else o,)
            if math.isfinite(ret.half_period)
        ]
        c_eq = max(c_eqs, default=0.0)
        row: dict[str, Any] = {
            "v_veh": v,
            "cases": [
                {
                    "T_hold": T,
                    "on": "spring" if sp else "vehicle",
                    "map_overshoot": r.overshoot,
                    "map_theta_end": r.theta_end,
                    "target": tg,
                }
                for (T, sp), r, tg in zip(cases, refs, targets, strict=True)
            ],
            "c_eq": c_eq,
            "tried": [{"factor": 0.0, "K_ad": 0.0, "overshoot": [o.overshoot for o in own]}],
        }
        met = all(o.overshoot <= tg for o, tg in zip(own, targets, strict=True))
        for f in chk.factors if (not met and c_eq > 0) else ():
            K_ad[i] = float(f) * c_eq
            law_now = make(table())
            own = [release(p, law_now, chk, v, T, spring) for T, spring in cases]
            row["tried"].append(
                {"factor": float(f), "K_ad": K_ad[i], "overshoot": [o.overshoot for o in own]}
            )
            met = all(o.overshoot <= tg for o, tg in zip(own, targets, strict=True))
            if met:
                break
        row["met"] = bool(met)
        veh = [(o, r) for (_, sp), o, r in zip(cases, own, refs, strict=True) if not sp]
        stop = max(abs(o.theta_end) for o, _ in veh)
        held = all(o.stuck for o, _ in veh)
        if held and stop > max(max(abs(r.theta_end) for _, r in veh), chk.theta_res):
            # held off centre by the friction left, T_res = k_col |theta_end|: the return stiffness
            # with which T_res holds the wheel no further than theta_res
            K_ret[i] = column_stiffness(p, v) * (stop / chk.theta_res - 1.0)
        row.update({"K_ad": K_ad[i], "K_ret": K_ret[i], "theta_end": stop})
        rows.append(row)
    return table(), {"speeds": rows}


def damped(p: Any, bench: Any, d: Any, T_c_removed: float) -> Any:
    """The design ``d`` (:class:`controllers.design.Design` of a law built on the production
    compensators) with the active damping and return sized for it (:func:`design` on the bench's
    ``[damping]`` check, against the shipped standard map), the margins taken again, and the
    block's tables, the releases tried and ``T_c_removed`` [N m] in the report."""
    import dataclasses

    from controllers import design as bench_design
    from controllers import production, standard_map

    def make(ad: ActiveDamping) -> Any:
        return d.law.spec.law(production.with_damping(d.law.params, ad), d.law.name)

    tables, rep = design(p, bench.damping, standard_map.law(), make, T_c_removed)
    law = make(tables)
    report = dict(d.report)
    report["margins"] = bench_design.checked(p, law, bench.points)
    gains = dict(report.get("gains", {}))
    src = (
        f"sized on the design model with the vehicle (controllers/params/design.toml [damping]) for "
        f"the {T_c_removed:.3g} N m of Coulomb friction the law removes"
    )
    for v, K_ad, K_ret in zip(tables.v_veh, tables.K_ad, tables.K_ret, strict=True):
        gains[f"K_ad_{v * 3.6:.0f}kmh"] = bench_design.gain(K_ad, "N*m*s/rad", src)
        gains[f"K_ret_{v * 3.6:.0f}kmh"] = bench_design.gain(
            K_ret, "N*m/rad", "the stiffness with which the friction left stops the wheel within theta_res"
        )
    report["gains"] = gains
    report["active_damping"] = {"T_c_removed": T_c_removed, **rep}
    return dataclasses.replace(d, law=law, params=law.params, report=report)
