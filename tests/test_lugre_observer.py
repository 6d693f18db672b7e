"""The corrected LuGre observer (controllers.lugre_observer, law ``lugre``) against hand calculations and
on the full plant: the paper's positive-realness condition, what the correction does at rest where
the open-loop bristle cannot move, the spec's convergence from a wrong bristle state, and the
monitor that trips on a stuck torque sensor with the command's steps inside the current-rate limit.

The law is built with the design's rules (:func:`controllers.lugre_observer.correction`) on the
quick laws' presliding element, without the margin and hunting searches (tests/test_design.py runs
those)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quick_laws import NOISE, quick_laws

from ceps_ctrl import params as param_sets
from controllers import ecu_effects, lugre_observer
from plant.ceps import load_params
from studies.compare import bench
from studies.compare import compare as comparison
from studies.runner import simulate
from studies.standard.lissajous import bench_plant


@pytest.fixture(scope="module")
def plant():
    return param_sets.replace(load_params(), **NOISE)


@pytest.fixture(scope="module")
def laws(plant):
    q = quick_laws(plant)
    return {"lugre": q["lugre"], "lugre-ff": q["lugre-ff"]}


@pytest.fixture(scope="module")
def scenario():
    return comparison.STUDY.scenario({"weave": "no"})


def test_the_load_estimate_meets_the_papers_positive_realness_condition(laws):
    """``H(s) = (sigma1 s + sigma0) a / (s + a) s / (s + omega_L)`` is positive real if and only if
    ``sigma0 (a + omega_L) >= sigma1 a omega_L``. The design's bandwidth (half the bound) passes with
    ``c >= 1`` and ``Re H >= 0`` on a grid; 5 % above the bound both fail: the real part of the
    transfer function, evaluated here, is negative where the closed form says, and the closed form
    ``Re H |(jw + a)(jw + omega_L)|^2 / (a w^2) = sigma1 w^2 + sigma0 (a + omega_L) - sigma1 a omega_L``
    holds at every frequency."""
    prm = laws["lugre"].params
    pre, c = prm.presliding, prm.correction
    f_acc = prm.compensators.inertia.f_acc
    a = 2 * math.pi * f_acc
    bound = lugre_observer.largest_load_bandwidth(pre, f_acc)
    assert bound == pytest.approx(pre.sigma0 * a / (pre.sigma1 * a - pre.sigma0), rel=1e-12)
    assert c.omega_L == pytest.approx(min(63.0, 0.5 * bound), rel=1e-12)  # lugre.toml's share and cap
    assert lugre_observer.passivity(pre, f_acc, c.omega_L) >= 1.0
    assert lugre_observer.positive_real_min(pre, f_acc, c.omega_L) >= 0.0
    above = 1.05 * bound
    assert lugre_observer.passivity(pre, f_acc, above) < 1.0
    assert lugre_observer.positive_real_min(pre, f_acc, above) < 0.0
    w = np.geomspace(1.0, 1e4, 50)
    s = 1j * w
    for wl in (c.omega_L, above):
        H = (pre.sigma1 * s + pre.sigma0) * a / (s + a) * s / (s + wl)
        closed = pre.sigma1 * w**2 + pre.sigma0 * (a + wl) - pre.sigma1 * a * wl
        assert H.real * np.abs((s + a) * (s + wl)) ** 2 / (a * w**2) == pytest.approx(closed, rel=1e-9)


def _at_rest(law, z0, n):
    """``T_f_hat`` [N m] of the law fed a column at rest (every sensor constant, the torque inside the
    map's deadband) from the bristle state ``z0``, sample by sample."""
    m, prm = law.model, law.params
    x = {**dict(zip(m.state_names, law.xc0(), strict=True)), "z": z0}
    u = {"T_tb_s": 0.3, "i_m_s": 0.0, "theta_m_s": 0.0, "theta_sw_s": 0.3 / load_params().torsion_bar.k_tb,
         "v_veh_s": 0.0}  # fmt: skip
    out = []
    for _ in range(n):
        x, y = m.step(x, {k: u[k] for k in m.input_names}, prm)
        out.append(float(y["T_f_hat"]))
    return np.array(out)


def test_at_rest_the_correction_moves_a_wrong_bristle_where_the_open_loop_one_stays(laws):
    """At rest the open-loop bristle cannot move (``z' = w - ... = 0``): a wrong state stays wrong. The
    correction moves it, and the load estimate takes the rest of the same residual: both integrate
    ``e`` (``sigma0 z~`` by ``k_z sigma0 T_s``, ``T_L`` by ``l_L = 1 - exp(-omega_L T_s)`` per sample)
    until ``e = 0``, so the friction estimate keeps ``1 / (1 + rho)`` of its error, ``rho = k_z sigma0
    T_s / l_L`` (at rest a wrong friction and a load are the same torque: no observer can split them
    further)."""
    n = 2000
    for name in ("lugre", "lugre-ff"):
        law = laws[name]
        prm = law.params
        z0 = -prm.friction.T_s / prm.presliding.sigma0
        d = np.abs(_at_rest(law, z0, n) - _at_rest(law, 0.0, n))
        if name == "lugre-ff":  # only the load part's smoothing remainder (1e-4 N m) moves with the filters
            assert d[-1] == pytest.approx(d[0], rel=1e-3)
            continue
        c, Ts = prm.correction, 1.0 / prm.map.sample_rate
        rho = c.k_z * prm.presliding.sigma0 * Ts / (1.0 - math.exp(-c.omega_L * Ts))
        dT0 = prm.presliding.sigma0 * abs(z0)  # the friction estimates' first difference, the spring's
        assert d[-1] == pytest.approx(dT0 / (1.0 + rho), rel=0.02)
        assert d[-1] < 0.6 * dT0


def test_converges_from_a_wrong_bristle_state_on_the_full_plant(plant, laws, scenario):
    """The spec's convergence check (:func:`studies.compare.bench.observer_convergence`): the 3 N m,
    1 Hz Lissajous run's sensor samples replayed from the bristle at its presliding limit against the
    first motion; the friction estimates agree within the comparison's tolerance (5 % of ``T_c``)
    within the first quarter period, the first stroke (sliding, the bristle's own dynamics forget the
    state as the open-loop observer's do; measured 0.07 s, the open loop 0.07 s)."""
    L = scenario.lissajous
    r = bench.observer_convergence(
        plant, laws["lugre"], 3.0, 1.0, L.settle, L.periods, L.load, scenario.integration,
        scenario.observer_tol,
    )  # fmt: skip
    assert r.ok, r.error
    assert r.metrics["t_conv"] < 0.25


def _hands_off(plant, law, sc):
    ho = sc.hands_off

    def T(t):
        return np.where(t < ho.t_release, bench.half_cosine(t, ho.T_hold, ho.t_ramp), 0.0)

    return simulate(
        bench_plant(plant, sc.lissajous.load), law, ho.duration,
        lambda t: {"T_drv": T(t), "F_ld": 0 * t, "v_veh": 0 * t}, options=sc.integration.options(),
    )  # fmt: skip


def test_monitor_trips_on_a_stuck_torque_sensor_and_the_command_keeps_the_rate_limit(plant, laws, scenario):
    """The hands-off return with the torque sensor stuck at 1 s, while the driver holds 3 N m, half a
    second before the release (controllers.ecu_effects): the monitor trips after the release (the
    twist residual sees the 3 N m the sensor still reads) and the command blends to the map's; the
    current target never steps by more than ``di_max T_s`` in that run, and without the fault the
    monitor stays quiet."""
    law = laws["lugre"]
    stuck = ecu_effects.ChannelError(
        gain=1.0, offset=0.0, fault_time=1.0, fault_gain=1.0, fault_offset=0.0, stuck=1.0
    )
    ts = _hands_off(plant, ecu_effects.on_ecu(law, ecu_effects.errors(T_tb_s=stuck)), scenario)
    deg = np.asarray(ts["ctrl.degraded"])
    assert deg[-1] == 1.0
    t_trip = float(ts.t[np.flatnonzero(deg > 0.5)[0]])
    assert scenario.hands_off.t_release < t_trip < scenario.hands_off.t_release + 0.5
    assert float(np.asarray(ts["ctrl.beta_law"])[-1]) == 0.0  # blended to the map by the end
    mp = law.params.map
    steps = np.abs(np.diff(np.asarray(ts["ctrl.i_tgt"])))
    assert steps.max() <= mp.di_max / mp.sample_rate
    clean = _hands_off(plant, law, scenario)
    assert float(np.max(clean["ctrl.degraded"])) == 0.0
    assert float(np.max(clean["ctrl.r_monitor"])) < 0.5 * law.params.fallback.r_max
