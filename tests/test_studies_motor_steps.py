"""Motor steps on the locked shaft against the hand model of the rotor on the coupling.

The worm side of the coupling is locked: the rotor ``J_m`` on the coupling ``k``, ``c``
rings at ``sqrt(k / J_m) / (2 pi)`` with ``zeta = c / (2 sqrt(k J_m))`` (friction off);
the bearing's Coulomb friction adds damping that matters more for a smaller swing. The
target arrives one ECU period after the command; the settled reaction torque is the
motor torque less at most the bearing's breakaway hold ``r_b mu_ba P``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from plant.ceps import load_params
from plant.friction import frictionless
from studies.standard import motor_steps
from studies.study import StudyContext


@pytest.fixture(scope="module")
def plant():
    return load_params()


def _metrics(plant, steps, **over):
    sc = motor_steps.STUDY.scenario({"steps": steps, **over})
    res = motor_steps.run(StudyContext(plant=plant, scenario=sc, progress=False))
    return sc, res


def test_locked_shaft_rings_at_the_coupling_mode(plant):
    k, c, J = plant.motor_coupling.k, plant.motor_coupling.c, plant.motor.J_m
    f0, z0 = math.sqrt(k / J) / (2 * math.pi), c / (2 * math.sqrt(k * J))
    # friction off: the linear rotor on the coupling
    _, res = _metrics(frictionless(plant, 1e-3), [1.0])
    m = {k_: v.value for k_, v in res.metrics.items()}
    assert m["f_ring_p1"] == pytest.approx(f0 * math.sqrt(1 - z0**2), rel=0.005)
    assert m["zeta_p1"] == pytest.approx(z0, rel=0.05)
    assert m["settled_p1"] == pytest.approx(1.0, rel=0.01)
    # with the bearing's friction: more damping, and more for the smaller step (Coulomb)
    _, res = _metrics(plant, [0.5, 1.0])
    m = {k_: v.value for k_, v in res.metrics.items()}
    assert m["zeta_p0_5"] > m["zeta_p1"] > 0.98 * z0
    b = plant.bearings.motor
    hold = b.r_b * b.friction.mu_ba * b.preload
    for tag, T in (("p0_5", 0.5), ("p1", 1.0)):
        assert abs(m[f"settled_{tag}"] - T) < hold + 0.01 * T


def test_figure_plots_the_reaction_torque_after_the_ecu_delay(plant):
    """The plotted curve is the coupling torque of the run (not k_t i_m), zero until the target
    arrives one ECU period after the command, and ringing: not a scaled exponential."""
    sc, res = _metrics(plant, [1.0])
    T_s = res.metrics["ecu_delay"].value
    ax = res.figures["steps"].axes[0]
    line = {ln.get_label(): ln for ln in ax.lines}["step +1 N m"]
    t_ms, y = line.get_data()
    case = motor_steps.LockedStep(plant, 1.0, T_s, tuple(np.linspace(0.0, sc.duration, sc.samples)),
                                  sc.integration)
    run = motor_steps.run_step(case)
    assert np.allclose(y, run.y["T_ml"])
    assert not np.allclose(y, run.y["T_m"], atol=0.05)
    assert np.all(y[t_ms < T_s * 1e3] == 0.0)
    assert np.any(y[t_ms > T_s * 1e3] != 0.0)
    assert res.metrics["overshoot_p1"].value > 0.2  # the rotor swings on the coupling
    assert "Fig. 4b" in ax.get_title()


def test_voltage_limit_slows_the_current_rise(plant):
    """A low battery: the bridge has V_max = eta (V_bat - R_supply |i|), enough for the steady
    R_m i_step (with 5 % to spare) but less than the PI loop's first demand K_p i_step =
    L_m omega_c i_step: the voltage limit is reached (voltage use 1) and the current rises slower
    than the first-order ln(9) / omega_c."""
    m_, ps = plant.motor, plant.power_stage
    i_step = 1.0 / m_.k_t
    V_bat = 1.05 * m_.R_m * i_step / ps.eta_drv + ps.R_supply * i_step
    assert ps.eta_drv * V_bat < m_.L_m * plant.current_controller.omega_c * i_step  # the limit bites
    low = param_sets.replace(plant, **{"power_stage.V_bat": V_bat})
    sc = motor_steps.STUDY.scenario({"steps": [1.0]})
    T_s = 1e-3
    t = np.linspace(0.0, sc.duration, sc.samples)
    fast = motor_steps.run_step(motor_steps.LockedStep(plant, 1.0, T_s, tuple(t), sc.integration))
    slow = motor_steps.run_step(motor_steps.LockedStep(low, 1.0, T_s, tuple(t), sc.integration))
    u_fast = np.max(np.abs(fast.y["E_cmd"]) / fast.y["V_max"])
    u_slow = np.max(np.abs(slow.y["E_cmd"]) / slow.y["V_max"])
    assert u_fast < 0.5 and u_slow == pytest.approx(1.0, abs=0.02)
    tr_fast, _ = motor_steps.step_metrics(t - T_s, fast.y["T_m"], 0.1, 0.9)
    tr_slow, _ = motor_steps.step_metrics(t - T_s, slow.y["T_m"], 0.1, 0.9)
    assert tr_fast == pytest.approx(math.log(9.0) / plant.current_controller.omega_c, rel=0.05)
    assert tr_slow > 1.1 * tr_fast
