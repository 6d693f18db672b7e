"""The sweep spec (``ceps-ctrl sweep SPEC.toml``): what varies, the design, what is computed, where it goes.

::

    label = "worm-friction"            # name of the sweep (progress, manifest)

    [design]
    kind = "lhs"                       # "grid", "lhs" (Latin hypercube) or "monte-carlo"
    points = 16                        # lhs / monte-carlo: number of points
    seed = 1                           # lhs / monte-carlo: random seed (required)

    [parameters]                       # plant parameters, dotted keys of the parameter set
    "worm.mesh.friction.mu_c" = { range = [0.04, 0.06] }
    "yoke.preload" = { range = ["600 N", "1000 N"], scale = "log" }

    [scenario]                         # scenario values, "<study>.<key>"
    "lissajous.torque_amplitude" = { range = ["2 N*m", "4 N*m"] }

    [evaluate]
    studies = ["lissajous"]            # studies run at every point; their metrics are the results
    metrics = ["lissajous.peak_angle_1Hz"]   # optional: keep only these ("<study>.<metric>",
                                       # checked against the metrics each study declares)
    params = "my_set.toml"             # optional: the plant set to start from (default: shipped)

    [evaluate.set]                     # optional: fixed scenario values at every point
    "lissajous.frequencies" = [1.0]

    [output]
    folder = "out/sweep-worm"          # where results go (``--out`` overrides)

    [run]
    workers = 2                        # local worker processes (``--workers`` overrides)

A dimension is ``{ range = [lo, hi] }`` (values with units are converted to the
field's SI unit; ``scale = "linear"`` (default) or ``"log"``), and for a grid also
``levels = n`` (n values from lo to hi) or ``{ values = [...] }`` (the grid's values).
A grid is the full product of its dimensions (first key slowest). Latin hypercube
(:class:`scipy.stats.qmc.LatinHypercube`) and Monte Carlo (uniform) sample the unit
cube with the seed and map it to each range (log-uniform with ``scale = "log"``).
Every value is checked against its field's allowed range. Paths (``evaluate.params``,
``output.folder``) are relative to the working directory, as on the command line.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import ParameterError
from ceps_ctrl.units import UnitProblem, to_si

DESIGNS = ("grid", "lhs", "monte-carlo")
SCALES = ("linear", "log")
TOP_KEYS = ("label", "design", "parameters", "scenario", "evaluate", "output", "run")


@dataclass(frozen=True)
class Dimension:
    """One varied quantity: its point key, SI unit and either a range or explicit values."""

    key: str
    unit: str
    lo: float | None = None
    hi: float | None = None
    scale: str = "linear"
    levels: int | None = None
    values: tuple[float, ...] | None = None

    def size(self) -> int:
        """The number of grid values (explicit values or levels)."""
        return len(self.values) if self.values is not None else int(self.levels or 0)

    def grid(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, float)
        assert self.lo is not None and self.hi is not None and self.levels is not None
        if self.scale == "log":
            return np.geomspace(self.lo, self.hi, self.levels)
        return np.linspace(self.lo, self.hi, self.levels)

    def map(self, u: np.ndarray) -> np.ndarray:
        """Unit-interval samples ``u`` to the range (uniform, or log-uniform)."""
        assert self.lo is not None and self.hi is not None
        if self.scale == "log":
            return np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class SweepSpec:
    label: str
    design: str
    n_points: int | None
    seed: int | None
    dimensions: tuple[Dimension, ...]
    scenario_keys: tuple[str, ...]
    studies: tuple[str, ...]
    metrics: tuple[str, ...] | None
    fixed: tuple[tuple[str, Any], ...]
    params: str | None
    folder: str | None
    workers: int
    source: str

    def points(self) -> DesignPoints:
        """The design's points (module docstring), each ``key -> SI value``, built lazily.

        Counting them (``n_points``) builds nothing, so a design too large for the memory
        is refused before any point exists (:func:`studies.sweep.run_sweep`).
        """
        if self.design == "grid":
            return GridPoints(self.dimensions)
        assert self.n_points is not None and self.seed is not None
        return SampledPoints(self.dimensions, self.design, self.n_points, self.seed)


class DesignPoints(Sequence):
    """The points of a design, built when first read; ``n_points`` and ``point_keys`` without building.

    ``len()`` is ``n_points`` (Python refuses a length past ``sys.maxsize``: ``n_points`` has
    none); items and slices as a list's; equal to any sequence of the same points.
    """

    dims: tuple[Dimension, ...]

    @property
    def point_keys(self) -> list[str]:
        return [d.key for d in self.dims]

    @property
    def n_points(self) -> int:
        raise NotImplementedError

    def __len__(self) -> int:
        return self.n_points

    def point(self, i: int) -> dict[str, float]:
        raise NotImplementedError

    def __getitem__(self, i: int | slice) -> Any:
        if isinstance(i, slice):
            return [self.point(k) for k in range(*i.indices(self.n_points))]
        k = i + self.n_points if i < 0 else i
        if not 0 <= k < self.n_points:
            raise IndexError(f"point {i} of {self.n_points}")
        return self.point(k)

    def __iter__(self) -> Iterator[dict[str, float]]:
        return (self.point(k) for k in range(self.n_points))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != self.n_points:
            return False
        return all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # type: ignore[assignment]


class GridPoints(DesignPoints):
    """The full product of the dimensions' values, first key slowest (``itertools.product`` order)."""

    def __init__(self, dims: tuple[Dimension, ...]) -> None:
        self.dims = dims
        self._grids: list[np.ndarray] | None = None

    @property
    def n_points(self) -> int:
        return math.prod(d.size() for d in self.dims)

    def point(self, i: int) -> dict[str, float]:
        if self._grids is None:
            self._grids = [d.grid() for d in self.dims]
        out: dict[str, float] = {}
        for d, g in zip(reversed(self.dims), reversed(self._grids), strict=True):
            i, j = divmod(i, len(g))
            out[d.key] = float(g[j])
        return {d.key: out[d.key] for d in self.dims}


