"""Column-friction and rack-efficiency studies against hand calculations (reduced resolution)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant.ceps import load_params
from studies.standard import column_friction, rack_efficiency


@pytest.fixture(scope="module")
def plant():
    return load_params()


def _hand_column_friction(plant, om):
    """The unloaded column's friction at the motor shaft [N m], written out here from the parameter
    set (independent of the study's own hand curve): the worm mesh at its preload slips at
    ``v_s = r_wg omega / cos(gamma)`` with both flanks at ``N = 2 k_c h0``, so
    ``T_mesh = r_wg N mu(v_s) / cos(gamma)``; the bearings add ``r_b mu (preload + radial load)``
    with the radial loads from the mesh's separating and tangential forces; the wheel bearing is
    reflected by the ratio. Each ``mu`` is the contact's steady state ``g(v) v/|v|_s + sigma2 v``
    with the model's smooth ``|v|_s = v^2 / sqrt(v^2 + eps^2)``."""
    w, b, nm = plant.worm, plant.bearings, plant.numerics

    def mu(f, v):
        g = f.mu_c + (f.mu_ba - f.mu_c) * np.exp(-((v / f.v_sb) ** 2))
        return g * np.sqrt(v * v + nm.v_eps**2) / v + f.sigma2 * v

    cg = math.cos(w.gamma)
    N = 2 * w.mesh.k_c * w.h0
    F = N * mu(w.mesh.friction, w.r_wg * om / cg)
    F_sep = N * math.sin(w.mesh.beta)
    R_a = np.sqrt(F_sep**2 + nm.N_eps**2)
    R_b = np.sqrt((F / cg) ** 2 + F_sep**2 + nm.N_eps**2)
    bm, bwg, bww = b.motor, b.worm, b.worm_wheel
    return (
        w.r_wg * F / cg
        + bm.r_b * bm.preload * mu(bm.friction, bm.r_b * om)
        + bwg.r_b * (bwg.preload + R_a) * mu(bwg.friction, bwg.r_b * om)
        + bww.r_b * (bww.preload + R_b) * mu(bww.friction, bww.r_b * om / w.n_w) / w.n_w
    )


def _fit(om, T):
    """Least squares of ``T_c + (T_s - T_c) exp(-(om/om_s)^2) + b om`` (scipy, relative residuals)."""
    from scipy.optimize import least_squares

    def res(x):
        T_c, T_s, om_s, b = x
        return (T_c + (T_s - T_c) * np.exp(-((om / om_s) ** 2)) + b * om) / T - 1.0

    x0 = [T.min(), T[0], math.sqrt(om.min() * om.max()), 0.0]
    return least_squares(res, x0, x_scale=np.abs(x0) + 1e-6).x


def test_column_friction_fit_recovers_generating_parameters(plant):
    sc = column_friction.STUDY.scenario({"speeds": 13})
    d = column_friction.sweep(plant, sc, show=False)
    fit = column_friction.fit_lumped(d["omega_m"], d["T_fric"], plant)
    # the generating parameters, by hand from the parameter set: worm mesh at preload
    w = plant.worm
    f = w.mesh.friction
    lever = 2 * w.mesh.k_c * w.h0 * w.r_wg / math.cos(w.gamma)  # [N m] per unit mu
    assert fit.T_c == pytest.approx(f.mu_c * lever, rel=0.05)
    assert fit.T_s == pytest.approx(f.mu_ba * lever, rel=0.05)
    assert fit.omega_s == pytest.approx(f.v_sb * math.cos(w.gamma) / w.r_wg, rel=0.05)
    # the bearings only add friction: the lumped torque lies above the mesh alone
    assert fit.T_c > f.mu_c * lever
    # the simulated rig meets the hand-built lumped curve (mesh + three bearings) point by point
    hand = _hand_column_friction(plant, d["omega_m"])
    assert d["T_fric"] == pytest.approx(hand, rel=0.01)
    # and the study's own hand curve is the same curve
    assert d["T_hand"] == pytest.approx(hand, rel=1e-9)
    # the study's fit and an independent fit of the hand curve agree
    T_c, T_s, om_s, _ = _fit(d["omega_m"], hand)
    assert (fit.T_c, fit.T_s, fit.omega_s) == pytest.approx((T_c, T_s, om_s), rel=0.05)


def test_column_friction_breakaway_is_every_contact_at_mu_ba(plant):
    """The breakaway (column-steps' band) is the hand curve with each contact at its ``mu_ba``:
    far below every Stribeck speed (and far above the smooth-|v| width) the curve tends to it."""
    w = plant.worm
    om = 5e-3  # rad/s at the motor: the mesh slips at 56 um/s, 1 % of its Stribeck speed, 56 x v_eps
    v_s = om * w.r_wg / math.cos(w.gamma)
    assert 30 * plant.numerics.v_eps < v_s < 0.02 * w.mesh.friction.v_sb
    hand = float(_hand_column_friction(plant, om))
    assert column_friction.lumped_breakaway(plant) == pytest.approx(hand, rel=0.01)


def test_column_friction_hand_curve_limits(plant):
    """Far above the Stribeck speed the mesh term is mu_c (+ sigma2 v) times the lever."""
    w = plant.worm
    f = w.mesh.friction
    om = 100.0 * f.v_sb * math.cos(w.gamma) / w.r_wg
    mesh = column_friction.lumped_steady_state(plant, np.array([om]))["wm"][0]
    v_s = w.r_wg * om / math.cos(w.gamma)
    lever = 2 * w.mesh.k_c * w.h0 * w.r_wg / math.cos(w.gamma)
    assert mesh == pytest.approx((f.mu_c + f.sigma2 * v_s) * lever, rel=1e-3)


def test_rack_efficiency_matches_closed_forms_above_preload(plant):
    sc = rack_efficiency.STUDY.scenario({"loads": [500.0, 3000.0, 8000.0], "steady.duration": "0.2 s",
                                         "steady.samples": 801})
    d = rack_efficiency.sweep(plant, sc, show=False)
    rp, y = plant.rack_pinion, plant.yoke
    hi = d["load"] >= sc.compare_above
    # mesh alone at mu_c (the slip speed is beyond the Stribeck speed), written out here
    mu, b = rp.mesh.friction.mu_c, rp.mesh.beta
    sa, ca = math.cos(rp.helix_p), math.sin(rp.helix_p)
    sb_, cb_ = math.cos(rp.helix_r), -math.sin(rp.helix_r)
    mesh_f = sa * (math.cos(b) * sb_ + mu * cb_) / (sb_ * (math.cos(b) * sa + mu * ca))
    mesh_b = sb_ * (math.cos(b) * sa - mu * ca) / (sa * (math.cos(b) * sb_ - mu * cb_))
    # the rack guide carries mu_y max(P_y, N sin b); above the preload one flank carries all
    # (N sin b > P_y): the guide removes mu_y sin(b) / cos(b) of the mesh force (helix_r = 0)
    mu_y = y.friction.mu_c
    for F, ef, eb in zip(d["load"][hi], d["eta_fwd"][hi], d["eta_back"][hi], strict=True):
        N_f = F / (math.cos(b) - mu_y * math.sin(b))
        N_b = F / (math.cos(b) + mu_y * math.sin(b))
        assert min(N_f, N_b) * math.sin(b) > y.preload  # one flank: the guide carries N sin b
        assert ef == pytest.approx(mesh_f * F / (N_f * math.cos(b)), rel=0.02)
        assert eb == pytest.approx(mesh_b * N_b * math.cos(b) / F, rel=0.02)
    assert d["eta_fwd_guide"][hi] == pytest.approx(d["eta_fwd"][hi], rel=0.02)
    assert d["eta_back_guide"][hi] == pytest.approx(d["eta_back"][hi], rel=0.02)
    # below the preload the fixed preload friction (mu N_pre at the mesh, mu_y P_y at the guide)
    # costs a larger share of the smaller load
    lo = ~hi
    assert all(d["eta_fwd"][lo] < d["eta_fwd"][hi].min()) and all(d["eta_back"][lo] < d["eta_back"][hi].min())
    assert d["eta_fwd_guide"][lo] == pytest.approx(d["eta_fwd"][lo], rel=0.02)
    assert d["eta_back_guide"][lo] == pytest.approx(d["eta_back"][lo], rel=0.02)
    # friction only takes away: below the mesh-alone form, and all below 1
    assert all(d["eta_fwd"] < mesh_f) and all(d["eta_back"] < mesh_b)
    assert all(d["valid_fwd"] == 1.0) and all(d["valid_back"] == 1.0)  # 500 N and up: the driver drives


def test_rack_efficiency_masks_loads_without_power_output(plant):
    """At 100 N the rack force cannot back-drive the pinion against the preload friction (yoke
    80 N breakaway, mesh preload): both ports supply power, no efficiency. Masked in the data
    and the figure (model and the guide closed form), never drawn below zero."""
    from studies.study import StudyContext

    sc = rack_efficiency.STUDY.scenario({"loads": [100.0, 3000.0], "steady.duration": "0.2 s",
                                         "steady.samples": 801})
    res = rack_efficiency.run(StudyContext(plant=plant, scenario=sc, progress=False))
    d = res.tables["efficiency"].columns
    assert list(d["valid_back"]) == [0.0, 1.0] and list(d["valid_fwd"]) == [1.0, 1.0]
    assert np.isnan(d["eta_back"][0]) and np.isnan(d["eta_back_guide"][0])
    ax = res.figures["efficiency"].axes[0]
    for ln in ax.lines:
        y = np.asarray(ln.get_ydata(), float)
        assert not np.any(y[np.isfinite(y)] < 0), ln.get_label()
    assert any("masked" in ln.get_label() for ln in ax.lines)
    assert "Fig. 10" in ax.get_title()
