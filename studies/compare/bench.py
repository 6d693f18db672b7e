"""The comparison's bench tests: each runs one assist law on one plant and returns a typed result.

Every test is a function ``(plant, law, scenario, ...) -> TestResult`` on the full plant with
one law in the loop (:func:`studies.runner.simulate`). A result carries the test's metrics (SI,
named as in :data:`studies.loops.METRICS` or in the test's docstring), the traces its figure
draws, whether the run stayed inside the physical envelope, and the counts the law's spec
declares (fallbacks, degradations). A failing simulation is a result with ``ok = False`` and the
reason, not an exception.

**Lissajous** (:func:`lissajous`, paper Fig. 12): the sine torque test of
:func:`studies.standard.lissajous.run_loop` on the bench load; loop metrics, the RMS motor
current and the battery energy over the last period, each declared estimate's RMS error over
its true signal's range, and the law's compiled step time per sample (:mod:`ceps_ctrl.replay`).

**Observer convergence** (:func:`observer_convergence`, laws whose spec declares one): the
Lissajous run's sensor samples replayed through the law from its spec's wrong initial state;
the convergence time is the last time the estimates differ by more than ``observer_tol`` times
the spec's tolerance scale [s].

**Inverse input** (:func:`inverse_input`, paper Fig. 13): wheel held, sine rack force.

**Hands-off return** (:func:`hands_off`): the driver torque rises smoothly (half-cosine over
``t_ramp``) to ``T_hold`` and is held until ``t_release``, then it is zero: the rack spring
returns the wheel. From the angle ``theta_0`` at the release, over the run's remainder::

    overshoot  = max(0, -min theta sign(theta_0)) / |theta_0|     past centre [1]
    settling   = first time after which |theta - theta_end| <= band |theta_0| stays [s]
    residual   = median swing between speed reversals over the last ``tail`` [rad]
    offset     = theta_end, the angle friction holds the wheel at [rad]

**Ramp and hold through centre** (:func:`ramp_hold`): from rest the driver torque falls
(half-cosine over ``t_pre``) to ``-T_ramp`` and is held for ``t_pre`` so the wheel settles, then
ramps linearly to ``+T_ramp`` over ``t_ramp`` (through centre, where the map's deadband and the
stick-slip act; this part is analysed), then back down to ``T_small`` (inside the map's
deadband) and holds it. Over the hold's last ``tail`` seconds: the wheel-speed reversals per
second and the median swing. From the ramp up: the torque deadband, the width in driver
torque over which the wheel angle stays within ``band_angle`` of its value at zero torque [N m].

A **limit cycle** is a self-sustained oscillation under constant input: after the release, or
in the hold, the angle's median swing between speed reversals over the last ``tail`` is more
than ``lc_angle`` and keeps more than ``decay`` of the swing of the ``tail`` before
(:mod:`ceps_ctrl.oscillation`: a lightly damped mode that rings down, a single slip or a creep is
not one).

**Weave** (:func:`weave`): the on-centre weave of :mod:`studies.vehicle.weave` on the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ceps_ctrl import oscillation
from ceps_ctrl.errors import CepsError, SimulationError
from ceps_ctrl.params import array_param, int_param, param
from controllers.base import AssistLaw
from studies.runner import simulate
from studies.scenario import Integration
from studies.standard import lissajous as lissajous_study
from studies.standard.lissajous import BenchLoad, bench_plant


@dataclass
class TestResult:
    """One bench test of one law on one plant (module docstring); SI units throughout."""

    ok: bool
    error: str = ""
    metrics: dict[str, float] = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)
    envelope_inside: bool = True
    counters: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(cls, meta: dict[str, Any], metrics: dict[str, float], series: dict[str, np.ndarray]) -> TestResult:
        """A result of a run whose ``meta`` (:attr:`ceps_ctrl.results.TimeSeries.meta`: envelope and
        counters) is given, with these metrics and traces."""
        return cls(True, "", metrics, series, bool(meta["envelope"]["inside"]), dict(meta["counters"]))

    @classmethod
    def failed(cls, exc: Exception) -> TestResult:
        return cls(False, str(exc))


def guarded(fn: Any, *args: Any) -> TestResult:
    """``fn(*args)``; a failing simulation or a refused input is a failed result, not an exception."""
    try:
        return fn(*args)
    except (SimulationError, CepsError) as exc:
        return TestResult.failed(exc)


# ------------------------------------------------------------------------------ scenario sections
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


BANDED = (("T_tb", "band_T_tb"), ("i_m", "band_i_m"), ("theta_sw", "band_theta"))


def bands(ts: Any, t_from: float, chatter: Any) -> dict[str, float]:
    """Band RMS of the torsion-bar torque, the motor current and the wheel angle over the window from
    ``t_from`` [s] to the run's end, of its second half (``band_<signal>``, with the strongest line's
    frequency [Hz]) and of its first (``band_<signal>_first``): :func:`ceps_ctrl.oscillation.band_rms`
    between the scenario's ``chatter.f_lo`` and ``f_hi``, the lower edge at least ``2 / half window``
    (what a half resolves). Nothing when ``chatter`` is None."""
    if chatter is None:
        return {}
    sel = ts.t >= t_from
    t = ts.t[sel]
    mid = 0.5 * (t[0] + t[-1])
    f_lo = max(chatter.f_lo, 2.0 / max(float(t[-1] - mid), 1e-300))
    out = {}
    for signal, key in BANDED:
        y = np.asarray(ts[signal])[sel]
        first, second = t < mid, t >= mid
        b = oscillation.band_rms(t[second], y[second], f_lo, chatter.f_hi)
        out[key], out[f"{key}_frequency"] = b.rms, b.peak_frequency
        out[f"{key}_first"] = oscillation.band_rms(t[first], y[first], f_lo, chatter.f_hi).rms
    return out


def chatter_of(r: TestResult, ref: TestResult, chatter: Any, decay: float) -> tuple[bool, str]:
    """Whether a hold's torque, current or angle chatters against the reference's same test, and on which.

    A signal chatters when its band RMS in the window's second half exceeds ``ratio`` times the
    reference's and its floor (:func:`ceps_ctrl.oscillation.chatters`) and keeps more than ``decay``
    of the first half's: a sustained oscillation, not a lightly damped mode ringing down after a
    stick (the steering wheel on its torsion bar rings for seconds).
    """
    floors = {
        "band_T_tb": chatter.floor_T_tb,
        "band_i_m": chatter.floor_i_m,
        "band_theta": chatter.floor_theta,
    }
    hit = []
    for _, key in BANDED:
        if key not in r.metrics or key not in ref.metrics:
            continue
        law = oscillation.Band(r.metrics[key], r.metrics[f"{key}_frequency"])
        base = oscillation.Band(ref.metrics[key], ref.metrics[f"{key}_frequency"])
        kept = law.rms / max(r.metrics[f"{key}_first"], 1e-300)
        if oscillation.chatters(law, base, chatter.ratio, floors[key]) and kept > decay:
            hit.append(f"{key[5:]} at {law.peak_frequency:.3g} Hz")
    return bool(hit), ", ".join(hit)


def half_cosine(t: np.ndarray, T: float, t_rise: float) -> np.ndarray:
    """``T (1 - cos(pi t / t_rise)) / 2`` up to ``t_rise``, ``T`` after [unit of T]: a smooth rise."""
    return T * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / t_rise, 0.0, 1.0)))


def sustained(
    t: np.ndarray, th: np.ndarray, om: np.ndarray, end: float, tail: float, lc: LimitCycle
) -> tuple[float, float, bool]:
    """``(amplitude [rad], reversals [1/s], limit cycle)`` of the window ``[end - tail, end]``
    (:func:`ceps_ctrl.oscillation.sustained`)."""
    o = oscillation.sustained(t, th, om, end, tail, lc.lc_angle, lc.decay)
    return o.amplitude, o.reversals, o.sustained


# ----------------------------------------------------------------------------------- the tests
def lissajous(
    plant: Any,
    law: AssistLaw,
    amplitude: float,
    f: float,
    settle: float,
    periods: int,
    load: BenchLoad,
    integ: Integration,
    timed: bool = False,
    closure_max: float = math.inf,
    extra_periods: int = 0,
) -> TestResult:
    """One Lissajous run with its effort, estimates and (``timed``) the law's compiled step time
    (module docstring).

    A loop whose ``loop_closure`` exceeds ``closure_max`` has not settled: it is run again with
    ``extra_periods`` more periods; if it still has not, the result says ``unsettled = 1`` and its
    loop metrics are not a steady loop's (the comparison does not score it).
    """
    label = f"compare lissajous {amplitude:g} N m {f:g} Hz"
    r = lissajous_study.run_loop(plant, law, amplitude, f, settle, periods, load, integ.options(), label)
    if r.metrics["loop_closure"] > closure_max and extra_periods > 0:
        longer = periods + extra_periods
        r = lissajous_study.run_loop(plant, law, amplitude, f, settle, longer, load, integ.options(), label)
    ts, sel = r.ts, r.last
    t = ts.t[sel]
    m = dict(r.metrics)
    m["i_rms"] = float(np.sqrt(np.mean(ts["i_m"][sel] ** 2)))
    m["energy"] = float(np.trapezoid(ts["P_bat"][sel], t))
    for e in law.spec.estimates:
        truth, est = ts[e.truth][sel], ts[f"ctrl.{e.name}"][sel]
        m[f"{e.name}_error"] = float(np.sqrt(np.mean((est - truth) ** 2)) / max(float(np.ptp(truth)), 1e-300))
    m["unsettled"] = float(r.metrics["loop_closure"] > closure_max)
    if timed:
        m.update(solve_times(law, ts))
    series = {"T": r.T, "theta": r.theta, "phase": r.phase}
    return TestResult.of(ts.meta, m, series)


def solve_times(law: AssistLaw, ts: Any) -> dict[str, float]:
    """The law's step replayed in compiled C on the run's sensor samples (:mod:`ceps_ctrl.replay`):
    per-sample time's median, 99th percentile and maximum [s]."""
    from ceps_ctrl.replay import replay

    m = law.model
    rp = replay(m.F, law.xc0(), np.vstack([ts[n] for n in m.input_names]).T, law.pc)
    s = rp.stats()
    return {"solve_median": s["median"], "solve_p99": s["p99"], "solve_max": s["max"]}