class SampledPoints(DesignPoints):
    """Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`) or uniform Monte Carlo samples of the
    unit cube with the seed, mapped to each range."""

    def __init__(self, dims: tuple[Dimension, ...], design: str, n: int, seed: int) -> None:
        self.dims, self.design, self.n, self.seed = dims, design, n, seed
        self._cols: list[np.ndarray] | None = None

    @property
    def n_points(self) -> int:
        return self.n

    def point(self, i: int) -> dict[str, float]:
        if self._cols is None:
            if self.design == "lhs":
                from scipy.stats import qmc

                U = qmc.LatinHypercube(d=len(self.dims), seed=self.seed).random(self.n)
            else:
                U = np.random.default_rng(self.seed).random((self.n, len(self.dims)))
            self._cols = [d.map(U[:, j]) for j, d in enumerate(self.dims)]
        return {d.key: float(c[i]) for d, c in zip(self.dims, self._cols, strict=True)}


def leaf_spec(cls: type, dotted: str) -> param_sets.Spec | None:
    """The :class:`ceps_ctrl.params.Spec` of the leaf ``a.b.c`` of parameter class ``cls``, or None."""
    node: Any = cls
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(node):
            return None
        fields = {f.name: f for f in dataclasses.fields(node)}
        f = fields.get(part)
        if f is None:
            return None
        spec = param_sets.spec_of(f)
        if spec is not None:
            return spec if i == len(parts) - 1 else None
        node = typing.get_type_hints(node)[part]
    return None


def _si(v: Any, unit: str, where: str, problems: list[str]) -> float | None:
    try:
        return to_si(v, unit)
    except UnitProblem as exc:
        problems.append(f"{where}: {exc}")
        return None


def _dimension(
    key: str, raw: Any, spec: param_sets.Spec | None, design: str, where: str, problems: list[str]
) -> Dimension | None:
    if spec is None or spec.kind != "float":
        return None
    if not isinstance(raw, dict):
        problems.append(f"{where}: expected a table such as {{ range = [lo, hi] }}")
        return None
    allowed = {"range", "scale", "levels", "values"}
    extra = sorted(set(raw) - allowed)
    if extra:
        problems.append(f"{where}: unknown key {extra[0]!r}; allowed: {', '.join(sorted(allowed))}")
        return None
    scale = raw.get("scale", "linear")
    if scale not in SCALES:
        problems.append(f"{where}.scale: {scale!r} is not one of {', '.join(SCALES)}")
        return None
    n0 = len(problems)

    def checked(v: Any, w: str) -> float | None:
        x = _si(v, spec.unit, w, problems)
        if x is not None:
            msg = spec.check(x)
            if msg:
                problems.append(f"{w}: {msg}")
                return None
        return x

    if "values" in raw:
        if design != "grid":
            problems.append(f"{where}.values: explicit values are for a grid design; use range for {design}")
            return None
        if "range" in raw or "levels" in raw:
            problems.append(f"{where}: give either values or range (and levels), not both")
            return None
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            problems.append(f"{where}.values: expected a non-empty array")
            return None
        xs = [checked(v, f"{where}.values[{i}]") for i, v in enumerate(vals)]
        if len(problems) > n0:
            return None
        return Dimension(key, spec.unit, values=tuple(float(x) for x in xs))  # type: ignore[arg-type]
    rng = raw.get("range")
    if not isinstance(rng, list) or len(rng) != 2:
        problems.append(f"{where}.range: expected [lo, hi] (values with units allowed)")
        return None
    lo, hi = checked(rng[0], f"{where}.range[0]"), checked(rng[1], f"{where}.range[1]")
    if len(problems) > n0:
        return None
    assert lo is not None and hi is not None
    if not hi > lo:
        problems.append(f"{where}.range: hi ({hi:g} {spec.unit}) must be above lo ({lo:g} {spec.unit})")
        return None
    if scale == "log" and lo <= 0:
        problems.append(f"{where}.range: a log scale needs lo > 0 (got {lo:g} {spec.unit})")
        return None
    levels = raw.get("levels")
    if design == "grid":
        if isinstance(levels, bool) or not isinstance(levels, int) or levels < 2:
            problems.append(f"{where}.levels: a grid over a range needs levels = an integer >= 2")
            return None
    elif levels is not None:
        problems.append(f"{where}.levels: levels are for a grid design, not {design}")
        return None
    return Dimension(key, spec.unit, lo, hi, scale, levels)


