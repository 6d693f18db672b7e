"""Operating points of the C-EPS plant: at rest (presliding) and steady sliding.

Built on :func:`ceps_ctrl.operating_point.find_steady`; see there for the friction
regimes. Two kinds:

* ``at_rest``: every velocity zero, currents settled, bristle states held at the
  given values (default 0: the friction carries no load, the presliding springs
  are centred). Linearised, each LuGre contact is a spring ``sigma0 N`` and a damper
  ``(sigma1 + sigma2) N`` to ground, its bristle state an integrator (eigenvalue 0).
* ``sliding``: the steering wheel turns at ``rate`` [rad/s] and the whole drive
  follows (every spring torque and mesh force steady, every acceleration zero,
  bristle states at their steady deflection). Linearised, each contact is the slope
  of its Stribeck curve plus a fast bristle pole ``-sigma0 |v| / g(v)``.

What balances the driver: with the torque port, the rack force ``F_ld`` is solved
for (the load that holds the given driver torque at rest, or that the driver
overcomes at ``rate``) unless a rack spring ``k_ld > 0`` positions the rack; with the
angle port the rig holds the wheel and ``T_sw`` follows. Without a rack spring the
absolute angle is free, so ``theta_sw`` is fixed at ``theta_sw``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ceps_ctrl.model import DiscreteModel
from ceps_ctrl.operating_point import ControllerLoop, OperatingPoint, SteadySpec, find_steady
from plant.ceps import ceps_model, state_scales
from plant.parameters import CepsParams
from plant.sensors import SENSOR_SOURCES

BRISTLES = ("p_wm", "p_rp", "p_yk", "p_bm", "p_bwg", "p_bww", "p_bp")
POSITIONS = ("theta_sw", "theta_m", "theta_wg", "theta_ww", "theta_u1", "theta_u2", "theta_p", "x_r")
# rates that vanish when the drive moves steadily: each spring and mesh deflection
STEADY_FORCES = (
    {"T_tb": 1.0},
    {"T_ml": 1.0},
    {"T_col": 1.0},
    {"T_int": 1.0},
    {"T_ps": 1.0},
    {"N1_wm": 1.0, "N2_wm": -1.0},
    {"N1_rp": 1.0, "N2_rp": -1.0},
)


def contact_slips(p: CepsParams, x: Mapping[str, float], y: Mapping[str, float]) -> dict[str, float]:
    """Slip speed of every LuGre contact [m/s] (mesh slips from the outputs, bearings ``r_b omega``)."""
    b = p.bearings
    return {
        "p_wm": y["v_s_wm"],
        "p_rp": y["v_s_rp"],
        "p_yk": x["v_r"],
        "p_bm": b.motor.r_b * x["omega_m"],
        "p_bwg": b.worm.r_b * x["omega_wg"],
        "p_bww": b.worm_wheel.r_b * x["omega_ww"],
        "p_bp": b.pinion.r_b * x["omega_p"],
    }


def contact_friction_params(p: CepsParams) -> dict:
    b = p.bearings
    return {
        "p_wm": p.worm.mesh.friction,
        "p_rp": p.rack_pinion.mesh.friction,
        "p_yk": p.yoke.friction,
        "p_bm": b.motor.friction,
        "p_bwg": b.worm.friction,
        "p_bww": b.worm_wheel.friction,
        "p_bp": b.pinion.friction,
    }


def friction_regime(p: CepsParams, x: Mapping[str, float], y: Mapping[str, float]) -> dict[str, str]:
    """Per contact: ``rest`` (|slip| <= ``v_eps``), ``sliding`` (>= Stribeck velocity) or ``stribeck``."""
    fr = contact_friction_params(p)
    out = {}
    for name, v in contact_slips(p, x, y).items():
        if abs(v) <= p.numerics.v_eps:
            out[name] = "rest"
        elif abs(v) >= fr[name].v_sb:
            out[name] = "sliding"
        else:
            out[name] = "stribeck"
    return out


def controller_loop(ctrl: DiscreteModel, pc: np.ndarray, n_settle: int) -> ControllerLoop:
    """The standard sensor wiring of an assist law for operating-point searches."""
    sensors = {n: SENSOR_SOURCES[n][0] for n in ctrl.input_names}
    return ControllerLoop(ctrl, np.asarray(pc, float), sensors, int(n_settle))


def _inputs(driver_port: str, T_drv: float, theta_ref: float, rate: float, F_ld: float, v_veh: float) -> dict:
    u = {"F_ld": F_ld, "v_veh": v_veh, "i_tgt": 0.0}
    if driver_port == "torque":
        u["T_drv"] = T_drv
    else:
        u["theta_ref"], u["omega_ref"] = theta_ref, rate
    return u


def _finish(op: OperatingPoint, p: CepsParams, driver_port: str) -> OperatingPoint:
    m = ceps_model(driver_port)
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    regime = friction_regime(p, op.x, {k: float(v) for k, v in y.items()})
    return OperatingPoint(op.x, op.u, op.xdot, op.xc, op.c, op.residual, op.iterations, regime)


def at_rest(
    p: CepsParams,
    driver_port: str = "torque",
    T_drv: float = 0.0,
    theta_ref: float = 0.0,
    F_ld: float = 0.0,
    v_veh: float = 0.0,
    controller: ControllerLoop | None = None,
    bristles: Mapping[str, float] | None = None,
    theta_sw: float = 0.0,
) -> OperatingPoint:
    """Equilibrium with every contact at rest (module docstring).

    Args:
        T_drv: driver torque [N m] (torque port); theta_ref: rig angle [rad] (angle port).
        F_ld: rack force [N]: the initial guess when it is solved for (torque port
            without a rack spring), the applied value otherwise.
        v_veh: vehicle speed [m/s]; bristles: bristle states [m] (default 0).
        theta_sw: steering-wheel angle [rad] held when the absolute angle is free.
    """
    m = ceps_model(driver_port)
    fixed = {n: 0.0 for n in BRISTLES}
    fixed.update(bristles or {})
    free: list[str] = []
    if driver_port == "torque" and p.rack_port.k_ld == 0:
        fixed["theta_sw"] = theta_sw
        free = ["F_ld"]
    spec = SteadySpec(
        fixed_states=fixed,
        free_inputs=free,
        zero_rates=[n for n in m.state_names if n not in BRISTLES],
    )
    u = _inputs(driver_port, T_drv, theta_ref, 0.0, F_ld, v_veh)
    x0 = {"theta_sw": theta_sw}
    op = find_steady(m, x0, u, m.pvec(p), spec, state_scales(p), _u_scales(p), controller)
    return _finish(op, p, driver_port)


def sliding(
    p: CepsParams,
    rate: float,
    driver_port: str = "torque",
    T_drv: float = 0.0,
    F_ld: float = 0.0,
    v_veh: float = 0.0,
    controller: ControllerLoop | None = None,
    theta_sw: float = 0.0,
) -> OperatingPoint:
    """Steady sliding: the wheel turns at ``rate`` [rad/s] (module docstring).

    The rack force ``F_ld`` [N] is solved for (initial guess ``F_ld``); with the angle
    port the rig angle ``theta_ref`` is solved for and ``omega_ref = rate``. A rack
    spring (``k_ld > 0``) cannot be in a steady slide and is rejected.
    """
    from ceps_ctrl.operating_point import OperatingPointError

    if rate == 0:
        raise OperatingPointError("sliding needs a non-zero rate; use at_rest for rate 0")
    if p.rack_port.k_ld != 0:
        raise OperatingPointError(
            f"rack_port.k_ld = {p.rack_port.k_ld:g} N/m: a rack spring cannot slide steadily; set it to 0"
        )
    m = ceps_model(driver_port)
    free = ["F_ld"] if driver_port == "torque" else ["theta_ref"]
    vel = [n for n in m.state_names if n not in POSITIONS]
    spec = SteadySpec(
        fixed_states={"theta_sw": theta_sw},
        free_inputs=free,
        zero_rates=vel,
        steady_outputs=STEADY_FORCES,
        targets={"omega_sw": rate},
    )
    u = _inputs(driver_port, T_drv, theta_sw, rate, F_ld, v_veh)
    x0 = _kinematic_guess(p, rate, theta_sw)
    op = find_steady(m, x0, u, m.pvec(p), spec, state_scales(p), _u_scales(p), controller)
    return _finish(op, p, driver_port)


def _kinematic_guess(p: CepsParams, rate: float, theta_sw: float) -> dict[str, float]:
    """Rigid-drive velocities for ``omega_sw = rate`` and steady bristle deflections."""
    from ceps_ctrl import lugre
    from plant.components.mesh import crossed_helical_geometry, worm_geometry

    w, rp = p.worm, p.rack_pinion
    gw = worm_geometry(w.gamma)
    gr = crossed_helical_geometry(rp.helix_p, rp.helix_r)
    om_ww = rate
    om_wg = w.r_ww * om_ww * gw.s_b / (w.r_wg * gw.s_a)
    v_r = rp.r_p * rate * gr.s_a / gr.s_b
    x = {
        "theta_sw": theta_sw,
        "omega_sw": rate,
        "omega_ww": om_ww,
        "omega_u1": rate,
        "omega_u2": rate,
        "omega_p": rate,
        "omega_m": om_wg,
        "omega_wg": om_wg,
        "v_r": v_r,
        "theta_ww": theta_sw,
        "theta_u1": theta_sw,
        "theta_u2": theta_sw,
        "theta_p": theta_sw,
    }
    slips = contact_slips(
        p,
        x,
        {
            "v_s_wm": w.r_wg * om_wg * gw.c_a - w.r_ww * om_ww * gw.c_b,
            "v_s_rp": rp.r_p * rate * gr.c_a - v_r * gr.c_b,
        },
    )
    for name, f in contact_friction_params(p).items():
        v = slips[name]
        x[name] = float(lugre.g(v, f)) * float(np.sign(v)) / f.sigma0
    return x


def _u_scales(p: CepsParams) -> dict[str, float]:
    return {"F_ld": p.yoke.preload, "theta_ref": 1.0, "T_drv": 1.0}
