"""Extended Kalman filter on a named continuous model, some of whose inputs are estimated states.

The estimated state is the model's state followed by the *augmented* inputs, each a
random walk (``d' = w``): ``xa = [x; d]``. Per sample of period ``Ts``:

Correction with the measured outputs ``y`` (a subset of the model's outputs, with
white noise of variances ``r``)::

    H = dh_y/dxa,  S = H P H^T + diag(r),  K = P H^T S^-1
    xa = xa + K (y - h_y(xa, u)),  P = (I - K H) P (I - K H)^T + K diag(r) K^T      (Joseph form)
    xa = clip(xa, lo, hi)                                   (states with physical bounds)

The clip projects the corrected estimate onto the states' physical range (a LuGre
bristle state stays within ``+-mu_ba / sigma0``: outside it the model's friction has
no bound and a linear correction could put it there).

Prediction over ``Ts`` with the known inputs ``u`` held, by the linearly implicit
(Rosenbrock) Euler step, L-stable, so the stiff LuGre bristle dynamics of the model
need no small step::

    A = df/dxa,  W = I - Ts A
    xa = xa + Ts W^-1 f(xa, u)
    P  = W^-1 P W^-T + Ts diag(q)

``W^-1`` is the exact transition of the linearised step (``d xa_next / d xa`` up to the
change of ``A``), ``q`` the process-noise intensities [state unit^2 / s]. ``W`` is factored
symbolically on its sparsity pattern (:mod:`ceps_ctrl.sparse_lu`), so both functions are
straight-line code that generates to C. ``P`` is carried as its upper triangle, row by row.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi as ca

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import SignalError
from ceps_ctrl.model import Model, Signal
from ceps_ctrl.sparse_lu import factor


def upper(P: ca.SX) -> ca.SX:
    """The upper triangle of a symmetric matrix, row by row, as a column."""
    n = P.size1()
    return ca.vertcat(*[P[i, j] for i in range(n) for j in range(i, n)])


def full(Pu: ca.SX, n: int) -> ca.SX:
    """The symmetric ``n x n`` matrix of its upper triangle ``Pu`` (row by row)."""
    rows: list[list[ca.SX]] = [[ca.SX(0)] * n for _ in range(n)]
    k = 0
    for i in range(n):
        for j in range(i, n):
            rows[i][j] = rows[j][i] = Pu[k]
            k += 1
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


class ExtendedKalman:
    """The EKF of the module docstring for ``model``.

    Args:
        model: the continuous model (its ``f``, ``h`` and names).
        measured: output names that are measured.
        augmented: input names estimated as random-walk states (appended to the state).
        Ts: sample period [s].
        bounds: ``params -> {state name: (lo, hi)}`` with the model's parameter tree (symbolic
            inside the functions): the physical range each bounded state is clipped to.

    Functions (CasADi, SX):
        ``correct(xa, Pu, u, y, p, r) -> (xa, Pu)`` and ``predict(xa, Pu, u, p, q) -> (xa, Pu)``,
        with ``u`` the model inputs that are not augmented (in model order) and ``p`` the
        model's parameter vector.
    """

    def __init__(
        self,
        model: Model,
        measured: Sequence[str],
        augmented: Sequence[str],
        Ts: float,
        bounds: Callable[[Any], Mapping[str, tuple[Any, Any]]] | None = None,
    ) -> None:
        for n in measured:
            model.index("output", n)
        for n in augmented:
            model.index("input", n)
        self.model = model
        self.measured = list(measured)
        self.augmented = list(augmented)
        self.known = [n for n in model.input_names if n not in self.augmented]
        if not isinstance(Ts, (int, float)):
            raise TypeError(f"the EKF's sample period must be a number (structural), got {type(Ts).__name__}")
        self.Ts = float(Ts)
        self.state_names = model.state_names + self.augmented
        self.n = len(self.state_names)
        self.bounds = bounds
        self._build()

    @property
    def states(self) -> list[Signal]:
        """The augmented state's signals (the model's, then the augmented inputs')."""
        return list(self.model.states) + [self.model.signals("input")[self.model.index("input", n)]
                                          for n in self.augmented]

    def u_full(self, xa: ca.SX, u: ca.SX) -> ca.SX:
        """The model's full input vector: the known inputs ``u`` and the augmented states of ``xa``."""
        m, nx = self.model, self.model.nx
        parts = []
        for name in m.input_names:
            if name in self.augmented:
                parts.append(xa[nx + self.augmented.index(name)])
            else:
                parts.append(u[self.known.index(name)])
        return ca.vertcat(*parts)

    def _build(self) -> None:
        m, n, nx = self.model, self.n, self.model.nx
        xa = ca.SX.sym("xa", n)
        Pu = ca.SX.sym("Pu", n * (n + 1) // 2)
        u = ca.SX.sym("u", len(self.known))
        y = ca.SX.sym("y", len(self.measured))
        p = ca.SX.sym("p", len(m.param_names))
        r = ca.SX.sym("r", len(self.measured))
        q = ca.SX.sym("q", n)
        uf = self.u_full(xa, u)
        P = full(Pu, n)
        # correction
        yy = m.h(xa[:nx], uf, p)
        hy = ca.vertcat(*[yy[m.index("output", k)] for k in self.measured])
        H = ca.jacobian(hy, xa)
        R = ca.diag(r)
        S = ca.mtimes([H, P, H.T]) + R
        # K = P H^T S^-1 (S, P symmetric): S is positive definite, so LU without pivoting holds
        s_lu = factor(S)
        HP = ca.mtimes(H, P)
        K = ca.horzcat(*[s_lu.solve(HP[:, j]) for j in range(n)]).T
        xc = xa + ca.mtimes(K, y - hy)
        if self.bounds is not None:
            lims = self.bounds(param_sets.symbolic(m.param_cls, p))
            xc = ca.vertcat(*[
                ca.fmin(ca.fmax(xc[i], lims[n][0]), lims[n][1]) if n in lims else xc[i]
                for i, n in enumerate(self.state_names)
            ])
        IKH = ca.SX.eye(n) - ca.mtimes(K, H)
        Pc = ca.mtimes([IKH, P, IKH.T]) + ca.mtimes([K, R, K.T])
        self.correct = ca.Function(
            f"{m.name}_ekf_correct", [xa, Pu, u, y, p, r], [xc, upper(Pc)],
            ["xa", "Pu", "u", "y", "p", "r"], ["xa_c", "Pu_c"],
        )  # fmt: skip
        # prediction
        fx = ca.vertcat(m.f(xa[:nx], uf, p), ca.SX.zeros(len(self.augmented)))
        A = ca.jacobian(fx, xa)
        W = ca.SX.eye(n) - self.Ts * A
        lu = factor(W)
        xp = xa + self.Ts * lu.solve(fx)
        X = ca.horzcat(*[lu.solve(P[:, j]) for j in range(n)])  # W^-1 P
        Pp = ca.horzcat(*[lu.solve(X[j, :].T) for j in range(n)]).T  # (W^-1 (W^-1 P)^T)^T = W^-1 P W^-T
        Pp = 0.5 * (Pp + Pp.T) + self.Ts * ca.diag(q)
        self.predict = ca.Function(
            f"{m.name}_ekf_predict", [xa, Pu, u, p, q], [xp, upper(Pp)],
            ["xa", "Pu", "u", "p", "q"], ["xa_p", "Pu_p"],
        )  # fmt: skip

    def index(self, name: str) -> int:
        """Position of ``name`` in the augmented state."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise SignalError(name, "EKF state", self.state_names) from None

    def p_names(self) -> list[str]:
        """Names of the covariance's upper-triangle entries, ``P_<a>__<b>``."""
        s = self.state_names
        return [f"P_{s[i]}__{s[j]}" for i in range(self.n) for j in range(i, self.n)]
