"""Test rigs of the paper's standard subsystem tests (paper sections 4.2-4.5).

Each rig is a :class:`ceps_ctrl.model.Model` assembled from the plant's own
component functions (:func:`plant.components.mesh.mesh_forces`,
:func:`plant.components.motor.power_stage`,
:func:`plant.components.bearing.contact_friction`); no physics is rewritten here.
The gear stages and bearings are wired once in :mod:`plant.components.gear_stages`,
shared with the assembled plant. All rigs read the whole plant parameter set
(:class:`plant.parameters.CepsParams`).

Speed control of a port is *imposed as an input*: the controlled body's speed
``omega_ref`` [rad/s] is an input and its angle a state with ``theta' = omega_ref``
(an ideal dynamometer); the torque the dynamometer must supply is an output,
from the body's equation of motion at constant speed (``J omega' = 0``).

Rigs:

* :func:`motor_rig` - power stage and motor on a dynamometer: ``omega_m`` imposed,
  ``i_tgt`` input. Shaft torque ``T_shaft = k_t i_m - T_f,m`` [N m].
* :func:`worm_rig` - worm gear, wheel speed imposed, torque ``T_wg`` on the free worm:
  ``J_wg omega_wg' = T_wg + r_wg F_A - T_f,wg``; the wheel's dynamometer supplies
  ``T_ww = T_f,ww - r_ww F_B`` [N m].
* :func:`rack_rig` - rack and pinion, pinion speed imposed, force ``F_r`` on the free
  rack: ``m_r v_r' = F_B - F_f,gr + F_r``; pinion dynamometer ``T_p = T_f,p - r_p F_A``.
* :func:`column_drag_rig` - unloaded power column (motor coupling, worm, wheel),
  motor speed imposed; the lumped friction torque is the motor-shaft torque
  ``T_fric = T_ml + T_f,m`` [N m].
* :func:`column_step_rig` - power column with all bodies free (input shaft, motor with
  its power stage, worm, wheel), an output shaft spring load ``k_out`` to ground and
  torque inputs at the input and output shafts, springs to ground at both shafts
  (study ``column-steps``).
* :func:`rack_step_rig` - rack and pinion with both bodies free: torque ``T_p`` on the
  pinion, force ``F_r`` on the rack, a torsion spring ``k_p`` on the pinion and a spring
  ``k_r`` on the rack, both to ground (study ``rack-steps``).
"""

from __future__ import annotations

from functools import cache
from typing import Any

from ceps_ctrl.model import Model, Signal, Vars
from plant.components.gear_stages import motor_bearing, rack_stage, worm_stage
from plant.components.motor import power_stage
from plant.parameters import CepsParams


def _sig(name: str, unit: str, doc: str) -> Signal:
    return Signal(name, unit, doc)


