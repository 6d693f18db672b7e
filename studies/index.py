"""An index page (Markdown) of a run of studies: run time, parameter set, figures, headline metrics.

Each study's headline metrics are the ones its module names in ``HEADLINE`` (metric keys
or :func:`fnmatch.fnmatch` patterns, in order); a study that names none shows its first
``FIRST_METRICS`` metrics. Every metric is listed with its value, unit and meaning; all
of them are in the study's ``metrics.json``. The study's notes follow its table.
"""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Sequence
from datetime import datetime
from fnmatch import fnmatch
from pathlib import Path
from typing import Any

from ceps_ctrl.results import atomic_write
from studies.study import load_metrics

TITLE = "# ceps-ctrl studies"
FIRST_METRICS = 8  # metrics shown for a study without HEADLINE


def is_index_page(path: Path) -> bool:
    """Whether ``path`` starts with this program's index title (a page of a run that kept no manifest)."""
    try:
        with open(path, errors="replace") as fh:
            return fh.readline().rstrip("\n") == TITLE
    except OSError:
        return False


def headline_patterns(name: str) -> tuple[str, ...] | None:
    """The ``HEADLINE`` of study ``name``'s module (None: it names none, or the study is unknown)."""
    from studies.study import registry

    study = registry().get(name)
    if study is None:
        return None
    mod = importlib.import_module(study.run.__module__)
    head = getattr(mod, "HEADLINE", None)
    return tuple(head) if head else None


def headline(name: str, metrics: dict[str, Any]) -> tuple[list[str], int]:
    """``(keys shown, number of metrics not shown)`` for study ``name``."""
    pats = headline_patterns(name)
    if pats is None:
        keys = list(metrics)[:FIRST_METRICS]
    else:
        keys = []
        for pat in pats:
            keys += [k for k in metrics if fnmatch(k, pat) and k not in keys]
    return keys, len(metrics) - len(keys)


def _value(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def _cell(text: str) -> str:
    """Text for a Markdown table cell: a ``|`` would end the cell."""
    return str(text).replace("|", "\\|")


def _file_id(path: str) -> str:
    try:
        return "sha256 " + hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]
    except OSError:
        return "not readable now"


def write_index(out: Path, runs: Sequence[Any], seconds: float | None = None) -> Path:
    """Write ``out/index.md`` for the studies written in ``runs`` (folders, or objects with
    ``folder`` and ``seconds`` [s]); ``seconds`` is the run time of the whole run [s]."""
    items = [(Path(getattr(r, "folder", r)), getattr(r, "seconds", None)) for r in runs]
    metas = [(folder, secs, load_metrics(folder)) for folder, secs in items]
    lines = [TITLE, ""]
    when = datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    total = f"{seconds:.0f} s" if seconds is not None else "not measured"
    lines.append(f"Run of {len(metas)} studies, {when}; run time {total}.")
    lines.append("")
    sources = sorted({m["parameter_set"]["source"] for _, _, m in metas})
    for src in sources:
        lines.append(f"Parameter set: `{src}` ({_file_id(src)}).")
    if metas:
        v = metas[0][2].get("versions", {})
        lines.append("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".")
    lines.append("")
    lines += ["| study | run time [s] | figures |", "|---|---|---|"]
    for folder, secs, meta in metas:
        figs = ", ".join(p.stem for p in sorted(folder.glob("*.png")))
        t = f"{secs:.1f}" if secs is not None else ""
        lines.append(f"| [{meta['study']}](#{meta['study']}) | {t} | {figs} |")
    lines.append("")
    for folder, secs, meta in metas:
        lines += [f'<a id="{meta["study"]}"></a>', f"## {meta['title']} (`{meta['study']}`)", ""]
        if secs is not None:
            lines += [f"Run time {secs:.1f} s.", ""]
        for png in sorted(folder.glob("*.png")):
            lines += [f"![{png.stem}]({folder.name}/{png.name})", ""]
        keys, rest = headline(meta["study"], meta["metrics"])
        lines += ["| headline metric | value | unit | meaning |", "|---|---|---|---|"]
        for k in keys:
            m = meta["metrics"][k]
            cells = (_cell(k), _value(m["value"]), _cell(m["unit"]), _cell(m.get("doc", "")))
            lines.append("| " + " | ".join(cells) + " |")
        if rest:
            lines += ["", f"{rest} more metrics in [{folder.name}/metrics.json]({folder.name}/metrics.json)."]
        notes = meta.get("notes") or []
        if notes:
            lines += ["", "Notes:", ""] + [f"- {n}" for n in notes]
        lines.append("")
    return atomic_write(Path(out) / "index.md", "\n".join(lines), owned=is_index_page)
