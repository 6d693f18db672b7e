"""The active damping and return (:mod:`controllers.active_damping`): its filter, driver-torque
estimate and hands-off confidence against closed forms, the describing function against the
energy a Coulomb torque takes per cycle, and the block sized for the static law on the full plant."""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from controllers import active_damping

TS = 1e-3  # s
J_SW, K_TB = 0.04, 143.0  # kg m^2, N m/rad: a wheel on its torsion bar
AD_ON = active_damping.ActiveDamping(
    v_veh=(0.0, 30.0), K_ad=(2.0, 4.0), K_ret=(0.0, 10.0), J_sw=J_SW, k_tb=K_TB, T_window=0.3,
    f_hands_off=2.0, f_drv=15.0,
)  # fmt: skip


def _filter(u: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    y = yd = 0.0
    out = []
    for uk in u:
        y, yd, ydd = active_damping.filter_step(y, yd, float(uk), f, TS)
        out.append((float(y), float(yd), float(ydd)))
    return tuple(np.array(c) for c in zip(*out, strict=True))


def test_the_filter_passes_a_constant_and_differentiates_a_ramp() -> None:
    """DC gain 1 with no rate; for the sampled ramp ``u = b t`` the filtered rate settles to ``b``
    and the output lags by ``2 b / w`` (a critically damped pair) less the half sample by which the
    samples, held over each period, lead the ramp they hold."""
    n = 2000
    t = np.arange(n) * TS
    y, yd, _ = _filter(np.full(n, 3.0), 15.0)
    assert y[-1] == pytest.approx(3.0, rel=1e-9) and abs(yd[-1]) < 1e-9
    b = 5.0
    y, yd, _ = _filter(b * t, 15.0)
    w = 2 * math.pi * 15.0
    assert yd[-1] == pytest.approx(b, rel=1e-3)
    assert b * t[-1] - y[-1] == pytest.approx(2 * b / w - b * TS / 2, rel=1e-3)


def _estimate(
    T_tb: np.ndarray, theta_c: np.ndarray, omega_c: np.ndarray, ad: active_damping.ActiveDamping = AD_ON
):
    xc = SimpleNamespace(w_sw_f=0.0, w_sw_fd=0.0, T_tb_f=0.0, T_tb_fd=0.0, c_ho=0.0)
    prev = T_tb[0]
    rows = []
    for T, th, om in zip(T_tb, theta_c, omega_c, strict=True):
        nxt, out, T_ad = active_damping.step(xc, T, (T - prev) / TS, th, om, 0.0, ad, TS)
        prev = T
        rows.append({k: float(v) for k, v in out.items()})
        xc = SimpleNamespace(**{k: float(v) for k, v in nxt.items()})
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_the_driver_torque_estimate_cancels_the_wheel_ringing_and_reads_a_held_torque() -> None:
    """Hands off, the wheel rings on its torsion bar at ``sqrt(k_tb / J_sw)`` against a still column:
    ``T_tb = A sin(w t)`` is then all inertial torque and the estimate stays near 0 (within 5 % of
    A once the filter has settled). A driver holding 2 N m on a still wheel reads 2 N m."""
    n = 1500
    t = np.arange(n) * TS
    w = math.sqrt(K_TB / J_SW)  # 9.5 Hz
    A = 1.5
    zero = np.zeros(n)
    est = _estimate(A * np.sin(w * t), zero, zero)["T_drv_hat"]
    tail = t > 0.5
    assert np.max(np.abs(est[tail])) < 0.05 * A
    held = _estimate(np.full(n, 2.0), zero, zero)["T_drv_hat"]
    assert held[-1] == pytest.approx(2.0, rel=1e-6)


def test_the_hands_off_confidence_rises_with_its_time_constant_and_drops_at_once() -> None:
    """Inside the window (T_drv = 0) the confidence follows ``1 - (1 - l)^k`` from 0; a driver
    torque of three windows takes it to ``exp(-9)`` at once."""
    n = 600
    zero = np.zeros(n)
    c = _estimate(zero, zero, zero)["hands_off"]
    l_c = 1 - math.exp(-2 * math.pi * AD_ON.f_hands_off * TS)
    k = np.arange(1, n + 1)
    assert c == pytest.approx(1 - (1 - l_c) ** k, rel=1e-9)
    T = np.where(np.arange(n) < 400, 0.0, 3 * AD_ON.T_window)
    c = _estimate(T, zero, zero, active_damping.ActiveDamping(**{**AD_ON.__dict__, "f_drv": 200.0}))[
        "hands_off"
    ]
    assert c[399] > 0.9 and c[460] < 1e-3


def test_the_damping_acts_by_speed_and_against_the_motion() -> None:
    """``T_ad = -c (K_ad(v) omega + K_ret(v) theta)``: at 15 m/s, halfway in the tables, with c = 1
    (the filter settled on the steady wheel speed, so the driver-torque estimate is 0)."""
    xc = SimpleNamespace(w_sw_f=2.0, w_sw_fd=0.0, T_tb_f=0.0, T_tb_fd=0.0, c_ho=1.0)
    big = active_damping.ActiveDamping(**{**AD_ON.__dict__, "f_hands_off": 1e6})
    _, out, T_ad = active_damping.step(xc, 0.0, 0.0, 0.1, 2.0, 15.0, big, TS)
    assert float(out["hands_off"]) == pytest.approx(1.0)
    assert float(T_ad) == pytest.approx(-(3.0 * 2.0 + 5.0 * 0.1))


def test_the_block_is_symbolic_in_its_parameters() -> None:
    """The law compiles the block with its parameters as symbols: the same numbers as the floats."""
    sym = active_damping.ActiveDamping(*[ca.SX.sym(n) for n in ("v0", "v1")][:0], **{
        "v_veh": (0.0, 30.0), "K_ad": (ca.SX.sym("Ka0"), ca.SX.sym("Ka1")), "K_ret": (0.0, 10.0),
        "J_sw": ca.SX.sym("J"), "k_tb": ca.SX.sym("k"), "T_window": ca.SX.sym("Tw"),
        "f_hands_off": ca.SX.sym("fh"), "f_drv": ca.SX.sym("fd"),
    })  # fmt: skip
    x = ca.SX.sym("x", 5)
    xc = SimpleNamespace(w_sw_f=x[0], w_sw_fd=x[1], T_tb_f=x[2], T_tb_fd=x[3], c_ho=x[4])
    nxt, out, T_ad = active_damping.step(xc, 0.2, 1.0, 0.05, 0.7, 10.0, sym, TS)
    params = [sym.K_ad[0], sym.K_ad[1], sym.J_sw, sym.k_tb, sym.T_window, sym.f_hands_off, sym.f_drv]
    f = ca.Function("f", [x, *params], [T_ad, nxt["c_ho"]])
    x0 = [0.1, 0.0, 0.2, 0.0, 0.5]
    names = ("w_sw_f", "w_sw_fd", "T_tb_f", "T_tb_fd", "c_ho")
    num = active_damping.step(
        SimpleNamespace(**dict(zip(names, x0, strict=True))), 0.2, 1.0, 0.05, 0.7, 10.0, AD_ON, TS
    )
    got = f(x0, 2.0, 4.0, J_SW, K_TB, 0.3, 2.0, 15.0)
    assert float(got[0]) == pytest.approx(float(num[2]), rel=1e-12)
    assert float(got[1]) == pytest.approx(float(num[0]["c_ho"]), rel=1e-12)


def test_the_describing_damping_takes_the_coulomb_torques_energy_per_cycle() -> None:
    """Over one cycle of ``theta = A sin(w t)`` a Coulomb torque ``T_c`` takes ``4 T_c A`` and a
    damper ``c`` takes ``pi c w A^2``: with ``c = c_eq`` the two are equal."""
    T_c, A, half = 0.7, 0.05, 0.2
    w = math.pi / half
    c = active_damping.describing_damping(T_c, half, A)
    t = np.linspace(0, 2 * math.pi / w, 200001)
    om = A * w * np.cos(w * t)
    coulomb = np.trapezoid(T_c * np.sign(om) * om, t)
    viscous = np.trapezoid(c * om * om, t)
    assert coulomb == pytest.approx(4 * T_c * A, rel=1e-4)
    assert viscous == pytest.approx(coulomb, rel=1e-4)


@pytest.fixture(scope="module")
def static_pair():
    """The static law as its design gives it (with the block) and the same law with the block
    switched off (the nominal sensors of compare)."""
    import dataclasses

    from controllers import design as bench_design
    from controllers import production, registry
    from plant.ceps import load_params
    from studies.compare import compare as comparison
    from studies.compare.scenario import with_noise

    sc = comparison.STUDY.scenario({"weave": "no"})
    p = with_noise(load_params(), sc.sensors)
    damped = registry.design("static", p, bench_design.load_options())
    plain = damped.law.spec.law(
        production.with_damping(damped.law.params, active_damping.off(p)), damped.law.name
    )
    return p, sc, dataclasses.replace(damped, law=plain, params=plain.params), damped


def test_the_damped_static_law_returns_hands_off_no_worse_than_the_map(static_pair) -> None:
    """Sized on the design model, on the full plant the damped static law's hands-off overshoot is at
    most the map's on the bench and on the vehicle at 100 and 140 km/h (undamped it overshoots
    more than the map at all three), and at 3 N m, 1 Hz it keeps at least 80 % of the undamped
    law's friction removal (the block acts hands off only)."""
    from controllers import standard_map
    from plant.friction import frictionless
    from studies.compare import bench, score
    from studies.compare import compare as comparison

    p, sc, d, damped = static_pair
    mp = standard_map.law()
    ho = lambda lw: bench.hands_off(  # noqa: E731
        p, lw, sc.hands_off, sc.lissajous.load, sc.limit_cycle, sc.integration, "hands-off"
    ).metrics["overshoot"]
    veh = lambda lw, v: bench.vehicle_release(  # noqa: E731
        p, lw, v, "pulse", sc.vehicle, sc.limit_cycle, sc.integration
    ).metrics["overshoot"]
    for case in (ho, lambda lw: veh(lw, 100 / 3.6), lambda lw: veh(lw, 140 / 3.6)):
        os_map, os_plain, os_damped = case(mp), case(d.law), case(damped.law)
        assert os_plain > os_map
        assert os_damped <= os_map + 1e-3
    L = sc.lissajous
    H = lambda pp, lw: comparison.friction_width(  # noqa: E731
        bench.lissajous(pp, lw, L.old_amplitude, L.old_frequency, L.settle, L.periods, L.load, sc.integration)
    )
    H_map, H_ref = H(p, mp), H(frictionless(p, sc.frictionless_scale), mp)
    plain = score.removed(H(p, d.law), H_map, H_ref)
    assert score.removed(H(p, damped.law), H_map, H_ref) >= 0.8 * plain
    assert damped.report["active_damping"]["speeds"][0]["K_ad"] > 0