def observer_convergence(
    plant: Any,
    law: AssistLaw,
    amplitude: float,
    f: float,
    settle: float,
    periods: int,
    load: BenchLoad,
    integ: Integration,
    tol: float,
) -> TestResult:
    """The law's observer started from its spec's wrong initial state, on the same sensor samples
    (module docstring); ``tol`` [1] times the spec's tolerance scale."""
    conv = law.spec.convergence
    if conv is None:
        raise CepsError(f"law {law.name}: its spec declares no convergence check")
    r = lissajous_study.run_loop(
        plant, law, amplitude, f, settle, periods, load, integ.options(), "observer convergence"
    )
    ts, m = r.ts, law.model
    xc = m.vector(
        "state",
        {**(law.spec.initial(law.params) if law.spec.initial else {}), **conv.wrong_initial(law.params)},
    )
    u = np.vstack([ts[n] for n in m.input_names])
    k_out = m.output_names.index(conv.output)
    wrong = np.empty(len(ts.t))
    for k in range(len(ts.t)):
        xn, y = m.F(xc, u[:, k], law.pc)
        xc, wrong[k] = np.array(xn).ravel(), float(y[k_out])
    d = np.abs(wrong - ts[f"ctrl.{conv.output}"])
    off = np.flatnonzero(d > tol * conv.tolerance(law.params))
    converged = bool(off.size == 0 or off[-1] < len(d) - 1)
    t_conv = float(ts.t[off[-1] + 1] - ts.t[0]) if off.size and off[-1] + 1 < len(d) else 0.0
    return TestResult.of(ts.meta, {"t_conv": t_conv if converged else math.inf, "dT_0": float(d[0])}, {})


