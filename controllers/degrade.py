"""Safe degradation of an observer-based law to the standard map: an innovation monitor and a
blended fallback, one copy for every law that uses them.

**Monitor** (:func:`monitor`). Each ECU sample the law hands in a normalised statistic ``r`` [1]
of its innovation: the normalised innovation squared ``nu' S^-1 nu`` of an EKF (chi-square with as
many degrees of freedom as measurements when the filter is consistent), or a residual squared
over the bound its design gives it, ``(e / e_max)^2``. The statistic is low-passed (first order,
cut-off ``f_monitor``)::

    r_f[k+1]  = r_f[k] + l (r[k] - r_f[k]),   l = 1 - exp(-2 pi f_monitor T_s)
    trip[k+1] = max(trip[k], r_f[k+1] > r_max)

The trip latches: a law that has diverged once stays on the map until the ECU restarts (an
observer whose estimate has left its model's validity does not come back by itself, and a
command that toggles between two laws is worse than either).

**Blend** (:func:`blend`). The command is ``i_tgt = i_map + beta (i_law - i_map)``; the law's share
``beta`` [1] starts at 1 and, once the monitor has tripped (or the law reports a failed sample),
falls to 0 no faster than the declared blend time ``T_blend`` allows and no faster than keeps the
blend's own current step within the current-rate limit ``di_max`` [A/s] of the power stage::

    d_beta = min(T_s / T_blend, di_max T_s / max(|i_law - i_map|, i_eps))
    beta[k+1] = max(beta[k] - trip d_beta, 0)

so the step the blend adds to the command in one sample, ``|d_beta (i_law - i_map)|``, is at most
``di_max T_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ceps_ctrl import ops
from ceps_ctrl.model import Signal
from ceps_ctrl.params import param
from controllers.base import Counter

STATES = (
    Signal("beta", "1", "the law's share of the current command (1 the law, 0 the map)"),
    Signal("r_f", "1", "low-passed innovation statistic of the monitor"),
    Signal("trip", "1", "1 once the monitor has tripped (latched)"),
)
OUTPUTS = (
    Signal("beta_law", "1", "the law's share of the current command"),
    Signal("degraded", "1", "1 once the law has degraded to the map"),
    Signal("r_monitor", "1", "the monitor's low-passed innovation statistic"),
)
COUNTER = Counter("degraded", "1", "1 when the law degraded to the map during the run", per_run="max")


@dataclass(frozen=True)
class Fallback:
    """The monitor and the blend (module docstring)."""

    r_max: float = param(
        "1", "bound of the low-passed innovation statistic beyond which the law trips", gt=0,
        typical=(1.0, 1e3),
    )  # fmt: skip
    f_monitor: float = param("Hz", "cut-off of the monitor's low-pass", gt=0, typical=(0.1, 100.0))
    T_blend: float = param("s", "time of a full blend from the law to the map", gt=0, typical=(1e-3, 2.0))
    i_eps: float = param("A", "current difference below which the blend runs at its declared time",
                         gt=0, typical=(1e-3, 1.0))  # fmt: skip


def initial() -> dict[str, float]:
    """The initial state: the law in command, nothing tripped [1]."""
    return {"beta": 1.0, "r_f": 0.0, "trip": 0.0}


def monitor(r_f: Any, trip: Any, r: Any, fb: Fallback, Ts: float) -> tuple[Any, Any]:
    """``(r_f[k+1], trip[k+1])`` of the module docstring's monitor [1]."""
    l_m = 1.0 - ops.exp(-2.0 * math.pi * fb.f_monitor * Ts)
    r_next = r_f + l_m * (r - r_f)
    return r_next, ops.fmax(trip, ops.if_else(r_next > fb.r_max, 1.0, 0.0))


def blend(
    beta: Any, trip: Any, i_law: Any, i_map: Any, fb: Fallback, di_max: float, Ts: float
) -> tuple[Any, Any]:
    """``(beta[k+1], i_tgt)``: the command of this sample ``i_map + beta (i_law - i_map)`` [A] and the
    law's next share [1] (module docstring)."""
    gap = ops.fmax(ops.fabs(i_law - i_map), fb.i_eps)
    d_beta = ops.fmin(Ts / fb.T_blend, di_max * Ts / gap)
    return ops.fmax(beta - trip * d_beta, 0.0), i_map + beta * (i_law - i_map)


def step(
    xc: Any, r: Any, failed: Any, i_law: Any, i_map: Any, fb: Fallback, di_max: float, Ts: float
) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """One ECU sample of monitor and blend: ``(next states, outputs, i_tgt [A])``.

    ``xc`` carries :data:`STATES`; ``r`` [1] is the innovation statistic and ``failed`` (0 or 1) a
    failure the law reports itself (a QP that did not solve), which trips at once.
    """
    r_f, trip = monitor(xc.r_f, xc.trip, r, fb, Ts)
    trip = ops.fmax(trip, failed)
    beta, i_tgt = blend(xc.beta, trip, i_law, i_map, fb, di_max, Ts)
    return (
        {"beta": beta, "r_f": r_f, "trip": trip},
        {"beta_law": xc.beta, "degraded": trip, "r_monitor": r_f},
        i_tgt,
    )
