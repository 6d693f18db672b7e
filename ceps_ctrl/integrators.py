"""Linearly implicit (Rosenbrock) one-step methods, built as CasADi expressions.

A Rosenbrock method needs no Newton iteration: each step evaluates the exact
Jacobian ``J = df/dx`` once and solves ``s`` linear systems with ``W = I - gamma h J``.
Because ``J`` is re-evaluated at every step, the jumps of the LuGre Jacobian at
slip reversals (orders of magnitude) are followed exactly, which is what breaks
frozen-Jacobian schemes. The tableaux used are L-stable, so the stiff mesh,
bristle and current-loop modes are damped instead of outrunning the step.

Form (Hairer & Wanner, Solving ODEs II, IV.7, the "a, c, m" form without the
time derivative, as the inputs are held over a step)::

    W = I / (gamma h) - J
    W k_i = f(x + sum_j a_ij k_j) + sum_j (c_ij / h) k_j,   i = 1..s
    x_next = x + sum_i m_i k_i

Tableaux: ``ros2`` (Verwer et al. 1999, order 2, gamma = 1 + 1/sqrt(2)) and
``rodas3`` (Sandu et al. 1997, order 3, stiffly accurate, embedded order 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ceps_ctrl.sparse_lu import factor


@dataclass(frozen=True)
class Tableau:
    """A Rosenbrock method in the ``(gamma, A, C, m)`` transformed form."""

    name: str
    order: int
    gamma: float
    A: np.ndarray  # strictly lower triangular
    C: np.ndarray  # strictly lower triangular
    m: np.ndarray
    e: np.ndarray  # error estimate weights: err = sum_i e_i k_i

    @property
    def stages(self) -> int:
        return len(self.m)


def _from_classic(
    name: str, order: int, alpha: np.ndarray, gam: np.ndarray, b: np.ndarray, b_hat: np.ndarray
) -> Tableau:
    """Transform the classic ``(alpha_ij, gamma_ij, b_i)`` form (HW IV.7.4) to ``(A, C, m)``."""
    g = gam[0, 0]
    G = np.array(gam, dtype=float)
    Ginv = np.linalg.inv(G)
    A = np.array(alpha, dtype=float) @ Ginv
    C = np.diag(np.diag(Ginv)) - Ginv
    m = np.array(b, dtype=float) @ Ginv
    e = (np.array(b, dtype=float) - np.array(b_hat, dtype=float)) @ Ginv
    # round-off of the inversion leaves ~1e-18 where the tableau has exact zeros
    A, C, m, e = (np.where(np.abs(v) < 1e-12, 0.0, v) for v in (A, C, m, e))
    return Tableau(name, order, float(g), A, C, m, e)


def _ros2() -> Tableau:
    g = 1.0 + 1.0 / math.sqrt(2.0)
    alpha = np.array([[0.0, 0.0], [1.0, 0.0]])
    gam = np.array([[g, 0.0], [-2.0 * g, g]])
    b = np.array([0.5, 0.5])
    return _from_classic("ros2", 2, alpha, gam, b, np.array([1.0, 0.0]))


def _rodas3() -> Tableau:
    alpha = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [0.75, -0.25, 0.5, 0]], dtype=float)
    g = 0.5
    gam = np.array([[g, 0, 0, 0], [1.0, g, 0, 0], [-0.25, -0.25, g, 0], [1.0 / 12, 1.0 / 12, -2.0 / 3, g]])
    b = np.array([5.0 / 6, -1.0 / 6, -1.0 / 6, 0.5])
    # embedded order-2 solution: the third stage's (stiffly accurate) value
    b_hat = np.array([0.75, -0.25, 0.5, 0.0])
    return _from_classic("rodas3", 3, alpha, gam, b, b_hat)


TABLEAUX = {"ros2": _ros2, "rodas3": _rodas3}


def tableau(name: str) -> Tableau:
    try:
        return TABLEAUX[name]()
    except KeyError:
        raise ValueError(f"unknown method {name!r}; available: {', '.join(TABLEAUX)}") from None


def rosenbrock_step(f: ca.Function, method: str = "rodas3") -> ca.Function:
    """One Rosenbrock step ``(x, u, p, h) -> (x_next, err)`` of ``x' = f(x, u, p)`` (SX Function).

    ``err`` is the embedded error estimate ``sum_i e_i k_i`` (a vector like ``x``).

    ``W`` is factored once per step by :mod:`ceps_ctrl.sparse_lu` on the Jacobian's
    sparsity pattern, so the step compiles to straight-line C with no linear-solver
    library.
    """
    tb = tableau(method)
    nx = f.size1_in(0)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    h = ca.SX.sym("h")
    fx = f(x, u, p)
    J = ca.jacobian(fx, x)
    W = ca.SX.eye(nx) / (tb.gamma * h) - J
    lu = factor(W)
    ks: list[ca.SX] = []
    for i in range(tb.stages):
        xi = x
        for j in range(i):
            if tb.A[i, j] != 0.0:
                xi = xi + tb.A[i, j] * ks[j]
        rhs = fx if i == 0 or not np.any(tb.A[i, :i]) else f(xi, u, p)
        for j in range(i):
            if tb.C[i, j] != 0.0:
                rhs = rhs + (tb.C[i, j] / h) * ks[j]
        ks.append(lu.solve(rhs))
    x_next = x
    err = ca.SX.zeros(nx)
    for i in range(tb.stages):
        if tb.m[i] != 0.0:
            x_next = x_next + tb.m[i] * ks[i]
        if tb.e[i] != 0.0:
            err = err + tb.e[i] * ks[i]
    return ca.Function(
        f"{f.name()}_{method}", [x, u, p, h], [x_next, err], ["x", "u", "p", "h"], ["x_next", "err"]
    )
