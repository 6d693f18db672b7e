"""Unit parsing: a value with a unit ("10 deg", "2.5 N*m/deg") converted to SI.

Built on pint, with one change to its definitions: **angle is a base dimension**
(``radian = [angle]``; degree, revolution = turn = cycle and rpm are defined on it).
pint's stock registry makes the radian dimensionless, so ``"0.25 Hz"`` would pass as
0.25 rad/s and ``"143 N*m"`` as a stiffness in N*m/rad. Here a unit must carry the
field's angle. The rules, for a field whose SI unit is ``unit``:

1. A bare number (int/float) is already in ``unit``.
2. A string with the field's dimension (angle included) converts: ``"2.5 N*m/deg"``
   -> 143.24 N*m/rad, ``"15 rpm"`` -> 1.5708 rad/s, ``"0.1 N*m/rpm"`` -> 0.955 N*m*s/rad.
3. A frequency (dimension 1/time: Hz, kHz, 1/s) for an angular-rate field
   (angle/time: rad/s) counts cycles per second, one cycle being 2 pi rad:
   ``"0.25 Hz"`` -> 1.5708 rad/s, ``"1 1/s"`` -> 6.2832 rad/s.
4. The reverse is refused: an angular rate (rad/s, deg/s, rpm) for a frequency field
   (Hz) is an error whose message gives the field's unit and the value in it
   (``"6283.19 rad/s"`` -> "write 1000 Hz if that is meant"). A Hz field is not
   always the rate of a phase (a ramp rate in 1/s, a sample rate), so dividing by
   2 pi behind the user's back could be wrong by exactly that factor.
5. Any other difference in the angle exponent is refused, naming the field's unit
   and the number that unit would read: ``"143 N*m"`` for N*m/rad ("write 143
   N*m/rad if that is meant"), ``"0.05 V*s/rad"`` for N*m/A, ``"10 deg"`` for a
   dimensionless field.
"""

from __future__ import annotations

import math
import re
import sys
from functools import lru_cache
from importlib import resources

import pint

ANGLE = "[angle]"
_TIME = "[time]"
_NUMBER = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?nan|[+-]?inf)", re.IGNORECASE)
_NONZERO_DIGIT = re.compile(r"^[+-]?0*\.?0*[1-9]")  # a mantissa that is not zero
_TINIEST = sys.float_info.min * sys.float_info.epsilon  # the smallest subnormal double, 5e-324


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    """The one unit registry of the toolkit: pint's definitions with ``radian = [angle]``."""
    defs = resources.files("pint")
    text = (defs / "default_en.txt").read_text(encoding="utf-8")
    constants = (defs / "constants_en.txt").read_text(encoding="utf-8")
    stock, angular = "radian = [] = rad", "radian = [angle] = rad"
    if text.count(stock) != 1 or text.count("@import constants_en.txt") != 1:
        raise RuntimeError("pint's default_en.txt changed: cannot make angle a dimension")
    text = text.replace(stock, angular).replace("@import constants_en.txt", constants)
    ureg = pint.UnitRegistry(None, autoconvert_offset_to_baseunit=True, cache_folder=None)
    ureg.load_definitions(text.splitlines())
    return ureg


class UnitProblem(ValueError):
    """A value's unit or number is unusable; the message says what is allowed."""


@lru_cache(maxsize=256)
def _target(unit: str) -> pint.Quantity:
    return registry().Quantity(1.0, unit)


def _split(dim: pint.util.UnitsContainer) -> tuple[float, dict[str, float]]:
    """(angle exponent, the other exponents) of a dimensionality."""
    d = dict(dim)
    return d.pop(ANGLE, 0), d


def _in_unit(mag: float, unit: str) -> str:
    return f"{mag:.6g}" if _target(unit).unitless else f"{mag:.6g} {unit}"


