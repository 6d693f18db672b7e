"""Generic compliant gear mesh with two flanks and load-dependent LuGre friction.

DESIGN.md section 3 and paper eqs. 7-12 (Tamura et al.). Two bodies, each reduced
to an equivalent mass at its pitch radius, move in the pitch plane: body A by
``q_a`` along unit vector ``a``, body B by ``q_b`` along ``b``. The tooth line is
``t``, its in-plane normal ``n``; ``a`` and ``b`` are given by their angles to
``n`` (``alpha_a``, ``alpha_b``, measured towards ``t``), so that
``s_a = n.a = cos(alpha_a)``, ``c_a = t.a = sin(alpha_a)`` and likewise for B.

    dh   = q_a s_a - q_b s_b                              in-plane approach [m]
    N_1  = clip(k_c (h0 + dh) + c_c dh')                  flank 1 normal force [N]
    N_2  = clip(k_c (h0 - dh) - c_c dh')                  flank 2 [N]
    v_s  = q_a' c_a - q_b' c_b                            slip along t [m/s]
    F    = mu(p, v_s) (N_1 + N_2)                         friction [N]
    F_A  = -((N_1 - N_2) cos(beta) s_a + F c_a)           force on A along a [N]
    F_B  = +((N_1 - N_2) cos(beta) s_b + F c_b)           force on B along b [N]

``clip`` is the smooth no-tension clip :func:`ceps_ctrl.smooth.pos_s`. The parts
of the contact force not along a body's motion load its bearings: in plane
``(N_1 - N_2) cos(beta) (-sin alpha) + F cos(alpha)``, out of plane
``(N_1 + N_2) sin(beta)`` (the separating force).

At constant ``mu`` and positive slip the element has the closed-form
efficiencies ``eta_AB = s_a (cos(beta) s_b + mu c_b) / (s_b (cos(beta) s_a + mu c_a))``
and ``eta_BA = s_b (cos(beta) s_a - mu c_a) / (s_a (cos(beta) s_b - mu c_b))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ceps_ctrl import lugre, ops
from ceps_ctrl.smooth import pos_s, pos_s_integral
from plant.parameters import Mesh


@dataclass(frozen=True)
class MeshGeometry:
    """Directions of the two bodies' motion relative to the tooth normal [rad]."""

    alpha_a: Any
    alpha_b: Any

    @property
    def s_a(self) -> Any:
        return ops.cos(self.alpha_a)

    @property
    def c_a(self) -> Any:
        return ops.sin(self.alpha_a)

    @property
    def s_b(self) -> Any:
        return ops.cos(self.alpha_b)

    @property
    def c_b(self) -> Any:
        return ops.sin(self.alpha_b)


def worm_geometry(gamma: Any) -> MeshGeometry:
    """Worm (A, along x) and wheel (B, along y), tooth line at lead angle ``gamma`` (eq. 10).

    ``n = (sin gamma, cos gamma)``, ``t = (cos gamma, -sin gamma)``:
    ``alpha_a = pi/2 - gamma``, ``alpha_b = -gamma``.
    """
    return MeshGeometry(alpha_a=0.5 * math.pi - gamma, alpha_b=-gamma)


def crossed_helical_geometry(helix_a: Any, helix_b: Any) -> MeshGeometry:
    """Crossed helical pair: helix angles on either side of the normal (shaft angle sum)."""
    return MeshGeometry(alpha_a=helix_a, alpha_b=-helix_b)


@dataclass(frozen=True)
class MeshForces:
    """What a mesh evaluation returns (forces in N, speeds in m/s)."""

    F_a: Any  # on body A along a
    F_b: Any  # on body B along b
    N_1: Any
    N_2: Any
    v_s: Any
    mu: Any
    F_fric: Any
    p_dot: Any  # bristle rate [m/s]
    R_a: Any  # bearing load magnitude on A [N]
    R_b: Any  # bearing load magnitude on B [N]
    F_sep: Any  # out-of-plane separating force [N]


def mesh_forces(
    q_a: Any, v_a: Any, q_b: Any, v_b: Any, p: Any, geo: MeshGeometry, m: Mesh, v_eps: Any, N_eps: Any
) -> MeshForces:
    """Evaluate the mesh (module docstring equations). Units: q [m], v [m/s], p [m]."""
    s_a, c_a, s_b, c_b = geo.s_a, geo.c_a, geo.s_b, geo.c_b
    dh = q_a * s_a - q_b * s_b
    dh_dot = v_a * s_a - v_b * s_b
    N_1 = pos_s(m.k_c * (m.h0 + dh) + m.c_c * dh_dot, N_eps)
    N_2 = pos_s(m.k_c * (m.h0 - dh) - m.c_c * dh_dot, N_eps)
    v_s = v_a * c_a - v_b * c_b
    p_dot = lugre.bristle_rate(p, v_s, m.friction, v_eps)
    mu = lugre.coefficient(p, v_s, m.friction, v_eps)
    F = mu * (N_1 + N_2)
    Nn = (N_1 - N_2) * ops.cos(m.beta)
    F_sep = (N_1 + N_2) * ops.sin(m.beta)
    perp_a = -Nn * c_a + F * s_a
    perp_b = -Nn * c_b + F * s_b
    return MeshForces(
        F_a=-(Nn * s_a + F * c_a),
        F_b=Nn * s_b + F * c_b,
        N_1=N_1,
        N_2=N_2,
        v_s=v_s,
        mu=mu,
        F_fric=F,
        p_dot=p_dot,
        R_a=ops.sqrt(perp_a * perp_a + F_sep * F_sep + N_eps * N_eps),
        R_b=ops.sqrt(perp_b * perp_b + F_sep * F_sep + N_eps * N_eps),
        F_sep=F_sep,
    )


def mesh_potential(q_a: Any, q_b: Any, geo: MeshGeometry, m: Mesh, N_eps: Any) -> Any:
    """Potential energy of the two flanks without damping [J].

    ``V = cos(beta) / k_c * sum_i P(k_c (h0 +- dh))`` with ``P`` the antiderivative of the
    clip, because the in-plane force along ``n`` is ``cos(beta) (N_1 - N_2)``.
    """
    dh = q_a * geo.s_a - q_b * geo.s_b
    P1 = pos_s_integral(m.k_c * (m.h0 + dh), N_eps)
    P2 = pos_s_integral(m.k_c * (m.h0 - dh), N_eps)
    return ops.cos(m.beta) * (P1 + P2) / m.k_c


def efficiency_closed_form(geo: MeshGeometry, beta: float, mu: float) -> tuple[float, float]:
    """Constant-``mu`` efficiencies ``(eta_AB, eta_BA)`` for positive slip (module docstring)."""
    cb = ops.cos(beta)
    s_a, c_a, s_b, c_b = geo.s_a, geo.c_a, geo.s_b, geo.c_b
    eta_ab = s_a * (cb * s_b + mu * c_b) / (s_b * (cb * s_a + mu * c_a))
    eta_ba = s_b * (cb * s_a - mu * c_a) / (s_a * (cb * s_b - mu * c_b))
    return eta_ab, eta_ba
