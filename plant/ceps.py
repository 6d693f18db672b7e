"""The assembled 8-DOF C-EPS plant (paper Fig. 2, DESIGN.md section 3).

Bodies, top to bottom: steering wheel (``theta_sw``), motor rotor (``theta_m``),
worm (``theta_wg``), worm wheel with the lower column (``theta_ww``), Cardan yoke 1
(``theta_u1``), Cardan yoke 2 (``theta_u2``), pinion (``theta_p``), rack (``x_r``).
Rotations are positive in one sense along the drive path (driver steers left =
positive); the rack moves positive when the pinion turns positive.

    J_sw omega_sw' = T_sw - T_tb
    J_m  omega_m'  = k_t i_m - T_ml - T_f,m
    J_wg omega_wg' = T_ml + r_wg F_A,w - T_f,wg
    J_ww omega_ww' = T_tb - T_col + r_ww F_B,w - T_f,ww
    J_u1 omega_u1' = T_col - r_1 T_int
    J_u2 omega_u2' = r_2 T_int - T_ps
    J_p  omega_p'  = T_ps + r_p F_A,r - T_f,p
    m_r  v_r'      = F_B,r - F_f,gr - F_load

with ``T_tb = k_tb (theta_sw - theta_ww) + c_tb (omega_sw - omega_ww)`` (eq. 6), the
motor-worm coupling ``T_ml``, the column and pinion shafts ``T_col``, ``T_ps``, the
intermediate shaft ``T_int`` (:mod:`plant.components.cardan`), the two meshes
(:mod:`plant.components.mesh`), bearing and yoke friction
(:mod:`plant.components.bearing`) and the power stage
(:mod:`plant.components.motor`). The rack load is
``F_load = F_ld + k_ld x_r + c_ld v_r``.

Driver port: ``driver_port="torque"`` takes ``T_drv`` as input (``T_sw = T_drv``);
``driver_port="angle"`` holds the wheel through a stiff rig,
``T_sw = k_rig (theta_ref - theta_sw) + c_rig (omega_ref - omega_sw)``, reported as
the output ``T_sw``.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from ceps_ctrl import params as P
from ceps_ctrl.lugre import LuGre, warn_if_not_passive
from ceps_ctrl.model import Model, Signal, Vars
from plant.components.cardan import intermediate_shaft, shaft_potential
from plant.components.gear_stages import motor_bearing, rack_stage, worm_stage
from plant.components.mesh import crossed_helical_geometry, mesh_potential, worm_geometry
from plant.components.motor import power_stage
from plant.parameters import CepsParams

DRIVER_PORTS = ("torque", "angle")

_BODIES = [
    ("sw", "steering wheel"),
    ("m", "motor rotor"),
    ("wg", "worm"),
    ("ww", "worm wheel and lower column"),
    ("u1", "Cardan yoke 1 (column side)"),
    ("u2", "Cardan yoke 2 (pinion side)"),
    ("p", "pinion"),
]

_BRISTLES = [
    ("p_wm", "worm mesh"),
    ("p_rp", "rack-pinion mesh"),
    ("p_yk", "rack guide (yoke)"),
    ("p_bm", "motor bearing"),
    ("p_bwg", "worm bearing"),
    ("p_bww", "worm-wheel bearing"),
    ("p_bp", "pinion bearing"),
]


def _states() -> list[Signal]:
    out: list[Signal] = []
    for key, doc in _BODIES:
        out.append(Signal(f"theta_{key}", "rad", f"{doc} angle"))
        out.append(Signal(f"omega_{key}", "rad/s", f"{doc} speed"))
    out.append(Signal("x_r", "m", "rack displacement"))
    out.append(Signal("v_r", "m/s", "rack speed"))
    out.append(Signal("i_m", "A", "motor current"))
    out.append(Signal("u_I", "V", "current-controller integrator"))
    out.extend(Signal(name, "m", f"LuGre bristle state, {doc}") for name, doc in _BRISTLES)
    return out


def _inputs(driver_port: str) -> list[Signal]:
    if driver_port == "torque":
        drv = [Signal("T_drv", "N*m", "driver torque on the steering wheel")]
    else:
        drv = [
            Signal("theta_ref", "rad", "rig angle command"),
            Signal("omega_ref", "rad/s", "rig speed command"),
        ]
    return drv + [
        Signal("F_ld", "N", "external rack load force (opposes positive travel)"),
        Signal("i_tgt", "A", "motor current target from the assist law"),
        Signal("v_veh", "m/s", "vehicle speed (seen by the sensors only)"),
    ]


OUTPUTS = [
    Signal("T_sw", "N*m", "torque applied at the steering wheel (driver or rig)"),
    Signal("T_tb", "N*m", "torsion-bar torque"),
    Signal("theta_sw", "rad", "steering-wheel angle"),
    Signal("omega_sw", "rad/s", "steering-wheel speed"),
    Signal("theta_m", "rad", "motor angle"),
    Signal("omega_m", "rad/s", "motor speed"),
    Signal("i_m", "A", "motor current"),
    Signal("T_m", "N*m", "motor electromagnetic torque"),
    Signal("E_cmd", "V", "motor command voltage"),
    Signal("V_max", "V", "available motor voltage"),
    Signal("P_bat", "W", "battery power (positive: drawn)"),
    Signal("I_bat", "A", "battery current"),
    Signal("T_ml", "N*m", "motor-worm coupling torque"),
    Signal("T_col", "N*m", "column shaft torque"),
    Signal("T_int", "N*m", "intermediate shaft torque"),
    Signal("T_ps", "N*m", "pinion shaft torque"),
    Signal("x_r", "m", "rack displacement"),
    Signal("v_r", "m/s", "rack speed"),
    Signal("F_load", "N", "total rack load force"),
    Signal("v_s_wm", "m/s", "worm mesh slip speed"),
    Signal("mu_wm", "1", "worm mesh friction coefficient"),
    Signal("N1_wm", "N", "worm mesh flank-1 normal force"),
    Signal("N2_wm", "N", "worm mesh flank-2 normal force"),
    Signal("v_s_rp", "m/s", "rack-pinion slip speed"),
    Signal("mu_rp", "1", "rack-pinion friction coefficient"),
    Signal("N1_rp", "N", "rack-pinion flank-1 normal force"),
    Signal("N2_rp", "N", "rack-pinion flank-2 normal force"),
    Signal("F_f_gr", "N", "rack-guide (yoke) friction force"),
    Signal("N_yk", "N", "rack-guide normal force"),
    Signal("T_f_m", "N*m", "motor bearing friction torque"),
    Signal("T_f_wg", "N*m", "worm bearing friction torque"),
    Signal("T_f_ww", "N*m", "worm-wheel bearing friction torque"),
    Signal("T_f_p", "N*m", "pinion bearing friction torque"),
    Signal("v_veh", "m/s", "vehicle speed"),
]


def ceps_equations(driver_port: str):
    """The plant's equations ``(x, u, p) -> (xdot, y)`` for one driver-port choice."""
    if driver_port not in DRIVER_PORTS:
        raise ValueError(f"driver_port must be one of {DRIVER_PORTS}, got {driver_port!r}")

    def equations(x: Vars, u: Vars, p: CepsParams) -> tuple[dict[str, Any], dict[str, Any]]:
        nm = p.numerics
        w, rp = p.worm, p.rack_pinion
        if driver_port == "torque":
            T_sw = u.T_drv
        else:
            rig = p.driver_rig
            T_sw = rig.k_rig * (u.theta_ref - x.theta_sw) + rig.c_rig * (u.omega_ref - x.omega_sw)

        tb = p.torsion_bar
        T_tb = tb.k_tb * (x.theta_sw - x.theta_ww) + tb.c_tb * (x.omega_sw - x.omega_ww)
        cp = p.motor_coupling
        T_ml = cp.k * (x.theta_m - x.theta_wg) + cp.c * (x.omega_m - x.omega_wg)
        cs = p.column_shaft
        T_col = cs.k * (x.theta_ww - x.theta_u1) + cs.c * (x.omega_ww - x.omega_u1)
        ps_ = p.pinion_shaft
        T_ps = ps_.k * (x.theta_u2 - x.theta_p) + ps_.c * (x.omega_u2 - x.omega_p)
        ish = intermediate_shaft(x.theta_u1, x.omega_u1, x.theta_u2, x.omega_u2, p.intermediate_shaft)

        ws = worm_stage(x.theta_wg, x.omega_wg, x.theta_ww, x.omega_ww, x.p_wm, x.p_bwg, x.p_bww, p)
        rs = rack_stage(x.theta_p, x.omega_p, x.x_r, x.v_r, x.p_rp, x.p_bp, x.p_yk, p)
        T_f_m, pd_bm = motor_bearing(x.p_bm, x.omega_m, p)
        wm, rm = ws.mesh, rs.mesh

        rport = p.rack_port
        F_load = u.F_ld + rport.k_ld * x.x_r + rport.c_ld * x.v_r

        mot = p.motor
        pw = power_stage(
            u.i_tgt, x.i_m, x.u_I, x.omega_m, mot, p.power_stage, p.current_controller,
            nm.i_eps, nm.P_eps,
        )
        T_m = mot.k_t * x.i_m
        ish_p = p.intermediate_shaft

        xdot = {
            "theta_sw": x.omega_sw,
            "omega_sw": (T_sw - T_tb) / p.steering_wheel.J_sw,
            "theta_m": x.omega_m,
            "omega_m": (T_m - T_ml - T_f_m) / mot.J_m,
            "theta_wg": x.omega_wg,
            "omega_wg": (T_ml + ws.T_worm) / w.J_wg,
            "theta_ww": x.omega_ww,
            "omega_ww": (T_tb - T_col + ws.T_wheel) / w.J_ww,
            "theta_u1": x.omega_u1,
            "omega_u1": (T_col + ish.T_u1) / ish_p.J_u1,
            "theta_u2": x.omega_u2,
            "omega_u2": (ish.T_u2 - T_ps) / ish_p.J_u2,
            "theta_p": x.omega_p,
            "omega_p": (T_ps + rs.T_pinion) / rp.J_p,
            "x_r": x.v_r,
            "v_r": (rs.F_rack - F_load) / rp.m_r,
            "i_m": pw.i_dot,
            "u_I": pw.uI_dot,
            "p_bm": pd_bm,
            **ws.p_dot,
            **rs.p_dot,
        }
        y = {
            "T_sw": T_sw, "T_tb": T_tb, "theta_sw": x.theta_sw, "omega_sw": x.omega_sw,
            "theta_m": x.theta_m, "omega_m": x.omega_m, "i_m": x.i_m, "T_m": T_m,
            "E_cmd": pw.E_cmd, "V_max": pw.V_max, "P_bat": pw.P_bat, "I_bat": pw.I_bat,
            "T_ml": T_ml, "T_col": T_col, "T_int": ish.T_int, "T_ps": T_ps,
            "x_r": x.x_r, "v_r": x.v_r, "F_load": F_load,
            "v_s_wm": wm.v_s, "mu_wm": wm.mu, "N1_wm": wm.N_1, "N2_wm": wm.N_2,
            "v_s_rp": rm.v_s, "mu_rp": rm.mu, "N1_rp": rm.N_1, "N2_rp": rm.N_2,
            "F_f_gr": rs.F_f_gr, "N_yk": rs.N_yk,
            "T_f_m": T_f_m, "T_f_wg": ws.T_f_wg, "T_f_ww": ws.T_f_ww, "T_f_p": rs.T_f_p,
            "v_veh": u.v_veh,
        }
        return xdot, y

    return equations