def inverse_input(plant: Any, law: AssistLaw, f: float, sc: Any) -> TestResult:
    """The inverse-input test at ``f`` [Hz] (:func:`studies.standard.inverse_input.run_case` on the
    study's scenario ``sc``): the gain ``mag`` [N m/N] and ``phase`` [deg]."""
    from studies.standard import inverse_input as inverse_study

    r = inverse_study.run_case(inverse_study.InvCase(plant, f, sc, law))
    meta = r.pop("meta")
    return TestResult.of(meta, r, {})


def hands_off(
    p: Any,
    law: AssistLaw,
    ho: HandsOff,
    load: BenchLoad,
    lc: LimitCycle,
    integ: Integration,
    label: str,
    chatter: Any = None,
) -> TestResult:
    """One hands-off return (module docstring): metrics and the angle trace."""
    v = load.vehicle_speed

    def T(t: np.ndarray) -> np.ndarray:
        return np.where(t < ho.t_release, half_cosine(t, ho.T_hold, ho.t_ramp), 0.0)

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
    metrics = {
        "theta_0": th0,
        "overshoot": max(0.0, -float(np.min(tha)) * np.sign(th0)) / abs(th0),
        "settling": settle,
        "residual": residual,
        "offset": th_end,
        "reversals": rev,
        "limit_cycle": float(lcyc),
        **bands(ts, ho.t_release + 0.5 * (ho.duration - ho.t_release), chatter),
    }
    return TestResult.of(ts.meta, metrics, {"t": ta, "theta": tha})


