"""Dominant parameters: sensitivities of the standard-test metrics to the plant parameters.

Metrics (:class:`studies.analysis.metrics.StandardMetrics`): the Lissajous loop's angle width
at zero torque and torque width at zero angle, inverse-input gain, worm and rack efficiency in
both directions, and the weave metrics once ``studies.vehicle.weave`` exists.

**Local** normalised sensitivities at the parameter set, by central differences of the
compiled simulator with relative step ``h``:

    S_ij = (d m_j / d x_i) (x_i / m_j) ~ (m_j(x_i (1 + h)) - m_j(x_i (1 - h))) / (2 h m_j(x))   [1]

(a 1 % change of ``x_i`` changes ``m_j`` by ``S_ij`` %); where one side leaves the field's
allowed range the difference is one-sided. A parameter at 0 has ``S = 0`` by definition and
is not run. The local ranking orders the parameters by ``max_j |S_ij|``.

**Global** screening (Morris, SALib) over ``x_i in [x_i0 (1 - r), x_i0 (1 + r)]`` (cut to the
field's allowed range, e.g. ``ff_bemf <= 1``) for the
``top`` parameters of the local ranking (all with ``top = 0``): ``trajectories`` one-at-a-time
paths on a ``levels``-level grid; for each metric ``mu*_ij`` (mean absolute elementary
effect) divided by ``|m_j(x0)|``: the relative change of the metric over the parameter's range.
The overall rank is by the mean over metrics of ``mu*_ij / max_i mu*_ij``. Where a sample puts
a LuGre ``mu_ba`` below its ``mu_c``, it is raised to ``mu_c`` (the set requires it).

Every point runs through the sweep machinery (:func:`studies.sweep.run_sweep`, ``--jobs``
workers) and is recorded under ``$CEPS_CTRL_CACHE/sweeps/`` by a hash of the parameter set,
scenario and points, so an interrupted study resumes where it stopped when it is run again;
the records are removed once the study has its result (a later run evaluates afresh).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import shutil
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.codegen import cache_dir
from ceps_ctrl.params import choice, int_param, param
from plant.parameters import CepsParams
from studies.analysis.metrics import StandardMetrics, weave_available
from studies.study import Metric, Study, StudyContext, StudyResult, Table

# groups of the set that are not the plant's physics: test-rig loads, solver tolerances, sensor models
NOT_PHYSICS = ("rack_port", "driver_rig", "numerics", "sensors")
GROUPS = tuple(f.name for f in dataclasses.fields(CepsParams))
SCOPES = ("physics", "friction", *(g for g in GROUPS if g not in NOT_PHYSICS))
SALIB_INSTALL = "pip install 'ceps-ctrl[sweep]' (or: pip install SALib)"
BOUND_MARGIN = 1e-9  # relative distance kept from a strict bound (gt, lt) of a field


@dataclass(frozen=True)
class MetricsSpec:
    lissajous: int = int_param("the Lissajous loop widths (1) or not (0)", ge=0, le=1)
    inverse_input: int = int_param("inverse-input gain (1) or not (0)", ge=0, le=1)
    worm_efficiency: int = int_param("worm efficiency both ways (1) or not (0)", ge=0, le=1)
    rack_efficiency: int = int_param("rack efficiency both ways (1) or not (0)", ge=0, le=1)
    weave: int = int_param("weave metrics when studies.vehicle.weave exists (1) or not (0)", ge=0, le=1)
    lissajous_frequency: float = param("Hz", "frequency of the Lissajous run", gt=0)
    inverse_input_frequency: float = param("Hz", "frequency of the inverse-input gain", gt=0)
    worm_load: float = param("N*m", "wheel-side load of the worm efficiency", gt=0)
    rack_load: float = param("N", "rack load of the rack efficiency", gt=0)
    weave_amplitude_tolerance: float = param(
        "1", "relative tolerance of the weave's amplitude search", gt=0, lt=1
    )


@dataclass(frozen=True)
class LocalSpec:
    step: float = param("1", "relative step h of the central differences", gt=0, lt=0.5)


@dataclass(frozen=True)
class ScreeningSpec:
    method: str = choice("global screening", ("morris", "none"))
    trajectories: int = int_param("Morris trajectories", ge=2)
    levels: int = int_param("Morris grid levels (even)", ge=2)
    range: float = param("1", "relative half-width r of each parameter's range", gt=0, lt=1)
    top: int = int_param("parameters of the local ranking that are screened (0: all)", ge=0)
    seed: int = int_param("Morris sampling seed", ge=0)


@dataclass(frozen=True)
class SensitivityScenario:
    parameters: str = choice("the parameters varied: all physics, the friction values, or one group", SCOPES)
    show: int = int_param("top parameters per metric in the figures and the index", ge=1)
    metrics: MetricsSpec
    local: LocalSpec
    screening: ScreeningSpec


def parameters(plant: Any, scope: str) -> list[tuple[str, float]]:
    """``(dotted name, nominal SI value)`` of the float parameters of ``scope``."""
    out = []
    for name, spec, v in param_sets.leaves(plant):
        if spec.kind != "float":
            continue
        group = name.split(".", 1)[0]
        if scope == "physics":
            keep = group not in NOT_PHYSICS
        elif scope == "friction":
            keep = ".friction." in f".{name}"
        else:
            keep = group == scope
        if keep:
            out.append((name, float(v)))
    return out


def evaluator(sc: SensitivityScenario, plant: Any = None) -> StandardMetrics:
    """The metrics evaluator of the scenario, perturbing ``plant`` (None: the shipped set)."""
    m = sc.metrics
    return StandardMetrics(bool(m.lissajous), bool(m.inverse_input), bool(m.worm_efficiency),
                           bool(m.rack_efficiency), bool(m.weave), m.lissajous_frequency,
                           m.inverse_input_frequency, m.worm_load, m.rack_load,
                           m.weave_amplitude_tolerance, base=plant)  # fmt: skip


def _folder(kind: str, plant: Any, ev: StandardMetrics, points: list[dict]) -> Any:
    h = hashlib.sha256(
        json.dumps([param_sets.flatten(plant), repr(ev), points], sort_keys=True).encode()
    ).hexdigest()
    return cache_dir() / "sweeps" / f"sensitivity-{kind}-{h[:16]}"


def specs(plant: Any) -> dict[str, param_sets.Spec]:
    """The field spec of every leaf of the set, by dotted name."""
    return {name: spec for name, spec, _ in param_sets.leaves(plant)}


def _allowed(spec: param_sets.Spec | None, v: float) -> bool:
    return spec is None or spec.check(v) is None


def local_points(params: list[tuple[str, float]], h: float, spec: dict[str, param_sets.Spec] | None = None
                 ) -> list[dict[str, float]]:  # fmt: skip
    """The nominal point, then ``x (1 + h)`` and ``x (1 - h)`` for each nonzero parameter; a side
    outside the field's allowed range (``ff_bemf = 1`` may not grow) is replaced by ``x`` itself,
    which makes that difference one-sided."""
    pts: list[dict[str, float]] = [{}]
    for name, x in params:
        if x != 0.0:
            sp = (spec or {}).get(name)
            up, dn = x * (1 + h), x * (1 - h)
            pts += [{name: up if _allowed(sp, up) else x}, {name: dn if _allowed(sp, dn) else x}]
    return pts


def local_sensitivities(rows: list[dict], params: list[tuple[str, float]], names: list[str], h: float
                        ) -> tuple[dict[str, float], np.ndarray]:  # fmt: skip
    """Nominal metrics and ``S[i, j] = (m_up - m_dn) / (m0 (x_up - x_dn) / x)`` (module docstring;
    NaN where a run failed). The rows are those of :func:`local_points`, in order."""
    nominal = rows[0]
    if nominal["status"] != "ok":
        from ceps_ctrl.errors import CepsError

        raise CepsError(f"sensitivity: the run at the parameter set itself failed: {nominal['error']}")
    m0 = {n: float(nominal[n]) for n in names}
    S = np.full((len(params), len(names)), np.nan)
    k = 1
    for i, (_, x) in enumerate(params):
        if x == 0.0:
            S[i] = 0.0
            continue
        up, dn = rows[k], rows[k + 1]
        k += 2
        name = params[i][0]
        span = (float(up[name]) - float(dn[name])) / x
        if up["status"] == "ok" and dn["status"] == "ok" and span != 0:
            for j, n in enumerate(names):
                S[i, j] = (float(up[n]) - float(dn[n])) / (span * m0[n]) if m0[n] != 0 else np.nan
    return m0, S


def morris(names: list[str], sc: ScreeningSpec) -> tuple[dict, np.ndarray]:
    """SALib's Morris sample on the unit cube: ``(problem, U)``."""
    try:
        from SALib.sample import morris as morris_sample
    except ImportError:
        from ceps_ctrl.errors import CepsError

        raise CepsError(f"global screening needs SALib, an optional extra: {SALIB_INSTALL}") from None
    problem = {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}
    return problem, morris_sample.sample(problem, sc.trajectories, num_levels=sc.levels, seed=sc.seed)


