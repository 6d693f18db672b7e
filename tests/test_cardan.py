"""Cardan joints and the intermediate shaft against the closed forms of docs/physics/cardan.md.

Single joint (Seherr-Thoss et al. 2006): ``tan(psi) = tan(theta) / cos(b)``,
``dpsi/dtheta = cos(b) / (1 - sin(b)^2 cos(theta)^2)`` in ``[cos b, 1/cos b]``.
Two joints: yokes on the shaft in one plane cancel exactly; 90 deg apart they add,
``tan(theta_2) = tan(theta_1) / cos(b)^2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ceps_ctrl import params as param_sets
from ceps_ctrl.mechanics import Flange
from ceps_ctrl.model import Vars
from plant.ceps import load_params
from plant.components.cardan import CardanShaft, joint_angle, joint_ratio
from plant.parameters import CepsParams

BENDS = [math.radians(d) for d in (5.0, 20.0, 35.0)]
THETAS = np.linspace(-3.0 * math.pi, 3.0 * math.pi, 2401)


SHAFT = CardanShaft()


def _shaft(**changes: float) -> CepsParams:
    """The default set with ``intermediate_shaft`` fields changed."""
    return param_sets.replace(load_params(), **{f"intermediate_shaft.{k}": v for k, v in changes.items()})


class _Torques:
    """The shaft element's torques: T_int, on yoke 1 and 2 [N m], and the twist [rad]."""

    def __init__(self, th1: float, w1: float, th2: float, w2: float, p: CepsParams) -> None:
        out = SHAFT.evaluate({"a": Flange(th1, w1), "b": Flange(th2, w2)}, Vars({}), Vars({}), p)
        s = p.intermediate_shaft
        self.T_int, self.T_u1, self.T_u2 = out.y["T_int"], out.forces["a"], out.forces["b"]
        phase_2 = s.phase_u1 + s.yoke_phase
        self.twist = joint_angle(th1, s.bend_u1, s.phase_u1) - joint_angle(th2, s.bend_u2, phase_2)


def intermediate_shaft(th1: float, w1: float, th2: float, w2: float, p: CepsParams) -> _Torques:
    return _Torques(th1, w1, th2, w2, p)


def shaft_potential(th1: float, th2: float, p: CepsParams) -> float:
    return SHAFT.potential({"a": Flange(th1, 0.0), "b": Flange(th2, 0.0)}, Vars({}), p)


def _angles(theta: np.ndarray, bend: float, phase: float) -> np.ndarray:
    return np.array([joint_angle(float(t), bend, phase) for t in theta])


def _ratios(theta: np.ndarray, bend: float, phase: float) -> np.ndarray:
    return np.array([joint_ratio(float(t), bend, phase) for t in theta])


@pytest.mark.parametrize("bend", BENDS)
def test_joint_ratio_formula_and_range(bend: float) -> None:
    """joint_ratio = cos(b) / (1 - sin(b)^2 cos(theta)^2), within [cos b, 1/cos b], both reached."""
    r = _ratios(THETAS, bend, 0.0)
    hand = math.cos(bend) / (1.0 - math.sin(bend) ** 2 * np.cos(THETAS) ** 2)
    assert np.allclose(r, hand, rtol=1e-14, atol=0)
    assert np.all(r >= math.cos(bend) * (1 - 1e-14))
    assert np.all(r <= (1 + 1e-14) / math.cos(bend))
    assert r.min() == pytest.approx(math.cos(bend), rel=1e-12)  # theta = pi/2
    assert r.max() == pytest.approx(1.0 / math.cos(bend), rel=1e-12)  # theta = 0


@pytest.mark.parametrize("bend", BENDS)
@pytest.mark.parametrize("phase", [0.0, 0.7])
def test_joint_angle_closed_form_and_continuity(bend: float, phase: float) -> None:
    """tan(psi - phi) = tan(theta - phi) / cos(b); psi is continuous over three turns each way."""
    psi = _angles(THETAS, bend, phase)
    a, c = THETAS - phase, psi - phase
    # cross-multiplied form avoids the poles of tan
    assert np.allclose(np.sin(c) * np.cos(a) * math.cos(bend), np.sin(a) * np.cos(c), atol=1e-13)
    # same quadrant: the output turns with the input
    assert np.all(np.abs(psi - THETAS) < bend)
    step = np.diff(psi)
    assert np.all(step > 0) and np.max(step) < 1.1 / math.cos(bend) * (THETAS[1] - THETAS[0])
    # a full input turn is a full output turn
    assert joint_angle(2 * math.pi + 0.3, bend, phase) - joint_angle(0.3, bend, phase) == pytest.approx(
        2 * math.pi, abs=1e-13
    )