@cache
def ceps_model(driver_port: str = "torque") -> Model:
    """The full C-EPS plant model (cached per structure; values are a separate input)."""
    return Model(
        name=f"ceps_{driver_port}",
        states=_states(),
        inputs=_inputs(driver_port),
        outputs=OUTPUTS,
        param_cls=CepsParams,
        equations=ceps_equations(driver_port),
        structure={"driver_port": driver_port},
    )


def mechanical_energy(x: dict[str, float], p: CepsParams) -> float:
    """Kinetic plus elastic energy of the mechanism and the coil's magnetic energy [J].

    Used by the energy-conservation check (friction and damping off): it must stay
    constant when the motor circuit is open and no port does work.
    """
    w, rp, ish = p.worm, p.rack_pinion, p.intermediate_shaft
    kin = 0.5 * (
        p.steering_wheel.J_sw * x["omega_sw"] ** 2
        + p.motor.J_m * x["omega_m"] ** 2
        + w.J_wg * x["omega_wg"] ** 2
        + w.J_ww * x["omega_ww"] ** 2
        + ish.J_u1 * x["omega_u1"] ** 2
        + ish.J_u2 * x["omega_u2"] ** 2
        + rp.J_p * x["omega_p"] ** 2
        + rp.m_r * x["v_r"] ** 2
    )
    el = 0.5 * (
        p.torsion_bar.k_tb * (x["theta_sw"] - x["theta_ww"]) ** 2
        + p.motor_coupling.k * (x["theta_m"] - x["theta_wg"]) ** 2
        + p.column_shaft.k * (x["theta_ww"] - x["theta_u1"]) ** 2
        + p.pinion_shaft.k * (x["theta_u2"] - x["theta_p"]) ** 2
        + p.rack_port.k_ld * x["x_r"] ** 2
    )
    el += shaft_potential(x["theta_u1"], x["theta_u2"], ish)
    el += mesh_potential(
        w.r_wg * x["theta_wg"], w.r_ww * x["theta_ww"], worm_geometry(w.gamma), w.mesh, p.numerics.N_eps
    )
    el += mesh_potential(
        rp.r_p * x["theta_p"], x["x_r"], crossed_helical_geometry(rp.helix_p, rp.helix_r), rp.mesh,
        p.numerics.N_eps,
    )
    return kin + el + 0.5 * p.motor.L_m * x["i_m"] ** 2


