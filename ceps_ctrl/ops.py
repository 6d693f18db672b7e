"""Math functions that work on floats, numpy arrays and CasADi SX/MX alike.

Component physics is written once against these, so the same code builds the
symbolic model and evaluates as plain Python (the baseline a user would write).
A Python float goes through :mod:`math` (so a float evaluation rounds as the
compiled C does), a numpy array through numpy, a CasADi symbol through CasADi.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

_SYM = (ca.SX, ca.MX, ca.DM)


def _sym(*xs: Any) -> bool:
    return any(isinstance(x, _SYM) for x in xs)


def _unary(name: str, doc: str) -> Callable[[Any], Any]:
    ca_fn, math_fn, np_fn = getattr(ca, name), getattr(math, name), getattr(np, name)

    def fn(x: Any) -> Any:
        if _sym(x):
            return ca_fn(x)
        if isinstance(x, np.ndarray):
            return np_fn(x)
        return math_fn(x)

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = doc
    return fn


sqrt = _unary("sqrt", "``sqrt(x)``.")
exp = _unary("exp", "``exp(x)``.")
expm1 = _unary("expm1", "``exp(x) - 1``, accurate for small ``x``.")
log = _unary("log", "``ln(x)``.")
sin = _unary("sin", "``sin(x)`` [x in rad].")
cos = _unary("cos", "``cos(x)`` [x in rad].")
tan = _unary("tan", "``tan(x)`` [x in rad].")
atan = _unary("atan", "``atan(x)`` [rad].")
tanh = _unary("tanh", "``tanh(x)``.")
floor = _unary("floor", "``floor(x)``.")


def _binary(
    name: str, ca_fn: Callable[[Any, Any], Any], np_fn: Callable[[Any, Any], Any],
    py_fn: Callable[[Any, Any], Any], doc: str,
) -> Callable[[Any, Any], Any]:
    """``name(a, b)``: CasADi when an argument is symbolic, numpy when one is an array, else ``py_fn``."""

    def fn(a: Any, b: Any) -> Any:
        if _sym(a, b):
            return ca_fn(a, b)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            return np_fn(a, b)
        return py_fn(a, b)

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = doc
    return fn


atan2 = _binary("atan2", ca.atan2, np.arctan2, math.atan2, "``atan2(y, x)`` [rad].")
fmin = _binary("fmin", ca.fmin, np.fmin, min, "``min(a, b)``.")
fmax = _binary("fmax", ca.fmax, np.fmax, max, "``max(a, b)``.")


def if_else(cond: Any, a: Any, b: Any) -> Any:
    """``a`` where ``cond`` holds, else ``b``; symbolic when any argument is."""
    if _sym(cond, a, b):
        return ca.if_else(cond, a, b)
    if isinstance(cond, np.ndarray):
        return np.where(cond, a, b)
    return a if cond else b


def fabs(x: Any) -> Any:
    """``|x|`` (exact; its derivative at 0 is taken as 0)."""
    if _sym(x):
        return ca.fabs(x)
    return np.abs(x) if isinstance(x, np.ndarray) else abs(x)


def sign(x: Any) -> Any:
    """``sign(x)`` in {-1, 0, 1} (exact; zero derivative)."""
    if _sym(x):
        return ca.sign(x)
    if isinstance(x, np.ndarray):
        return np.sign(x)
    return float((x > 0) - (x < 0))
