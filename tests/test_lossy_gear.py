"""The worm as a lossy gear at the column (plant.lumped_column) against hand calculations and the
full plant: its efficiencies, its loss at a torque and a power-flow direction, continuity through
the smoothed sign, the stuck mode, and the Stribeck samples the design model gives with the motor
carrying the column's friction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ceps_ctrl import params as param_sets
from plant import lumped_column, operating_points
from plant.ceps import ceps_model, design_model, load_params

COS20, TAN10 = math.cos(math.radians(20)), math.tan(math.radians(10))


@pytest.fixture(scope="module")
def plant():
    return load_params()


@pytest.fixture(scope="module")
def gear(plant):
    return lumped_column.lossy_gear(plant)


def _raised(p, k):
    f = p.worm.mesh.friction
    return param_sets.replace(
        p, **{"worm.mesh.friction.mu_c": k * f.mu_c, "worm.mesh.friction.mu_ba": k * f.mu_ba}
    )


def test_loss_coefficients_at_the_raised_breakaway_by_hand():
    """mu = 0.105 (the default breakaway 0.07 raised by half), beta = 20 deg, gamma = 10 deg:
    eta_f = (0.93969 - 0.10500 x 0.17633) / (0.93969 + 0.10500 / 0.17633) = 0.92118 / 1.53517 = 0.60005,
    eta_b = (0.93969 - 0.59547) / (0.93969 + 0.01851) = 0.34421 / 0.95821 = 0.35922, so the column
    loses 0.400 per N m transmitted while the motor drives and 1.784 while it is back-driven."""
    mu = 0.105
    eta_f, eta_b = lumped_column.worm_efficiencies(mu, math.radians(10), math.radians(20))
    assert eta_f == pytest.approx((COS20 - mu * TAN10) / (COS20 + mu / TAN10), rel=1e-12)
    assert eta_b == pytest.approx((COS20 - mu / TAN10) / (COS20 + mu * TAN10), rel=1e-12)
    assert (eta_f, eta_b) == pytest.approx((0.60005, 0.35922), abs=2e-5)
    g = lumped_column.LossyGear(
        gamma=math.radians(10), beta=math.radians(20), mu_c=mu, mu_ba=mu, v_sb=0.005, lever=0.2, N_pre=0.0
    )
    c_f, c_b = lumped_column.loss_coefficients(mu, g)
    assert c_f == pytest.approx(0.400, abs=1e-3)
    assert c_b == pytest.approx(1.784, abs=1e-3)


def test_gear_from_the_parameter_set(plant, gear):
    """Lever ``n_w r_wg / cos(gamma)`` = 20.5 x 0.011 m / cos(10 deg) = 0.22898 m/rad, preload's normal
    force ``2 k_c h0`` = 2 x 1e7 N/m x 5e-6 m = 100 N; lead and pressure angles and the Stribeck
    curve are the worm mesh's."""
    assert gear.lever == pytest.approx(20.5 * 0.011 / math.cos(math.radians(10)), rel=1e-12)
    assert gear.lever == pytest.approx(0.22898, abs=1e-5)
    assert gear.N_pre == pytest.approx(100.0, rel=1e-12)
    f = plant.worm.mesh.friction
    assert (gear.gamma, gear.beta, gear.mu_c, gear.mu_ba, gear.v_sb) == (
        plant.worm.gamma,
        plant.worm.mesh.beta,
        f.mu_c,
        f.mu_ba,
        f.v_sb,
    )


def test_loss_at_20_newton_metres_each_way_by_hand(gear):
    """Sliding at 1 rad/s (the mesh slips at 0.229 m/s, 46 Stribeck speeds: mu = mu_c = 0.05),
    20 N m transmitted. By hand: eta_f = (0.93969 - 0.00882) / (0.93969 + 0.28356) = 0.76098,
    eta_b = (0.93969 - 0.28356) / (0.93969 + 0.00882) = 0.69175; the preload's loss
    0.05 x 0.22898 x 100 = 1.1449 N m is in g already, so the load part is
    0.23902 x 20 - 1.1449 = 3.6355 N m while the motor drives and 0.44562 x 20 - 1.1449 = 7.7675 N m
    while the column back-drives it; below the lift-off torque 1.1449 / 0.23902 = 4.790 N m nothing."""
    L = lambda T_a, w: lumped_column.gear_loss(T_a, w, math.copysign(1.0, w), gear, None)  # noqa: E731
    assert L(20.0, 1.0) == pytest.approx(3.6355, abs=2e-4)
    assert L(-20.0, -1.0) == pytest.approx(3.6355, abs=2e-4)  # the same power flow mirrored
    assert L(-20.0, 1.0) == pytest.approx(7.7675, abs=2e-4)
    assert L(20.0, -1.0) == pytest.approx(7.7675, abs=2e-4)
    assert L(4.7, 1.0) == 0.0 and L(4.9, 1.0) > 0.0
    # the smoothed element meets the exact one where the torque is far above its smoothing width
    assert lumped_column.gear_loss(20.0, 1.0, 1.0, gear, 0.01) == pytest.approx(3.6355, abs=2e-3)


