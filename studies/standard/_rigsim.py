"""Open-loop simulation of a rig model (:mod:`plant.rigs`) and parallel case runs.

The rig ODE ``x' = f(x, u, p)`` is integrated by CVODES (BDF, variable order,
Newton with the exact CasADi Jacobian) in scaled states ``z = x / s``:
``z' = f(s z, u, p) / s``, so one absolute tolerance ``atol`` [1] serves states of
very different size (angles in rad, LuGre bristles in um). Inputs are held
piecewise constant over the output grid (CasADi >= 3.6 integrator API).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl.errors import CepsError, SimulationError
from ceps_ctrl.integrators import rtol_problem
from ceps_ctrl.model import Model
from ceps_ctrl.params import param
from ceps_ctrl.progress import bar as progress_bar
from ceps_ctrl.signals import default_in_worker


@dataclass(frozen=True)
class RigIntegration:
    """CVODES tolerances of a rig run (scenario table ``[integration]``)."""

    rtol: float = param("1", "relative tolerance", gt=0, lt=1)
    atol: float = param("1", "absolute tolerance of the scaled states", gt=0, lt=1)

    def validate(self) -> list[str]:
        why = rtol_problem(self.rtol)  # CVODES's error test is as bounded by round-off
        return [why] if why else []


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
    F = model.integrator(f"{model.name}_sim", t[0], t[1:], s, tol.rtol, tol.atol)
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


def cpu_count() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_count(jobs: int, n_cases: int, label: str) -> int:
    """Processes for ``n_cases`` cases: ``jobs``, at most the cases and the CPUs (said on stderr).

    Raises:
        CepsError: ``jobs < 1``.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise CepsError(f"{label}: jobs {jobs!r}: the number of parallel processes must be an integer >= 1")
    cpus = cpu_count()
    used = max(1, min(jobs, n_cases, cpus))
    if used < jobs:
        print(
            f"note: {label}: {jobs} jobs capped at {used} ({n_cases} cases, {cpus} CPUs)",
            file=sys.stderr,
            flush=True,
        )
    return used


def run_cases(
    fn: Callable[[Any], Any], cases: Sequence[Any], jobs: int, label: str, show: bool = True
) -> list[Any]:
    """``[fn(c) for c in cases]``, in up to ``jobs`` processes (order kept), with a progress bar.

    ``jobs`` is capped at the number of cases and of CPUs (:func:`worker_count`).
    ``fn`` must be a module-level function (picklable); each process builds its rig once.
    """
    jobs = worker_count(jobs, len(cases), label)
    out: list[Any] = []
    with progress_bar(len(cases), label, "case", show) as bar:
        if jobs == 1:
            for c in cases:
                out.append(fn(c))
                bar.update()
            return out
        with ProcessPoolExecutor(max_workers=jobs, initializer=default_in_worker) as ex:
            for r in ex.map(fn, cases):
                out.append(r)
                bar.update()
    return out


def steady_mean(run: RigRun, name: str, fraction: float) -> float:
    """Mean of output ``name`` over the last ``fraction`` of the run [its unit]."""
    n = len(run.t)
    k = min(n - 1, int(n * (1.0 - fraction)))
    return float(np.mean(run.y[name][k:]))
