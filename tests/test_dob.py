"""The disturbance-observer law (:mod:`controllers.dob`) against closed forms, the design model's
column and the full plant.

The Q filter against scipy's own frequency response and group delay; the nominal inverse against
the components' inertias reflected by hand; a step of the disturbance on the design model's rigid
column estimated (open loop) and rejected (fed back) with the Q filter's step response; the
observer's noise at rest against a simulation of the sensors' noise; the designed bandwidth
against the margins of ``controllers/params/design.toml``; the share of friction removed on a
reduced grid of the comparison's Lissajous bench and no limit cycle in the hands-off return; the
monitor tripping on a stuck torque sensor (:mod:`controllers.ecu_effects`) with the fallback's
current steps inside the current-rate limit.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy import signal

from ceps_ctrl.model import Vars
from controllers import dob, ecu_effects, registry
from controllers.design import load_options
from plant import lumped_column
from plant.ceps import load_params
from plant.friction import frictionless
from studies.compare import bench, score
from studies.compare import compare as comparison
from studies.compare.scenario import with_noise
from studies.runner import simulate
from studies.standard.lissajous import bench_plant

TS = 1e-3  # s, the ECU sample of controllers/params/standard_map.toml


# ------------------------------------------------------------------------------ the Q filter
@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("f_Q", [5.0, 20.0, 80.0])
def test_the_q_filter_passes_dc_and_is_3_db_down_at_its_bandwidth(order: int, f_Q: float) -> None:
    """The cascade ``((1 - a) / (1 - a z^-1))^n`` built as polynomials and evaluated by scipy:
    gain 1 at DC, ``1/sqrt(2)`` at ``f_Q``; its group delay at low frequency ``n a T_s / (1 - a)``."""
    a = dob.stage_pole(f_Q, order, TS)
    assert 0.0 < a < 1.0
    num = [(1.0 - a) ** order]
    den = np.poly(np.full(order, a))
    _, H = signal.freqz(num, den, worN=[0.0, f_Q], fs=1.0 / TS)
    assert abs(H[0]) == pytest.approx(1.0, abs=1e-9)
    assert abs(H[1]) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)
    _, gd = signal.group_delay((num, den), w=[0.01 * f_Q], fs=1.0 / TS)
    assert gd[0] * TS == pytest.approx(dob.group_delay(f_Q, order, TS), rel=1e-3)
    np.testing.assert_allclose(dob.response(np.array([0.0, f_Q]), f_Q, order, TS), H, rtol=1e-9)


# ------------------------------------------------------------------------------ the nominal inverse
def test_the_nominal_column_is_the_design_models_rigid_column() -> None:
    """``J_c = J_ww + n_w^2 (J_m + J_wg) + J_u1 + J_u2 + J_p + m_r r_p^2`` (Cardan ratios 1 on centre,
    the rack through the pinion radius), by hand from the components; ``B_c`` the lumped friction's
    viscous part."""
    p = load_params()
    w, s, rp = p.worm, p.intermediate_shaft, p.rack_pinion
    J_hand = w.J_ww + w.n_w**2 * (p.motor.J_m + w.J_wg) + s.J_u1 + s.J_u2 + rp.J_p + rp.m_r * rp.r_p**2
    friction = dataclasses.replace(_friction(p), b=0.123)
    nom = dob.nominal_column(p, friction)
    assert nom.J_c == pytest.approx(J_hand, rel=1e-2)
    assert nom.B_c == 0.123


def _friction(p):
    ff = load_options().friction_fit
    return lumped_column.fit(p, ff.rates, ff.assist, ff.load_rate)[0]


@functools.cache
def _map():
    """The shipped map's parameters (its sample rate, gear ratio, motor constant)."""
    return registry.get("map").design(load_params(), load_options()).params


def _observer_states(order: int) -> dict[str, float]:
    names = ("theta_m_prev", "w_prev", "p_prev") + tuple(f"q_{k}{i + 1}" for k in "dw" for i in range(order))
    return dict.fromkeys(names, 0.0)


def _column_run(nom: dob.NominalColumn, f_Q: float, order: int, feed_back: bool, n: int, k0: int, D: float):
    """The rigid column ``J_c w' + B_c w = P - d`` (exact between samples, ``P`` held), a step of ``d``
    to ``D`` [N m] at sample ``k0``; the observer of :func:`controllers.dob.disturbance` reads its
    motor angle and torque; with ``feed_back`` the motor torque is ``P = d_hat`` of the last sample.
    Returns ``d_hat`` per sample and the torque ``d - P`` left on the column [N m]."""
    mp = _map()
    a = dob.stage_pole(f_Q, order, TS)
    xc = _observer_states(order)
    theta, w, P = 0.0, 0.0, 0.0
    lam = nom.B_c / nom.J_c
    d_hat, left = np.zeros(n), np.zeros(n)
    for k in range(n):
        m = Vars({"theta_m_s": mp.n_w * theta, "T_tb_s": 0.0, "i_m_s": P / (mp.n_w * mp.k_t)})
        nxt: dict[str, float] = {}
        d_hat[k], _, _ = dob.disturbance(Vars(xc), m, mp, nom, a, order, nxt)
        xc = {**xc, **{key: float(v) for key, v in nxt.items()}, "theta_m_prev": mp.n_w * theta}
        P = d_hat[k] if feed_back else 0.0
        d = D if k >= k0 else 0.0
        left[k] = d - P
        w_inf = (P - d) / nom.B_c
        e = math.exp(-lam * TS)
        theta += w_inf * TS + (w - w_inf) * (1.0 - e) / lam
        w = w_inf + (w - w_inf) * e
    return d_hat, left