def morris_ranges(params: list[tuple[str, float]], r: float, spec: dict[str, param_sets.Spec] | None = None
                  ) -> list[tuple[float, float]]:  # fmt: skip
    """``[x0 (1 - r), x0 (1 + r)]`` (ordered), cut to each field's hard bounds (a strict bound
    by ``BOUND_MARGIN`` of its value)."""
    out = []
    for name, x in params:
        lo, hi = sorted((x * (1 - r), x * (1 + r)))
        sp = (spec or {}).get(name)
        if sp is not None:
            m = BOUND_MARGIN
            for b, strict, is_low in ((sp.ge, False, True), (sp.gt, True, True), (sp.le, False, False),
                                      (sp.lt, True, False)):  # fmt: skip
                if b is None:
                    continue
                edge = b + (m * max(abs(b), 1.0) if strict else 0.0) * (1 if is_low else -1)
                lo, hi = (max(lo, edge), hi) if is_low else (lo, min(hi, edge))
        out.append((lo, hi))
    return out


def morris_points(U: np.ndarray, params: list[tuple[str, float]], r: float,
                  spec: dict[str, param_sets.Spec] | None = None) -> list[dict[str, float]]:  # fmt: skip
    """Unit-cube samples to ``lo + u (hi - lo)`` over :func:`morris_ranges` (``x0 (1 + r (2 u - 1))``
    inside the bounds)."""
    rng = morris_ranges(params, r, spec)
    return [
        {n: lo + u * (hi - lo) for (n, _), (lo, hi), u in zip(params, rng, row, strict=True)} for row in U
    ]


