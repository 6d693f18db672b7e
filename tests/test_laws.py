"""Assist laws: compiled form against the Python form, TOML round trip, sensor checks, bad input.

The laws here are built with the design rules' parts (friction fit, presliding, EKF noise) but
without the margin and hunting searches, which :mod:`tests.test_design` runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from quick_laws import NOISE, quick_laws

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from controllers import registry
from plant import lumped_column
from plant.ceps import load_params
from studies.runner import simulate


@pytest.fixture(scope="module")
def plant():
    return param_sets.replace(load_params(), **NOISE)


@pytest.fixture(scope="module")
def built(plant):
    """One law of each kind for the noisy default set (but the NMPC, tested in test_nmpc)."""
    laws = quick_laws(plant)
    laws.pop("nmpc")
    return laws


# The EKF's pure-float form rounds its parameter-derived constants in another order than the
# symbolic graph; its correction amplifies those 1e-16 differences by the innovation's
# conditioning (initial angle variance (10 rad)^2 over a measurement variance of (4.4e-4 rad)^2),
# measured at 4e-11 relative on the rack-force estimate. Its compiled form and its CasADi
# function (the same graph) agree to 1e-12 like every other law's.
PYTHON_FORM_TOL = {
    "map": 1e-12, "comp": 1e-12, "static": 1e-12, "lugre": 1e-12, "lugre-ff": 1e-12, "ekf": 1e-9,
}  # fmt: skip


@pytest.mark.parametrize("name", ["map", "comp", "static", "lugre", "lugre-ff", "ekf"])
def test_compiled_law_equals_its_python_form(plant, built, name):
    """The sensor samples the compiled closed loop fed the law, replayed from the same initial
    state through the law's CasADi function and through its Python form (plain floats,
    ``DiscreteModel.step``), give the compiled outputs at every sample: to 1e-12 (absolute in
    each output's SI unit, relative above 1), the EKF's float form to ``PYTHON_FORM_TOL``."""
    law = built[name]
    T = lambda t: 3.0 * np.sin(2 * math.pi * 1.5 * t)  # noqa: E731
    ts = simulate(plant, law, 0.25, lambda t: {"T_drv": T(t), "F_ld": 0 * t, "v_veh": 10.0 + 0 * t})
    m = law.model
    xc = dict(zip(m.state_names, law.xc0(), strict=True))
    xv = law.xc0()
    worst_py = worst_fn = 0.0
    for k in range(len(ts.t)):
        u = {n: float(ts[n][k]) for n in m.input_names}
        xc, y = m.step(xc, u, law.params)
        xn, yv = m.F(xv, np.array([u[n] for n in m.input_names]), law.pc)
        xv, yv = np.array(xn).ravel(), np.array(yv).ravel()
        for i, n in enumerate(m.output_names):
            c = float(ts[f"ctrl.{n}"][k])
            worst_py = max(worst_py, abs(float(y[n]) - c) / max(1.0, abs(c)))
            worst_fn = max(worst_fn, abs(yv[i] - c) / max(1.0, abs(c)))
    assert len(ts.t) >= 240  # every ECU sample of the 0.25 s run was compared
    assert worst_fn <= 1e-12
    assert worst_py <= PYTHON_FORM_TOL[name]


def test_replay_is_sensitive_to_the_inputs(plant, built):
    """The replay check can fail: one torque sample changed by one quantisation step changes
    the map's command (the check above would see a misaligned or mis-scaled input)."""
    law = built["map"]
    T = lambda t: 3.0 * np.sin(2 * math.pi * 1.5 * t)  # noqa: E731
    ts = simulate(plant, law, 0.1, lambda t: {"T_drv": T(t), "F_ld": 0 * t, "v_veh": 10.0 + 0 * t})
    m = law.model
    k = len(ts.t) - 1
    xc = dict(zip(m.state_names, law.xc0(), strict=True))
    for j in range(k + 1):
        u = {n: float(ts[n][j]) for n in m.input_names}
        if j == k:
            u["T_tb_s"] += 0.005
        xc, y = m.step(xc, u, law.params)
    assert abs(float(y["i_tgt"]) - float(ts["ctrl.i_tgt"][k])) > 1e-6


@pytest.mark.parametrize("name", ["map", "static", "lugre", "lugre-ff"])
def test_law_toml_round_trip(built, name, tmp_path):
    """A law written with ``dump_toml`` and read by ``controllers.registry.load`` has the same
    parameter vector (the design command's output is loadable)."""
    law = built[name]
    path = tmp_path / f"{name}.toml"
    path.write_text(param_sets.dump_toml(law.params, "test"))
    back = registry.load(name, path)
    assert np.array_equal(back.pc, law.pc)


def test_unknown_law_names_the_known_ones(plant):
    with pytest.raises(CepsError, match="known laws: map, comp, static, lugre, ekf"):
        registry.design("lqr", plant)
    with pytest.raises(CepsError, match="known laws"):
        registry.load("lqr", "x.toml")


def test_missing_sensor_fails_at_design_time_naming_it(plant):
    """The EKF reads the motor current; without a current sensor its design is refused before it
    runs, naming the channel and the key that removes it. The map does not read it."""
    no_current = param_sets.replace(plant, **{"sensors.i_m.fitted": "no"})
    with pytest.raises(CepsError, match=r"i_m_s \(sensors\.i_m\.fitted = 'no'\)"):
        registry.design("ekf", no_current)
    no_angle = param_sets.replace(plant, **{"sensors.theta_m.fitted": "no"})
    with pytest.raises(CepsError, match="theta_m_s"):
        registry.design("map", no_angle)


def test_missing_sensor_fails_at_run_time(plant, built):
    no_current = param_sets.replace(plant, **{"sensors.i_m.fitted": "no"})
    with pytest.raises(CepsError, match="i_m_s"):
        simulate(no_current, built["ekf"], 0.01, lambda t: {"T_drv": 0 * t, "F_ld": 0 * t, "v_veh": 0 * t})


def test_bristle_observer_forgets_a_wrong_initial_state_at_the_lugre_rate(built):
    """Fed a constant column speed ``w`` (motor-angle ramp), the observer started from the
    opposite presliding limit ``z0 = -g(0) / sigma0`` and the one started from rest converge to
    the same friction estimate: once the speed estimate has settled, their difference shrinks
    per sample by exactly ``exp(-sigma0 |w| T_s / g(w))`` (the exact bristle update), so it
    falls below 5 % of ``T_c`` after about ``g / (sigma0 |w|) ln(|dT_0| / (0.05 T_c))``."""
    law = built["lugre-ff"]
    m, prm = law.model, law.params
    el = lumped_column.element(prm.friction, prm.presliding)
    Ts, n_w, w = 1.0 / prm.map.sample_rate, prm.map.n_w, 0.05  # rad/s at the column
    x_rest = dict(zip(m.state_names, law.xc0(), strict=True))
    x_wrong = {**x_rest, "z": -prm.friction.T_s / el.sigma0}
    dT = []
    for k in range(400):
        u = {"T_tb_s": 1.0, "theta_m_s": n_w * w * k * Ts, "v_veh_s": 0.0}
        x_rest, y_r = m.step(x_rest, u, prm)
        x_wrong, y_w = m.step(x_wrong, u, prm)
        dT.append(float(y_w["T_f_hat"]) - float(y_r["T_f_hat"]))
    dT = np.abs(np.array(dT))
    fr = prm.friction
    g_w = fr.T_c + (fr.T_s - fr.T_c) * math.exp(-((w / fr.omega_s) ** 2))
    rate = math.exp(-el.sigma0 * w * Ts / g_w)
    k0 = 100  # the speed estimate (a 100 Hz low-pass of the angle difference) has settled to 1e-16
    assert dT[k0 + 20] / dT[k0] == pytest.approx(rate**20, rel=1e-6)
    below = np.flatnonzero(dT > 0.05 * prm.friction.T_c)
    t_conv = (below[-1] + 1) * Ts
    assert t_conv < 0.4 * len(dT) * Ts  # it converged within the run
    # the settled exponential from k0 on, extrapolated to the threshold (dT[0] carries the
    # presliding damper's first-sample spike sigma1 dz', not the spring's difference)
    t_exp = k0 * Ts + g_w / (el.sigma0 * w) * math.log(dT[k0] / (0.05 * fr.T_c))
    assert t_conv == pytest.approx(t_exp, abs=2 * Ts)
