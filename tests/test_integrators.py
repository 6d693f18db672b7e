"""Rosenbrock steps (order, L-stability) and the symbolic sparse LU against LAPACK."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl.integrators import rosenbrock_step, tableau
from ceps_ctrl.model import Model
from ceps_ctrl.sparse_lu import factor
from plant.parameters import CepsParams

METHODS = ["ros2", "rodas3"]


def _autonomous(rhs: ca.SX, x: ca.SX) -> ca.Function:
    """``f(x, u, p)`` with unused scalar ``u`` and ``p``, as rosenbrock_step expects."""
    return ca.Function("rhs", [x, ca.SX.sym("u"), ca.SX.sym("p")], [rhs])


def _integrate(step: ca.Function, x0: np.ndarray, h: float, n: int) -> np.ndarray:
    """``n`` fixed steps of size ``h``; returns all iterates (rows)."""
    xs = [np.asarray(x0, dtype=float)]
    for _ in range(n):
        xn, _err = step(xs[-1], 0.0, 0.0, h)
        xs.append(np.array(xn).ravel())
    return np.array(xs)


def _observed_order(step: ca.Function, x0: np.ndarray, exact: np.ndarray, T: float) -> list[float]:
    errs = []
    for n in (10, 20, 40):
        xs = _integrate(step, x0, T / n, n)
        errs.append(np.linalg.norm(xs[-1] - exact))
    return [math.log2(errs[k] / errs[k + 1]) for k in range(2)]


@pytest.mark.parametrize("method", METHODS)
def test_order_on_linear_problem(method: str) -> None:
    """On x' = A x (damped oscillator) the global error falls by 2^order when h halves."""
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    x = ca.SX.sym("x", 2)
    step = rosenbrock_step(_autonomous(ca.mtimes(ca.DM(A), x), x), method)
    x0 = np.array([1.0, 0.0])
    T = 1.0
    w, v = np.linalg.eig(A)
    exact = np.real(v @ np.diag(np.exp(w * T)) @ np.linalg.solve(v, x0))
    orders = _observed_order(step, x0, exact, T)
    p = tableau(method).order
    assert all(abs(o - p) < 0.25 for o in orders), orders


@pytest.mark.parametrize("method", METHODS)
def test_order_on_nonlinear_problem(method: str) -> None:
    """On the pendulum theta'' = -sin(theta) the error falls by 2^order (nonlinear order conditions)."""
    x = ca.SX.sym("x", 2)
    step = rosenbrock_step(_autonomous(ca.vertcat(x[1], -ca.sin(x[0])), x), method)
    x0 = np.array([1.2, 0.3])
    T = 2.0
    ref_step = rosenbrock_step(_autonomous(ca.vertcat(x[1], -ca.sin(x[0])), x), "rodas3")
    exact = _integrate(ref_step, x0, T / 4000, 4000)[-1]
    orders = _observed_order(step, x0, exact, T)
    p = tableau(method).order
    assert all(abs(o - p) < 0.3 for o in orders), orders


@pytest.mark.parametrize("method", METHODS)
def test_stability_function_vanishes_at_infinity(method: str) -> None:
    """L-stability: for y' = lambda y with h lambda = -1e6 one step damps by more than 1e3."""
    x = ca.SX.sym("x")
    step = rosenbrock_step(_autonomous(-1e6 * x, x), method)
    y1 = float(step(1.0, 0.0, 0.0, 1.0)[0])
    assert abs(y1) < 1e-3
    # and A-stable along the imaginary axis-ish: a lightly damped stiff oscillator decays
    x2 = ca.SX.sym("x", 2)
    osc = ca.vertcat(x2[1], -1e8 * x2[0] - 1.0 * x2[1])
    step2 = rosenbrock_step(_autonomous(osc, x2), method)
    xs = _integrate(step2, np.array([1.0, 0.0]), 1e-2, 20)
    energy = 1e8 * xs[:, 0] ** 2 + xs[:, 1] ** 2
    assert np.all(np.diff(energy) <= 0.0)


@pytest.mark.parametrize("method", METHODS)
def test_stiff_decay_follows_cos(method: str) -> None:
    """y' = -1e6 (y - cos t), started off the slow manifold, follows cos t at h = 1e-2 without ringing."""
    x = ca.SX.sym("x", 2)  # (y, t): the time is a state, the step is autonomous
    step = rosenbrock_step(_autonomous(ca.vertcat(-1e6 * (x[0] - ca.cos(x[1])), 1.0), x), method)
    xs = _integrate(step, np.array([2.0, 0.0]), 1e-2, 300)
    err = xs[:, 0] - np.cos(xs[:, 1])
    assert abs(err[0]) == pytest.approx(1.0)
    # the initial offset of 1 is gone after one step (R(-1e4) ~ 0), and stays gone
    assert np.max(np.abs(err[1:])) < 1e-3
    # no oscillation: after the transient the error is a smooth O(h^2) drift (no sign
    # alternation from step to step; it changes sign only where cos t does)
    tail = err[3:]
    assert np.max(np.abs(tail)) < (1e-2) ** 2
    flips = np.sum(np.sign(tail[1:]) != np.sign(tail[:-1]))
    assert flips <= 2, flips


@pytest.mark.parametrize("h", [1e-7, 1e-5, 1e-3])
@pytest.mark.parametrize("method", METHODS)
def test_sparse_lu_matches_lapack(
    torque_model: Model,
    default_params: CepsParams,
    operating_points: list[tuple[np.ndarray, np.ndarray]],
    method: str,
    h: float,
) -> None:
    """factor(W).solve(b) on the plant's W = I/(gamma h) - J is as accurate as LAPACK.

    At random operating points and at rest (stiffest LuGre Jacobian), the residual
    ``||W z - b||`` is at most 100 times numpy.linalg.solve's (or than the round-off
    floor ``eps ||W|| ||z||``).
    """
    m, p = torque_model, default_params
    gamma = tableau(method).gamma
    x, u, hh, b = ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu), ca.SX.sym("h"), ca.SX.sym("b", m.nx)
    J = ca.jacobian(m.f(x, u, m.pvec(p)), x)
    W = ca.SX.eye(m.nx) / (gamma * hh) - J
    fn = ca.Function("lu_solve", [x, u, hh, b], [ca.densify(W), factor(W).solve(b)])
    rest = (m.vector("state", {}), m.vector("input", {}))
    rng = np.random.default_rng(11)
    for x0, u0 in [*operating_points, rest]:
        rhs = rng.standard_normal(m.nx)
        W_val, z = (np.array(v) for v in fn(x0, u0, h, rhs))
        z = z.ravel()
        z_ref = np.linalg.solve(W_val, rhs)
        res_lu = np.linalg.norm(W_val @ z - rhs)
        res_ref = np.linalg.norm(W_val @ z_ref - rhs)
        floor = np.finfo(float).eps * np.linalg.norm(W_val, 2) * np.linalg.norm(z_ref)
        assert np.all(np.isfinite(z))
        assert res_lu <= 100.0 * max(res_ref, floor), (res_lu, res_ref, floor)
