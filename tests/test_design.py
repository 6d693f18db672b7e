"""The designed laws on the full plant, measured as ``compare`` does.

Each law is designed by :func:`controllers.registry.design` for the parameter set with the
comparison's nominal sensor noise, then run through the comparison's own bench tests
(:mod:`studies.compare.bench`): the share of the friction-caused mean torque width removed,
``1 - |H_law - H_ref| / (H_map - H_ref)`` (:func:`studies.compare.score.removed`, signed, so that
over-compensation counts against a law) with ``H_ref`` the map on the frictionless plant, at the
comparison's single point of the first comparison (3 N m, 1 Hz), the LuGre law's on the grid
(its median). These are the slowest tests of the suite (a design takes 10-20 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from controllers.design import load_options
from plant.ceps import load_params
from plant.friction import frictionless, scale_friction
from studies.compare import bench, robustness, score
from studies.compare import compare as comparison
from studies.compare.scenario import with_noise
from studies.runner import simulate

F_TABLE = 1.0  # Hz, the first comparison's frequency


@pytest.fixture(scope="module")
def scenario():
    return comparison.STUDY.scenario({"weave": "no"})


@pytest.fixture(scope="module")
def nominal(scenario):
    p = with_noise(load_params(), scenario.sensors)
    return p, comparison.designs(p, ("map", "lugre", "ekf", "nmpc"), load_options(), False)


def _lissajous(p, law, sc):
    L = sc.lissajous
    return bench.lissajous(p, law, L.old_amplitude, F_TABLE, L.settle, L.periods, L.load, sc.integration)


def _removed(p, law, map_law, sc) -> float:
    H = lambda pp, lw: comparison.friction_width(_lissajous(pp, lw, sc))  # noqa: E731
    return score.removed(H(p, law), H(p, map_law), H(frictionless(p, sc.frictionless_scale), map_law))


def _hands_off_and_hold(p, law, sc):
    ho = bench.hands_off(p, law, sc.hands_off, sc.lissajous.load, sc.limit_cycle, sc.integration, "hands-off")
    rh = bench.ramp_hold(p, law, sc.ramp_hold, sc.hold_load, sc.limit_cycle, sc.integration, "ramp-hold")
    return ho, rh


# the comparison's Lissajous grid without its 1 and 2 N m rows (at 1 N m the map's loop hardly opens
# beyond the frictionless one's and most of those loops are unsettled; the median is the headline)
GRID_AMPLITUDES = (3.0, 5.0)  # N m
GRID_FREQUENCIES = (0.5, 1.0, 2.0)  # Hz


def _grid_median(p, law, map_law, sc) -> float:
    """The grid median of the share removed (:func:`studies.compare.score.grid_summary`), each point
    against the map and the map on the frictionless plant, a loop that does not settle (law, map or
    reference) not scored, as the comparison does."""
    L = sc.lissajous
    ref = frictionless(p, sc.frictionless_scale)

    def run(pp, lw, a, f):
        r = bench.lissajous(pp, lw, a, f, L.settle, L.periods, L.load, sc.integration, False, sc.closure_max,
                            sc.extra_periods)  # fmt: skip
        return comparison.friction_width(r), bool(r.metrics["unsettled"])

    values, unsettled = {}, set()
    for a in GRID_AMPLITUDES:
        for f in GRID_FREQUENCIES:
            (H, u), (H_map, u_map), (H_ref, u_ref) = (run(p, law, a, f), run(p, map_law, a, f),
                                                     run(ref, map_law, a, f))  # fmt: skip
            values[(a, f)] = score.removed(H, H_map, H_ref)
            if u or u_map or u_ref:
                unsettled.add((a, f))
    g = score.grid_summary(values, unsettled)
    assert g.scored >= len(values) // 2, (values, unsettled)
    return g.median


def test_lugre_removes_64_percent_on_the_grid_without_limit_cycle(nominal, scenario):
    """Default set: the corrected LuGre observer law's grid median of the share removed is at least
    64 % (the open-loop law's before the worm became a lossy gear, on the comparison's grid: 64 %;
    measured now 80 % on this grid), its margins hold and its passivity condition is met, and neither
    the hands-off return nor the hold through centre cycles."""
    p, des = nominal
    sc = scenario
    d = des["lugre"]
    assert d.report["margins"]["pass"]
    assert d.report["passivity"]["pass"] and d.report["passivity"]["min_Re_H_over_abs_H"] >= 0.0
    assert _grid_median(p, d.law, des["map"].law, sc) >= 0.64
    ho, rh = _hands_off_and_hold(p, d.law, sc)
    assert not ho.metrics["limit_cycle"] and not rh.metrics["limit_cycle"]
    assert ho.counters == {"degraded": 0.0} and rh.counters == {"degraded": 0.0}


def test_lugre_holds_no_limit_cycle_with_every_friction_30_percent_lower(nominal, scenario):
    """The law designed for the default set on the plant with every contact's friction x0.7
    (:func:`plant.friction.scale_friction`), where the open-loop law cycles (measured: a 0.8 deg swing
    in both): the hands-off return and the hold through centre settle without a limit cycle."""
    p, des = nominal
    ho, rh = _hands_off_and_hold(scale_friction(p, 0.7), des["lugre"].law, scenario)
    assert not ho.metrics["limit_cycle"] and not rh.metrics["limit_cycle"]


def test_nmpc_removes_80_percent_and_more_than_the_ekf_without_limit_cycle_or_fallback(nominal, scenario):
    """On the default set the NMPC removes >= 80 % of the friction-caused torque width at 1 Hz and
    at least as much as the EKF, its linearised margins are met, neither the hands-off return nor the hold
    cycles, no run leaves the envelope (current limit, rack travel), no sample falls back to
    the map and its innovation monitor never degrades it."""
    p, des = nominal
    sc = scenario
    nm = des["nmpc"].law
    assert des["nmpc"].report["margins"]["pass"]
    assert _removed(p, nm, des["map"].law, sc) >= 0.80
    assert _removed(p, nm, des["map"].law, sc) >= _removed(p, des["ekf"].law, des["map"].law, sc)
    ho, rh = _hands_off_and_hold(p, nm, sc)
    assert not ho.metrics["limit_cycle"] and not rh.metrics["limit_cycle"]
    liss = _lissajous(p, nm, sc)
    assert liss.envelope_inside
    # each run reports the NMPC's own counters (its spec's): no fallback, no degradation in any of them
    assert [r.counters for r in (liss, ho, rh)] == [{"fallback": 0.0, "degraded": 0.0}] * 3


@pytest.mark.xfail(
    strict=True,
    reason="the NMPC designed for the nominal set cycles on the hands-off return with every friction "
    "x0.7 (measured: overshoot 76 %, a 0.22 deg cycle that does not decay); its model's friction, "
    "fitted on the nominal set, then exceeds the plant's",
)
def test_nmpc_stays_stable_at_30_percent_friction_mismatch_and_tenfold_noise(nominal, scenario):
    """The NMPC designed for the nominal set, on the plant with every friction x0.7 and
    x1.3 and with tenfold sensor noise (the comparison's robustness sweep: Lissajous, hands-off,
    hold through centre), has every run finite and inside the envelope and none cycles (at x0.7
    the LuGre and EKF laws do cycle, so the check can fail)."""
    p, des = nominal
    sub = {n: des[n] for n in ("map", "nmpc")}
    rows, _ = robustness.robustness(p, sub, scenario, load_options(), 1, False)
    mine = [r for r in rows if r["law"] == "nmpc"]
    assert {r["case"] for r in mine} == {"friction x0.7", "friction x1.3", "noise x10"}
    assert all(r["stable"] and not r["limit_cycle"] for r in mine), mine
    # the counters reach the robustness rows through the sweep machinery
    assert all("fallback" in r["counters"] for r in mine)


def _raised(scenario, k: float):
    base = with_noise(load_params(), scenario.sensors)
    f = base.worm.mesh.friction
    return param_sets.replace(
        base, **{"worm.mesh.friction.mu_c": k * f.mu_c, "worm.mesh.friction.mu_ba": k * f.mu_ba}
    )


def test_lugre_designed_for_worm_friction_raised_by_a_quarter_removes_60_percent(scenario):
    """The procedure works off the default set: with the worm mesh's mu_c and mu_ba raised by a quarter,
    the law designed for that plant removes at least 60 % of its friction-caused mean torque width,
    grid median (against the map on the same plant). Measured 84 % (on main before the lossy gear:
    58 %, its Stribeck curve fitted on a design model that booked the column's friction as torque the
    worm transmits)."""
    p = _raised(scenario, 1.25)
    des = comparison.designs(p, ("map", "lugre"), load_options(), False)
    assert _grid_median(p, des["lugre"].law, des["map"].law, scenario) >= 0.60


def test_lugre_designed_for_worm_friction_raised_by_half_removes_half(scenario):
    """With the worm mesh's friction raised by half the worm loses 1.78 N m per N m transmitted
    back-driven at breakaway (0.40 driving); the law designed for that plant, its lossy gear derived
    from the mesh, still removes at least half of the friction-caused mean torque width, grid median.
    Measured 81 % (on main: 53 %)."""
    p = _raised(scenario, 1.5)
    des = comparison.designs(p, ("map", "lugre"), load_options(), False)
    assert _grid_median(p, des["lugre"].law, des["map"].law, scenario) >= 0.50


def test_ekf_rack_force_tracks_the_true_rack_force(nominal, scenario):
    """In the Lissajous test at 1 Hz the EKF's rack-force estimate stays within 10 % RMS of the
    true rack force's range over the last period (the rack spring's force, plant output F_load)."""
    p, des = nominal
    L = scenario.lissajous
    pp = param_sets.replace(p, **{"rack_port.k_ld": L.load.k_ld, "rack_port.c_ld": L.load.c_ld})
    w = 2 * math.pi * F_TABLE
    ts = simulate(
        pp,
        des["ekf"].law,
        L.settle + L.periods / F_TABLE,
        lambda t: {"T_drv": L.old_amplitude * np.sin(w * t), "F_ld": 0 * t, "v_veh": 0 * t},
        options=scenario.integration.options(),
    )
    last = ts.t >= ts.t[-1] - 1.0 / F_TABLE
    F_true, F_hat = ts["F_load"][last], ts["ctrl.F_r_hat"][last]
    rng = float(np.ptp(F_true))
    assert rng > 1000.0  # the test drives the rack through kilonewtons
    assert float(np.sqrt(np.mean((F_hat - F_true) ** 2))) <= 0.10 * rng