@cache
def motor_rig() -> Model:
    """Motor and power stage, shaft speed imposed (``omega_m`` input) [states A, V, m]."""
    states = [
        _sig("i_m", "A", "motor current"),
        _sig("u_I", "V", "current-controller integrator"),
        _sig("p_bm", "m", "LuGre bristle state, motor bearing"),
    ]
    inputs = [
        _sig("i_tgt", "A", "current target"),
        _sig("omega_m", "rad/s", "imposed motor speed"),
    ]
    outputs = [
        _sig("i_m", "A", "motor current"),
        _sig("T_m", "N*m", "electromagnetic torque k_t i_m"),
        _sig("T_shaft", "N*m", "shaft torque delivered to the dynamometer"),
        _sig("E_cmd", "V", "command voltage"),
        _sig("V_max", "V", "available voltage"),
        _sig("P_bat", "W", "battery power"),
        _sig("I_bat", "A", "battery current"),
        _sig("P_mech", "W", "mechanical shaft power T_shaft omega_m"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        m, nm = p.motor, p.numerics
        pw = power_stage(
            u.i_tgt, x.i_m, x.u_I, u.omega_m, m, p.power_stage, p.current_controller, nm.i_eps, nm.P_eps
        )
        T_f_m, pd_b = motor_bearing(x.p_bm, u.omega_m, p)
        T_m = m.k_t * x.i_m
        T_shaft = T_m - T_f_m
        xdot = {"i_m": pw.i_dot, "u_I": pw.uI_dot, "p_bm": pd_b}
        y = {
            "i_m": x.i_m, "T_m": T_m, "T_shaft": T_shaft, "E_cmd": pw.E_cmd, "V_max": pw.V_max,
            "P_bat": pw.P_bat, "I_bat": pw.I_bat, "P_mech": T_shaft * u.omega_m,
        }
        return xdot, y

    return Model("motor_rig", states, inputs, outputs, CepsParams, eq, {"rig": "motor"})


@cache
def worm_rig() -> Model:
    """Worm gear: wheel speed imposed (``omega_ww`` input), torque ``T_wg`` on the worm."""
    states = [
        _sig("theta_ww", "rad", "wheel angle (theta' = omega_ww)"),
        _sig("theta_wg", "rad", "worm angle"),
        _sig("omega_wg", "rad/s", "worm speed"),
        _sig("p_wm", "m", "LuGre bristle state, worm mesh"),
        _sig("p_bwg", "m", "LuGre bristle state, worm bearing"),
        _sig("p_bww", "m", "LuGre bristle state, worm-wheel bearing"),
    ]
    inputs = [
        _sig("omega_ww", "rad/s", "imposed wheel speed"),
        _sig("T_wg", "N*m", "external torque on the worm shaft"),
    ]
    outputs = [
        _sig("omega_wg", "rad/s", "worm speed"),
        _sig("omega_ww", "rad/s", "wheel speed"),
        _sig("T_wg", "N*m", "worm-shaft torque"),
        _sig("T_ww", "N*m", "torque supplied by the wheel dynamometer"),
        _sig("v_s", "m/s", "mesh slip speed"),
        _sig("mu", "1", "mesh friction coefficient"),
        _sig("N_1", "N", "flank-1 normal force"),
        _sig("N_2", "N", "flank-2 normal force"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        ws = worm_stage(x.theta_wg, x.omega_wg, x.theta_ww, u.omega_ww, x.p_wm, x.p_bwg, x.p_bww, p)
        wm = ws.mesh
        xdot = {
            "theta_ww": u.omega_ww,
            "theta_wg": x.omega_wg,
            "omega_wg": (u.T_wg + ws.T_worm) / p.worm.J_wg,
            **ws.p_dot,
        }
        y = {
            "omega_wg": x.omega_wg, "omega_ww": u.omega_ww, "T_wg": u.T_wg,
            "T_ww": -ws.T_wheel,
            "v_s": wm.v_s, "mu": wm.mu, "N_1": wm.N_1, "N_2": wm.N_2,
        }
        return xdot, y

    return Model("worm_rig", states, inputs, outputs, CepsParams, eq, {"rig": "worm"})


@cache
def rack_rig() -> Model:
    """Rack and pinion: pinion speed imposed (``omega_p`` input), force ``F_r`` on the rack."""
    states = [
        _sig("theta_p", "rad", "pinion angle (theta' = omega_p)"),
        _sig("x_r", "m", "rack position"),
        _sig("v_r", "m/s", "rack speed"),
        _sig("p_rp", "m", "LuGre bristle state, rack-pinion mesh"),
        _sig("p_bp", "m", "LuGre bristle state, pinion bearing"),
        _sig("p_yk", "m", "LuGre bristle state, rack guide (yoke)"),
    ]
    inputs = [
        _sig("omega_p", "rad/s", "imposed pinion speed"),
        _sig("F_r", "N", "external force on the rack along +x"),
    ]
    outputs = [
        _sig("omega_p", "rad/s", "pinion speed"),
        _sig("v_r", "m/s", "rack speed"),
        _sig("T_p", "N*m", "torque supplied by the pinion dynamometer"),
        _sig("F_r", "N", "external rack force"),
        _sig("v_s", "m/s", "mesh slip speed"),
        _sig("mu", "1", "mesh friction coefficient"),
        _sig("F_f_gr", "N", "rack-guide friction force"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        rs = rack_stage(x.theta_p, u.omega_p, x.x_r, x.v_r, x.p_rp, x.p_bp, x.p_yk, p)
        rm = rs.mesh
        xdot = {
            "theta_p": u.omega_p,
            "x_r": x.v_r,
            "v_r": (rs.F_rack + u.F_r) / p.rack_pinion.m_r,
            **rs.p_dot,
        }
        y = {
            "omega_p": u.omega_p, "v_r": x.v_r, "T_p": -rs.T_pinion, "F_r": u.F_r,
            "v_s": rm.v_s, "mu": rm.mu, "F_f_gr": rs.F_f_gr,
        }
        return xdot, y

    return Model("rack_rig", states, inputs, outputs, CepsParams, eq, {"rig": "rack"})


@cache
def column_drag_rig() -> Model:
    """Unloaded power column (coupling, worm, wheel), motor speed imposed (``omega_m`` input)."""
    states = [
        _sig("theta_m", "rad", "motor angle (theta' = omega_m)"),
        _sig("theta_wg", "rad", "worm angle"),
        _sig("omega_wg", "rad/s", "worm speed"),
        _sig("theta_ww", "rad", "wheel angle"),
        _sig("omega_ww", "rad/s", "wheel speed"),
        _sig("p_wm", "m", "LuGre bristle state, worm mesh"),
        _sig("p_bm", "m", "LuGre bristle state, motor bearing"),
        _sig("p_bwg", "m", "LuGre bristle state, worm bearing"),
        _sig("p_bww", "m", "LuGre bristle state, worm-wheel bearing"),
    ]
    inputs = [_sig("omega_m", "rad/s", "imposed motor speed")]
    outputs = [
        _sig("omega_m", "rad/s", "motor speed"),
        _sig("omega_ww", "rad/s", "wheel speed"),
        _sig("T_fric", "N*m", "lumped friction torque at the motor shaft"),
        _sig("v_s", "m/s", "mesh slip speed"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        w, cp = p.worm, p.motor_coupling
        T_ml = cp.k * (x.theta_m - x.theta_wg) + cp.c * (u.omega_m - x.omega_wg)
        ws = worm_stage(x.theta_wg, x.omega_wg, x.theta_ww, x.omega_ww, x.p_wm, x.p_bwg, x.p_bww, p)
        T_f_m, pd_bm = motor_bearing(x.p_bm, u.omega_m, p)
        xdot = {
            "theta_m": u.omega_m,
            "theta_wg": x.omega_wg,
            "omega_wg": (T_ml + ws.T_worm) / w.J_wg,
            "theta_ww": x.omega_ww,
            "omega_ww": ws.T_wheel / w.J_ww,
            "p_bm": pd_bm,
            **ws.p_dot,
        }
        y = {
            "omega_m": u.omega_m, "omega_ww": x.omega_ww,
            "T_fric": T_ml + T_f_m, "v_s": ws.mesh.v_s,
        }
        return xdot, y

    return Model("column_drag_rig", states, inputs, outputs, CepsParams, eq, {"rig": "column_drag"})


@cache
def column_step_rig() -> Model:
    """Power column with free ports: input shaft (steering-wheel side of the torsion bar),
    motor (current target), output shaft (wheel) on a spring ``k_out`` to ground.

    ``J_sw omega_sw' = T_in - T_tb - k_in theta_sw - c_in omega_sw``;
    ``J_m omega_m' = k_t i_m - T_ml - T_f,m``; ``J_wg omega_wg' = T_ml + r_wg F_A - T_f,wg``;
    ``J_ww omega_ww' = T_tb + r_ww F_B - T_f,ww - k_out theta_ww - c_out omega_ww + T_out``
    (torques in N m). A port with ``k = c = 0`` is free.
    """
    bodies = [("sw", "input shaft"), ("m", "motor"), ("wg", "worm"), ("ww", "output shaft")]
    states = []
    for k, d in bodies:
        states += [_sig(f"theta_{k}", "rad", f"{d} angle"), _sig(f"omega_{k}", "rad/s", f"{d} speed")]
    states += [
        _sig("i_m", "A", "motor current"), _sig("u_I", "V", "current-controller integrator"),
        _sig("p_wm", "m", "bristle, worm mesh"), _sig("p_bm", "m", "bristle, motor bearing"),
        _sig("p_bwg", "m", "bristle, worm bearing"), _sig("p_bww", "m", "bristle, wheel bearing"),
    ]
    inputs = [
        _sig("T_in", "N*m", "torque on the input shaft"),
        _sig("i_tgt", "A", "motor current target"),
        _sig("T_out", "N*m", "torque on the output shaft"),
        _sig("k_in", "N*m/rad", "input-shaft spring to ground"),
        _sig("k_out", "N*m/rad", "output-shaft spring to ground"),
        _sig("c_in", "N*m*s/rad", "input-shaft spring damping"),
        _sig("c_out", "N*m*s/rad", "output-shaft spring damping"),
    ]
    outputs = [
        _sig("T_tb", "N*m", "torsion-bar torque"),
        _sig("T_m", "N*m", "motor torque"),
        _sig("T_spring_in", "N*m", "input-shaft spring torque"),
        _sig("T_spring_out", "N*m", "output-shaft spring torque"),
        _sig("theta_ww", "rad", "output shaft angle"),
        _sig("theta_sw", "rad", "input shaft angle"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        w, nm, cp, tb, mot = p.worm, p.numerics, p.motor_coupling, p.torsion_bar, p.motor
        T_tb = tb.k_tb * (x.theta_sw - x.theta_ww) + tb.c_tb * (x.omega_sw - x.omega_ww)
        T_ml = cp.k * (x.theta_m - x.theta_wg) + cp.c * (x.omega_m - x.omega_wg)
        ws = worm_stage(x.theta_wg, x.omega_wg, x.theta_ww, x.omega_ww, x.p_wm, x.p_bwg, x.p_bww, p)
        T_f_m, pd_bm = motor_bearing(x.p_bm, x.omega_m, p)
        pw = power_stage(
            u.i_tgt, x.i_m, x.u_I, x.omega_m, mot, p.power_stage, p.current_controller, nm.i_eps, nm.P_eps
        )
        T_m = mot.k_t * x.i_m
        T_sp_in = u.k_in * x.theta_sw + u.c_in * x.omega_sw
        T_sp_out = u.k_out * x.theta_ww + u.c_out * x.omega_ww
        xdot = {
            "theta_sw": x.omega_sw,
            "omega_sw": (u.T_in - T_tb - T_sp_in) / p.steering_wheel.J_sw,
            "theta_m": x.omega_m,
            "omega_m": (T_m - T_ml - T_f_m) / mot.J_m,
            "theta_wg": x.omega_wg,
            "omega_wg": (T_ml + ws.T_worm) / w.J_wg,
            "theta_ww": x.omega_ww,
            "omega_ww": (T_tb + ws.T_wheel - T_sp_out + u.T_out) / w.J_ww,
            "i_m": pw.i_dot, "u_I": pw.uI_dot,
            "p_bm": pd_bm, **ws.p_dot,
        }
        y = {
            "T_tb": T_tb, "T_m": T_m, "T_spring_in": T_sp_in, "T_spring_out": T_sp_out,
            "theta_ww": x.theta_ww, "theta_sw": x.theta_sw,
        }
        return xdot, y

    return Model("column_step_rig", states, inputs, outputs, CepsParams, eq, {"rig": "column_step"})


@cache
def rack_step_rig() -> Model:
    """Rack and pinion with both ports free, each with a spring to ground.

    ``J_p omega_p' = T_p + r_p F_A - r_bp F_f,p - k_p theta_p - c_p omega_p``;
    ``m_r v_r' = F_B - F_f,gr + F_r - k_r x_r - c_r v_r`` (units: N m, N). The pinion
    bearing carries preload plus the mesh reaction, the rack guide (yoke) its preload
    plus the mesh's separating force.
    """
    states = [
        _sig("theta_p", "rad", "pinion angle"),
        _sig("omega_p", "rad/s", "pinion speed"),
        _sig("x_r", "m", "rack position"),
        _sig("v_r", "m/s", "rack speed"),
        _sig("p_rp", "m", "LuGre bristle state, rack-pinion mesh"),
        _sig("p_bp", "m", "LuGre bristle state, pinion bearing"),
        _sig("p_yk", "m", "LuGre bristle state, rack guide (yoke)"),
    ]
    inputs = [
        _sig("T_p", "N*m", "external torque on the pinion"),
        _sig("F_r", "N", "external force on the rack along +x"),
        _sig("k_p", "N*m/rad", "pinion torsion spring to ground"),
        _sig("c_p", "N*m*s/rad", "pinion spring damping"),
        _sig("k_r", "N/m", "rack spring to ground"),
        _sig("c_r", "N*s/m", "rack spring damping"),
    ]
    outputs = [
        _sig("T_spring_p", "N*m", "pinion spring torque k_p theta_p + c_p omega_p"),
        _sig("F_spring_r", "N", "rack spring force k_r x_r + c_r v_r"),
        _sig("omega_p", "rad/s", "pinion speed"),
        _sig("v_r", "m/s", "rack speed"),
        _sig("v_s", "m/s", "mesh slip speed"),
        _sig("mu", "1", "mesh friction coefficient"),
        _sig("F_f_gr", "N", "rack-guide friction force"),
    ]

    def eq(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        rp = p.rack_pinion
        rs = rack_stage(x.theta_p, x.omega_p, x.x_r, x.v_r, x.p_rp, x.p_bp, x.p_yk, p)
        rm = rs.mesh
        T_sp = u.k_p * x.theta_p + u.c_p * x.omega_p
        F_sp = u.k_r * x.x_r + u.c_r * x.v_r
        xdot = {
            "theta_p": x.omega_p,
            "omega_p": (u.T_p + rs.T_pinion - T_sp) / rp.J_p,
            "x_r": x.v_r,
            "v_r": (rs.F_rack + u.F_r - F_sp) / rp.m_r,
            **rs.p_dot,
        }
        y = {
            "T_spring_p": T_sp, "F_spring_r": F_sp, "omega_p": x.omega_p, "v_r": x.v_r,
            "v_s": rm.v_s, "mu": rm.mu, "F_f_gr": rs.F_f_gr,
        }
        return xdot, y

    return Model("rack_step_rig", states, inputs, outputs, CepsParams, eq, {"rig": "rack_step"})
