"""Step-response machinery shared by the column and rack step studies (paper Figs. 8, 11).

A case runs twice on a rig: step *up* from rest, then step *down* from the end
state of the first run (:func:`simulate_up_down`). :func:`step_metrics` evaluates
one response: settled value (mean over the last ``tail`` of the run), rise time
(``rise_low`` to ``rise_high`` of the change) [s], overshoot [1], the half-cycle
logarithmic decrement ``delta`` of the first two extrema [1], the damping ratio
derived from it [1] and the ringing frequency [Hz].

Damping, one definition for every step study. The deviation from the settled value,
per unit change, starts at ``e_0 = -1`` and swings through the extrema ``e_1 > 0``
(the overshoot), ``e_2 < 0``, ... A single mode halves its period between successive
extrema, ``|e_k| / |e_k+1| = exp(zeta pi / sqrt(1 - zeta^2))``, so with the half-cycle
decrement ``delta = ln(e_1 / |e_2|)`` and the ringing frequency of the same half cycle

    zeta = delta / sqrt(pi^2 + delta^2)  [1],     f_ring = 1 / (2 (t_e2 - t_e1))  [Hz]

(:func:`half_cycle_extrema`: half cycles between zero crossings of the deviation, so a
small ripple of a faster mode is not taken for one; extremum times refined by a parabola).

A damping ratio says something only where a viscously damped mode rings. Then each
half cycle shrinks by the same factor, the first one (``e_0 = -1`` to the overshoot
``e_1 = OS``) included: ``delta = -ln(OS)``. Friction does otherwise: Coulomb friction
takes a fixed amplitude per half cycle and the motion stops inside the stick band, so
a large first swing (86 % overshoot) can be followed by a small second one and a large
``delta``, whose "zeta" would be wrong. The response is therefore called
**friction-arrested** (``friction_arrested = 1``, ``zeta`` NaN) when the two decrements
disagree, ``|delta / (-ln OS) - 1| > decrement_tolerance``, or when there is no second
extremum (the gear sticks after the first swing: the decrement does not apply). The
overshoot and the ringing frequency (of the first half cycle where there is no second
one... NaN) are reported either way. Without overshoot ``zeta`` is 1 (no ringing:
critically damped or more, or held by friction).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ceps_ctrl.model import Model
from ceps_ctrl.params import param
from plant.ceps import state_scales
from studies.standard._rigsim import RigIntegration, RigRun, simulate_rig
from studies.study import Metric, Table


@dataclass(frozen=True)
class StepMetricsSpec:
    """How step responses are evaluated (scenario table ``[metrics]``)."""

    rise_low: float = param("1", "rise-time lower fraction of the change", gt=0, lt=1)
    rise_high: float = param("1", "rise-time upper fraction of the change", gt=0, lt=1)
    tail: float = param("1", "trailing fraction of each run averaged for the settled value", gt=0, lt=1)
    decrement_tolerance: float = param(
        "1", "largest |delta / (-ln OS) - 1| of a viscously damped ring (else friction-arrested)", gt=0
    )

    def validate(self) -> list[str]:
        if self.rise_low >= self.rise_high:
            return [f"rise_low: {self.rise_low:g} must be below rise_high ({self.rise_high:g})"]
        return []


@dataclass(frozen=True)
class UpDown:
    """One case's two runs on the same grid ``t`` [s]: ``up`` (0 -> step) and ``down`` (step -> 0)."""

    t: np.ndarray
    up: RigRun
    down: RigRun


def simulate_up_down(
    model: Model, plant: Any, t: np.ndarray, u_fixed: dict[str, float], u_step: dict[str, float],
    tol: RigIntegration,
) -> UpDown:
    """Step up from rest with inputs ``u_fixed + u_step``, then down to ``u_fixed`` from its end state.

    Two integrator runs (CVODES restarts at the step), each over the grid ``t`` [s].
    """
    scales = state_scales(plant, model)
    up = simulate_rig(model, plant, t, {**u_fixed, **u_step}, None, scales, tol)
    x_end = {k: float(v[-1]) for k, v in up.x.items()}
    down = simulate_rig(model, plant, t, u_fixed, x_end, scales, tol)
    return UpDown(t=t, up=up, down=down)


def vertex(t: np.ndarray, y: np.ndarray, i: int) -> float:
    """Time [s] of the vertex of the parabola through samples ``i-1, i, i+1`` (uniform grid)."""
    if i <= 0 or i >= len(y) - 1:
        return float(t[i])
    a, b, c = y[i - 1], y[i], y[i + 1]
    den = a - 2 * b + c
    return float(t[i] + (0.5 * (a - c) / den if den != 0 else 0.0) * (t[1] - t[0]))