def morris_indices(
    problem: dict, U: np.ndarray, Y: np.ndarray, sc: ScreeningSpec
) -> tuple[np.ndarray, np.ndarray]:
    """``(mu*, sigma)`` per parameter [metric unit per unit of the normalised range] (SALib)."""
    from SALib.analyze import morris as morris_analyze

    res = morris_analyze.analyze(problem, U, Y, num_levels=sc.levels, seed=sc.seed)
    return np.asarray(res["mu_star"], float), np.asarray(res["sigma"], float)


class LabelledTable(Table):
    """A :class:`studies.study.Table` with a first column of text labels."""

    def __init__(self, label: str, labels: list[str], columns: dict[str, np.ndarray], units: dict[str, str]):
        super().__init__(columns, units)
        self.label, self.labels = label, labels

    def to_csv(self) -> str:
        names = list(self.columns)
        head = ",".join([self.label] + [f"{n} [{self.units[n]}]" for n in names])
        rows = [",".join([lab] + [f"{float(self.columns[n][i]):.10g}" for n in names])
                for i, lab in enumerate(self.labels)]  # fmt: skip
        return head + "\n" + "\n".join(rows) + "\n"


TORNADO_COLUMNS = 4  # panels per row of the tornado figure


def _tornado(names: list[str], params: list[str], S: np.ndarray, show: int, title: str) -> Any:
    """One panel per metric: its ``show`` largest ``|S|`` as signed horizontal bars."""
    import matplotlib.pyplot as plt

    ncol = min(TORNADO_COLUMNS, len(names))
    nrow = -(-len(names) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, (0.32 * show + 1.0) * nrow), squeeze=False)
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    for j, (n, ax) in enumerate(zip(names, axes.ravel(), strict=False)):
        order = np.argsort(-np.nan_to_num(np.abs(S[:, j]), nan=-1.0))[:show][::-1]
        ax.barh(range(len(order)), S[order, j], color=["C3" if v < 0 else "C0" for v in S[order, j]])
        ax.set_yticks(range(len(order)), [params[i] for i in order], fontsize=7)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_title(n, fontsize=9)
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def run(ctx: StudyContext) -> StudyResult:
    from studies.sweep import run_sweep

    sc, plant = ctx.scenario, ctx.plant
    ev = evaluator(sc, plant)  # the study's own set (--params), not the shipped one
    names = ev.names()
    notes: list[str] = []
    if sc.metrics.weave and not weave_available():
        notes.append(
            "weave metrics: studies.vehicle.weave is not installed, so they are not part of this run"
        )
    params = parameters(plant, sc.parameters)
    zero = [n for n, x in params if x == 0.0]
    if zero:
        notes.append(f"at 0 (normalised sensitivity 0 by definition, not run): {', '.join(zero)}")
    pts = local_points(params, sc.local.step, specs(plant))
    res = run_sweep(pts, ev, _folder("local", plant, ev, pts), ctx.jobs, None, "sensitivity-local",
                    progress=ctx.progress)  # fmt: skip
    names = (
        [n for n in res.rows[0] if n in names or n.startswith("weave.")]
        if res.rows[0]["status"] == "ok"
        else names
    )
    m0, S = local_sensitivities(res.rows, params, names, sc.local.step)
    failed = [r for r in res.rows if r["status"] == "failed"]
    if failed:
        notes.append(
            f"{len(failed)} local runs failed (their sensitivities are NaN), e.g. {failed[0]['error']}"
        )
    folders = [res.folder]
    if res.resumed:
        notes.append(f"resumed an interrupted run: {res.resumed} local points were recorded in {res.folder}")
    pnames = [n for n, _ in params]
    finite = np.where(np.isfinite(S), np.abs(S), -1.0)  # a failed parameter (NaN) ranks last
    score = finite.max(axis=1) if S.size else np.zeros(0)
    order = np.argsort(-score)
    figures = {
        "tornado_local": _tornado(names, pnames, S, sc.show, "Local normalised sensitivities (x/m) dm/dx")
    }
    rank = np.empty(len(params))
    rank[order] = np.arange(1, len(params) + 1)
    cols = {"rank": rank, "nominal": np.array([x for _, x in params])}
    units = {"rank": "1", "nominal": "SI"}
    for j, n in enumerate(names):
        cols[f"S[{n}]"], units[f"S[{n}]"] = S[:, j], "1"
    tables: dict[str, Table] = {"local": LabelledTable("parameter", pnames, cols, units)}
    metrics = {f"nominal {n}": Metric(v, _unit(n), f"{n} at the parameter set") for n, v in m0.items()}
    for j, n in enumerate(names):
        top = np.argsort(-np.nan_to_num(np.abs(S[:, j]), nan=-1.0))[: sc.show]
        for r, i in enumerate(top, 1):
            metrics[f"local {n} #{r} {pnames[i]}"] = Metric(float(S[i, j]), "1", f"S of {n} to {pnames[i]}")
    if sc.screening.method == "morris":
        folders += _screening(ctx, ev, names, params, order, m0, figures, tables, metrics, notes)
    for f in folders:
        shutil.rmtree(f, ignore_errors=True)
    return StudyResult(figures=figures, tables=tables, metrics=metrics, notes=notes)