def test_static_curve_carries_the_loss_of_the_power_flow(plant, gear):
    """The static curve opposes the motion with ``g(w) + L``: motor driving (``T_a w > 0``) the forward
    loss, back-driven the backward one; at rest the mesh's coefficient is its breakaway ``mu_ba``."""
    f = lumped_column.ColumnFriction(T_c=2.0, T_s=3.0, omega_s=0.02, b=0.01, gear=gear)
    g1 = 2.0 + 1.0 * math.exp(-((1.0 / 0.02) ** 2))
    assert lumped_column.steady_torque(1.0, 20.0, f, 1e-6) == pytest.approx(g1 + 3.6355 + 0.01, abs=1e-3)
    assert lumped_column.steady_torque(1.0, -20.0, f, 1e-6) == pytest.approx(g1 + 7.7675 + 0.01, abs=1e-3)
    assert lumped_column.steady_torque(-1.0, -20.0, f, 1e-6) == pytest.approx(-(g1 + 3.6355 + 0.01), abs=1e-3)
    assert lumped_column.mesh_coefficient(0.0, gear) == gear.mu_ba


def test_loss_is_continuous_through_the_smoothed_sign(gear):
    """20 N m transmitted, the column's speed passing through zero under the static law's smoothed
    sign ``tanh(w / w_0)``: the load part goes from the back-driven loss to the driving one without a
    step (halving the grid halves the largest step between neighbours: a bounded slope), through
    the mean of the two coefficients at ``w = 0``."""
    w0, eps, T_a = 0.02, 0.05, 20.0

    def L(w):
        return np.array([float(lumped_column.gear_loss(T_a, x, math.tanh(x / w0), gear, eps)) for x in w])

    steps = []
    for n in (2001, 4001):
        w = np.linspace(-0.2, 0.2, n)
        steps.append(float(np.max(np.abs(np.diff(L(w))))))
    assert steps[1] == pytest.approx(steps[0] / 2, rel=0.05)
    mu0 = gear.mu_ba
    c_f, c_b = lumped_column.loss_coefficients(mu0, gear)
    x = 0.5 * (c_f + c_b) * math.hypot(T_a, eps) - mu0 * gear.lever * gear.N_pre
    mean = 0.5 * (x + math.hypot(x, eps))  # the smooth clip
    assert float(lumped_column.gear_loss(T_a, 0.0, 0.0, gear, eps)) == pytest.approx(mean, rel=1e-12)
    ends = L(np.array([-0.2, 0.2]))
    assert ends[0] == pytest.approx(0.44562 * 20 - 1.1449, rel=1e-3)
    assert ends[1] == pytest.approx(0.23902 * 20 - 1.1449, rel=1e-3)


def _stuck_run(f, pre, T_a, T_ext, J, eps, t_ramp):
    """A column of inertia ``J`` on the dynamic element, the motor transmitting ``T_a`` and an external
    torque rising linearly to ``T_ext`` over ``t_ramp``, then held as long: ``J w' = T_ext(t) - T_f(z,
    z', w, T_a)`` from rest (a slow rise, so the presliding speeds stay far below the Stribeck speed);
    the final angle [rad], speed [rad/s] and bristle state [rad]."""

    def rhs(t, x):
        th, w, z = x
        zd = float(lumped_column.bristle_rate(z, w, f, pre, 1e-9))
        T = T_ext * min(t / t_ramp, 1.0)
        return [w, (T - float(lumped_column.torque(z, zd, w, T_a, f, pre, eps))) / J, zd]

    sol = solve_ivp(rhs, (0.0, 2 * t_ramp), [0.0, 0.0, 0.0], method="Radau", rtol=1e-8, atol=1e-12)
    assert sol.success
    return float(sol.y[0, -1]), float(sol.y[1, -1]), float(sol.y[2, -1])


