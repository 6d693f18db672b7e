"""The gear stages with their bearings, wired once for the plant and every rig.

Worm stage (worm mesh, worm bearing, worm-wheel bearing)::

    T_worm  = r_wg F_A - T_f,wg     net torque of the stage on the worm [N m]
    T_wheel = r_ww F_B - T_f,ww     net torque of the stage on the wheel [N m]

Rack stage (rack-pinion mesh, pinion bearing, rack guide)::

    T_pinion = r_p F_A - T_f,p      net torque of the stage on the pinion [N m]
    F_rack   = F_B - F_f,gr         net force of the stage on the rack [N]

Each bearing carries its preload plus the mesh reaction on its body, the rack
guide its preload plus the mesh's separating force (DESIGN.md section 3). The
mesh is :func:`plant.components.mesh.mesh_forces`, the contacts
:func:`plant.components.bearing.contact_friction`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from plant.components.bearing import contact_friction
from plant.components.mesh import MeshForces, crossed_helical_geometry, mesh_forces, worm_geometry
from plant.parameters import CepsParams


@dataclass(frozen=True)
class WormStage:
    T_worm: Any  # [N m]
    T_wheel: Any  # [N m]
    T_f_wg: Any  # worm bearing friction torque [N m]
    T_f_ww: Any  # worm-wheel bearing friction torque [N m]
    mesh: MeshForces
    p_dot: dict[str, Any]  # bristle rates p_wm, p_bwg, p_bww [m/s]


@dataclass(frozen=True)
class RackStage:
    T_pinion: Any  # [N m]
    F_rack: Any  # [N]
    T_f_p: Any  # pinion bearing friction torque [N m]
    F_f_gr: Any  # rack-guide friction force [N]
    N_yk: Any  # rack-guide normal force [N]
    mesh: MeshForces
    p_dot: dict[str, Any]  # bristle rates p_rp, p_bp, p_yk [m/s]


def worm_stage(
    theta_wg: Any,
    omega_wg: Any,
    theta_ww: Any,
    omega_ww: Any,
    p_wm: Any,
    p_bwg: Any,
    p_bww: Any,
    p: CepsParams,
) -> WormStage:
    """Worm stage torques (module docstring); angles [rad], speeds [rad/s], bristles [m]."""
    w, nm, b = p.worm, p.numerics, p.bearings
    r_ww = w.r_ww
    wm = mesh_forces(
        w.r_wg * theta_wg, w.r_wg * omega_wg, r_ww * theta_ww, r_ww * omega_ww,
        p_wm, worm_geometry(w.gamma), w.mesh, nm.v_eps, nm.N_eps,
    )  # fmt: skip
    F_bwg, pd_bwg = contact_friction(
        p_bwg, b.worm.r_b * omega_wg, b.worm.preload + wm.R_a, b.worm.friction, nm.v_eps
    )
    F_bww, pd_bww = contact_friction(
        p_bww, b.worm_wheel.r_b * omega_ww, b.worm_wheel.preload + wm.R_b, b.worm_wheel.friction, nm.v_eps
    )
    T_f_wg, T_f_ww = b.worm.r_b * F_bwg, b.worm_wheel.r_b * F_bww
    return WormStage(
        T_worm=w.r_wg * wm.F_a - T_f_wg,
        T_wheel=r_ww * wm.F_b - T_f_ww,
        T_f_wg=T_f_wg,
        T_f_ww=T_f_ww,
        mesh=wm,
        p_dot={"p_wm": wm.p_dot, "p_bwg": pd_bwg, "p_bww": pd_bww},
    )


def rack_stage(
    theta_p: Any, omega_p: Any, x_r: Any, v_r: Any, p_rp: Any, p_bp: Any, p_yk: Any, p: CepsParams
) -> RackStage:
    """Rack stage torque and force (module docstring); [rad], [rad/s], [m], [m/s], bristles [m]."""
    rp, nm, b = p.rack_pinion, p.numerics, p.bearings.pinion
    rm = mesh_forces(
        rp.r_p * theta_p, rp.r_p * omega_p, x_r, v_r,
        p_rp, crossed_helical_geometry(rp.helix_p, rp.helix_r), rp.mesh, nm.v_eps, nm.N_eps,
    )  # fmt: skip
    F_bp, pd_bp = contact_friction(p_bp, b.r_b * omega_p, b.preload + rm.R_a, b.friction, nm.v_eps)
    N_yk = p.yoke.preload + rm.F_sep
    F_f_gr, pd_yk = contact_friction(p_yk, v_r, N_yk, p.yoke.friction, nm.v_eps)
    T_f_p = b.r_b * F_bp
    return RackStage(
        T_pinion=rp.r_p * rm.F_a - T_f_p,
        F_rack=rm.F_b - F_f_gr,
        T_f_p=T_f_p,
        F_f_gr=F_f_gr,
        N_yk=N_yk,
        mesh=rm,
        p_dot={"p_rp": rm.p_dot, "p_bp": pd_bp, "p_yk": pd_yk},
    )


def motor_bearing(p_bm: Any, omega_m: Any, p: CepsParams) -> tuple[Any, Any]:
    """Motor bearing friction torque ``T_f,m`` [N m] (preload only) and its bristle rate [m/s]."""
    b, nm = p.bearings.motor, p.numerics
    F, pd = contact_friction(p_bm, b.r_b * omega_m, b.preload, b.friction, nm.v_eps)
    return b.r_b * F, pd
