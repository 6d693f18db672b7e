"""Smooth table interpolation that works on floats and CasADi symbols alike.

The table values may be symbolic (parameters), so the interpolant is written
out as expressions instead of a CasADi ``interpolant`` (whose parametric
B-splines are not supported).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ceps_ctrl import ops


def _slopes(x: Sequence[Any], y: Sequence[Any]) -> list[Any]:
    """Fritsch-Butland slopes: harmonic mean of adjacent secants, 0 at sign changes and ends.

    Zero end slopes make a boost table flat at its deadband and at its limit.
    """
    n = len(x)
    sec = [(y[i + 1] - y[i]) / (x[i + 1] - x[i]) for i in range(n - 1)]
    d = [0.0] * n
    for i in range(1, n - 1):
        a, b = sec[i - 1], sec[i]
        hm = 2.0 * a * b / (a + b + ops.if_else(a + b == 0, 1.0, 0.0))
        d[i] = ops.if_else(a * b > 0, hm, 0.0)
    return d


def pchip(x: Sequence[float], y: Sequence[Any], t: Any) -> Any:
    """Monotone C1 cubic Hermite interpolation of ``(x, y)`` at ``t``, held flat outside.

    On segment ``[x_i, x_{i+1}]`` with ``s = (t - x_i) / h_i``:
    ``y = h00 y_i + h10 h_i d_i + h01 y_{i+1} + h11 h_i d_{i+1}`` (cubic Hermite basis),
    slopes ``d`` from :func:`_slopes`. Monotone data give a monotone curve.
    """
    n = len(x)
    if n < 2 or len(y) != n:
        raise ValueError("pchip needs at least two points and as many values")
    d = _slopes(x, y)
    res = y[-1]
    for i in range(n - 2, -1, -1):
        h = x[i + 1] - x[i]
        s = (t - x[i]) / h
        s2, s3 = s * s, s * s * s
        seg = (
            (2 * s3 - 3 * s2 + 1) * y[i]
            + (s3 - 2 * s2 + s) * h * d[i]
            + (-2 * s3 + 3 * s2) * y[i + 1]
            + (s3 - s2) * h * d[i + 1]
        )
        res = ops.if_else(t < x[i + 1], seg, res)
    return ops.if_else(t <= x[0], y[0], res)


def linear_weights(x: Sequence[float], t: Any) -> list[Any]:
    """Weights ``w_i`` with ``sum w_i y_i`` = linear interpolation at ``t`` (clamped)."""
    n = len(x)
    if n == 1:
        return [1.0]
    w: list[Any] = []
    for i in range(n):
        wi = 0.0
        if i > 0:  # rising edge on [x_{i-1}, x_i]
            lam = (t - x[i - 1]) / (x[i] - x[i - 1])
            wi = wi + ops.if_else((t > x[i - 1]) * (t <= x[i]), lam, 0.0)
        if i < n - 1:  # falling edge on (x_i, x_{i+1}]
            lam = (x[i + 1] - t) / (x[i + 1] - x[i])
            wi = wi + ops.if_else((t > x[i]) * (t <= x[i + 1]), lam, 0.0)
        w.append(wi)
    w[0] = w[0] + ops.if_else(t <= x[0], 1.0, 0.0)
    w[-1] = w[-1] + ops.if_else(t > x[-1], 1.0, 0.0)
    return w