def _table(tree: dict, key: str, problems: list[str], required: bool = False) -> dict:
    v = tree.get(key, None)
    if v is None:
        if required:
            problems.append(f"[{key}]: missing table")
        return {}
    if not isinstance(v, dict):
        problems.append(f"{key}: expected a table")
        return {}
    return v


def _strings(v: Any, where: str, problems: list[str]) -> tuple[str, ...] | None:
    if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v):
        problems.append(f"{where}: expected an array of names")
        return None
    return tuple(v)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec (module docstring); every problem is one line naming its key.

    Raises:
        ParameterError: unknown or missing keys, unknown parameters, studies or scenario
            keys, values with wrong units or out of range, a design without what it needs.
    """
    from plant.parameters import CepsParams
    from studies.study import registry

    src = str(path)
    tree = param_sets.read_toml(path)
    problems: list[str] = []
    for k in tree:
        if k not in TOP_KEYS:
            problems.append(f"{k}: unknown key; allowed: {', '.join(TOP_KEYS)}")
    label = tree.get("label")
    if not isinstance(label, str) or not label.strip():
        problems.append("label: missing (a name for the sweep)")
        label = ""
    design = _table(tree, "design", problems, required=True)
    kind = design.get("kind")
    if kind not in DESIGNS:
        problems.append(f"design.kind: {kind!r} is not one of {', '.join(DESIGNS)}")
    for k in design:
        if k not in ("kind", "points", "seed"):
            problems.append(f"design.{k}: unknown key; allowed: kind, points, seed")
    n_points = seed = None
    if kind in ("lhs", "monte-carlo"):
        n_points, seed = design.get("points"), design.get("seed")
        if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
            problems.append(f"design.points: a {kind} design needs points = an integer >= 1")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            problems.append(
                f"design.seed: a {kind} design needs seed = an integer >= 0 (reproducible points)"
            )
    elif kind == "grid":
        for k in ("points", "seed"):
            if k in design:
                problems.append(f"design.{k}: a grid takes its points from the dimensions' levels/values")
    dims: list[Dimension] = []
    for key, raw in _table(tree, "parameters", problems).items():
        spec = leaf_spec(CepsParams, key)
        if spec is None or spec.kind != "float":
            problems.append(
                f"parameters.{key}: not a float parameter of the plant set (see ceps-ctrl params show)"
            )
            continue
        d = _dimension(key, raw, spec, str(kind), f"parameters.{key}", problems)
        if d:
            dims.append(d)
    reg = registry()
    ev = _table(tree, "evaluate", problems, required=True)
    for k in ev:
        if k not in ("studies", "metrics", "params", "set"):
            problems.append(f"evaluate.{k}: unknown key; allowed: studies, metrics, params, set")
    studies = _strings(ev.get("studies"), "evaluate.studies", problems) or ()
    for s in studies:
        if s not in reg:
            problems.append(f"evaluate.studies: unknown study {s!r}; available: {', '.join(reg)}")
    metrics = None
    if "metrics" in ev:
        metrics = _strings(ev["metrics"], "evaluate.metrics", problems)
        for m in metrics or ():
            if m.split(".", 1)[0] not in studies:
                problems.append(
                    f"evaluate.metrics: {m!r} must be '<study>.<metric>' of a study in evaluate.studies"
                )
    params = ev.get("params")
    if params is not None and not isinstance(params, str):
        problems.append("evaluate.params: expected the path of a plant parameter file")
        params = None

    def scenario_spec(key: str, where: str) -> param_sets.Spec | None:
        study, _, sub = key.partition(".")
        if study not in studies:
            problems.append(f"{where}: {key!r} must be '<study>.<key>' of a study in evaluate.studies")
            return None
        spec = leaf_spec(reg[study].scenario_cls, sub)
        if spec is None:
            problems.append(f"{where}: {sub!r} is not a value of the {study} scenario")
        return spec

    scen_keys = []
    for key, raw in _table(tree, "scenario", problems).items():
        spec = scenario_spec(key, f"scenario.{key}")
        if spec is None:
            continue
        if spec.kind != "float":
            problems.append(f"scenario.{key}: only float values can vary; set the others in [evaluate.set]")
            continue
        d = _dimension(key, raw, spec, str(kind), f"scenario.{key}", problems)
        if d:
            dims.append(d)
            scen_keys.append(key)
    fixed = []
    table_set = ev.get("set", {})
    if not isinstance(table_set, dict):
        problems.append("evaluate.set: expected a table of '<study>.<key>' = value")
        table_set = {}
    for key, raw in table_set.items():
        if scenario_spec(key, f"evaluate.set.{key}") is not None:
            fixed.append((key, _frozen(raw)))
    if not dims and not problems:
        problems.append("parameters / scenario: nothing varies; name at least one dimension")
    if metrics and not problems:
        problems += _undeclared_metrics(metrics, fixed, reg)
    out = _table(tree, "output", problems)
    for k in out:
        if k != "folder":
            problems.append(f"output.{k}: unknown key; allowed: folder")
    folder = out.get("folder")
    if folder is not None and not isinstance(folder, str):
        problems.append("output.folder: expected a path")
    elif isinstance(folder, str) and not folder.strip():
        problems.append("output.folder: an empty path; name a folder ('.' for the working directory)")
    run = _table(tree, "run", problems)
    for k in run:
        if k != "workers":
            problems.append(f"run.{k}: unknown key; allowed: workers")
    workers = run.get("workers", 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        problems.append(f"run.workers: {workers!r}: expected an integer >= 1")
    if problems:
        raise ParameterError(problems, src)
    return SweepSpec(
        label=str(label), design=str(kind), n_points=n_points, seed=seed, dimensions=tuple(dims),
        scenario_keys=tuple(scen_keys), studies=tuple(studies), metrics=metrics, fixed=tuple(fixed),
        params=params, folder=folder, workers=int(workers), source=src,
    )  # fmt: skip


SHOWN_METRICS = 12  # declared metrics named in a message at most


def _undeclared_metrics(
    metrics: tuple[str, ...], fixed: list[tuple[str, Any]], reg: dict[str, Any]
) -> list[str]:
    """A problem for each ``<study>.<metric>`` that the study does not declare (``Study.metric_names``)
    under its scenario with the spec's fixed values; studies that declare none are not checked here."""
    from studies.study import declared_metrics, metric_declared

    problems = []
    for study in dict.fromkeys(m.split(".", 1)[0] for m in metrics):
        over = {k.split(".", 1)[1]: thawed(v) for k, v in fixed if k.split(".", 1)[0] == study}
        try:
            declared = declared_metrics(reg[study], reg[study].scenario(over))
        except ParameterError:
            continue  # the fixed values themselves are reported when the points run
        if declared is None:
            continue
        for m in metrics:
            name = m.split(".", 1)[1] if m.startswith(f"{study}.") else None
            if name is not None and not metric_declared(name, declared):
                close = difflib.get_close_matches(name, declared, n=3, cutoff=0.5)
                hint = f"closest: {', '.join(close)}; " if close else ""
                shown = ", ".join(declared[:SHOWN_METRICS]) + (
                    f" and {len(declared) - SHOWN_METRICS} more" if len(declared) > SHOWN_METRICS else "")
                problems.append(f"evaluate.metrics: {m!r} is not a metric of study {study} (with this spec's "
                                f"[evaluate.set]); {hint}its metrics: {shown}")  # fmt: skip
    return problems


def _frozen(v: Any) -> Any:
    """TOML value as a hashable one (arrays as tuples, tables as sorted item tuples)."""
    if isinstance(v, list):
        return tuple(_frozen(e) for e in v)
    if isinstance(v, dict):
        return tuple(sorted((k, _frozen(e)) for k, e in v.items()))
    return v


def thawed(v: Any) -> Any:
    """The inverse of :func:`_frozen` for arrays (what a scenario override takes)."""
    if isinstance(v, tuple):
        if v and all(isinstance(e, tuple) and len(e) == 2 and isinstance(e[0], str) for e in v):
            return {k: thawed(e) for k, e in v}
        return [thawed(e) for e in v]
    return v
