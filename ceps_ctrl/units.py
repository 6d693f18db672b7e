"""Unit parsing: a value with a unit ("10 deg", "2.5 N*m/deg") converted to SI.

Built on pint. A bare number is taken to be in the field's SI unit already.
"""

from __future__ import annotations

import math
from functools import lru_cache

import pint


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    """The one unit registry of the toolkit (rad is dimensionless, as in SI)."""
    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    ureg.define("rpm = revolution / minute")
    return ureg


class UnitProblem(ValueError):
    """A value's unit or number is unusable; the message says what is allowed."""


def to_si(value: object, unit: str) -> float:
    """Convert ``value`` to the SI unit ``unit`` and return the magnitude.

    Args:
        value: an int/float (already SI) or a string "<number> <unit>".
        unit: the field's SI unit, a pint expression ("N*m/rad", "kg*m^2", "1").

    Raises:
        UnitProblem: wrong type, no number, unknown unit, wrong dimension, NaN/inf.
    """
    ureg = registry()
    if isinstance(value, bool):
        raise UnitProblem(f"expected a number in {unit}, got a boolean")
    if isinstance(value, (int, float)):
        mag = float(value)
    elif isinstance(value, str):
        try:
            q = ureg.Quantity(value.strip())
        except Exception as exc:  # pint raises several unrelated types
            raise UnitProblem(f"cannot read {value!r} as a quantity ({exc})") from None
        if not isinstance(q, pint.Quantity):
            raise UnitProblem(f"cannot read {value!r} as a quantity")
        target = ureg.Quantity(1.0, unit)
        if q.unitless and not target.unitless:
            raise UnitProblem(
                f"{value!r} has no unit; write a bare number for {unit} or add a unit"
            )
        try:
            mag = float(q.to(unit).magnitude)
        except pint.DimensionalityError:
            raise UnitProblem(
                f"{value!r} has the wrong dimension: expected {unit} "
                f"({target.dimensionality}), got {q.units} ({q.dimensionality})"
            ) from None
    else:
        raise UnitProblem(f"expected a number in {unit}, got {type(value).__name__}")
    if not math.isfinite(mag):
        raise UnitProblem(f"must be finite, got {value!r}")
    return mag