def _unit(name: str) -> str:
    return {
        "lissajous.angle_width_at_zero_torque": "rad",
        "lissajous.torque_width_at_zero_angle": "N*m",
        "inverse_input.gain": "N*m/N",
    }.get(name, "1")


def _screening(ctx: StudyContext, ev: StandardMetrics, names: list[str], params: list[tuple[str, float]],
               order: np.ndarray, m0: dict[str, float], figures: dict, tables: dict, metrics: dict,
               notes: list[str]) -> list[Any]:  # fmt: skip
    """Morris screening of the top parameters of the local ranking (module docstring); its sweep folder."""
    import matplotlib.pyplot as plt

    from studies.sweep import run_sweep

    sc = ctx.scenario.screening
    chosen = [params[i] for i in order if params[i][1] != 0.0]
    if sc.top:
        chosen = chosen[: sc.top]
    try:
        problem, U = morris([n for n, _ in chosen], sc)
    except Exception as exc:  # SALib missing: local results stand, the note says why
        notes.append(f"global screening skipped: {exc}")
        warnings.warn(f"sensitivity: global screening skipped: {exc}", stacklevel=2)
        return []
    pts = morris_points(U, chosen, sc.range, specs(ctx.plant))
    res = run_sweep(pts, ev, _folder("morris", ctx.plant, ev, pts), ctx.jobs, None, "sensitivity-morris",
                    progress=ctx.progress)  # fmt: skip
    if res.resumed:
        notes.append(f"resumed an interrupted run: {res.resumed} Morris points were recorded in {res.folder}")
    ok = np.array([r["status"] == "ok" for r in res.rows])
    if not ok.all():
        notes.append(
            f"{int((~ok).sum())} Morris runs failed; the screening is skipped: {res.failed[0]['error']}"
        )
        return [res.folder]
    mu = np.zeros((len(chosen), len(names)))
    sig = np.zeros_like(mu)
    for j, n in enumerate(names):
        Y = np.array([float(r[n]) for r in res.rows])
        mu_s, s_ = morris_indices(problem, U, Y, sc)
        scale = abs(m0[n]) if m0[n] != 0 else 1.0
        mu[:, j], sig[:, j] = mu_s / scale, s_ / scale
    top = np.max(mu, axis=0)
    overall = np.mean(mu / np.where(top > 0, top, 1.0), axis=1)
    rank = np.argsort(-overall)
    labels = [chosen[i][0] for i in rank]
    cols = {"overall": overall[rank]}
    units = {"overall": "1"}
    for j, n in enumerate(names):
        cols[f"mu_star[{n}]"], cols[f"sigma[{n}]"] = mu[rank, j], sig[rank, j]
        units[f"mu_star[{n}]"] = units[f"sigma[{n}]"] = "1"
    tables["morris"] = LabelledTable("parameter", labels, cols, units)
    show = min(ctx.scenario.show, len(labels))
    fig, ax = plt.subplots(figsize=(7, 0.35 * show + 1.5))
    ax.barh(range(show), overall[rank][:show][::-1])
    ax.set_yticks(range(show), labels[:show][::-1], fontsize=8)
    ax.set_xlabel("overall Morris score (mean over metrics of mu*/max mu*)")
    ax.set_title(f"Global screening over +-{100 * sc.range:g} % ({sc.trajectories} trajectories)")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    figures["ranking_morris"] = fig
    for r in range(show):
        metrics[f"global #{r + 1} {labels[r]}"] = Metric(float(overall[rank][r]), "1", "overall Morris score")
    if not math.isfinite(float(np.sum(overall))):
        notes.append("the Morris scores are not finite")
    return [res.folder]


# the index page shows the global ranking and each metric's leading parameter (studies.index)
HEADLINE = ("global #*", "local * #1 *")

STUDY = Study(
    name="sensitivity",
    title="Dominant parameters: local sensitivities and Morris screening of the standard-test metrics",
    scenario_cls=SensitivityScenario,
    scenario_file="sensitivity.toml",
    run=run,
    in_all=False,
)
