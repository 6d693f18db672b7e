"""The single-track vehicle on the rack port (plant.components.vehicle) against closed forms.

Oracles: the steady single-track formulas with the understeer gradient
``K = m (l_r/C_f - l_f/C_r)/l`` and ``r/delta = u/(l + K u^2)`` (Rajamani 2012, ch. 3); the
rack force by hand from the front-axle force balance ``F_yf = m a_y l_r / l``, the trails and
the steering arm; the weight (jacking) moment from an independent geometric computation (the
lowest rim point of each wheel disc turned about its kingpin axis by scipy's rotations,
differentiated numerically); the tyre lag from a simulated step; the hands-off stability from
the eigenvalues of the linearised plant (ceps_ctrl.linearize).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from ceps_ctrl import params as param_sets
from ceps_ctrl.linearize import linearize, linearize_discrete, modes, sampled_loop, zoh
from ceps_ctrl.mechanics import Assembly, Body
from controllers import standard_map
from plant.ceps import RACK_PORTS, ceps_model, load_params
from plant.components import vehicle
from plant.friction import frictionless
from plant.operating_points import at_rest
from plant.parameters import CepsParams
from plant.sensors import SENSOR_SOURCES

G_N = 9.80665


@pytest.fixture(scope="module")
def p() -> CepsParams:
    return load_params()


@pytest.fixture(scope="module")
def vehicle_only():
    """The vehicle element alone, its rack held at a position (speed-imposed body, ``v_r = 0``)."""
    rack = Body("r", "rack", lambda q: q.rack_pinion.m_r, translational=True, motion="speed")
    return Assembly("vehicle_only", [rack], [vehicle.VehicleLoad()], CepsParams).model()


def _steady(model, p: CepsParams, delta: float, speed: float) -> tuple[dict, dict]:
    """Steady cornering of the held-rack vehicle at rotation ``delta`` [rad] and ``speed`` [m/s].

    The vehicle equations are affine in its states: ``f(x) = f(0) + A x``, solved for ``f = 0``.
    """
    veh_states = ["v_y", "omega_z", "alpha_f", "alpha_r"]
    x0 = model.vector("state", {"x_r": delta * p.vehicle.steering.l_sa})
    u = model.vector("input", {"v_veh": speed})
    pv = model.pvec(p)
    idx = [model.index("state", n) for n in veh_states]
    A = np.array(model.jacobians()(x0, u, pv)[0])[np.ix_(idx, idx)]
    f0 = np.array(model.f(x0, u, pv)).ravel()[idx]
    x = x0.copy()
    x[idx] = np.linalg.solve(A, -f0)
    xd = np.array(model.f(x, u, pv)).ravel()
    assert np.max(np.abs(xd[idx])) < 1e-9
    y = model.named("output", np.array(model.h(x, u, pv)).ravel())
    return model.named("state", x), {k: float(v) for k, v in y.items()}


def _axis_vertical(geo) -> float:
    return 1.0 / math.sqrt(1.0 + math.tan(geo.kingpin) ** 2 + math.tan(geo.caster) ** 2)


# --------------------------------------------------------------------------------- steady cornering
@pytest.mark.parametrize("speed", [10.0, 100 / 3.6, 40.0])
def test_steady_yaw_rate_gain_and_lateral_acceleration(vehicle_only, p, speed: float) -> None:
    """``r / delta_w = u / (l + K u^2)`` and ``a_y = u r`` in steady cornering (Rajamani 2012, ch. 3)."""
    veh = p.vehicle
    l = veh.l_f + veh.l_r
    K = veh.m * (veh.l_r / veh.front.C_alpha - veh.l_f / veh.rear.C_alpha) / l
    delta = math.radians(2.0)
    x, y = _steady(vehicle_only, p, delta, speed)
    delta_w = delta * _axis_vertical(veh.steering)
    assert y["delta_w"] == pytest.approx(delta_w, rel=1e-12)
    assert x["omega_z"] / delta_w == pytest.approx(speed / (l + K * speed**2), rel=1e-9)
    assert y["a_y"] == pytest.approx(speed * x["omega_z"], rel=1e-9)


def test_oversteer_gain_grows_towards_the_critical_speed(vehicle_only, p) -> None:
    """An oversteering set (``K < 0``) has the gain ``u / (l + K u^2)`` above the neutral ``u / l``."""
    q = param_sets.replace(p, **{"vehicle.rear.C_alpha": 0.6 * p.vehicle.front.C_alpha})
    veh = q.vehicle
    l = veh.l_f + veh.l_r
    K = veh.m * (veh.l_r / veh.front.C_alpha - veh.l_f / veh.rear.C_alpha) / l
    assert K < 0
    u = 0.5 * math.sqrt(l / -K)  # half the critical speed
    x, y = _steady(vehicle_only, q, math.radians(1.0), u)
    gain = x["omega_z"] / y["delta_w"]
    assert gain == pytest.approx(u / (l + K * u * u), rel=1e-9)
    assert gain > u / l


def test_understeer_gradient_property(p) -> None:
    """``Vehicle.understeer_gradient`` is ``m (l_r/C_f - l_f/C_r) / l`` (hand value of the shipped car)."""
    # 1573 kg (1.58/160e3 - 1.10/160e3) / 2.68 m = 1.7608e-3 rad/(m/s^2)
    assert p.vehicle.understeer_gradient == pytest.approx(1573 * (1.58 - 1.10) / 160e3 / 2.68, rel=1e-12)


def _rim_lift(delta: float, geo) -> float:
    """Sum over both wheels of the lowest rim point's height [m], by brute force (independent oracle).

    Each wheel is a disc of radius ``R_w`` centred at ``(-t_m, +-r_s, R_w)`` from the kingpin
    axis' ground point, in the x-z plane, turned by ``delta`` about the axis (scipy rotation);
    its lowest point is searched along the rim.
    """
    tl, tn = math.tan(geo.kingpin), math.tan(geo.caster)
    total = 0.0
    for side in (1.0, -1.0):
        k = np.array([-tn, -side * tl, 1.0])
        rot = Rotation.from_rotvec(delta * k / np.linalg.norm(k))
        centre = np.array([-geo.t_m, side * geo.r_s, geo.R_w])

        def z(phi: float, rot=rot, centre=centre) -> float:
            pt = centre + geo.R_w * np.array([math.sin(phi), 0.0, -math.cos(phi)])
            return float(rot.apply(pt)[2])

        phis = np.linspace(-math.pi, math.pi, 721)
        k0 = int(np.argmin([z(f) for f in phis]))
        res = minimize_scalar(
            z, bounds=(phis[k0] - 0.01, phis[k0] + 0.01), method="bounded", options={"xatol": 1e-12}
        )
        total += res.fun
    return total


@pytest.mark.parametrize("delta", [0.02, 0.1, 0.3])
def test_weight_moment_matches_the_lifted_rims(p, delta: float) -> None:
    """``M_w = (F_zf/2) d(sum h)/d delta``, with ``h`` the lowest rim point of each turned wheel."""
    veh = p.vehicle
    F_zf = veh.m * G_N * veh.l_r / (veh.l_f + veh.l_r)
    step = 1e-4
    dh = (_rim_lift(delta + step, veh.steering) - _rim_lift(delta - step, veh.steering)) / (2 * step)
    assert float(vehicle.weight_moment(delta, veh)) == pytest.approx(0.5 * F_zf * dh, rel=1e-5)
    assert float(vehicle.wheel_lift(delta, veh.steering)[0]) == pytest.approx(
        _rim_lift(delta, veh.steering), abs=1e-10
    )


def test_weight_centring_stiffness_small_angle(p) -> None:
    """Small angles: ``M_w = -k_w delta``, ``k_w = F_zf k_z^2 (R tan(l)^2 + r_s tan(l) - t_m tan(n))``.

    By hand for the shipped car: F_zf = 1573 * 9.80665 * 1.58 / 2.68 = 9094 N; the bracket is
    0.31 * 0.05330 + 0.010 * 0.23087 - 0.020 * 0.06993 = 0.017445 m; k_z^2 = 1 / 1.06030, so
    k_w = 149.6 N m/rad. Kingpin inclination centres, caster with trail de-centres.
    """
    veh = p.vehicle
    k_w = float(vehicle.centring_stiffness(veh))
    assert k_w == pytest.approx(149.6, rel=2e-3)
    step = 1e-3
    rim = 0.5 * 9094.4 * (_rim_lift(step, veh.steering) - _rim_lift(-step, veh.steering)) / (2 * step)
    assert rim == pytest.approx(0.0, abs=1e-6)  # symmetric loads: no first-order moment
    m_small = 0.5 * 9094.4 * (_rim_lift(2 * step, veh.steering) - _rim_lift(0.0, veh.steering)) / (2 * step)
    assert -m_small / step == pytest.approx(k_w, rel=2e-3)
    no_kingpin = param_sets.replace(p, **{"vehicle.steering.kingpin": 0.0}).vehicle
    assert float(vehicle.centring_stiffness(no_kingpin)) < 0  # caster alone lowers the car when steered


def test_rack_force_at_a_lateral_acceleration_by_hand(vehicle_only, p) -> None:
    """Steady cornering: ``F_veh = (k_z (t_p + t_m) m a_y l_r / l - M_w(delta)) / l_sa``.

    Hand numbers at 100 km/h and delta = 1 deg (shipped car): ``a_y = u^2 delta_w / (l + K u^2)``,
    ``F_yf = m a_y l_r / l`` from the force and moment balance, the lever of the total trail
    50 mm times ``k_z`` through the 105 mm steering arm; ``M_w`` from the rims.
    """
    veh, geo = p.vehicle, p.vehicle.steering
    u, delta = 100 / 3.6, math.radians(1.0)
    _, y = _steady(vehicle_only, p, delta, u)
    l = veh.l_f + veh.l_r
    K = veh.m * (veh.l_r / veh.front.C_alpha - veh.l_f / veh.rear.C_alpha) / l
    kz = _axis_vertical(geo)
    a_y = u * u * kz * delta / (l + K * u * u)
    F_yf = veh.m * a_y * veh.l_r / l
    F_zf = veh.m * G_N * veh.l_r / l
    step = 1e-4
    M_w = 0.5 * F_zf * (_rim_lift(delta + step, geo) - _rim_lift(delta - step, geo)) / (2 * step)
    hand = (kz * (geo.t_p + geo.t_m) * F_yf - M_w) / geo.l_sa
    assert y["a_y"] == pytest.approx(a_y, rel=1e-9)
    assert y["F_yf"] == pytest.approx(F_yf, rel=1e-9)
    assert y["F_veh"] == pytest.approx(hand, rel=1e-6)
    assert y["F_load"] == pytest.approx(hand, rel=1e-6)  # F_ld = 0
    # by hand: K u^2 = 1.3587 m, a_y = 771.6 * 0.016950 / 4.0387 = 3.238 m/s^2 (0.330 g),
    # F_yf = 3003 N, trail moment 145.8 N m, weight moment -149.6 * 0.01745 = -2.61 N m
    assert a_y / G_N == pytest.approx(0.3302, abs=5e-4)
    assert hand == pytest.approx((145.83 + 2.61) / 0.105, rel=2e-3)


def test_tyre_lag_time_constant_is_relaxation_length_over_speed(vehicle_only, p) -> None:
    """Steered by a step with the body held still, ``alpha_f`` rises as ``1 - exp(-t u / sigma_f)``."""
    q = param_sets.replace(p, **{"vehicle.m": 1e12, "vehicle.I_z": 1e12, "vehicle.front.sigma": 0.6})
    pv = vehicle_only.pvec(q)
    delta = math.radians(1.0)
    for u in (10.0, 30.0):
        uu = vehicle_only.vector("input", {"v_veh": u})
        x0 = vehicle_only.vector("state", {"x_r": delta * q.vehicle.steering.l_sa})
        i_a = vehicle_only.index("state", "alpha_f")
        tau = 0.6 / u
        sol = solve_ivp(
            lambda t, x, uu=uu: np.array(vehicle_only.f(x, uu, pv)).ravel(),
            (0.0, 5 * tau),
            x0,
            rtol=1e-10,
            atol=1e-12,
            dense_output=True,
        )
        final = delta * _axis_vertical(q.vehicle.steering)
        t = np.linspace(0.0, 5 * tau, 20001)
        frac = sol.sol(t)[i_a] / final
        t63 = float(np.interp(1.0 - math.exp(-1.0), frac, t))
        assert t63 == pytest.approx(tau, rel=1e-4)


# -------------------------------------------------------------------------------- inside the plant
def test_rack_port_is_a_structural_choice() -> None:
    """The default plant is unchanged; the vehicle plant adds four states and reads ``v_veh``."""
    spring, veh = ceps_model("torque"), ceps_model("torque", "vehicle")
    assert RACK_PORTS == ("spring", "vehicle")
    assert spring.name == "ceps_torque" and spring.nx == 25
    assert veh.nx == 29 and veh.state_names[:25] == spring.state_names
    assert veh.state_names[25:] == ["v_y", "omega_z", "alpha_f", "alpha_r"]
    assert set(spring.input_names) == set(veh.input_names)  # F_ld stays an input
    with pytest.raises(ValueError, match="rack_port must be one of"):
        ceps_model("torque", "trailer")


def test_steady_cornering_in_the_plant_by_hand(p) -> None:
    """Wheel held at 5 deg, 100 km/h, no assist, friction unloaded (bristles 0): the steady state.

    The road-wheel angle follows the rack, the lateral acceleration is the single-track gain
    of it, the rack carries the vehicle's force plus ``F_ld``, and the torsion bar holds that
    force through the rack gain: ``T_tb = G (F_ld + F_veh)`` (Cardan pair phased to cancel).
    """
    m = ceps_model("angle", "vehicle")
    veh, u = p.vehicle, 100 / 3.6
    l = veh.l_f + veh.l_r
    K = veh.m * (veh.l_r / veh.front.C_alpha - veh.l_f / veh.rear.C_alpha) / l
    for F_ld in (0.0, 300.0):
        op = at_rest(p, "angle", theta_ref=math.radians(5.0), F_ld=F_ld, v_veh=u, model=m)
        y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
        y = {k: float(v) for k, v in y.items()}
        assert y["delta_w"] == pytest.approx(
            y["x_r"] / veh.steering.l_sa * _axis_vertical(veh.steering), rel=1e-9
        )
        assert y["a_y"] == pytest.approx(u * u * y["delta_w"] / (l + K * u * u), rel=1e-6)
        assert y["F_load"] == pytest.approx(F_ld + y["F_veh"], rel=1e-12)
        assert y["T_tb"] == pytest.approx(p.rack_pinion.G * y["F_load"], rel=1e-4)


def _slow_modes(sys, f_max: float = 5.0):
    return [mo for mo in modes(sys) if abs(mo.lam) > 1e-6 and mo.f_n < f_max]


def test_hands_off_straight_ahead_stability(p) -> None:
    """Eigenvalues of the linearised plant + vehicle, straight ahead, hands off (``T_drv = 0``).

    Without friction and without assist (motor current held at 0) the free-control mode of
    steering and vehicle (about 1.5 Hz) is damped at 15 m/s and grows above a critical speed
    (100 km/h, 40 m/s): the damping the tyres give the steering falls with speed and the
    column has almost none of its own (the free-steering instability; Pacejka 2012, ch. 1).
    The standard map's motor-speed damping makes it stable at 100 km/h; with the parameter
    set's friction (presliding at rest) the column is held and every mode decays.
    """
    m = ceps_model("torque", "vehicle")
    free = frictionless(p, 1e-6)

    def plant(q: CepsParams, speed: float):
        return linearize(m, np.zeros(m.nx), m.vector("input", {"v_veh": speed}), m.pvec(q))

    worst = {s: max(mo.lam.real for mo in _slow_modes(plant(free, s))) for s in (15.0, 100 / 3.6, 40.0)}
    assert worst[15.0] < -0.5
    assert worst[100 / 3.6] > 0.1 and worst[40.0] > worst[100 / 3.6]
    oscillating = [mo for mo in _slow_modes(plant(free, 40.0)) if mo.lam.real > 0]
    assert oscillating and all(0.8 < mo.f_n < 3.0 and abs(mo.lam.imag) > 0 for mo in oscillating)

    law = standard_map.law()
    dm = law.model
    speed = 100 / 3.6
    ctrl = linearize_discrete(
        dm,
        np.zeros(len(dm.state_names)),
        np.array([speed if n == "v_veh_s" else 0.0 for n in dm.input_names]),
        law.pc,
    )
    loop = sampled_loop(
        zoh(plant(free, speed), dm.Ts), ctrl, {n: SENSOR_SOURCES[n][0] for n in dm.input_names}
    )
    with np.errstate(divide="ignore", invalid="ignore"):  # the bristle integrators sit at z = 1
        assisted = [mo for mo in modes(loop) if np.isfinite(mo.lam) and abs(mo.lam) > 1e-6 and mo.f_n < 5.0]
    assert max(mo.lam.real for mo in assisted) < -0.5

    held = _slow_modes(plant(p, speed), f_max=50.0)
    assert max(mo.lam.real for mo in held) < -0.1


def test_negative_trail_makes_the_steering_diverge(p) -> None:
    """With the total trail negative the aligning moment pushes away from centre: a real positive eigenvalue.

    Friction removed and no assist; ``t_p + t_m = -20 mm`` at 100 km/h.
    """
    m = ceps_model("torque", "vehicle")
    q = param_sets.replace(frictionless(p, 1e-6), **{"vehicle.steering.t_m": -0.05})
    sys = linearize(m, np.zeros(m.nx), m.vector("input", {"v_veh": 100 / 3.6}), m.pvec(q))
    real_positive = [mo for mo in _slow_modes(sys) if mo.lam.real > 0.1 and abs(mo.lam.imag) < 1e-9]
    assert real_positive


def test_tyre_lag_drives_the_column_mode_when_friction_is_gone(p) -> None:
    """Wheel held by the rig, no friction, no assist: the column on the torsion bar (about 6 Hz).

    The tyres' force lags the steering by ``sigma / u``; at 6 Hz that lag turns the aligning
    moment into a negatively damped spring and the column mode grows (``sigma`` = 0.5 m),
    while lag-free tyres (``sigma`` = 1 mm) leave it damped by the trail's swing. The parameter
    set's friction damps it (the column's main damping, docs/physics/friction.md).
    """
    m = ceps_model("angle", "vehicle")

    def column_mode(q: CepsParams, speed: float):
        sys = linearize(m, np.zeros(m.nx), m.vector("input", {"v_veh": speed}), m.pvec(q))
        return max(
            (mo for mo in modes(sys) if 3.0 < mo.f_n < 10.0 and abs(mo.lam.imag) > 0),
            key=lambda mo: mo.lam.real,
        )

    free = frictionless(p, 1e-3)
    lag_free = param_sets.replace(free, **{"vehicle.front.sigma": 1e-3, "vehicle.rear.sigma": 1e-3})
    for speed in (15.0, 100 / 3.6):
        assert column_mode(free, speed).lam.real > 0.1
        assert column_mode(lag_free, speed).lam.real < -0.1
    assert column_mode(free, 15.0).lam.real > column_mode(free, 100 / 3.6).lam.real  # more lag at low speed
