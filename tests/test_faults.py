"""The current-rate limit every law's command ends with (controllers.standard_map.slewed) and the
comparison's faults test (studies.compare.bench.fault_run) that judges it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quick_laws import quick_laws

from ceps_ctrl import export_host
from ceps_ctrl import params as param_sets
from controllers import standard_map
from plant.ceps import load_params
from studies.compare import bench
from studies.compare import compare as comparison

T_STEP = 3.0  # N m, a torque-sensor step far beyond what steering gives in one sample


@pytest.fixture(scope="module")
def plant():
    return load_params()


@pytest.fixture(scope="module")
def laws(plant):
    return quick_laws(plant)


def _replay(law, T_tb):
    """The law's outputs over the torque readings ``T_tb`` [N m] (motor still, vehicle at rest)."""
    m = law.model
    U = np.zeros((len(T_tb), len(m.input_names)))
    U[:, m.input_names.index("T_tb_s")] = T_tb
    Y = export_host.python_replay(m.F, law.xc0(), U, law.pc)
    return Y[:, m.output_names.index("i_tgt")]


@pytest.mark.parametrize("name", ["map", "static", "lugre", "ekf"])
def test_a_torque_step_ramps_the_current_at_the_rate_limit(laws, name):
    """A 3 N m torque-reading step: the map's boost slope times its lead asks for a current step
    beyond di_max T_s; the command ramps at exactly di_max T_s per sample (the limit is a slew, not
    a filter) and then meets the command of the same law without the limit. Not the EKF's: its
    estimate is driven by the current applied, so a different current history leaves a different
    estimate behind (its rack force a random walk in the model)."""
    law = laws[name]
    mp = law.params if name == "map" else law.params.map
    T_tb = np.r_[np.zeros(5), np.full(400, T_STEP)]
    step = mp.di_max / mp.sample_rate
    free_params = param_sets.replace(law.params, **{("di_max" if name == "map" else "map.di_max"): 1e12})
    free = _replay(law.spec.law(free_params, law.name), T_tb)
    limited = _replay(law, T_tb)
    assert np.max(np.abs(np.diff(free))) > 1.5 * step  # the step the limit is for
    d = np.diff(limited)
    assert np.max(np.abs(d)) <= step * (1 + 1e-12)
    assert d[4] == pytest.approx(math.copysign(step, free[5]), rel=1e-12)  # the step's first sample
    if name != "ekf":
        assert limited[-1] == pytest.approx(free[-1], rel=1e-9, abs=1e-9)


@pytest.fixture(scope="module")
def fault_setup():
    sc = comparison.STUDY.scenario({"weave": "no"})
    return sc, standard_map.load_params().di_max


def test_the_map_keeps_its_current_within_the_rate_limit_on_a_torque_offset(plant, laws, fault_setup):
    """The 1 N m torque-sensor offset mid-steer: the map has no monitor (detected is NaN, not 0)
    and its largest current step is within di_max T_s."""
    sc, di_max = fault_setup
    args = (sc.lissajous.load, sc.integration, di_max)
    r = bench.fault_run(plant, laws["map"], sc.faults, "torque_offset", *args)
    assert math.isnan(r.metrics["detected"])
    assert r.metrics["rate_ok"] == 1.0
    assert r.metrics["di_step"] <= di_max / standard_map.load_params().sample_rate * (1 + 1e-9)


def test_the_lugre_observer_detects_a_stuck_torque_sensor_and_not_a_healthy_one(plant, laws, fault_setup):
    """The observer's monitor reads the twist against the stuck torque reading: it trips after the
    fault (within the steer's half period, the twist changes sign) and never without it."""
    sc, di_max = fault_setup
    args = (sc.lissajous.load, sc.integration, di_max)
    healthy = bench.fault_run(plant, laws["lugre"], sc.faults, None, *args)
    stuck = bench.fault_run(plant, laws["lugre"], sc.faults, "torque_stuck", *args)
    assert healthy.metrics["detected"] == 0.0
    assert stuck.metrics["detected"] == 1.0
    assert 0.0 < stuck.metrics["t_detect"] <= 0.5 / sc.faults.frequency
    assert stuck.metrics["rate_ok"] == 1.0
