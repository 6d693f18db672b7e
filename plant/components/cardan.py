"""Cardan (universal) joints and the intermediate shaft (paper eqs. 13-14).

A joint with bend ``b`` whose input yoke is at angle ``phi`` to the bend plane maps
the input angle ``theta`` to the output angle ``psi`` with
``tan(psi - phi) = tan(theta - phi) / cos(b)`` (Seherr-Thoss et al. 2006), written
without branch cuts as ``psi = theta + atan2((1 - cos b) sin(a) cos(a), cos(b) cos(a)^2 + sin(a)^2)``,
``a = theta - phi``. Its velocity ratio is
``r = dpsi/dtheta = cos(b) / (1 - sin(b)^2 cos(a)^2)``, in ``[cos b, 1/cos b]``.
The inverse map is the same map with ``phi + pi/2``.

The intermediate shaft is modelled from both ends: ``psi_top`` = joint 1 applied
to ``theta_u1``, ``psi_bot`` = joint 2 (phase ``phase_u1 + yoke_phase``) applied to
``theta_u2``. Its torque ``T_int = k (psi_top - psi_bot) + c (psi_top' - psi_bot')``
acts on yoke 1 as ``-r_1 T_int`` and on yoke 2 as ``+r_2 T_int`` (virtual work),
so the joints transmit energy exactly. With equal bends and ``yoke_phase = 0`` the
two maps are equal and the ripple cancels; with ``yoke_phase = pi/2`` it adds:
``tan(theta_2) = tan(theta_1) / cos(b)^2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ceps_ctrl import ops
from plant.parameters import IntermediateShaft


def joint_angle(theta: Any, bend: Any, phase: Any) -> Any:
    """Output angle ``psi`` of a Cardan joint [rad] (module docstring)."""
    a = theta - phase
    sa, ca_ = ops.sin(a), ops.cos(a)
    cb = ops.cos(bend)
    return theta + ops.atan2((1.0 - cb) * sa * ca_, cb * ca_ * ca_ + sa * sa)


def joint_ratio(theta: Any, bend: Any, phase: Any) -> Any:
    """Velocity ratio ``r = cos(b) / (1 - sin(b)^2 cos(theta - phase)^2)`` [1]."""
    c = ops.cos(theta - phase)
    sb = ops.sin(bend)
    return ops.cos(bend) / (1.0 - sb * sb * c * c)


@dataclass(frozen=True)
class ShaftTorques:
    T_int: Any  # shaft torque [N m]
    T_u1: Any  # on yoke 1 [N m]
    T_u2: Any  # on yoke 2 [N m]
    twist: Any  # [rad]


def intermediate_shaft(
    theta_u1: Any, omega_u1: Any, theta_u2: Any, omega_u2: Any, s: IntermediateShaft
) -> ShaftTorques:
    """Torques of the intermediate shaft with its two joints (module docstring)."""
    phase_2 = s.phase_u1 + s.yoke_phase
    psi_top = joint_angle(theta_u1, s.bend_u1, s.phase_u1)
    psi_bot = joint_angle(theta_u2, s.bend_u2, phase_2)
    r1 = joint_ratio(theta_u1, s.bend_u1, s.phase_u1)
    r2 = joint_ratio(theta_u2, s.bend_u2, phase_2)
    twist = psi_top - psi_bot
    T_int = s.k * twist + s.c * (r1 * omega_u1 - r2 * omega_u2)
    return ShaftTorques(T_int=T_int, T_u1=-r1 * T_int, T_u2=r2 * T_int, twist=twist)


def shaft_potential(theta_u1: Any, theta_u2: Any, s: IntermediateShaft) -> Any:
    """Elastic energy of the intermediate shaft ``k twist^2 / 2`` [J]."""
    twist = joint_angle(theta_u1, s.bend_u1, s.phase_u1) - joint_angle(
        theta_u2, s.bend_u2, s.phase_u1 + s.yoke_phase
    )
    return 0.5 * s.k * twist * twist
