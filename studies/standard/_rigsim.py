"""Open-loop simulation of a rig model (:mod:`plant.rigs`) and parallel case runs.

The rig ODE ``x' = f(x, u, p)`` is integrated by CVODES (BDF, variable order,
Newton with the exact CasADi Jacobian) in scaled states ``z = x / s``:
``z' = f(s z, u, p) / s``, so one absolute tolerance ``atol`` [1] serves states of
very different size (angles in rad, LuGre bristles in um). Inputs are held
piecewise constant over the output grid (CasADi >= 3.6 integrator API).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl.errors import SimulationError
from ceps_ctrl.model import Model
from ceps_ctrl.params import param


@dataclass(frozen=True)
class RigIntegration:
    """CVODES tolerances of a rig run (scenario table ``[integration]``)."""

    rtol: float = param("1", "relative tolerance", gt=0, lt=1)
    atol: float = param("1", "absolute tolerance of the scaled states", gt=0, lt=1)


@dataclass
class RigRun:
    """Outputs and states of a rig run on the grid ``t`` [s]."""

    t: np.ndarray
    y: dict[str, np.ndarray]
    x: dict[str, np.ndarray]


def simulate_rig(
    model: Model,
    params: Any,
    t: np.ndarray,
    u: Mapping[str, np.ndarray | float],
    x0: Mapping[str, float] | None,
    scales: Mapping[str, float],
    tol: RigIntegration,
) -> RigRun:
    """Integrate ``model`` over the grid ``t`` [s] with inputs ``u`` (held over each interval).

    Args:
        u: input name -> value [input unit] (scalar, or one value per grid point; the
            value at ``t_k`` is held over ``[t_k, t_k+1)``). Missing inputs are 0.
        x0: initial state by name (0 elsewhere).
        scales: typical magnitude of each state (missing: 1).
    Returns:
        The outputs ``h(x, u, p)`` and states at every grid point.
    """
    t = np.asarray(t, float)
    s = np.array([scales.get(n, 1.0) for n in model.state_names])
    z = ca.SX.sym("z", model.nx)
    uu = ca.SX.sym("u", model.nu)
    pp = ca.SX.sym("p", len(model.param_names))
    ode = model.f(z * s, uu, pp) / s
    opts = {"abstol": tol.atol, "reltol": tol.rtol, "max_num_steps": 200000}
    dae = {"x": z, "u": uu, "p": pp, "ode": ode}
    F = ca.integrator(f"{model.name}_sim", "cvodes", dae, t[0], t[1:], opts)
    U = np.zeros((model.nu, len(t)))
    for name, v in u.items():
        U[model.index("input", name)] = np.broadcast_to(np.asarray(v, float), t.shape)
    pv = model.pvec(params)
    xs0 = model.vector("state", x0 or {})
    try:
        zf = np.array(F(x0=xs0 / s, u=U[:, :-1], p=pv)["xf"])
    except RuntimeError as exc:
        raise SimulationError(f"{model.name}: CVODES failed ({str(exc).splitlines()[-1]})") from None
    X = np.column_stack([xs0, zf * s[:, None]])
    if not np.all(np.isfinite(X)):
        raise SimulationError(f"{model.name}: non-finite state")
    Y = np.array(model.h.map(len(t))(X, U, pv))
    return RigRun(t=t, y=model.named("output", Y), x=model.named("state", X))


def progress(label: str, done: int, total: int) -> None:
    """One-line progress counter on stderr."""
    end = "\n" if done == total else ""
    print(f"\r{label}: {done}/{total} cases", end=end, file=sys.stderr, flush=True)


def run_cases(
    fn: Callable[[Any], Any], cases: Sequence[Any], jobs: int, label: str, show: bool = True
) -> list[Any]:
    """``[fn(c) for c in cases]``, in ``jobs`` processes when ``jobs > 1`` (order kept).

    ``fn`` must be a module-level function (picklable); each process builds its rig once.
    """
    out: list[Any] = []
    if jobs <= 1 or len(cases) <= 1:
        for i, c in enumerate(cases):
            out.append(fn(c))
            if show:
                progress(label, i + 1, len(cases))
        return out
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        for i, r in enumerate(ex.map(fn, cases)):
            out.append(r)
            if show:
                progress(label, i + 1, len(cases))
    return out


def steady_mean(run: RigRun, name: str, fraction: float) -> float:
    """Mean of output ``name`` over the last ``fraction`` of the run [its unit]."""
    n = len(run.t)
    k = min(n - 1, int(n * (1.0 - fraction)))
    return float(np.mean(run.y[name][k:]))
