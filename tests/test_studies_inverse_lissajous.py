"""Inverse-input and Lissajous studies against quasi-static physics (reduced resolution).

Inverse input: with the wheel held, quasi-statically the pinion torque
``eta_back F r_eff`` divides between torsion bar and assist, ``T_tb (1 + K_a)``. The
worm gear's load-dependent friction makes that only the loading branch of a loop whose
width grows with the assist torque; the estimate holds once friction is small against
the swing (``friction_scale``), and with the plant's own friction the response lies
well below it.

Lissajous: without friction the plant is viscous (torsion-bar, shaft and mesh damping,
motor-speed damping): the energy per cycle (loop area) vanishes as f -> 0. With friction a
rate-independent part remains. The wheel on the torsion bar is a lightly damped mode,
decay time ``2 J_sw / c_tb``: the loops are periodic only after several of those.
"""

from __future__ import annotations

import math

import pytest

from ceps_ctrl import params as param_sets
from controllers import standard_map
from controllers.standard_map import load_params as load_map
from plant.ceps import load_params
from plant.friction import frictionless
from studies.standard import inverse_input, lissajous


@pytest.fixture(scope="module")
def plant():
    return load_params()


def _inverse(plant, scale: float):
    sc = inverse_input.STUDY.scenario({"frequencies": [1.0], "periods": 2, "settle": "2 s",
                                       "friction_scale": scale})
    r = inverse_input.run_case(inverse_input.InvCase(plant, 1.0, sc))
    return sc, r, inverse_input.static_estimate(plant, sc, r["T_tb_mean"])


def test_inverse_input_quasi_static_magnitude(plant):
    sc, r, est = _inverse(plant, 0.1)
    rp = plant.rack_pinion
    # hand: r_eff is the rack travel per pinion radian; K_a the 100 km/h slope of the map
    assert est["r_eff"] == pytest.approx(rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r), rel=1e-12)
    cm = load_map().boost
    row = [v for v, s in zip(cm.T_assist, cm.v_veh, strict=True) if abs(s - sc.vehicle_speed) < 1e-9][0]
    # the swing stays between the 2.5 and 5 N m breakpoints, where the table rises at 3 N m / N m
    slope = (row[5] - row[3]) / (cm.T_tb[5] - cm.T_tb[3])
    assert est["K_a"] == pytest.approx(slope, rel=0.05)
    # eta_back of the crossed-helical mesh at mu_c (friction scaled), written out here:
    # n = cos(alpha), t = sin(alpha), alpha_a = helix_p, alpha_b = -helix_r
    mu, beta = 0.1 * rp.mesh.friction.mu_c, rp.mesh.beta
    n_a, t_a = math.cos(rp.helix_p), math.sin(rp.helix_p)
    n_b, t_b = math.cos(rp.helix_r), -math.sin(rp.helix_r)
    eta_back = n_b * (math.cos(beta) * n_a - mu * t_a) / (n_a * (math.cos(beta) * n_b - mu * t_b))
    G = rp.r_p * n_a / n_b
    assert r["mag"] == pytest.approx(eta_back * G / (1 + slope), rel=0.15)


def test_inverse_input_friction_band_lowers_the_response(plant):
    """Full friction: the worm gear's friction band (about 2 N m at T_p = 13.6 N m) takes
    a large part of the 6.8 N m pinion-torque swing: the magnitude stays below ~0.6 G0."""
    _, r, est = _inverse(plant, 1.0)
    assert r["mag"] < 0.6 * est["G0"]


def _no_friction(p):
    """Every friction force times 1e-4: negligible, the bristle time constant unchanged."""
    return frictionless(p, 1e-4)


def test_lissajous_hysteresis_is_friction_rate_independent(plant):
    ctrl = standard_map.law(param_sets.replace(load_map(), **{"damping.K_d": 2.5}))
    t_mode = 2 * plant.steering_wheel.J_sw / plant.torsion_bar.c_tb  # wheel-mode decay time [s]
    f1, f2 = 0.125, 0.25
    sc = lissajous.STUDY.scenario({"frequencies": [f1, f2], "settle": f"{5 * t_mode} s"})
    area = {}
    for name, p in (("friction", plant), ("none", _no_friction(plant))):
        res = lissajous.run_all(p, sc, show=False, law=ctrl)
        for r in res:
            assert r["metrics"]["loop_closure"] < 0.02  # periodic after 5 decay times of the wheel mode
        area[name] = [r["metrics"]["loop_area"] for r in res]
    # zero-frequency intercept of the area, a(0) ~ 2 a(f1) - a(f2) for f2 = 2 f1
    a0_none = 2 * area["none"][0] - area["none"][1]
    a0_fric = 2 * area["friction"][0] - area["friction"][1]
    assert a0_none < 0.1 * area["friction"][0]  # viscous only: no loop left at f -> 0
    assert a0_fric > 0.3 * area["friction"][0]  # friction: a rate-independent loop remains
    assert area["none"][0] < 0.5 * area["friction"][0]