@pytest.mark.parametrize("bend", BENDS)
def test_joint_ratio_is_derivative_of_joint_angle(bend: float) -> None:
    """The velocity ratio is dpsi/dtheta of the angle map (central differences)."""
    h = 1e-6
    theta = THETAS[::10]
    dpsi = (_angles(theta + h, bend, 0.4) - _angles(theta - h, bend, 0.4)) / (2 * h)
    assert np.allclose(dpsi, _ratios(theta, bend, 0.4), rtol=1e-8, atol=0)


def test_phased_pair_cancels() -> None:
    """Equal bends, yokes in one plane: zero twist whenever theta_u1 = theta_u2."""
    for bend in BENDS:
        s = _shaft(bend_u1=bend, bend_u2=bend, yoke_phase=0.0, phase_u1=0.3)
        for theta in THETAS[::7]:
            out = intermediate_shaft(float(theta), 1.0, float(theta), 1.0, s)
            assert abs(out.twist) < 1e-14
            assert abs(out.T_int) < 1e-12
            assert shaft_potential(float(theta), float(theta), s) < 1e-20


@pytest.mark.parametrize("bend", BENDS)
def test_90_degree_yokes_add(bend: float) -> None:
    """Yokes 90 deg apart: zero twist at tan(theta_2) = tan(theta_1)/cos(b)^2; range [cos^2 b, 1/cos^2 b]."""
    s = _shaft(bend_u1=bend, bend_u2=bend, yoke_phase=math.pi / 2, phase_u1=0.0, k=1.0)

    def twist(theta_1: float, theta_2: float) -> float:
        return float(intermediate_shaft(theta_1, 0.0, theta_2, 0.0, s).twist)

    theta_1 = np.linspace(-1.5, 1.5, 61)
    theta_2 = np.array([brentq(lambda t2, t1=t1: twist(t1, t2), t1 - 0.7, t1 + 0.7, xtol=1e-15)
                        for t1 in theta_1])
    assert np.allclose(np.tan(theta_2), np.tan(theta_1) / math.cos(bend) ** 2, rtol=1e-10, atol=1e-12)
    # transmission ratio of the pair d theta_2 / d theta_1 from the closed form
    t1 = np.linspace(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3, 4001)
    t2 = np.arctan(np.tan(t1) / math.cos(bend) ** 2)
    ratio = np.gradient(t2, t1)
    assert ratio.min() == pytest.approx(math.cos(bend) ** 2, rel=1e-4)
    assert ratio.max() == pytest.approx(1.0 / math.cos(bend) ** 2, rel=1e-4)
    # the model's torque ratio across the shaft is the inverse of the pair's speed ratio
    for a, b in zip(theta_1[::6], theta_2[::6], strict=True):
        r1, r2 = joint_ratio(float(a), bend, 0.0), joint_ratio(float(b), bend, math.pi / 2)
        speed_ratio = r1 / r2  # d theta_2 / d theta_1 at zero twist
        hand = (1.0 / math.cos(bend) ** 2) * (1 + math.tan(a) ** 2) / (
            1 + math.tan(a) ** 2 / math.cos(bend) ** 4
        )
        assert speed_ratio == pytest.approx(hand, rel=1e-9)


def test_intermediate_shaft_does_virtual_work() -> None:
    """With c = 0 the yoke torques do exactly the work stored: T_u1 w1 + T_u2 w2 = -d/dt(k tw^2/2)."""
    s = _shaft(c=0.0, bend_u1=math.radians(20.0), bend_u2=math.radians(30.0),
               phase_u1=0.4, yoke_phase=math.radians(50.0))
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(20):
        th1, th2 = rng.uniform(-6.0, 6.0), 0.0
        th2 = th1 + rng.uniform(-0.05, 0.05)
        w1, w2 = rng.uniform(-5.0, 5.0, size=2)
        out = intermediate_shaft(th1, w1, th2, w2, s)
        power = out.T_u1 * w1 + out.T_u2 * w2
        dV = (
            shaft_potential(th1 + h * w1, th2 + h * w2, s) - shaft_potential(th1 - h * w1, th2 - h * w2, s)
        ) / (2 * h)
        assert power == pytest.approx(-dV, rel=1e-7, abs=1e-9 * s.intermediate_shaft.k)
        stored = 0.5 * s.intermediate_shaft.k * out.twist**2
        assert stored == pytest.approx(shaft_potential(th1, th2, s), rel=1e-14)


def test_ideal_torque_ratio_is_inverse_speed_ratio() -> None:
    """A single joint's torque ratio is the inverse of its speed ratio (lossless joint)."""
    s = _shaft(c=0.0, k=1000.0)
    rng = np.random.default_rng(3)
    for _ in range(10):
        th1 = rng.uniform(-4, 4)
        th2 = th1 + 0.01
        out = intermediate_shaft(th1, 0.0, th2, 0.0, s)
        r1 = joint_ratio(th1, s.intermediate_shaft.bend_u1, s.intermediate_shaft.phase_u1)
        assert -out.T_u1 / out.T_int == pytest.approx(r1, rel=1e-14)
