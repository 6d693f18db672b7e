"""Analytic checks of the assembled plant (docs/physics/index.md, checks the plant passes).

Static gains against a hand calculation of the lever and compliance chain, energy
conservation with friction and damping off, the motor's no-load speed and stall
torque, exact Jacobians against finite differences, and the model container.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import SignalError
from ceps_ctrl.model import Model
from plant.ceps import contacts, mechanical_energy, state_scales
from plant.components.motor import power_stage
from plant.parameters import CepsParams

DAMPING_KEYS: tuple[str, ...] = (
    "torsion_bar.c_tb",
    "motor_coupling.c",
    "column_shaft.c",
    "intermediate_shaft.c",
    "pinion_shaft.c",
    "worm.mesh.c_c",
    "rack_pinion.mesh.c_c",
    "rack_port.c_ld",
)

POSITIONS = ("theta_sw", "theta_m", "theta_wg", "theta_ww", "theta_u1", "theta_u2", "theta_p", "x_r")
SPEEDS = ("omega_sw", "omega_m", "omega_wg", "omega_ww", "omega_u1", "omega_u2", "omega_p", "v_r")


def frictionless(mu: float = 1e-9, sigma0: float = 1e-6) -> dict[str, float]:
    """Changes that make every LuGre contact (almost) frictionless.

    ``mu_c = mu_ba = mu`` and ``sigma1 = sigma2 = 0``; a small ``sigma0`` keeps the
    bristle rate ``sigma0 |v| / g`` moderate (non-stiff) while ``|mu| <= mu``.
    """
    out: dict[str, float] = {}
    for key in (c.friction for c in contacts()):
        out.update({f"{key}.mu_c": mu, f"{key}.mu_ba": mu, f"{key}.sigma0": sigma0,
                    f"{key}.sigma1": 0.0, f"{key}.sigma2": 0.0})
    return out


def undamped() -> dict[str, float]:
    """Changes that set every viscous damping coefficient to zero."""
    return {key: 0.0 for key in DAMPING_KEYS}


def kinematic_rack_gain(p: CepsParams) -> float:
    """Rack travel per pinion radian by hand: ``r_p cos(helix_p) / cos(helix_r)`` [m/rad].

    A flank that neither compresses nor opens keeps ``dh = r_p theta_p cos(helix_p) -
    x_r cos(helix_r) = 0``.
    """
    rp = p.rack_pinion
    return rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r)


def static_equilibrium(model: Model, p: CepsParams, u: dict[str, float]) -> dict[str, float]:
    """Equilibrium with all speeds zero and every bristle state zero (no friction at rest).

    Unknowns: the eight positions, the motor current and the PI integrator; equations:
    the eight accelerations and the two electrical rates vanish (Newton, CasADi).
    """
    unknown = [*POSITIONS, "i_m", "u_I"]
    z = ca.SX.sym("z", len(unknown))
    parts: list[Any] = [0.0] * model.nx
    for k, name in enumerate(unknown):
        parts[model.index("state", name)] = z[k]
    x = ca.vertcat(*parts)
    xdot = model.f(x, model.vector("input", u), model.pvec(p))
    g = ca.vertcat(*[xdot[model.index("state", n)] for n in [*SPEEDS, "i_m", "u_I"]])
    rf = ca.rootfinder("eq", "newton", {"x": z, "g": g}, {"abstol": 1e-12, "max_iter": 50})
    sol = np.array(rf(x0=np.zeros(len(unknown)))["x"]).ravel()
    residual = np.array(ca.Function("r", [z], [g])(sol)).ravel()
    assert np.all(np.isfinite(sol)) and np.max(np.abs(residual)) < 1e-6
    return dict(zip(unknown, sol, strict=True))


def chain_compliance(p: CepsParams) -> float:
    """Series compliance from the steering wheel to the rack, referred to the wheel [rad/(N m)].

    Torsion bar, column shaft, intermediate shaft (seen through joint 1 at zero angle,
    ratio ``1/cos b``: ``cos(b)^2 / k``), pinion shaft, and the two-flank rack mesh
    (normal stiffness ``2 k_c cos(beta)`` along ``n``, lever ``r_p cos(helix_p)``).
    """
    ish, rp = p.intermediate_shaft, p.rack_pinion
    lever_n = rp.r_p * math.cos(rp.helix_p)
    return (
        1.0 / p.torsion_bar.k_tb
        + 1.0 / p.column_shaft.k
        + math.cos(ish.bend_u1) ** 2 / ish.k
        + 1.0 / p.pinion_shaft.k
        + 1.0 / (2.0 * rp.mesh.k_c * math.cos(rp.mesh.beta) * lever_n**2)
    )


def test_rack_travel_per_steering_angle(torque_model: Model, default_params: CepsParams) -> None:
    """Static driver torque into a rack spring, motor current 0: x_r / theta_sw by hand.

    Kinematically the rack moves ``G = r_p cos(helix_p)/cos(helix_r)`` per pinion
    radian and the phased Cardan pair is 1:1, so ``x_r / theta_sw = G`` for a rigid
    chain; with the chain compliance ``C`` in series with the rack spring seen at the
    wheel, ``k_ld G^2``, it is ``G / (1 + k_ld G^2 C)``.
    """
    k_ld = 2e4
    p = param_sets.replace(default_params, **frictionless(), **{"rack_port.k_ld": k_ld})
    T = 0.02
    eq = static_equilibrium(torque_model, p, {"T_drv": T, "i_tgt": 0.0})
    G = kinematic_rack_gain(p)
    hand = G / (1.0 + k_ld * G**2 * chain_compliance(p))
    assert eq["x_r"] / eq["theta_sw"] == pytest.approx(hand, rel=1e-5)
    assert eq["x_r"] / eq["theta_sw"] == pytest.approx(G, rel=2e-2)  # compliance is a small correction
    assert eq["x_r"] == pytest.approx(T / (G * k_ld), rel=1e-5)  # lever: F = T / G
    assert abs(eq["i_m"]) < 1e-9
    # the 1:1 Cardan pair: equal yoke angles up to the shaft twist, which joint 1 (ratio
    # r = cos b / (1 - sin^2 b cos^2 theta), docs/physics/cardan.md) scales by 1/r^2
    b = p.intermediate_shaft.bend_u1
    r = math.cos(b) / (1.0 - math.sin(b) ** 2 * math.cos(eq["theta_u1"]) ** 2)
    assert eq["theta_u1"] - eq["theta_u2"] == pytest.approx(T / (p.intermediate_shaft.k * r**2), rel=1e-5)


def test_torsion_bar_torque_under_rack_load(angle_model: Model, default_params: CepsParams) -> None:
    """Wheel held, static rack force F, motor current 0: T_tb = F r_p cos(helix_p)/cos(helix_r).

    Frictionless lever by virtual work: the rack force acts on the pinion through the
    lever ``r_p cos(helix_p) / cos(helix_r)``; the Cardan pair passes torque with the
    ratio ``r_1 / r_2`` of its joints, which is 1 up to the shaft twist.
    """
    p = param_sets.replace(default_params, **frictionless())
    for F in (-300.0, 50.0, 120.0):
        eq = static_equilibrium(angle_model, p, {"theta_ref": 0.0, "omega_ref": 0.0, "F_ld": F})
        x = {n: 0.0 for n in angle_model.state_names} | {k: v for k, v in eq.items()}
        _, y = angle_model.evaluate(x, {"theta_ref": 0.0, "omega_ref": 0.0, "F_ld": F}, p)
        # joint torque ratios (docs/physics/cardan.md) at the equilibrium yoke angles: 1:1 up to the twist
        b1, b2 = p.intermediate_shaft.bend_u1, p.intermediate_shaft.bend_u2
        r1 = math.cos(b1) / (1.0 - math.sin(b1) ** 2 * math.cos(eq["theta_u1"]) ** 2)
        r2 = math.cos(b2) / (1.0 - math.sin(b2) ** 2 * math.cos(eq["theta_u2"]) ** 2)
        lever = kinematic_rack_gain(p)
        assert y["T_tb"] == pytest.approx(F * lever * r1 / r2, rel=1e-9)
        assert y["T_tb"] == pytest.approx(F * lever, rel=2e-5)
        assert y["T_sw"] == pytest.approx(y["T_tb"], rel=1e-9)  # the rig holds the whole torque


def _energy_state(model: Model, p: CepsParams) -> np.ndarray:
    """A non-trivial initial state: all springs twisted, all bodies moving, meshes in contact."""
    w = p.worm
    G = kinematic_rack_gain(p)
    x = {
        "theta_sw": 0.12, "theta_ww": 0.10, "theta_u1": 0.0997, "theta_u2": 0.0995, "theta_p": 0.0992,
        "omega_sw": 2.0, "omega_ww": -1.0, "omega_u1": -0.5, "omega_u2": 0.7, "omega_p": 0.3,
        "theta_m": w.n_w * 0.10 + 2e-4, "theta_wg": w.n_w * 0.10 + 5e-5,
        "omega_m": 3.0, "omega_wg": -1.5,
    }
    x["x_r"] = G * x["theta_p"] + 3e-7
    x["v_r"] = G * 0.2
    return model.vector("state", x)


def _energy_run(
    m: Model, p: CepsParams, x0: np.ndarray, t_end: float, rtol: float
) -> tuple[np.ndarray, np.ndarray]:
    """CVODES run of the unforced plant with quadratures of the electrical input power
    ``E_cmd i_m - R_m i_m^2`` and of the friction power (all contacts); returns
    the states and the two accumulated works on a 51-point grid."""
    x = ca.SX.sym("x", m.nx)
    pv = m.pvec(p)
    u = m.vector("input", {"T_drv": 0.0, "F_ld": 0.0, "i_tgt": 0.0})
    yv = m.h(x, u, pv)
    y = {n: yv[k] for k, n in enumerate(m.output_names)}
    s = {n: x[k] for k, n in enumerate(m.state_names)}
    p_el = y["E_cmd"] * s["i_m"] - p.motor.R_m * s["i_m"] ** 2
    # friction power of every contact, from its own outputs; the meshes' by hand from mu and the flanks
    p_fric = (
        y["mu_wm"] * (y["N1_wm"] + y["N2_wm"]) * y["v_s_wm"]
        + y["mu_rp"] * (y["N1_rp"] + y["N2_rp"]) * y["v_s_rp"]
        + sum(y[f"F_f_{c.key}"] * y[f"v_s_{c.key}"] for c in contacts() if c.key not in ("wm", "rp"))
    )
    grid = np.linspace(0.0, t_end, 51)
    sim = ca.integrator(
        "energy", "cvodes", {"x": x, "ode": m.f(x, u, pv), "quad": ca.vertcat(p_el, p_fric)},
        0.0, list(grid[1:]), {"reltol": rtol, "abstol": rtol * 1e-3, "max_num_steps": 500000},
    )
    out = sim(x0=x0)
    return np.array(out["xf"]).T, np.array(out["qf"]).T


@pytest.mark.parametrize("i0", [0.0, 8.0])
def test_energy_is_conserved_without_friction_and_damping(
    torque_model: Model, default_params: CepsParams, i0: float
) -> None:
    """With friction and damping off and no port doing work, the stored energy is constant.

    Balance ``E(t) - E(0) = int(E_cmd i_m - R_m i_m^2) dt - int(P_friction) dt``: the
    electrical power into the motor (``k_t = k_bemf`` couples circuit and rotor
    losslessly) minus the residual friction (coefficients 1e-12). With ``i_m(0) = 0``
    the power stage keeps the current at zero and both integrals vanish, so ``E`` is
    conserved; with ``i_m(0) = 8 A`` the current loop removes the coil energy and the
    balance still holds. Tolerance: 2e-9 of the initial energy over 50 ms with CVODES
    at rtol 1e-12 (the drift measured is ~2e-10 and shrinks with rtol, i.e. it is
    integrator error, which the test checks too).
    """
    m = torque_model
    p = param_sets.replace(default_params, **frictionless(mu=1e-12), **undamped(), **{"rack_port.k_ld": 2e4})
    x0 = _energy_state(m, p)
    x0[m.index("state", "i_m")] = i0
    xs, work = _energy_run(m, p, x0, 0.05, 1e-12)
    E0 = mechanical_energy(m.named("state", x0), p)
    E = np.array([mechanical_energy(m.named("state", xi), p) for xi in xs])
    assert E0 > 0.05  # a non-trivial amount of stored energy [J]
    assert np.max(np.abs(xs[:, m.index("state", "theta_sw")] - x0[0])) > 1e-3  # it moved
    balance = E - E0 - work[:, 0] + work[:, 1]
    assert np.max(np.abs(balance)) < 2e-9 * E0
    assert np.max(np.abs(work[:, 1])) < 1e-10 * E0  # friction really is off
    if i0 == 0.0:
        assert np.max(np.abs(xs[:, m.index("state", "i_m")])) < 1e-9
        assert np.max(np.abs(E - E0)) < 2e-9 * E0
        # the drift is integration error: a 100x looser tolerance drifts much more
        xs_loose, _ = _energy_run(m, p, x0, 0.05, 1e-10)
        E_loose = mechanical_energy(m.named("state", xs_loose[-1]), p)
        assert abs(E[-1] - E0) < 0.2 * abs(E_loose - E0)
    else:
        coil = 0.5 * p.motor.L_m * i0**2
        assert work[-1, 0] < -0.5 * coil  # the current loop removed the coil energy


def _power_stage_residual(p: CepsParams, i_tgt: float, omega_m: Any, i_m: Any, u_I: Any) -> Any:
    nm = p.numerics
    return power_stage(
        i_tgt=i_tgt, i_m=i_m, u_I=u_I, omega_m=omega_m, m=p.motor, ps=p.power_stage, cc=p.current_controller,
        i_eps=nm.i_eps, P_eps=nm.P_eps, V_eps=nm.V_eps,
    )


def test_motor_no_load_speed(default_params: CepsParams) -> None:
    """Full command, no load torque: the rotor settles at omega = eta_drv V_bat / k_bemf.

    In steady state without load the torque ``k_t i_m`` is zero, so ``i_m = 0``, the
    supply drop vanishes and the saturated command ``eta_drv V_bat`` balances the
    back-EMF alone.
    """
    p = default_params
    z = ca.SX.sym("z", 3)  # omega_m, i_m, u_I
    for sign in (1.0, -1.0):
        pw = _power_stage_residual(p, sign * 2.0 * p.power_stage.i_max, z[0], z[1], z[2])
        g = ca.vertcat(pw.i_dot, pw.uI_dot, p.motor.k_t * z[1])  # J_m omega' = k_t i (no load)
        rf = ca.rootfinder("nl", "newton", {"x": z, "g": g}, {"abstol": 1e-12})
        sol = np.array(rf(x0=[sign * 200.0, 0.0, sign * 10.0])["x"]).ravel()
        hand = p.power_stage.eta_drv * p.power_stage.V_bat / p.motor.k_bemf
        assert sol[0] == pytest.approx(sign * hand, rel=1e-9)
        assert abs(sol[1]) < 1e-9


def test_motor_stall_torque(default_params: CepsParams) -> None:
    """Rotor held, command beyond the limit: the current settles at i_max, torque k_t i_max."""
    p = default_params
    z = ca.SX.sym("z", 2)  # i_m, u_I
    for sign in (1.0, -1.0):
        pw = _power_stage_residual(p, sign * 1.5 * p.power_stage.i_max, 0.0, z[0], z[1])
        rf = ca.rootfinder("st", "newton", {"x": z, "g": ca.vertcat(pw.i_dot, pw.uI_dot)}, {"abstol": 1e-12})
        sol = np.array(rf(x0=[0.0, 0.0])["x"]).ravel()
        assert p.motor.k_t * sol[0] == pytest.approx(sign * p.motor.k_t * p.power_stage.i_max, rel=1e-9)
        # the voltage this needs, R_m i_max, is within what the supply gives at that current
        v_max = p.power_stage.eta_drv * (p.power_stage.V_bat - p.power_stage.R_supply * p.power_stage.i_max)
        assert p.motor.R_m * p.power_stage.i_max < v_max


def test_motor_stall_in_the_plant(angle_model: Model, default_params: CepsParams) -> None:
    """Plant with the wheel held and current target beyond the limit: T_m = k_t i_max at rest."""
    p = param_sets.replace(default_params, **frictionless())
    u = {"theta_ref": 0.0, "omega_ref": 0.0, "i_tgt": 100.0}
    eq = static_equilibrium(angle_model, p, u)
    x = {n: 0.0 for n in angle_model.state_names} | eq
    _, y = angle_model.evaluate(x, u, p)
    assert y["T_m"] == pytest.approx(p.motor.k_t * p.power_stage.i_max, rel=1e-9)
    # the worm gear multiplies it by n_w at the column (frictionless); the rig reacts the sum
    assert y["T_tb"] == pytest.approx(-p.worm.n_w * y["T_m"], rel=1e-6)


def test_jacobian_equals_finite_differences(
    torque_model: Model, default_params: CepsParams, operating_points: list[tuple[np.ndarray, np.ndarray]]
) -> None:
    """The exact CasADi Jacobians df/dx and df/du equal central differences (rel. 1e-5).

    Each state is perturbed by 1e-6 of its typical magnitude (plant.ceps.state_scales);
    entries are compared after scaling rows and columns by the state scales, against
    the size of the row.
    """
    m, p = torque_model, default_params
    pv = m.pvec(p)
    scale = np.array([state_scales(p)[n] for n in m.state_names])
    x, u = ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu)
    fx = m.f(x, u, pv)
    jac = ca.Function("exact_jac", [x, u], [ca.jacobian(fx, x), ca.jacobian(fx, u)])
    f_num = ca.Function("fn", [x, u], [fx])
    u_scale = np.array([1.0, 100.0, 10.0, 10.0])
    for x0, u0 in operating_points:
        Jx, Ju = (np.array(a) for a in jac(x0, u0))
        Jx_fd, Ju_fd = np.zeros_like(Jx), np.zeros_like(Ju)
        for j in range(m.nx):
            dx = np.zeros(m.nx)
            dx[j] = 1e-6 * scale[j]
            Jx_fd[:, j] = (np.array(f_num(x0 + dx, u0)) - np.array(f_num(x0 - dx, u0))).ravel() / (2 * dx[j])
        for j in range(m.nu):
            du = np.zeros(m.nu)
            du[j] = 1e-6 * u_scale[j]
            Ju_fd[:, j] = (np.array(f_num(x0, u0 + du)) - np.array(f_num(x0, u0 - du))).ravel() / (2 * du[j])
        for J, J_fd, cs in ((Jx, Jx_fd, scale), (Ju, Ju_fd, u_scale)):
            S, S_fd = J * cs[None, :] / scale[:, None], J_fd * cs[None, :] / scale[:, None]
            row = np.max(np.abs(S), axis=1, keepdims=True)
            err = np.abs(S - S_fd)
            bad = err > 1e-5 * np.abs(S) + 1e-7 * row
            assert not bad.any(), [
                (m.state_names[i], j, S[i, j], S_fd[i, j]) for i, j in zip(*np.nonzero(bad), strict=True)
            ][:5]


def test_state_names_unique_with_units(torque_model: Model, angle_model: Model) -> None:
    """25 states with unique names, each with an SI unit; inputs and outputs likewise named."""
    for m in (torque_model, angle_model):
        assert m.nx == 25
        for kind in ("state", "input", "output"):
            names = [s.name for s in m.signals(kind)]
            assert len(set(names)) == len(names)
            assert all(s.unit for s in m.signals(kind)), kind
        assert sum(s.unit == "rad" for s in m.states) == 7
        assert sum(s.unit == "rad/s" for s in m.states) == 7


def test_unknown_signal_lists_available_names(torque_model: Model) -> None:
    """Model.index of an unknown name raises SignalError listing the available names."""
    with pytest.raises(SignalError) as info:
        torque_model.index("state", "theta_xx")
    msg = str(info.value)
    assert "theta_xx" in msg
    for name in torque_model.state_names:
        assert name in msg
    with pytest.raises(KeyError):  # SignalError is also a KeyError
        torque_model.vector("input", {"T_nope": 1.0})


def test_evaluate_equals_casadi_f(
    torque_model: Model, default_params: CepsParams, operating_points: list[tuple[np.ndarray, np.ndarray]]
) -> None:
    """The float evaluation of the equations equals the CasADi Function f and h."""
    m, p = torque_model, default_params
    for x0, u0 in operating_points[:3]:
        xdot, y = m.evaluate(m.named("state", x0), m.named("input", u0), p)
        f_val = np.array(m.f(x0, u0, m.pvec(p))).ravel()
        h_val = np.array(m.h(x0, u0, m.pvec(p))).ravel()
        f_float = [xdot[n] for n in m.state_names]
        assert np.allclose(f_float, f_val, rtol=1e-12, atol=1e-12 * np.abs(f_val).max())
        assert np.allclose([y[n] for n in m.output_names], h_val, rtol=1e-12, atol=1e-9)


def test_available_voltage_never_inverts(default_params: CepsParams) -> None:
    """Beyond i = V_bat / R_supply the bridge has no voltage left: V_max -> 0, never negative,
    so the saturation cannot invert and drive the current further (a driver torque of 1e5 N m,
    far past the current limit, is the case that would expose an inversion)."""
    p, nm = default_params, default_params.numerics
    ps = p.power_stage
    i_zero = ps.V_bat / ps.R_supply  # [A] where the supply drop eats the battery voltage
    for i_m in (0.5 * i_zero, i_zero, 2 * i_zero, 15 * i_zero):
        out = _power_stage_residual(p, 1e4, 0.0, i_m, 0.0)
        hand = ps.eta_drv * max(ps.V_bat - ps.R_supply * i_m, 0.0)
        assert out.V_max >= 0.0
        assert out.V_max == pytest.approx(hand, abs=nm.V_eps)
        assert abs(out.E_cmd) <= out.V_max + 1e-15


def test_envelope_is_reported(default_params: CepsParams) -> None:
    """A 1e5 N m driver torque drives the rack past its end stop and the back-driven motor past
    i_max: the run says so (metrics and an EnvelopeWarning); a 2 N m run stays inside."""
    from controllers import standard_map
    from studies.runner import EnvelopeWarning, simulate

    p = param_sets.replace(default_params, **{"rack_port.k_ld": 1e6})
    law = standard_map.law()

    def run(T: float):
        return simulate(p, law, 0.1, lambda t: {"T_drv": T + 0 * t, "F_ld": 0 * t, "v_veh": 0 * t})

    with pytest.warns(EnvelopeWarning, match="leaves the physical envelope"):
        ts = run(1e5)
    env = ts.meta["envelope"]
    assert not env["inside"]
    assert env["x_r_peak"] > p.rack_pinion.x_max
    assert np.max(ts["V_max"]) <= p.power_stage.eta_drv * p.power_stage.V_bat + 1e-9
    assert np.min(ts["V_max"]) >= 0.0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", EnvelopeWarning)
        calm = run(2.0)
    assert calm.meta["envelope"]["inside"]


def test_yoke_carries_the_larger_of_preload_and_separating_force(default_params: CepsParams) -> None:
    """Rack stage at rest: both flanks carry the yoke preload, (N_1 + N_2) sin(beta) = P_y, and the
    guide carries P_y; pressed hard (one flank), the guide carries the separating force instead."""
    from ceps_ctrl.mechanics import Flange
    from ceps_ctrl.model import Vars
    from plant.components.gear_stages import RackStage

    p = default_params
    rp, y = p.rack_pinion, p.yoke
    stage = RackStage()
    x = Vars({"p_rp": 0.0, "p_bp": 0.0, "p_yk": 0.0})
    sb = math.sin(rp.mesh.beta)
    rest = stage.evaluate({"a": Flange(0.0, 0.0), "b": Flange(0.0, 0.0)}, x, Vars({}), p).y
    assert (rest["N1_rp"] + rest["N2_rp"]) * sb == pytest.approx(y.preload, rel=1e-6)
    assert rest["N_yk"] == pytest.approx(y.preload, abs=p.numerics.N_eps)
    # push the pinion ahead of the rack by five preload deflections: flank 2 lifts off
    h0 = y.preload / (2 * rp.mesh.k_c * sb)
    dq = 5 * h0 / math.cos(rp.helix_p)
    hard = stage.evaluate({"a": Flange(dq / rp.r_p, 0.0), "b": Flange(0.0, 0.0)}, x, Vars({}), p).y
    N1 = rp.mesh.k_c * (h0 + dq * math.cos(rp.helix_p))  # by hand, flank 1 alone
    assert hard["N1_rp"] == pytest.approx(N1, rel=1e-6) and hard["N2_rp"] < 1.0
    assert hard["N_yk"] == pytest.approx(N1 * sb, rel=1e-6)
    assert hard["N_yk"] > 2 * y.preload  # not preload + separating force: the yoke reacts one of them


def test_model_as_python_control_system(torque_model: Model, default_params: CepsParams) -> None:
    """Model.to_nlsys: the python-control system evaluates the same f and h, by name."""
    sys = torque_model.to_nlsys(default_params)
    assert list(sys.state_labels) == torque_model.state_names
    assert list(sys.output_labels) == torque_model.output_names
    x = torque_model.vector("state", {"omega_sw": 1.0, "theta_sw": 0.1, "i_m": 5.0})
    u = torque_model.vector("input", {"T_drv": 2.0, "i_tgt": 3.0})
    pv = torque_model.pvec(default_params)
    assert np.allclose(sys._rhs(0.0, x, u), np.array(torque_model.f(x, u, pv)).ravel())
    assert np.allclose(sys._out(0.0, x, u), np.array(torque_model.h(x, u, pv)).ravel())