def _q_step(f_Q: float, order: int, n: int, k0: int) -> np.ndarray:
    """The Q filter's response to a unit step at sample ``k0`` (scipy's lfilter)."""
    a = dob.stage_pole(f_Q, order, TS)
    x = (np.arange(n) >= k0).astype(float)
    return signal.lfilter([(1.0 - a) ** order], np.poly(np.full(order, a)), x)


@pytest.mark.parametrize("order", [1, 2])
def test_a_step_disturbance_is_estimated_and_rejected_with_the_q_filters_step_response(order: int) -> None:
    """On the design model's column: the estimate follows Q's step response one sample late (the
    inverse model's central differences sit at the last sample), within 5 % of the step; fed back
    as motor torque, the torque left on the column is ``(1 - Q)`` of the step, one sample late
    as the estimate, and below 2 % of it after five half windows."""
    p = load_params()
    nom = dob.NominalColumn(J_c=lumped_column.column_inertia(p), B_c=0.05)
    f_Q, n, k0, D = 10.0, 400, 50, 2.0
    d_hat, _ = _column_run(nom, f_Q, order, False, n, k0, D)
    np.testing.assert_allclose(d_hat, D * _q_step(f_Q, order, n, k0 + 1), atol=0.05 * D)
    _, left = _column_run(nom, f_Q, order, True, n, k0, D)
    np.testing.assert_allclose(left[k0:], D * (1.0 - _q_step(f_Q, order, n, k0 + 1))[k0:], atol=0.05 * D)
    settled = k0 + int(5.0 * dob.half_window(dob.stage_pole(f_Q, order, TS), order, TS) / TS)
    assert np.max(np.abs(left[settled:])) < 0.02 * D


def test_the_noise_at_rest_is_the_sensors_noise_through_the_observer() -> None:
    """White noise on the motor angle, torque and current through :func:`controllers.dob.disturbance`
    at rest: the estimate's standard deviation is :func:`controllers.dob.noise_at_rest` (10 %)."""
    p = load_params()
    mp = _map()
    nom = dob.NominalColumn(J_c=lumped_column.column_inertia(p), B_c=0.05)
    q = dob.QFilter(order=2, f_Q=20.0)
    a = dob.stage_pole(q.f_Q, q.order, TS)
    s = p.sensors
    rng = np.random.default_rng(1)
    n = 12000
    th = rng.normal(0.0, 1.0, n) * math.sqrt(s.theta_m.noise_std**2 + s.theta_m.quant**2 / 12)
    T = rng.normal(0.0, 1.0, n) * math.sqrt(s.T_tb.noise_std**2 + s.T_tb.quant**2 / 12)
    i = rng.normal(0.0, 1.0, n) * math.sqrt(s.i_m.noise_std**2 + s.i_m.quant**2 / 12)
    xc = _observer_states(q.order)
    d_hat = np.zeros(n)
    for k in range(n):
        nxt: dict[str, float] = {}
        d_hat[k], _, _ = dob.disturbance(
            Vars(xc), Vars({"theta_m_s": th[k], "T_tb_s": T[k], "i_m_s": i[k]}), mp, nom, a, q.order, nxt
        )
        xc = {**xc, **nxt, "theta_m_prev": th[k]}
    assert np.std(d_hat[1000:]) == pytest.approx(dob.noise_at_rest(p, mp, nom, q), rel=0.1)


# ------------------------------------------------------------------------------ the design, on the plant
@pytest.fixture(scope="module")
def scenario():
    return comparison.STUDY.scenario({"weave": "no"})


@pytest.fixture(scope="module")
def designed(scenario):
    p = with_noise(load_params(), scenario.sensors)
    return p, comparison.designs(p, ("map", "dob"), load_options(), False)


def test_the_designed_bandwidth_is_the_largest_candidate_meeting_noise_and_margins(designed) -> None:
    """Every larger candidate of the tuning failed the noise bound or the margins; the chosen one is
    stable at every point of ``all_margins`` (rest, presliding, sliding; broken at the torque sensor
    and at the current command) with the phase and gain margins of ``design.toml``."""
    _, des = designed
    d = des["dob"]
    pts = load_options().points
    f_Q = d.params.q.f_Q
    rows = {r["f_Q"]: r for r in d.report["q_filter_tried"]}
    chosen = rows[f_Q]
    assert chosen["all_stable"] and chosen["margins_pass"] and not chosen["hunting"]
    assert chosen["pm_min_deg"] >= math.degrees(pts.pm_min) and chosen["gm_min_db"] >= pts.gm_min_db
    assert chosen["noise"] <= dob.SPEC.tuning.load().noise_max
    assert all(not r.get("margins_pass") for f, r in rows.items() if f > f_Q)
    assert d.report["margins"]["pass"]


