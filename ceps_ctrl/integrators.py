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
    x_next = x + sum_i m_i k_i,   err = sum_i e_i k_i

``err`` is the difference between the solution and the embedded one of order
``embedded_order``, so it is ``O(h^(embedded_order + 1))``.

Tableaux (order / embedded order / stages):

- ``ros2``: Verwer et al. 1999, 2 / 1 / 2, gamma = 1 + 1/sqrt(2);
- ``rodas3``: Sandu et al. 1997, 3 / 2 / 4, stiffly accurate;
- ``rodas4``: Hairer & Wanner (Solving ODEs II, IV.7, code ``rodas.f``), 4 / 3 / 6, stiffly accurate;
- ``rodas5p``: Steinebach (BIT Numer. Math. 63, 2023), 5 / 4 / 8, stiffly accurate.

On the 10 s closed-loop benchmark (``benchmarks/closed_loop.py``) ``rodas5p`` at rtol 1e-3
takes 15x fewer step attempts than ``rodas3`` at 3e-7 for half its steering-angle error
(2.7e-5 rad), at 2.6x the cost per step: 6x less time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ceps_ctrl.sparse_lu import factor

# The smallest relative tolerance a method is asked for. The error estimate err = sum_i e_i k_i is a
# difference of stage combinations, and the round-off of those combinations is some hundred units in
# the last place of the state: below 100 machine epsilons (2.2e-14) the controller chases round-off
# (on the sine_steer scenario, rodas5p: 1e-15 takes 25x the steps of 1e-13 and 1e-16 shrinks the step
# to 1e-8 s until it fails).
MIN_RTOL = 100 * float(np.finfo(float).eps)


def rtol_problem(rtol: float) -> str | None:
    """Why ``rtol`` cannot be met in double precision (below :data:`MIN_RTOL`), else None."""
    if rtol < MIN_RTOL:
        return (f"rtol: {rtol:g} is below what the integrator can reach in double precision: under "
                f"{MIN_RTOL:.2g} (100 machine epsilons) its error estimate is round-off and the step "
                f"shrinks until the run fails; allowed rtol >= {MIN_RTOL:.2g}")  # fmt: skip
    return None


@dataclass(frozen=True)
class Tableau:
    """A Rosenbrock method in the ``(gamma, A, C, m, e)`` transformed form.

    ``order`` is the order of ``x_next``, ``embedded_order`` that of the embedded
    solution ``x_next - err``.
    """

    name: str
    order: int
    embedded_order: int
    gamma: float
    A: np.ndarray  # strictly lower triangular
    C: np.ndarray  # strictly lower triangular
    m: np.ndarray
    e: np.ndarray  # error estimate weights: err = sum_i e_i k_i

    @property
    def stages(self) -> int:
        return len(self.m)


def _from_classic(
    name: str, orders: tuple[int, int], alpha: np.ndarray, gam: np.ndarray, b: np.ndarray, b_hat: np.ndarray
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
    return Tableau(name, *orders, float(g), A, C, m, e)


def _ros2() -> Tableau:
    g = 1.0 + 1.0 / math.sqrt(2.0)
    alpha = np.array([[0.0, 0.0], [1.0, 0.0]])
    gam = np.array([[g, 0.0], [-2.0 * g, g]])
    b = np.array([0.5, 0.5])
    return _from_classic("ros2", (2, 1), alpha, gam, b, np.array([1.0, 0.0]))


def _rodas3() -> Tableau:
    alpha = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [0.75, -0.25, 0.5, 0]], dtype=float)
    g = 0.5
    gam = np.array([[g, 0, 0, 0], [1.0, g, 0, 0], [-0.25, -0.25, g, 0], [1.0 / 12, 1.0 / 12, -2.0 / 3, g]])
    b = np.array([5.0 / 6, -1.0 / 6, -1.0 / 6, 0.5])
    # embedded order-2 solution: the third stage's (stiffly accurate) value
    b_hat = np.array([0.75, -0.25, 0.5, 0.0])
    return _from_classic("rodas3", (3, 2), alpha, gam, b, b_hat)


