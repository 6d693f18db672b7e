"""Bearing and guide friction: LuGre in coefficient form under a varying normal load.

A rotary bearing of effective radius ``r_b`` slips at ``v = r_b omega``; its friction
torque is ``T_f = r_b mu(p, v) N`` with ``N = preload + R`` (``R`` the mesh reaction
it carries). A linear guide (the rack yoke) is the same with ``r_b = 1`` and
``v`` the rack speed. See :mod:`ceps_ctrl.lugre` for ``mu``.
"""

from __future__ import annotations

from typing import Any

from ceps_ctrl import lugre
from ceps_ctrl.lugre import LuGre


def contact_friction(p: Any, v: Any, N: Any, f: LuGre, v_eps: Any) -> tuple[Any, Any]:
    """Friction force ``mu(p, v) N`` [N] and bristle rate ``p'`` [m/s] of a contact."""
    return lugre.coefficient(p, v, f, v_eps) * N, lugre.bristle_rate(p, v, f, v_eps)