def _removed(p, law, map_law, sc, A: float, f: float) -> float:
    L = sc.lissajous

    def H(pp, lw):
        r = bench.lissajous(pp, lw, A, f, L.settle, L.periods, L.load, sc.integration)
        return comparison.friction_width(r)

    return score.removed(H(p, law), H(p, map_law), H(frictionless(p, sc.frictionless_scale), map_law))


def test_the_dob_removes_60_percent_at_3_n_m_without_limit_cycle(designed, scenario) -> None:
    """The median over 3 N m x 0.5, 1, 2 Hz of the share removed is at least 60 % (the comparison's
    whole grid gives less: at 1 N m the friction size is hardly measured); the hands-off return and
    the hold through centre do not cycle and the monitor stays quiet."""
    p, des = designed
    sc = scenario
    law, map_law = des["dob"].law, des["map"].law
    shares = [_removed(p, law, map_law, sc, 3.0, f) for f in (0.5, 1.0, 2.0)]
    assert np.median(shares) >= 0.60, shares
    ho = bench.hands_off(p, law, sc.hands_off, sc.lissajous.load, sc.limit_cycle, sc.integration, "hands-off")
    rh = bench.ramp_hold(p, law, sc.ramp_hold, sc.hold_load, sc.limit_cycle, sc.integration, "ramp-hold")
    assert ho.ok and rh.ok
    assert not ho.metrics["limit_cycle"] and not rh.metrics["limit_cycle"]
    assert ho.counters["degraded"] == 0 and rh.counters["degraded"] == 0


@pytest.mark.parametrize("fault", ["stuck", "offset"])
def test_the_monitor_trips_on_a_torque_sensor_fault_within_the_rate_limit(designed, scenario, fault) -> None:
    """The torque sensor freezes (or its reading steps by 1 N m) at 1.5 s of a 3 N m, 1 Hz sine: no
    trip before, a trip within 0.5 s after (the torsion bar's twist no longer matches the reading),
    and no step of the current target beyond ``di_max T_s`` (the offset steps the boost at once)."""
    p, des = designed
    law = des["dob"].law
    error = {"stuck": {"stuck": 1.0}, "offset": {"fault_offset": 1.0}}[fault]
    stuck = dataclasses.replace(ecu_effects.NO_ERROR, fault_time=1.5, **error)
    faulty = ecu_effects.on_ecu(law, ecu_effects.errors(T_tb_s=stuck))
    L = scenario.lissajous
    w = 2.0 * math.pi
    ts = simulate(
        bench_plant(p, L.load), faulty, 3.0,
        lambda t: {"T_drv": 3.0 * np.sin(w * t), "F_ld": 0.0 * t, "v_veh": 0.0 * t},
        "torque", scenario.integration.options(),
    )  # fmt: skip
    t, deg = ts.t, ts["ctrl.degraded"]
    assert np.max(deg[t < 1.5]) == 0.0
    assert np.max(deg[(t > 1.5) & (t < 2.0)]) == 1.0
    i = ts["ctrl.i_tgt"]
    sel = t > 1.5
    di = np.abs(np.diff(i[sel])) / np.maximum(np.diff(t[sel]), TS)
    assert np.max(di) <= law.params.map.di_max * (1.0 + 1e-6)


def test_the_compiled_law_equals_its_python_form_and_its_toml(designed, tmp_path) -> None:
    """The sensor samples of a closed-loop run (through a reversal and the observer's windows)
    replayed through the law's Python form (plain floats) give the compiled outputs to 1e-9
    (relative above 1, in each output's SI unit); the law written as TOML and read back by
    ``controllers.registry.load`` has the same parameter vector."""
    from ceps_ctrl import params

    p, des = designed
    law = des["dob"].law
    ts = simulate(
        bench_plant(p, comparison.STUDY.scenario({"weave": "no"}).lissajous.load), law, 0.6,
        lambda t: {"T_drv": 3.0 * np.sin(2 * math.pi * 2.0 * t), "F_ld": 0 * t, "v_veh": 0 * t},
    )  # fmt: skip
    m = law.model
    xc = dict(zip(m.state_names, law.xc0(), strict=True))
    worst = 0.0
    for k in range(len(ts.t)):
        xc, y = m.step(xc, {n: float(ts[n][k]) for n in m.input_names}, law.params)
        for n in m.output_names:
            c = float(ts[f"ctrl.{n}"][k])
            worst = max(worst, abs(float(y[n]) - c) / max(1.0, abs(c)))
    assert worst <= 1e-9
    path = tmp_path / "dob.toml"
    path.write_text(params.dump_toml(law.params, "test"))
    assert np.array_equal(registry.load("dob", path).pc, law.pc)