def _stiffly_accurate(
    name: str, orders: tuple[int, int], gamma: float, a: list[list[float]], c: list[list[float]]
) -> Tableau:
    """A stiffly accurate method in the transformed form of Hairer's ``rodas.f`` (stages 1..s).

    ``a[i-2]`` holds ``a_i1 .. a_i,i-1`` of the stages ``i = 2 .. r`` (``r = len(a) + 1``).
    Each later stage takes the argument of the one before plus its increment
    (``a_ij = a_rj`` for ``j < r``, ``a_ij = 1`` for ``r <= j < i``), and so does the
    solution (``m_j = a_rj``, ``m_j = 1`` for ``j >= r``). The embedded solution is the
    last stage's argument, hence ``err = x_next - x_embedded = k_s``. ``c[i-2]`` holds
    ``c_i1 .. c_i,i-1`` of the stages ``i = 2 .. s``.
    """
    s = len(c) + 1
    A = np.zeros((s, s))
    C = np.zeros((s, s))
    for i, row in enumerate(a, start=1):
        A[i, : len(row)] = row
    q = len(a)  # stage r, 0-based
    for i in range(q + 1, s):
        A[i, :q] = A[q, :q]
        A[i, q:i] = 1.0
    for i, row in enumerate(c, start=1):
        C[i, : len(row)] = row
    m = np.concatenate([A[q, :q], np.ones(s - q)])
    e = np.zeros(s)
    e[-1] = 1.0
    return Tableau(name, *orders, gamma, A, C, m, e)


def _rodas4() -> Tableau:
    """RODAS4: Hairer & Wanner (Solving ODEs II, IV.7; coefficients of their code ``rodas.f``),
    6 stages, order 4, embedded order 3, stiffly accurate, L-stable."""
    a = [
        [1.544],
        [0.9466785280815826, 0.2557011698983284],
        [3.314825187068521, 2.896124015972201, 0.9986419139977817],
        [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950],
    ]
    c = [
        [-5.6688],
        [-2.430093356833875, -0.2063599157091915],
        [-0.1073529058151375, -9.594562251023355, -20.47028614809616],
        [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160],
        [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054],
    ]
    return _stiffly_accurate("rodas4", (4, 3), 0.25, a, c)


def _rodas5p() -> Tableau:
    """RODAS5P: Steinebach (BIT Numer. Math. 63, 2023, "Construction of Rosenbrock-Wanner method
    Rodas5P and numerical benchmarks within the Julia Differential Equations package"),
    8 stages, order 5, embedded order 4, stiffly accurate, L-stable."""
    a = [
        [3.0],
        [2.849394379747939, 0.45842242204463923],
        [-6.954028509809101, 2.489845061869568, -10.358996098473584],
        [2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641],
        [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256,
         0.030198172008377946],
    ]  # fmt: skip
    c = [
        [-14.155112264123755],
        [-17.97296035885952, -2.859693295451294],
        [147.12150275711716, -1.41221402718213, 71.68940251302358],
        [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306],
        [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
         -0.6610691825249471],
        [30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
         -19.097331116725623, -28.087943162872662],
        [37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
         -40.06618937091002, -54.66780262877968, -9.48861652309627],
    ]  # fmt: skip
    return _stiffly_accurate("rodas5p", (5, 4), 0.21193756319429014, a, c)


TABLEAUX = {"ros2": _ros2, "rodas3": _rodas3, "rodas4": _rodas4, "rodas5p": _rodas5p}


def tableau(name: str) -> Tableau:
    try:
        return TABLEAUX[name]()
    except KeyError:
        raise ValueError(f"unknown method {name!r}; available: {', '.join(TABLEAUX)}") from None


def rosenbrock_step(f: ca.Function, method: str = "rodas5p") -> ca.Function:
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
