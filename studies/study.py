"""The study interface: a scenario (TOML, overridable) plus code that runs it and reports.

A study module (in :mod:`studies.standard` or :mod:`studies.linear`) defines a
module-level ``STUDY = Study(...)``; :func:`registry` finds them all, so a new
study needs no edit elsewhere. Running a study writes ``DIR/NAME/``: the figure
(PNG), the data (CSV) and ``metrics.json`` (numbers with units, the parameter
set and scenario used, versions).

Ownership: ``DIR/NAME/`` is the study's own folder. A run replaces it as a whole
(built in a temporary sibling, then swapped in atomically by
:func:`ceps_ctrl.results.replace_dir`: a crash leaves the old or the new result,
never half), so files of an earlier run that this run no longer writes go too.
A folder that holds anything the study did not write (a file not listed in its
``metrics.json``, a sub-folder) is refused before the study runs, naming those
entries: a study never deletes what it did not write.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import platform
import shutil
import sys
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError, ParameterError
from ceps_ctrl.results import atomic_write, dir_mode, remove_stale, replace_dir, temp_prefix, write_json

# entries of a foreign folder named in the refusal at most
LIST_AT_MOST = 10


@dataclass
class Metric:
    value: float
    unit: str
    doc: str = ""


@dataclass
class Table:
    """Columns of equal length, each with a unit, written as one CSV file."""

    columns: dict[str, np.ndarray]
    units: dict[str, str]

    def to_csv(self) -> str:
        names = list(self.columns)
        header = ",".join(f"{n} [{self.units[n]}]" for n in names)
        data = np.column_stack([np.asarray(self.columns[n], float) for n in names])
        return header + "\n" + "\n".join(",".join(f"{v:.10g}" for v in row) for row in data) + "\n"


@dataclass
class StudyResult:
    """What a study returns: figures (name -> matplotlib Figure), tables, metrics, text files
    (file name -> content, e.g. a Markdown table or a parameter TOML), and the JSON-able
    ``extra`` written into ``metrics.json`` beside the metrics."""

    figures: dict[str, Any] = field(default_factory=dict)
    tables: dict[str, Table] = field(default_factory=dict)
    metrics: dict[str, Metric] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    texts: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class StudyContext:
    """What a study's ``run`` receives."""

    plant: Any  # plant.parameters.CepsParams
    scenario: Any  # the study's scenario parameter object
    jobs: int = 1
    progress: bool = True
    law: Any = None  # controllers.base.AssistLaw in the loop (None: the shipped standard map)
    options: dict[str, Any] | None = None  # a study's command options (compare: the user's laws, Monte Carlo)

    def __post_init__(self) -> None:
        if self.law is None:
            from controllers import standard_map

            self.law = standard_map.law()


@dataclass(frozen=True)
class Study:
    """A named study: its scenario class and shipped defaults, and its ``run``."""

    name: str
    title: str
    scenario_cls: type
    scenario_file: str  # file name under studies/scenarios/
    run: Callable[[StudyContext], StudyResult]
    # analyses that design laws or sweep hundreds of points (compare, sensitivity) run on their
    # own; ``study all`` is the paper's tests and the linear and vehicle studies
    in_all: bool = True
    # the names of the metrics ``run`` returns under a scenario (fnmatch patterns allowed where a
    # name depends on something only the run knows); None: not declared. A sweep checks the
    # metrics it asks for against them before its first point (studies.sweep.spec).
    metric_names: Callable[[Any], Iterable[str]] | None = None

    def default_tree(self) -> dict[str, Any]:
        path = Path(str(resources.files("studies") / "scenarios" / self.scenario_file))
        return tomllib.loads(path.read_text())

    def scenario(self, overrides: Mapping[str, Any] | None = None) -> Any:
        tree = self.default_tree()
        for key, value in (overrides or {}).items():
            set_dotted(tree, key, value, self.name)
        return param_sets.load(self.scenario_cls, tree, f"scenario {self.name}")


def declared_metrics(study: Study, scenario: Any) -> list[str] | None:
    """The metric names (or fnmatch patterns) of ``study`` under ``scenario``; None if it declares none."""
    if study.metric_names is None:
        return None
    return list(study.metric_names(scenario))


def metric_declared(name: str, declared: Iterable[str]) -> bool:
    """Whether metric ``name`` is one of ``declared`` (names, or fnmatch patterns such as ``f_ring_*``)."""
    return any(name == d or fnmatchcase(name, d) for d in declared)


def undeclared(declared: Iterable[str], produced: Iterable[str]) -> tuple[list[str], list[str]]:
    """``(produced but not declared, declared names without a pattern that were not produced)``."""
    declared, produced = list(declared), list(produced)
    extra = [m for m in produced if not metric_declared(m, declared)]
    missing = [d for d in declared if not any(c in d for c in "*?[") and d not in produced]
    return extra, missing