def ramp_hold(
    p: Any,
    law: AssistLaw,
    rh: RampHold,
    load: BenchLoad,
    lc: LimitCycle,
    integ: Integration,
    label: str,
    chatter: Any = None,
) -> TestResult:
    """One ramp through centre and hold (module docstring): metrics and traces."""
    v = load.vehicle_speed
    t0 = 2 * rh.t_pre
    t1 = t0 + rh.t_ramp
    t2 = t1 + rh.t_down
    duration = t2 + rh.t_hold

    def T(t: np.ndarray) -> np.ndarray:
        pre = -half_cosine(t, rh.T_ramp, rh.t_pre)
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
    metrics = {
        "torque_range_in_centre_window": deadband,
        "residual": residual,
        "reversals": rev,
        "limit_cycle": float(lcyc),
        **bands(ts, float(t[-1]) - rh.tail, chatter),
    }
    series = {
        "T_ramp": Tsw[ramp],
        "theta_ramp": th[ramp],
        "t_hold": t[t >= t2] - t2,
        "theta_hold": th[t >= t2],
    }
    return TestResult.of(ts.meta, metrics, series)


def weave(plant: Any, law: AssistLaw) -> TestResult:
    """The on-centre weave (:func:`studies.vehicle.weave.run_case`, its shipped scenario at the plant's
    friction): its metrics and the analysed window."""
    from studies.vehicle import weave as weave_study

    sc = weave_study.STUDY.scenario({"friction_scales": [1.0]})
    r = weave_study.run_case(weave_study.WeaveCase(plant, sc, law, 1.0))
    return TestResult.of(r["meta"], {k: float(v) for k, v in r["metrics"].items()}, r["window"])


# ------------------------------------------------------------------------- steering characteristic
@dataclass(frozen=True)
class Characteristic:
    """The quasi-static steering characteristic: the wheel on the angle rig, a slow triangle
    ``0 -> +A -> -A -> +A`` at ``rate`` on the bench load; the last two branches are analysed."""

    amplitude: float = param("rad", "steering-wheel angle amplitude of the ramp", gt=0)
    rate: float = param("rad/s", "steering-wheel rate of the ramp", gt=0)
    grid: int = int_param("angles the branches are compared at", ge=11)
    centre_window: float = param("rad", "half width of the on-centre gradient's fit", gt=0)
    deviation_max: float = param(
        "1",
        "characteristic deviation above which a law changes the assist, not only the friction",
        gt=0,
        lt=1,
    )