def half_cycle_extrema(t: np.ndarray, e: np.ndarray, t_hi: float) -> tuple[int | None, int | None]:
    """Indices of the first two half-cycle extrema of the deviation ``e`` after ``t_hi`` [s].

    Half cycles are delimited by zero crossings of ``e`` (so a ripple that does not
    cross zero is not a half cycle): ``e_1 = max e`` between the first upward and the
    next downward crossing, ``e_2 = min e`` from there to the next upward crossing (or
    the end of the run). ``None`` where a half cycle does not exist.
    """
    k = int(np.searchsorted(t, t_hi))
    pos = e > 0
    ups = [j for j in range(max(k, 1), len(e)) if pos[j] and not pos[j - 1]]
    if not ups:
        return None, None
    u1 = ups[0]
    downs = [j for j in range(u1 + 1, len(e)) if not pos[j] and pos[j - 1]]
    if not downs:
        return u1 + int(np.argmax(e[u1:])), None
    d1 = downs[0]
    i1 = u1 + int(np.argmax(e[u1:d1]))
    later = [j for j in range(d1 + 1, len(e)) if pos[j] and not pos[j - 1]]
    u2 = later[0] if later else len(e)
    return i1, d1 + int(np.argmin(e[d1:u2]))


def damping_ratio(log_dec: float, overshoot: float) -> float:
    """``zeta = delta / sqrt(pi^2 + delta^2)`` [1] from the half-cycle decrement (module docstring).

    ``delta = log_dec`` when it exists (finite), else ``-ln(overshoot)`` for
    ``0 < overshoot < 1``; 1 without overshoot; NaN otherwise.
    """
    if np.isfinite(log_dec):
        delta = log_dec
    elif overshoot <= 0.0:
        return 1.0
    elif overshoot < 1.0:
        delta = -float(np.log(overshoot))
    else:
        return float("nan")
    return float(delta / np.sqrt(np.pi**2 + delta**2))


def friction_arrested(log_dec: float, overshoot: float, tolerance: float) -> bool:
    """Whether the decay is not that of a viscously damped mode (module docstring).

    True when there is overshoot and either no second extremum (``log_dec`` NaN) or a
    half-cycle decrement that differs from the first half cycle's ``-ln(overshoot)`` by
    more than ``tolerance`` (relative).
    """
    if overshoot <= 0.0:
        return False
    if not np.isfinite(log_dec) or overshoot >= 1.0:
        return True
    first = -float(np.log(overshoot))
    return bool(abs(log_dec / first - 1.0) > tolerance)


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, spec: StepMetricsSpec) -> dict[str, float]:
    """Metrics of a step response ``y`` [unit] starting from ``y0`` (module docstring).

    Returns ``settled`` [unit], ``rise_time`` [s], ``overshoot`` [1], ``zeta`` [1] (NaN where
    friction-arrested), ``log_dec`` [1] (NaN without two extrema), ``f_ring`` [Hz] and
    ``friction_arrested`` [1] (1: the decrement does not apply).
    """
    n = len(t)
    k_tail = min(n - 1, int(n * (1.0 - spec.tail)))
    y_f = float(np.mean(y[k_tail:]))
    change = y_f - y0
    z = (y - y0) / change
    info = ct.step_info(z, t, final_output=1.0, RiseTimeLimits=(spec.rise_low, spec.rise_high))
    t_hi = float(t[np.argmax(z >= spec.rise_high)])
    os_ = float(info["Overshoot"]) / 100.0
    e = z - 1.0
    i1, i2 = half_cycle_extrema(t, e, t_hi)
    log_dec = f_ring = float("nan")
    if i1 is not None and i2 is not None and e[i1] > 0 > e[i2]:
        log_dec = float(np.log(e[i1] / -e[i2]))
        f_ring = 0.5 / (vertex(t, e, i2) - vertex(t, e, i1))
    arrested = friction_arrested(log_dec, os_, spec.decrement_tolerance)
    zeta = float("nan") if arrested else damping_ratio(log_dec, os_)
    return {
        "settled": y_f, "rise_time": float(info["RiseTime"]), "overshoot": os_, "zeta": zeta,
        "log_dec": log_dec, "f_ring": f_ring, "friction_arrested": float(arrested),
    }


def response_text(m: dict[str, float]) -> str:
    """Overshoot, ringing frequency and damping of one response, for a title ("OS 86 %, 77 Hz, ...")."""
    parts = [f"OS {100 * m['overshoot']:.0f} %"]
    if np.isfinite(m["f_ring"]):
        parts.append(f"ring {m['f_ring']:.3g} Hz")
    parts.append("zeta friction-arrested" if m["friction_arrested"] else f"zeta {m['zeta']:.2f}")
    return ", ".join(parts)


METRIC_UNITS = {"rise_time": "s", "overshoot": "1", "zeta": "1", "log_dec": "1", "f_ring": "Hz",
                "friction_arrested": "1"}
METRIC_DOCS = {
    "settled": "settled value (mean over the tail)",
    "rise_time": "rise time between rise_low and rise_high of the change",
    "overshoot": "overshoot past the settled value per unit change",
    "zeta": "damping ratio delta / sqrt(pi^2 + delta^2) from the half-cycle decrement delta = log_dec; "
            "NaN where friction-arrested",
    "log_dec": "half-cycle logarithmic decrement ln(e1/|e2|) of the first two half-cycle extrema",
    "f_ring": "ringing frequency 1 / (2 (t_e2 - t_e1)) of the same half cycle",
    "friction_arrested": "1: friction arrests the motion (no second extremum, or a decrement unlike the "
                         "first half cycle's -ln(overshoot)): zeta does not apply",
}
#: The metrics of one response (:func:`step_metrics`), in order.
STEP_KEYS = ("settled", "rise_time", "overshoot", "zeta", "log_dec", "f_ring", "friction_arrested")


