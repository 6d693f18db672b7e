"""The transition study (studies/vehicle/transition.py): ramp profile, return metrics, physics, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controllers import standard_map
from plant.ceps import load_params
from plant.friction import frictionless
from studies.cli import main
from studies.vehicle import transition

REDUCED = {"amplitude_iterations": 2, "amplitude_tolerance": 0.05, "hold": "1 s", "after_release": "2 s"}


def test_triangle_ramps_at_the_rate_through_centre() -> None:
    """0 -> A in A/rate, down through 0 to -A, back up; the rate is +-rate throughout."""
    A, rate = math.radians(10.0), math.radians(5.0)
    prof = transition.triangle(A, rate)
    T1 = A / rate
    t = np.array([0.0, 0.5 * T1, T1, 2 * T1, 3 * T1, 4 * T1, 5 * T1])
    assert prof.theta(t) == pytest.approx(A * np.array([0.0, 0.5, 1.0, 0.0, -1.0, 0.0, 1.0]), abs=1e-12)
    tm = np.array([0.5 * T1, 1.5 * T1, 2.5 * T1, 3.5 * T1])
    assert prof.omega(tm) == pytest.approx(rate * np.array([1.0, -1.0, -1.0, 1.0]))


def test_return_metrics_of_an_exponential_return() -> None:
    """``theta = th_res + (th_0 - th_res) exp(-t/tau)``: return time tau ln 10, no overshoot."""
    t = np.linspace(0.0, 6.0, 6001)
    th0, res, tau, t_rel = 0.1, 0.02, 0.3, 1.0
    th = np.where(t < t_rel, th0, res + (th0 - res) * np.exp(-(t - t_rel) / tau))
    m = transition.return_metrics(t, th, 0 * t, t_rel, 0.5)
    assert m["release_angle"] == pytest.approx(th0)
    assert m["residual_angle"] == pytest.approx(res, rel=1e-5)
    assert m["returnability"] == pytest.approx(0.8, rel=1e-4)
    assert m["return_time"] == pytest.approx(tau * math.log(10.0), abs=2e-3)
    assert m["overshoot"] == 0.0


@pytest.fixture(scope="module")
def transitions() -> dict[float, dict]:
    p, sc, law = load_params(), transition.STUDY.scenario(REDUCED), standard_map.law()
    return {k: transition.run_case(transition.TransitionCase(p, sc, law, k)) for k in (0.5, 1.0, 2.0)}


def test_friction_holds_the_wheel_off_centre(transitions) -> None:
    """More friction: wider torque loop, more angle left after the release, lower returnability."""
    m = {k: r["metrics"] for k, r in transitions.items()}
    for k in m:
        assert m[k]["stiffness_at_centre"] > 0
        assert abs(m[k]["release_angle"]) > 0.5 * transition.STUDY.scenario(REDUCED).release_angle
    for name in ("torque_width_at_zero_angle", "angle_width_at_zero_torque", "residual_angle"):
        assert m[0.5][name] < m[1.0][name] < m[2.0][name], name
    assert m[2.0]["returnability"] < m[1.0]["returnability"] < 1.0


def test_without_friction_the_wheel_returns_to_centre() -> None:
    """Friction x1e-3 (all of it): the aligning and weight moments bring the wheel back to centre."""
    p = frictionless(load_params(), 1e-3)
    sc = transition.STUDY.scenario(REDUCED | {"after_release": "3 s"})
    m = transition.run_case(transition.TransitionCase(p, sc, standard_map.law(), 1.0))["metrics"]
    assert abs(m["residual_angle"]) < 0.02 * abs(m["release_angle"])
    assert m["returnability"] == pytest.approx(1.0, abs=0.02)
    assert abs(m["residual_yaw_rate"]) < math.radians(0.05)


def test_transition_from_the_cli(tmp_path) -> None:
    """``study transition`` writes both figures, the ramp and return data and the metrics."""
    argv = ["study", "transition", "--out", str(tmp_path), "--set", "friction_scales=[1.0]"]
    for k, v in REDUCED.items():
        argv += ["--set", f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}"]
    assert main(argv) == 0
    folder = tmp_path / "transition"
    files = {f.name for f in folder.iterdir()}
    assert {
        "torque_vs_angle.png",
        "return_to_centre.png",
        "ramp_x1.csv",
        "return_x1.csv",
        "metrics.json",
    } <= files
    meta = json.loads((folder / "metrics.json").read_text())
    assert meta["metrics"]["stiffness_at_centre"]["unit"] == "N*m/deg"