def test_stuck_mode_holds_between_the_backward_and_forward_limits(gear):
    """At rest the element holds any torque between its breakaway limits, and which limit applies is
    the power flow the slip would have: with 20 N m transmitted the mesh at its breakaway coefficient
    loses 4.52 N m more pushed along the motor's torque (c_f = 0.306) and 13.48 N m more held
    against it (c_b = 0.754). Held, the column stops within a few presliding angles and its bristle
    rests where ``T = zeta (g + c(zeta) T_a - T_pre)``, ``c(zeta) = ((1 + zeta) c_f + (1 - zeta) c_b)
    / 2`` (a quadratic in ``zeta = sigma0 z / g``). A torque of g + 1.2 L_f breaks the column away
    along the motor's torque; the same torque against it is held."""
    f = lumped_column.ColumnFriction(T_c=2.0, T_s=3.0, omega_s=0.02, b=0.0, gear=gear)
    J = 0.15
    pre = lumped_column.presliding_at_angle(f, 1e-3, J, 1.0)
    T_a, eps = 20.0, 0.01
    c_f, c_b = lumped_column.loss_coefficients(gear.mu_ba, gear)
    T_pre = gear.mu_ba * gear.lever * gear.N_pre
    L_f, L_b = c_f * T_a - T_pre, c_b * T_a - T_pre
    assert (L_f, L_b) == pytest.approx((4.52, 13.48), abs=0.01)
    g0 = f.T_s
    theta_pre = g0 / pre.sigma0

    def zeta_held(T):
        # zeta (g0 - T_pre + T_a (c_f + c_b) / 2) + zeta^2 T_a (c_f - c_b) / 2 = T, the root in [-1, 1]
        roots = np.roots([T_a * (c_f - c_b) / 2, g0 - T_pre + T_a * (c_f + c_b) / 2, -T])
        return float(next(r.real for r in roots if abs(r.imag) < 1e-12 and -1 <= r.real <= 1))

    for T_ext in (g0 + 0.8 * L_f, -(g0 + 0.8 * L_b), -(g0 + 1.2 * L_f)):
        th, w, z = _stuck_run(f, pre, T_a, T_ext, J, eps, 1.0)
        assert abs(w) < 1e-6 and abs(th) < 5 * theta_pre, T_ext
        assert pre.sigma0 * z / g0 == pytest.approx(zeta_held(T_ext), rel=1e-3), T_ext
    th, w, _ = _stuck_run(f, pre, T_a, g0 + 1.2 * L_f, J, eps, 1.0)
    assert th > 100 * theta_pre and w > 0


def test_derived_loss_meets_the_full_plant_in_steady_sliding(plant, gear):
    """The full plant (compliant worm mesh with its bearings) sliding at 1 rad/s, the motor
    transmitting +-10 N m against a rack load that takes it: the friction beyond the unloaded
    column's is the lossy gear's within 10 % both ways (measured 1.275 against 1.245 N m driving,
    3.480 against 3.311 N m back-driven; the rack mesh and bearings add the rest)."""
    m = ceps_model("angle")
    ratios = design_model("two_inertia", "angle", "lag").mechanism.ratios(plant)
    G, n = ratios["r"], ratios["m"]

    def friction(T_a):
        F_ld = T_a / G
        i_tgt = T_a / (n * plant.motor.k_t)
        op = operating_points.sliding(plant, 1.0, "angle", model=m, F_ld=F_ld, i_tgt=i_tgt)
        y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(plant))).ravel())
        return float(y["T_sw"]) + n * float(y["T_m"]) - F_ld * G

    T0 = friction(0.0)
    for T_a in (10.0, -10.0):
        derived = float(lumped_column.gear_loss(T_a, 1.0, 1.0, gear, None))
        assert friction(T_a) - T0 == pytest.approx(derived, rel=0.10), T_a


def test_stribeck_samples_are_the_full_plants_unloaded_friction(plant):
    """With the worm's friction raised by a quarter, the design model sliding with the motor carrying
    the column's friction gives the full plant's unassisted friction within 1 % at a slow and a fast
    rate (the worm mesh on its preload in both)."""
    p = _raised(plant, 1.25)
    rates = np.array([0.005, 1.0])
    T_f, T_a = lumped_column.motor_driven_samples(p, rates)
    assert T_a == pytest.approx(T_f, rel=0.05)  # the motor carries the friction: the driver's torque is small
    m = ceps_model("angle")
    for w, T in zip(rates, T_f, strict=True):
        op = operating_points.sliding(p, float(w), "angle", model=m)
        y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
        assert T == pytest.approx(float(y["T_sw"]), rel=0.01), w


def test_transmitted_torque_carries_the_compensations_own_share(gear):
    """A motor torque of 20 N m plus 0.8 of the load part, sliding at 1 rad/s: driving, the worm
    transmits T = (20 - 0.8 x 1.1449) / (1 - 0.8 x 0.23902) = 23.596 N m, back-driven
    T = (20 + 0.8 x 1.1449) / (1 + 0.8 x 0.44562) = 15.419 N m; each is the fixed point
    T = 20 + 0.8 s L(T). Below the lift-off (3 N m) the load part stays zero."""
    for s, T_hand in ((1.0, 23.596), (-1.0, 15.419)):
        T = float(lumped_column.transmitted_torque(20.0, s, 1.0, 0.8, gear, 1e-6))
        assert T == pytest.approx(T_hand, abs=2e-3)
        assert T == pytest.approx(20.0 + 0.8 * s * lumped_column.gear_loss(T, 1.0, s, gear, None), rel=1e-9)
    T = float(lumped_column.transmitted_torque(3.0, 1.0, 1.0, 0.8, gear, 1e-6))
    assert lumped_column.gear_loss(T, 1.0, 1.0, gear, None) == 0.0
