"""Linear studies (bode-direct, bode-inverse, step-linear, margins, reduced-models) against hand physics.

Reduced resolution throughout; every study is also run from the CLI and its metrics parsed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plant import operating_points as OP
from plant import reduced as R
from plant.ceps import load_params
from studies.cli import main
from studies.linear.common import plant_linear, response


@pytest.fixture(scope="module")
def plant():
    return load_params()


def _run(tmp_path, name: str, *sets: str) -> dict:
    argv = ["study", name, "--out", str(tmp_path)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    d = json.loads((tmp_path / name / "metrics.json").read_text())
    assert all(math.isfinite(m["value"]) or math.isinf(m["value"]) for m in d["metrics"].values())
    return {k: m["value"] for k, m in d["metrics"].items()}


def test_step_linear_final_value_is_static_balance(tmp_path):
    """At a steady state the wheel does not accelerate: T_tb = T_drv, so a unit step ends at 1."""
    m = _run(tmp_path, "step-linear")
    assert m["T_tb_static"] == pytest.approx(1.0, rel=1e-3)
    assert m["T_tb_final"] == pytest.approx(m["T_tb_static"], rel=0.03)
    # the torsion bar twists by T_tb / k_tb; the column below it can only add to the wheel angle
    assert m["theta_sw_static"] >= (1.0 - 1e-6) / load_params().torsion_bar.k_tb
    assert m["x_r_static"] > 0  # the rack moves the way the driver turns
    csv = (tmp_path / "step-linear" / "step.csv").read_text().splitlines()
    assert len(csv) > 100


def test_two_inertia_static_compliance(plant):
    """Presliding yoke spring k_f to ground: theta_sw / T_drv = 1/k_tb + 1/k_f, x_r / T_drv = r_eff / k_f."""
    fr = R.yoke_friction(plant, "rest")
    two = R.two_inertia(plant, fr)
    f = plant.yoke.friction
    r = plant.rack_pinion.r_p * math.cos(plant.rack_pinion.helix_p) / math.cos(plant.rack_pinion.helix_r)
    k_f = f.sigma0 * plant.yoke.preload * r**2
    H = response(two, "theta_sw", "T_drv", np.array([1e-4]))[0]
    assert abs(H) == pytest.approx(1 / plant.torsion_bar.k_tb + 1 / k_f, rel=1e-4)
    Hx = response(two, "x_r", "T_drv", np.array([1e-4]))[0]
    assert abs(Hx) == pytest.approx(r / k_f, rel=1e-4)
    # the three-inertia model adds the series shaft compliance 1/k_s in theta_sw
    three = R.three_inertia(plant, fr)
    k_s = 1 / (1 / plant.column_shaft.k + 1 / plant.intermediate_shaft.k + 1 / plant.pinion_shaft.k)
    H3 = response(three, "theta_sw", "T_drv", np.array([1e-4]))[0]
    assert abs(H3) == pytest.approx(1 / plant.torsion_bar.k_tb + 1 / k_s + 1 / k_f, rel=1e-4)


def test_held_wheel_static_gain_is_lever_and_full_model_loses_to_efficiency(plant):
    """Wheel held, assist off: the lossless reduced model passes F_ld r_eff to the rig; the full
    model in sliding (rack back-driving) passes less, by the mesh efficiency and yoke load."""
    op = OP.sliding(plant, -3.0, "angle", F_ld=2000.0)
    fr = R.yoke_friction(plant, "sliding", op.x["v_r"])
    rig = plant.driver_rig
    held = R.held_wheel(R.two_inertia(plant, fr), rig.k_rig, rig.c_rig)
    r = R.rack_gain(plant)
    H = response(held, "T_sw", "F_ld", np.array([1e-3]))[0]
    assert abs(H) == pytest.approx(r, rel=1e-3)
    Hf = response(plant_linear(plant, op, "angle"), "T_sw", "F_ld", np.array([0.5]))[0]
    assert 0.85 * r < abs(Hf) < r


def test_bode_direct_mass_line(tmp_path):
    """Sliding, assist off, no rack spring: x_r / T_sw follows r_eff / (J_tot w^2) below the
    torsion-bar mode (~10.6 Hz; at 1 Hz the correction is ~1 %)."""
    m = _run(tmp_path, "bode-direct", "f=[1.0, 2.0]")
    assert m["x_r_T_drv_open_dc_mag"] == pytest.approx(m["x_r_T_drv_open_mass_line"], rel=0.03)
    # the assist adds torque at the column: the closed loop moves the rack more per N m
    assert m["x_r_T_drv_closed_dc_mag"] > m["x_r_T_drv_open_dc_mag"]


def test_bode_inverse_against_nonlinear(tmp_path):
    """Presliding (rest) holds the mechanism on the bristle springs: far stiffer than the
    nonlinear run, whose rack swing exceeds the presliding range; the ratios in the metrics
    equal the magnitudes of the comparison table."""
    m = _run(tmp_path, "bode-inverse", "f=[1.0, 5.0]")
    assert m["rest_ratio_lowest_f"] < 0.2
    rows = (tmp_path / "bode-inverse" / "comparison.csv").read_text().splitlines()
    head = [h.split(" [")[0] for h in rows[0].split(",")]
    first = dict(zip(head, map(float, rows[1].split(",")), strict=True))
    assert first["sliding_ratio"] == pytest.approx(first["sliding_mag"] / first["nonlinear_mag"], rel=1e-9)
    assert m["sliding_ratio_lowest_f"] == pytest.approx(first["sliding_ratio"], rel=1e-9)
    # the quasi-static lever bounds every linear low-frequency response from above
    r = R.rack_gain(load_params())
    assert first["sliding_mag"] < r and first["rest_mag"] < r


def test_margins_and_reduced_models_run(tmp_path):
    mm = _run(tmp_path, "margins", "T_tb=[2.0]", "v_veh=[0.0]", "regimes=\"sliding\"")
    assert mm["lead_sliding_all_stable"] == 1.0
    rm = _run(tmp_path, "reduced-models", "f_direct=[0.5, 2.0]", "f_inverse=[1.0, 10.0]")
    # below the wheel anti-resonance the rigid-column models follow the full one closely
    assert rm["direct_two_x_r_T_drv_err_max"] < 0.05
    assert rm["direct_three_T_tb_T_drv_err_max"] < 0.05
