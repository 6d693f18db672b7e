"""The compiled closed loop: agreement with the CVODES reference, sensors, parameters as inputs."""

from __future__ import annotations

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from ceps_ctrl.errors import SimulationError
from controllers import standard_map
from plant.ceps import load_params, state_scales
from studies import scenario as sim_scenario
from studies.runner import closed_loop_for, simulate

SCENARIO = "studies/scenarios/sine_steer.toml"


@pytest.fixture(scope="module")
def setup():
    sc = sim_scenario.load(SCENARIO)
    plant = param_sets.replace(load_params(), **{"rack_port.k_ld": sc.rack.k_ld})
    return sc, plant, standard_map.law()


def test_compiled_agrees_with_cvodes_reference_over_10_s(setup):
    """10 s closed loop (3 N m sine at 1 Hz, map at 1 kHz, rack spring): compiled vs CVODES rtol 1e-9.

    Held tolerance: max |theta_sw - theta_ref| < 1e-4 rad at rtol 1e-7 (peak angle ~1.1 rad;
    measured 9.3e-7 with rodas5p). The loop is sensitive at the stick-slip events of each reversal,
    which is what sets the tolerance needed (see the benchmark for the trade-off).
    """
    sc, plant, ctrl = setup
    cl = closed_loop_for(plant, ctrl, "torque", SimOptions(rtol=1e-7))
    m = cl.plant
    p, pc = m.pvec(plant), ctrl.pc
    scale = m.vector("state", state_scales(plant))
    ours = cl.run(10.0, sim_scenario.profiles(sc), p, pc, x_scale=scale)
    ref = cl.run_reference(10.0, sim_scenario.profiles(sc), p, pc, x_scale=scale, rtol=1e-9)
    err = np.max(np.abs(ours["theta_sw"] - ref["theta_sw"]))
    assert np.max(np.abs(ref["theta_sw"])) > 0.5  # the scenario really steers
    assert err < 1e-4
    # the motor current, the stiffest signal, agrees too (relative to its range)
    di = np.max(np.abs(ours["i_m"] - ref["i_m"])) / np.ptp(ref["i_m"])
    assert di < 0.05


def test_sensor_quantisation_and_rate(setup):
    """A quantised torque sensor reports multiples of its step; a 100 Hz speed sensor holds 10 samples."""
    sc, plant, ctrl = setup
    q = 0.05
    plant_q = param_sets.replace(plant, **{"sensors.T_tb.quant": q})
    t_end = 0.3

    def prof(t):
        return {"T_drv": 2.0 * np.sin(2 * np.pi * t), "F_ld": 0 * t, "v_veh": 10.0 * t}

    ts = simulate(plant_q, ctrl, t_end, prof)
    k = ts["T_tb_s"] / q
    assert np.allclose(k, np.round(k), atol=1e-9)
    assert np.max(np.abs(ts["T_tb_s"] - ts["T_tb"])) <= q / 2 + 1e-12
    v = ts["v_veh_s"]
    # v_veh ramps, so the held samples change only every 10th ECU sample
    changes = np.flatnonzero(np.diff(v) != 0) + 1
    assert len(changes) > 5 and np.all(changes % 10 == 0)


def test_parameters_are_inputs_of_the_compiled_code(setup):
    """One compiled function serves two parameter sets; a stiffer torsion bar twists less."""
    sc, plant, ctrl = setup
    cl = closed_loop_for(plant, ctrl, "torque", SimOptions())
    lib = cl.compile()
    m = cl.plant
    scale = m.vector("state", state_scales(plant))

    def prof(t):
        # raised-cosine ramp to 0.5 N m over 0.4 s: quasi-static, little ringing
        T = 0.5 * 0.5 * (1 - np.cos(np.pi * np.clip(t / 0.4, 0, 1)))
        return {"T_drv": T, "F_ld": 0 * t, "v_veh": 0 * t}

    stiff = param_sets.replace(plant, **{"torsion_bar.k_tb": 2 * plant.torsion_bar.k_tb})
    a = cl.run(0.8, prof, m.pvec(plant), ctrl.pc, x_scale=scale)
    b = cl.run(0.8, prof, m.pvec(stiff), ctrl.pc, x_scale=scale)
    assert cl.compile() is lib  # the same compiled library served both sets
    tail = a.t > 0.6
    T_a, T_b = np.mean(a["T_tb"][tail]), np.mean(b["T_tb"][tail])
    twist_a = T_a / plant.torsion_bar.k_tb
    twist_b = T_b / stiff.torsion_bar.k_tb
    # 0.5 N m is inside the map's deadband: the column is held by friction and the
    # torsion bar carries the driver torque, twist = T / k_tb
    assert T_a == pytest.approx(0.5, rel=0.05)
    assert twist_b == pytest.approx(twist_a / 2, rel=0.05)


def test_bad_sensor_rate_and_duration(setup):
    sc, plant, ctrl = setup
    bad = param_sets.replace(plant, **{"sensors.v_veh.rate": 300.0})
    with pytest.raises(SimulationError, match="integer divisor"):
        simulate(bad, ctrl, 0.1, lambda t: {"T_drv": 0 * t, "F_ld": 0 * t, "v_veh": 0 * t})
    with pytest.raises(SimulationError, match="shorter than one sample"):
        simulate(plant, ctrl, 0.0, lambda t: {"T_drv": 0 * t, "F_ld": 0 * t, "v_veh": 0 * t})
