"""Operating point and linearisation with a rack spring load, in either friction regime.

At rest the spring ``k_rack`` [N/m] is part of the equilibrium. A steady slide cannot
hold a spring (its force grows with the travel, :func:`plant.operating_points.sliding`
refuses one), so in sliding the point is the steady slide *through the centre*: solved
without the spring (the wheel angle is held at 0, so the rack sits at ``x_r ~ 0`` up to
the gear deflections) and linearised with it. There the spring adds its stiffness to
the linear model while its force ``k_rack x_r`` is almost zero; that residual force [N]
is returned so a study can report how far from steady the point is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from ceps_ctrl.operating_point import OperatingPoint
from studies.linear.common import OperatingPointSpec, operating_point


@dataclass(frozen=True)
class LoadedPoint:
    """The plant with the rack spring (for the linearisation), its operating point, residual force."""

    plant: Any  # plant.parameters.CepsParams with rack_port.k_ld = k_rack
    op: OperatingPoint
    spring_force: float  # k_rack x_r at the point [N]


def loaded_point(p: Any, spec: OperatingPointSpec, k_rack: float, law: Any) -> LoadedPoint:
    """Solve ``spec``'s point with the rack spring ``k_rack`` [N/m] (module docstring).

    Raises:
        CepsError: ``spec.k_ld`` is set as well (the spring is ``k_rack`` alone).
    """
    if spec.k_ld != 0:
        raise CepsError(f"op.k_ld = {spec.k_ld:g} N/m: the rack spring is the scenario's rack_load; "
                        "set op.k_ld to 0")
    if spec.regime == "rest":
        op = operating_point(p, param_sets.replace(spec, k_ld=k_rack), law)
    else:
        op = operating_point(p, spec, law)
    pp = param_sets.replace(p, **{"rack_port.k_ld": k_rack})
    return LoadedPoint(pp, op, float(k_rack * op.x["x_r"]))