def state_scales(p: CepsParams) -> dict[str, float]:
    """Typical magnitude of each state, from the parameter set (for error control).

    Angles 1 rad, speeds 1 rad/s, the rack scaled by the pinion radius, the current
    by its limit, the integrator by the battery voltage, and each bristle state by
    its presliding range ``mu_ba / sigma0``.
    """
    out = {s.name: 1.0 for s in _states() if s.unit in ("rad", "rad/s")}
    out["x_r"] = p.rack_pinion.r_p
    out["v_r"] = p.rack_pinion.r_p
    out["i_m"] = p.power_stage.i_max
    out["u_I"] = p.power_stage.V_bat
    fr = {
        "p_wm": p.worm.mesh.friction, "p_rp": p.rack_pinion.mesh.friction, "p_yk": p.yoke.friction,
        "p_bm": p.bearings.motor.friction, "p_bwg": p.bearings.worm.friction,
        "p_bww": p.bearings.worm_wheel.friction, "p_bp": p.bearings.pinion.friction,
    }
    for name, f in fr.items():
        out[name] = f.mu_ba / f.sigma0
    return out


def default_params_path() -> Path:
    """Path of the shipped default parameter set."""
    return Path(str(resources.files("plant") / "params" / "default.toml"))


def friction_contacts(p: CepsParams) -> dict[str, LuGre]:
    """Every LuGre contact of the plant by its parameter path."""
    b = p.bearings
    return {
        "worm.mesh.friction": p.worm.mesh.friction,
        "rack_pinion.mesh.friction": p.rack_pinion.mesh.friction,
        "yoke.friction": p.yoke.friction,
        "bearings.motor.friction": b.motor.friction,
        "bearings.worm.friction": b.worm.friction,
        "bearings.worm_wheel.friction": b.worm_wheel.friction,
        "bearings.pinion.friction": b.pinion.friction,
    }


def load_params(path: str | Path | None = None) -> CepsParams:
    """Load a C-EPS parameter set (the shipped default when ``path`` is None).

    Warns (UserWarning) for every friction contact that may not be passive.
    """
    p = P.load_toml(CepsParams, path or default_params_path())
    for name, f in friction_contacts(p).items():
        warn_if_not_passive(f, name)
    return p