def set_dotted(tree: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Set ``a.b.c = value`` in a nested dict; the key must exist already."""
    node = tree
    parts = key.split(".")
    for part in parts[:-1]:
        if not isinstance(node.get(part), dict):
            raise ParameterError([f"{key}: unknown key (no table {part!r})"], f"scenario {where}")
        node = node[part]
    if parts[-1] not in node:
        allowed = ", ".join(sorted(node))
        raise ParameterError([f"{key}: unknown key; allowed here: {allowed}"], f"scenario {where}")
    node[parts[-1]] = value


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax when it parses ("3", "[1, 2]"), else the bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items: list[str], flag: str = "--set") -> dict[str, Any]:
    """``["a.b=3", "c=x"]`` -> ``{"a.b": 3, "c": "x"}`` (values by :func:`parse_value`).

    Raises:
        CepsError: an item without ``=`` or with an empty key.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise CepsError(f"{flag} {item!r}: expected KEY=VALUE")
        out[key.strip()] = parse_value(value.strip())
    return out


def registry() -> dict[str, Study]:
    """All studies: every module-level ``STUDY`` in the sub-packages of :mod:`studies`.

    A new study (or a new package of studies) needs no edit elsewhere.
    """
    import studies

    out: dict[str, Study] = {}
    for pkg in pkgutil.iter_modules(studies.__path__):
        if not pkg.ispkg:
            continue
        sub = importlib.import_module(f"studies.{pkg.name}")
        for info in pkgutil.iter_modules(sub.__path__):
            mod = importlib.import_module(f"studies.{pkg.name}.{info.name}")
            study = getattr(mod, "STUDY", None)
            if isinstance(study, Study):
                out[study.name] = study
    return dict(sorted(out.items()))


def versions() -> dict[str, str]:
    import casadi
    import control
    import scipy

    from studies import __version__

    return {
        "ceps_ctrl": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "control": control.__version__,
    }


def own_files(folder: Path, name: str) -> set[str]:
    """Names in ``folder`` that a run of study ``name`` wrote (from its ``metrics.json``)."""
    try:
        meta = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(meta, dict) or meta.get("study") != name:
        return set()
    files = meta.get("files")
    if isinstance(files, list):
        listed = {f for f in files if isinstance(f, str) and "/" not in f and f not in ("", ".", "..")}
    else:  # written before the list was kept: figures and tables
        listed = {p.name for p in folder.glob("*") if p.suffix in (".png", ".csv") and p.is_file()}
    return listed | {"metrics.json"}


def check_result_folder(out_dir: Path, name: str) -> None:
    """Refuse ``out_dir/name`` when it is a file or holds entries study ``name`` did not write."""
    folder = Path(out_dir) / name
    if not folder.exists() and not folder.is_symlink():
        return
    if not folder.is_dir() or folder.is_symlink():
        raise CepsError(f"{folder} is in the way: study {name} writes a folder there; move it away")
    own = own_files(folder, name)
    foreign = sorted(
        p.name + ("/" if p.is_dir() else "") for p in folder.iterdir() if p.name not in own or p.is_dir()
    )
    if foreign:
        shown = ", ".join(foreign[:LIST_AT_MOST]) + (
            f" and {len(foreign) - LIST_AT_MOST} more" if len(foreign) > LIST_AT_MOST else ""
        )
        raise CepsError(
            f"{folder} holds files that study {name} did not write: {shown}; a study replaces its "
            "whole folder, so move them away or choose another --out"
        )


def write_result(
    study: Study, ctx: StudyContext, result: StudyResult, out_dir: Path, params_source: str
) -> Path:
    """Write ``out_dir/NAME/``: built in a temporary sibling folder, then swapped in atomically.

    Raises:
        CepsError: ``out_dir/NAME`` holds files the study did not write (see
            :func:`check_result_folder`), or a write failed (no permission, full disk);
            the old result is then left as it was.
    """
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    final = out_dir / study.name
    check_result_folder(out_dir, study.name)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        remove_stale(out_dir, [study.name])  # left by a run that was killed
        tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(study.name), dir=out_dir))
        os.chmod(tmp, dir_mode())
    except OSError as exc:
        raise CepsError(f"cannot write to {out_dir}: {exc.strerror}") from None
    try:
        files = []
        for name, fig in result.figures.items():
            fig.savefig(tmp / f"{name}.png", dpi=120, bbox_inches="tight")
            plt.close(fig)
            files.append(f"{name}.png")
        # the folder's record of its files is metrics.json (own_files), not the shared manifest
        for name, table in result.tables.items():
            atomic_write(tmp / f"{name}.csv", table.to_csv(), claim=False)
            files.append(f"{name}.csv")
        for name, text in result.texts.items():
            atomic_write(tmp / name, text, claim=False)
            files.append(name)
        meta = {
            "study": study.name,
            "title": study.title,
            "metrics": {
                k: {"value": m.value, "unit": m.unit, "doc": m.doc} for k, m in result.metrics.items()
            },
            "notes": result.notes,
            **result.extra,
            "scenario": param_sets.describe(ctx.scenario),
            "parameter_set": {"source": params_source, "values": param_sets.describe(ctx.plant)},
            "versions": versions(),
            "command": " ".join(sys.argv),
            "files": sorted(files),
        }
        write_json(tmp / "metrics.json", meta, claim=False)
        check_result_folder(out_dir, study.name)  # again: files may have appeared while it ran
        replace_dir(tmp, final)
        return final
    except OSError as exc:
        raise CepsError(f"cannot write {final}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def load_metrics(folder: Path) -> dict[str, Any]:
    return json.loads((Path(folder) / "metrics.json").read_text())
