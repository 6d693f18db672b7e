"""Smooth replacements for non-smooth primitives (|x|, max(x, 0), sign).

Each takes an explicit tolerance ``eps`` in the unit of ``x``: the parameter sets
carry it under ``[numerics]`` so no tolerance is a literal in model code.
"""

from __future__ import annotations

from typing import Any

from ceps_ctrl import ops


def abs_s(x: Any, eps: Any) -> Any:
    """Smooth absolute value ``x^2 / sqrt(x^2 + eps^2)`` (exact 0 at x = 0, C-infinity).

    The error against |x| is below ``0.3 eps`` everywhere and ``eps^2 / (2|x|)``
    for |x| >> eps: second order in ``eps``, so a LuGre steady state in sliding
    (``g |v| / abs_s(v)``) is off by ``g eps^2 / (2 v^2)`` only, and its slope by
    ``g eps^2 / |v|^3``.
    """
    return x * x / ops.sqrt(x * x + eps * eps)


def sign_s(x: Any, eps: Any) -> Any:
    """Smooth sign ``x / sqrt(x^2 + eps^2)``."""
    return x / ops.sqrt(x * x + eps * eps)


def pos_s(x: Any, eps: Any) -> Any:
    """Smooth ``max(x, 0)``: ``(x + sqrt(x^2 + eps^2)) / 2`` (never negative)."""
    return 0.5 * (x + ops.sqrt(x * x + eps * eps))


def pos_s_integral(x: Any, eps: Any) -> Any:
    """Antiderivative of :func:`pos_s`, zero at x = 0.

    ``P(x) = (x^2 + x s + eps^2 ln((x + s) / eps)) / 4`` with ``s = sqrt(x^2 + eps^2)``;
    ``dP/dx = (x + s) / 2``. It is the potential energy (per unit stiffness) of a
    smoothly clipped spring, used by energy checks.
    """
    s = ops.sqrt(x * x + eps * eps)
    return (x * x + x * s + eps * eps * ops.log((x + s) / eps)) / 4.0


def sat(x: Any, lo: Any, hi: Any) -> Any:
    """Hard saturation ``min(max(x, lo), hi)`` (piecewise linear)."""
    return ops.fmin(ops.fmax(x, lo), hi)
