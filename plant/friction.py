"""Parameter-set changes over every LuGre contact of the plant (declared once, :func:`plant.ceps.contacts`).

``scale_friction(p, k)`` multiplies ``mu_c`` and ``mu_ba`` of every contact by ``k``
[1] (the level changes, the presliding range ``mu_ba / sigma0`` with it).

``frictionless(p, k)`` multiplies ``mu_c``, ``mu_ba``, ``sigma0``, ``sigma1`` and ``sigma2``
by ``k``: then ``p' = v - sigma0 |v| p / g(v)`` is unchanged (``sigma0 / g`` is), so along
any motion every bristle state is the same and every friction force
``(sigma0 p + sigma1 p' + sigma2 v) N`` is exactly ``k`` times the original -- presliding
springs included. A small ``k`` is the frictionless reference; the bristle time scale
and the passivity of each contact are kept.
"""

from __future__ import annotations

from ceps_ctrl import params as param_sets
from plant.ceps import contacts
from plant.parameters import CepsParams


def _scaled(p: CepsParams, k: float, fields: tuple[str, ...]) -> CepsParams:
    if k == 1.0:
        return p
    ch = {}
    for c in contacts():
        f = c.params(p)
        for name in fields:
            ch[f"{c.friction}.{name}"] = getattr(f, name) * k
    return param_sets.replace(p, **ch)


def scale_friction(p: CepsParams, k: float) -> CepsParams:
    """``p`` with ``mu_c`` and ``mu_ba`` of every contact multiplied by ``k`` [1] (module docstring)."""
    return _scaled(p, k, ("mu_c", "mu_ba"))


def frictionless(p: CepsParams, k: float) -> CepsParams:
    """``p`` with every friction force exactly ``k`` times as large [1] (module docstring)."""
    return _scaled(p, k, ("mu_c", "mu_ba", "sigma0", "sigma1", "sigma2"))