def triangle(A: float, rate: float) -> tuple[Any, Any]:
    """``theta(t) = A tri(rate t / A)`` [rad] starting at 0 rising, and its rate [rad/s]."""

    def phase(t: np.ndarray) -> np.ndarray:
        return np.mod(np.asarray(t, float) * rate / A + 1.0, 4.0)  # 1 at t = 0, in [0, 4)

    def theta(t: np.ndarray) -> np.ndarray:
        s = phase(t)
        return A * np.where(s < 2.0, s - 1.0, 3.0 - s)

    def omega(t: np.ndarray) -> np.ndarray:
        return np.where(phase(t) < 2.0, rate, -rate)

    return theta, omega


def characteristic(
    plant: Any, law: AssistLaw, ch: Characteristic, load: BenchLoad, integ: Integration
) -> TestResult:
    """The steering characteristic (:class:`Characteristic`): on the angle grid ``|theta| <= 0.95 A`` the
    hands' torque of the falling branch ``T_down`` and of the rising one ``T_up`` [N m]; the mean branch
    ``(T_up + T_down) / 2`` (the assist characteristic), the width ``T_up - T_down`` (its hysteresis,
    signed) and the on-centre gradient of the mean branch [N m/rad] (least squares over
    ``|theta| < centre_window``)."""
    from studies.vehicle.common import hand_torque

    A, rate = ch.amplitude, ch.rate
    theta, omega = triangle(A, rate)
    t_fall = A / rate  # the falling branch from +A starts here, the rising one from -A at 3 A / rate
    duration = 5.0 * A / rate
    pp = bench_plant(plant, load)
    v = load.vehicle_speed
    ts = simulate(
        pp,
        law,
        duration,
        lambda t: {"theta_ref": theta(t), "omega_ref": omega(t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        "angle",
        integ.options(),
        label=f"characteristic {law.name}",
    )
    t, th = ts.t, ts["theta_sw"]
    T = hand_torque(ts, pp)
    down = (t >= t_fall) & (t < 3.0 * t_fall)
    up = t >= 3.0 * t_fall
    grid = np.linspace(-0.95 * A, 0.95 * A, ch.grid)
    T_down = np.interp(grid, th[down][::-1], T[down][::-1])
    T_up = np.interp(grid, th[up], T[up])
    mean = 0.5 * (T_up + T_down)
    near = np.abs(grid) < ch.centre_window
    gradient = float(np.polyfit(grid[near], mean[near], 1)[0]) if near.sum() >= 2 else float("nan")
    metrics = {
        "characteristic_width_at_zero_angle": float(np.interp(0.0, grid, T_up - T_down)),
        "on_centre_gradient": gradient,
        "characteristic_range": float(np.ptp(mean)),
    }
    return TestResult.of(ts.meta, metrics, {"theta": grid, "T_mean": mean, "T_up": T_up, "T_down": T_down})


def characteristic_deviation(r: TestResult, ref: TestResult) -> float:
    """RMS difference of the mean branches over the ramp, as a share of the reference's range [1].

    The range is the torque the reference's mean branch spans from the centre to the ramp's end,
    ``max |T_mean,ref|`` (the characteristic is odd: half its peak-to-peak). Of the peak-to-peak the
    same deviation is half as large; measured on the default set (ramp +-10 deg, 5 MN/m): the map
    3.8 %, the map without its deadband 23 %, the map with its assist doubled 17 %.
    """
    d = r.series["T_mean"] - ref.series["T_mean"]
    return float(np.sqrt(np.mean(d * d)) / max(float(np.max(np.abs(ref.series["T_mean"]))), 1e-300))


# ---------------------------------------------------------------------- the vehicle at speed, hands off
@dataclass(frozen=True)
class VehicleRelease:
    """Hands-off release ("free control") on the single-track vehicle at each of ``speeds``.

    ``turn``: the driver torque rises (half-cosine over ``t_ramp``) to the torque that holds a
    steady turn at ``lateral_acceleration`` (searched, :func:`studies.vehicle.common.find_amplitude`)
    and is released at ``t_release``. ``pulse``: a torque pulse ``pulse_torque`` of ``t_pulse``
    (half-sine) from straight ahead. After the release, over ``after`` seconds: the wheel's
    overshoot past centre (of the angle at the release, or of the pulse's peak angle), the damping
    ratio of the return (the second-order one of that overshoot, ``zeta = -ln(OS) / sqrt(pi^2 +
    ln(OS)^2)``; 1 without overshoot), the yaw-rate overshoot, the angle friction holds the wheel at
    (the mean over the last ``tail``), the time to settle within ``band`` of the starting angle
    around it, and the residual oscillation over the last ``tail``.
    """

    speeds: tuple = array_param("m/s", "vehicle speeds", gt=0)
    lateral_acceleration: float = param("m/s^2", "steady lateral acceleration of the turn", gt=0)
    t_ramp: float = param("s", "rise of the holding torque", gt=0)
    t_release: float = param("s", "release time of the turn", gt=0)
    search_tolerance: float = param("1", "relative tolerance of the turn's lateral acceleration", gt=0, lt=1)
    search_runs: int = int_param("runs of the torque search at most", ge=1)
    pulse_torque: float = param("N*m", "peak of the torque pulse", gt=0)
    t_pulse: float = param("s", "duration of the half-sine torque pulse", gt=0)
    after: float = param("s", "time analysed after the release or the pulse", gt=0)
    band: float = param("1", "settling band, share of the starting angle", gt=0, lt=1)
    tail: float = param("s", "window of the residual oscillation", gt=0)


def damping_of_overshoot(overshoot: float) -> float:
    """The damping ratio [1] of the second-order system with this overshoot [1] (1 without one)."""
    if overshoot <= 0.0:
        return 1.0
    x = math.log(min(overshoot, 1.0))
    return float(max(0.0, -x / math.sqrt(math.pi**2 + x * x)))


def _release_metrics(t: np.ndarray, th: np.ndarray, om: np.ndarray, r: np.ndarray, t0: float, th0: float,
                     vr: VehicleRelease, lc: LimitCycle) -> dict[str, float]:  # fmt: skip
    after = t >= t0
    ta, tha, ra = t[after] - t0, th[after], r[after]
    sgn = 1.0 if th0 >= 0 else -1.0
    overshoot = max(0.0, -sgn * float(np.min(sgn * tha))) / max(abs(th0), 1e-300)
    r0 = float(ra[np.argmax(np.abs(ra))]) if ra.size else 0.0
    rs = 1.0 if r0 >= 0 else -1.0
    yaw_overshoot = max(0.0, -rs * float(np.min(rs * ra))) / max(abs(r0), 1e-300)
    end = float(np.mean(tha[ta >= ta[-1] - vr.tail]))
    outside = np.abs(tha - end) > vr.band * abs(th0)
    settle = float(ta[np.flatnonzero(outside)[-1]]) if outside.any() else 0.0
    residual, _, lcyc = sustained(ta, tha, om[after], float(ta[-1]), vr.tail, lc)
    return {
        "theta_0": th0,
        "offset": end,
        "overshoot": overshoot,
        "damping": damping_of_overshoot(overshoot),
        "yaw_rate_overshoot": yaw_overshoot,
        "settling": settle,
        "residual": residual,
        "limit_cycle": float(lcyc),
    }


def bracketed_search(run: Any, target: float, first: float, tolerance: float, runs: int) -> Any:
    """The run whose response ``y`` meets ``target`` within ``tolerance`` (relative), searched over an input
    ``x`` whose response rises with it: ``run(x) -> (time series, y)``.

    The friction of the column makes the response a step-like function of the input near its breakaway,
    so no proportional correction is used: the input grows (times 1.5) or shrinks until the target is
    bracketed, then regula falsi with the Illinois modification; at most ``runs`` runs, the closest one
    returned.
    """
    best = None
    lo = hi = None  # (x, y - target)
    x = first
    for _ in range(runs):
        ts, y = run(x)
        err = y - target
        if best is None or abs(err) < abs(best[1]):
            best = (ts, err)
        if abs(err) <= tolerance * abs(target):
            break
        if err < 0:
            lo = (x, err) if lo is None or x > lo[0] else lo
        else:
            hi = (x, err) if hi is None or x < hi[0] else hi
        if lo is None:
            x = hi[0] / 1.5
        elif hi is None:
            x = lo[0] * 1.5
        else:  # regula falsi between the bracket's ends
            x = lo[0] - lo[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
            if err < 0 and lo[0] == x:
                hi = (hi[0], 0.5 * hi[1])
    assert best is not None
    return best[0]


def holding_torque_guess(plant: Any, speed: float, a_y: float) -> float:
    """The driver torque [N m] of a steady turn at ``a_y`` [m/s^2] with the shipped map and no friction:
    ``T + B(T, v) = T_man(a_y)`` (the column's static balance; :func:`studies.vehicle.common.manual_torque`),
    the first guess of the turn's torque search."""
    from scipy.optimize import brentq

    from controllers import standard_map
    from studies.vehicle import common as vehicle_common

    mp = standard_map.load_params()
    T_man = float(vehicle_common.manual_torque(plant, speed, np.array([a_y]))[0])
    return float(brentq(lambda T: T + float(standard_map.boost(T, speed, mp.boost)) - T_man, 0.0, T_man))


def vehicle_release(plant: Any, law: AssistLaw, speed: float, kind: str, vr: VehicleRelease, lc: LimitCycle,
                    integ: Integration) -> TestResult:  # fmt: skip
    """The hands-off release at ``speed`` [m/s] from a steady turn (``kind = "turn"``) or after a torque
    pulse (``"pulse"``): :class:`VehicleRelease`'s metrics and the traces after the release."""
    from studies.vehicle import common as vehicle_common

    opts = integ.options()
    if kind == "pulse":

        def T(t: np.ndarray) -> np.ndarray:
            return np.where(t < vr.t_pulse, vr.pulse_torque * np.sin(np.pi * t / vr.t_pulse), 0.0)

        ts = vehicle_common.run_torque(plant, law, speed, vr.t_pulse + vr.after, T, opts, f"pulse {law.name}")
        th = ts["theta_sw"]
        th0 = float(th[np.argmax(np.abs(th))])  # the pulse's peak angle
        sel = ts.t >= ts.t[np.argmax(np.abs(th))]
        t_from = float(ts.t[sel][0])
    elif kind == "turn":

        def run(A: float):
            def T(t: np.ndarray) -> np.ndarray:
                return np.where(t < vr.t_release, half_cosine(t, A, vr.t_ramp), 0.0)

            ts = vehicle_common.run_torque(
                plant, law, speed, vr.t_release + vr.after, T, opts, f"turn {law.name} {speed * 3.6:.0f} km/h"
            )
            return ts, float(np.interp(vr.t_release, ts.t, ts["a_y"]))

        first = holding_torque_guess(plant, speed, vr.lateral_acceleration)
        ts = bracketed_search(run, vr.lateral_acceleration, first, vr.search_tolerance, vr.search_runs)
        t_from = vr.t_release
        th0 = float(np.interp(t_from, ts.t, ts["theta_sw"]))
    else:
        raise ValueError(f"release kind must be 'turn' or 'pulse', got {kind!r}")
    t, th, om, r = ts.t, ts["theta_sw"], ts["omega_sw"], ts["omega_z"]
    m = _release_metrics(t, th, om, r, t_from, th0, vr, lc)
    after = t >= t_from
    return TestResult.of(ts.meta, m, {"t": t[after] - t_from, "theta": th[after], "omega_z": r[after]})


# --------------------------------------------------------------------------------- hands on: the arms
def arm_hold(
    plant: Any, law: AssistLaw, arm: Any, load: BenchLoad, lc: LimitCycle, integ: Integration, chatter: Any
) -> TestResult:
    """The hold with the driver's arms on the wheel (:func:`studies.compare.scenario.arm_plant`): the
    commanded angle rises (half-cosine over ``t_ramp``) to ``hold_angle`` and holds to
    ``hold_duration``; over the last ``tail``: the angle's median swing and limit cycle, and the band
    RMS of torque, current and angle (:func:`bands`)."""
    from studies.compare.scenario import arm_plant

    pp = bench_plant(arm_plant(plant, arm), load)
    v = load.vehicle_speed

    def theta(t: np.ndarray) -> np.ndarray:
        return half_cosine(t, arm.hold_angle, arm.t_ramp)

    def omega(t: np.ndarray) -> np.ndarray:
        x = np.clip(np.asarray(t, float) / arm.t_ramp, 0.0, 1.0)
        return np.where(t < arm.t_ramp, 0.5 * np.pi / arm.t_ramp * arm.hold_angle * np.sin(np.pi * x), 0.0)

    ts = simulate(
        pp,
        law,
        arm.hold_duration,
        lambda t: {"theta_ref": theta(t), "omega_ref": omega(t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        "angle",
        integ.options(),
        label=f"arm hold {law.name}",
    )
    t, th, om = ts.t, ts["theta_sw"], ts["omega_sw"]
    residual, rev, lcyc = sustained(t, th, om, float(t[-1]), arm.tail, lc)
    m = {"residual": residual, "reversals": rev, "limit_cycle": float(lcyc)}
    m.update(bands(ts, float(t[-1]) - arm.tail, chatter))
    tail = t >= t[-1] - arm.tail
    series = {"t": t[tail], "theta": th[tail], "T_tb": ts["T_tb"][tail], "i_m": ts["i_m"][tail]}
    return TestResult.of(ts.meta, m, series)


def arm_weave(plant: Any, law: AssistLaw, arm: Any) -> TestResult:
    """The on-centre weave with the driver's arms on the wheel: :func:`weave` on
    :func:`studies.compare.scenario.arm_plant`."""
    from studies.compare.scenario import arm_plant

    return weave(arm_plant(plant, arm), law)


DEGRADED = "degraded"  # the output a law with a monitor raises when it degrades (controllers.degrade)


def fault_run(
    p: Any, law: AssistLaw, fs: Any, kind: str | None, load: BenchLoad, integ: Integration, di_max: float
) -> TestResult:
    """The sine steer of :class:`studies.compare.scenario.Faults` with the fault ``kind`` from
    ``fault_time`` (None: no fault, the reference run), the law on an ECU whose readings carry it
    (:func:`controllers.ecu_effects.on_ecu`).

    Metrics after the fault: ``detected`` (1 when the law's ``degraded`` output rose; NaN for a law
    without a monitor), ``t_detect`` [s] from the fault to it, ``di_step`` [A] the largest change
    of the current target from one ECU sample to the next and ``rate_ok`` (1 when it is within
    ``di_max T_s``, ``di_max`` [A/s] the power stage's current-rate limit); the traces ``t`` [s] and
    ``T_tb`` [N m] for the torque transient against the run without the fault.
    """
    from controllers.ecu_effects import on_ecu

    run_law = law if kind is None else on_ecu(law, fs.errors(kind))
    w = 2.0 * math.pi * fs.frequency
    v = load.vehicle_speed
    ts = simulate(
        bench_plant(p, load),
        run_law,
        fs.duration,
        lambda t: {"T_drv": fs.amplitude * np.sin(w * t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        options=integ.options(),
        label=f"fault {kind or 'none'} {law.name}",
    )
    t = ts.t
    after = t >= fs.fault_time
    i = ts["ctrl.i_tgt"]
    steps = np.abs(np.diff(i))[after[1:]]
    di_step = float(np.max(steps)) if steps.size else 0.0
    Ts = law.model.Ts
    metrics: dict[str, float] = {"di_step": di_step, "rate_ok": float(di_step <= di_max * Ts * (1 + 1e-9))}
    name = f"ctrl.{DEGRADED}"
    if DEGRADED in law.model.output_names:
        hit = np.flatnonzero(after & (ts[name] > 0.5))
        metrics["detected"] = float(hit.size > 0)
        metrics["t_detect"] = float(t[hit[0]] - fs.fault_time) if hit.size else math.nan
    else:
        metrics["detected"], metrics["t_detect"] = math.nan, math.nan
    return TestResult.of(ts.meta, metrics, {"t": t, "T_tb": ts["T_tb"]})