ZETA_NOTE = (
    "each title gives, per direction, the overshoot OS, the ringing frequency of the first half cycle and "
    "zeta = delta / sqrt(pi^2 + delta^2) from the half-cycle decrement delta = ln(e1/|e2|); 'friction-"
    "arrested' where friction, not a viscous damper, ends the motion (no second extremum, or delta unlike "
    "the first half cycle's -ln(OS) by more than decrement_tolerance): there zeta does not apply"
)


def direction_text(metrics: dict[str, Metric], name: str, d: str) -> str:
    """:func:`response_text` of case ``name``, direction ``d`` ("up"/"down"), from its metrics."""
    return response_text({k: metrics[f"{name}_{d}_{k}"].value for k in STEP_KEYS})


def case_metric_names(name: str) -> list[str]:
    """The metrics :func:`case_metrics` returns for case ``name``."""
    return [f"{name}_ideal", *(f"{name}_{d}_{k}" for d in ("up", "down") for k in STEP_KEYS),
            f"{name}_up_settled_ratio", f"{name}_zeta_difference", f"{name}_overshoot_difference"]


def case_metrics(
    name: str, what: str, r: UpDown, out: str, unit: str, ideal: float, spec: StepMetricsSpec
) -> dict[str, Metric]:
    """Step metrics of both directions of one case, keyed ``NAME_DIR_METRIC``, plus the ideal."""
    y_up, y_dn = r.up.y[out], r.down.y[out]
    m_up = step_metrics(r.t, y_up, 0.0, spec)
    m_dn = step_metrics(r.t, y_dn, float(y_up[-1]), spec)
    metrics: dict[str, Metric] = {
        f"{name}_ideal": Metric(ideal, unit, f"{what}: ideal (frictionless static) settled value"),
    }
    for d, m in (("up", m_up), ("down", m_dn)):
        for k, v in m.items():
            doc = f"{what}, step {d}: {METRIC_DOCS[k]}"
            metrics[f"{name}_{d}_{k}"] = Metric(v, METRIC_UNITS.get(k, unit), doc)
    metrics[f"{name}_up_settled_ratio"] = Metric(
        m_up["settled"] / ideal, "1", f"{what}: settled value after the step up / ideal"
    )
    metrics[f"{name}_zeta_difference"] = Metric(
        m_dn["zeta"] - m_up["zeta"], "1",
        f"{what}: zeta_down - zeta_up (up/down damping difference; NaN where either is friction-arrested)",
    )
    metrics[f"{name}_overshoot_difference"] = Metric(
        m_dn["overshoot"] - m_up["overshoot"], "1", f"{what}: overshoot_down - overshoot_up"
    )
    return metrics


def updown_table(name: str, r: UpDown, out: str, unit: str) -> Table:
    """The case's table: its time grid ``NAME_t`` [s] and the response ``out`` [``unit``] up and down."""
    return Table({f"{name}_t": r.t, f"{name}_up": r.up.y[out], f"{name}_down": r.down.y[out]},
                 {f"{name}_t": "s", f"{name}_up": unit, f"{name}_down": unit})


def updown_text(metrics: dict[str, Metric], name: str) -> str:
    """``up: ...; down: ...``: the step metrics of case ``name`` both ways (:func:`direction_text`)."""
    return f"up: {direction_text(metrics, name, 'up')}; down: {direction_text(metrics, name, 'down')}"


@dataclass(frozen=True)
class Band:
    """A friction band ``[lo, hi]`` [response unit] in which a response may settle, with its label."""

    lo: float
    hi: float
    label: str


def plot_updown(
    ax: Any, r: UpDown, out: str, ideal: float, scale: float, ylabel: str, title: str,
    band_up: Band | None = None, band_down: Band | None = None,
) -> None:
    """One panel: the step-up run then the step-down run end to end, the ideal staircase and the bands.

    ``band_up`` / ``band_down`` are shaded over the step-up / step-down run (values
    times ``scale``, as the response).
    """
    t2 = np.concatenate([r.t, r.t[-1] + r.t[1:]])
    y2 = np.concatenate([r.up.y[out], r.down.y[out][1:]])
    ideal2 = np.where(t2 < r.t[-1], ideal, 0.0)
    for band, t0, color in ((band_up, 0.0, "C2"), (band_down, r.t[-1], "C4")):
        if band is not None:
            ax.fill_between([t0, t0 + r.t[-1]], band.lo * scale, band.hi * scale, color=color, alpha=0.18,
                            lw=0, label=band.label)
    ax.plot(t2, y2 * scale, lw=1, label="model")
    ax.plot(t2, ideal2 * scale, "k--", lw=0.8, label="ideal (frictionless static)")
    ax.axvline(r.t[-1], color="0.6", lw=0.6)
    ax.set_xlabel("time [s] (step up at 0, step down at the grey line)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