def _convert(q: pint.Quantity, value: str, unit: str) -> float:
    """``q`` in ``unit`` under the module's angle rules (3-5)."""
    ureg = registry()
    target = _target(unit)
    if q.dimensionality == target.dimensionality:
        return float(q.to(unit).magnitude)
    a_q, rest_q = _split(q.dimensionality)
    a_t, rest_t = _split(target.dimensionality)
    if rest_q != rest_t:
        raise UnitProblem(
            f"{value!r} has the wrong dimension: expected {unit} "
            f"({target.dimensionality}), got {q.units:~} ({q.dimensionality})"
        )
    frequency = rest_t == {_TIME: -1}
    cycle = ureg.Quantity(1.0, "cycle")
    if frequency and a_q == 0 and a_t == 1:
        return float((q * cycle).to(unit).magnitude)  # rule 3: cycles per second
    if frequency and a_q == 1 and a_t == 0:
        hint = float((q / cycle).to(unit).magnitude)
        raise UnitProblem(
            f"{value!r} is an angular rate, but this field is a frequency in {unit}; "
            f"angular rates are not converted to it: write {_in_unit(hint, unit)} "
            "if that is meant (one cycle is 2 pi rad)"
        )
    rad = ureg.Quantity(1.0, "rad")
    hint = float((q * rad ** (a_t - a_q)).to(unit).magnitude)
    if a_q == 0:
        what = f"has no angle, but this field is in {unit}"
    elif target.unitless:
        what = "carries an angle, but this field is dimensionless (a bare number)"
    else:
        what = f"carries an angle, but this field is in {unit}, which has none"
    raise UnitProblem(
        f"{value!r} {what} (angle is a dimension here): write {_in_unit(hint, unit)} if that is meant"
    )


def to_si(value: object, unit: str) -> float:
    """Convert ``value`` to the SI unit ``unit`` and return the magnitude (module rules 1-5).

    Args:
        value: an int/float (already SI) or a string "<number> <unit>".
        unit: the field's SI unit, a pint expression ("N*m/rad", "kg*m^2", "1").

    Raises:
        UnitProblem: wrong type, no number, unknown unit, wrong dimension or angle, NaN/inf.
    """
    ureg = registry()
    if isinstance(value, bool):
        raise UnitProblem(f"expected a number in {unit}, got a boolean")
    if isinstance(value, (int, float)):
        mag = float(value)
    elif isinstance(value, str):
        if not _NUMBER.match(value):
            raise UnitProblem(f"{value!r} does not start with a number; write '<number> <unit>' ('11 mm')")
        try:
            q = ureg.Quantity(value.strip())
        except Exception as exc:  # pint raises several unrelated types
            raise UnitProblem(f"cannot read {value!r} as a quantity ({exc})") from None
        if not isinstance(q, pint.Quantity) or not isinstance(q.magnitude, (int, float)):
            raise UnitProblem(f"cannot read {value!r} as a quantity")
        if q.unitless and not _target(unit).unitless:
            raise UnitProblem(f"{value!r} has no unit; write a bare number for {unit} or add a unit")
        if q.magnitude == 0 and _NONZERO_DIGIT.search(_NUMBER.match(value).group(1)):
            raise UnitProblem(f"{value!r} underflows to 0: a double holds no magnitude below "
                              f"{_TINIEST:.0e}; check the exponent")  # fmt: skip
        mag = _convert(q, value, unit)
        if mag == 0 and q.magnitude != 0:
            raise UnitProblem(f"{value!r} underflows to 0 in {unit}: a double holds no magnitude below "
                              f"{_TINIEST:.0e}; check the exponent")  # fmt: skip
    else:
        raise UnitProblem(f"expected a number in {unit}, got {type(value).__name__}")
    if not math.isfinite(mag):
        raise UnitProblem(f"must be finite, got {value!r}")
    return mag


def check_unit(unit: str) -> None:
    """Raise :class:`UnitProblem` unless ``unit`` is a unit expression of the registry."""
    try:
        q = registry().Quantity(1.0, unit)
    except Exception as exc:  # pint raises several unrelated types
        raise UnitProblem(f"{unit!r} is not a unit ({exc})") from None
    if not isinstance(q, pint.Quantity):
        raise UnitProblem(f"{unit!r} is not a unit")


_PREFIXES = {-9: "n", -6: "u", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}
# Units shown with an SI prefix on their first symbol ("2 mm", "10 MN/m"); others as "1e+04 N*m/rad".
_PREFIXABLE = ("m", "m/s", "s", "N", "N/m", "N*s/m", "A", "V", "ohm", "H", "W", "Hz")


def format_si(value: float, unit: str) -> str:
    """A readable text of the SI ``value`` in ``unit``, parseable again by :func:`to_si`.

    Angles in degrees ("10 deg"), simple units with an SI prefix ("11 mm", "60 mohm"),
    dimensionless values bare, anything else as ``"<value> <unit>"``.
    """
    if unit == "1":
        return f"{value:g}"
    if unit == "rad":
        return f"{math.degrees(value):.4g} deg"
    if unit in _PREFIXABLE and value != 0 and math.isfinite(value):
        e = 3 * math.floor(math.log10(abs(value)) / 3)
        e = max(min(e, 9), -9)
        return f"{value / 10.0**e:.4g} {_PREFIXES[e]}{unit}"
    return f"{value:.4g} {unit}"
