"""The on-disk record of a sweep: a manifest, a per-point log and a table, so a sweep resumes.

Files in the sweep's folder ``OUT``:

* ``sweep.json`` - the manifest: label, the evaluator's fingerprint and every point
  (id, index, values), written once (atomically) when the sweep starts.
* ``results.jsonl`` - one JSON object per evaluated point, appended and synced to disk
  as each point finishes: ``id``, ``index``, ``point`` (the values), ``status``
  (``"ok"`` or ``"failed"``), ``error`` (the failure's text, else ``""``),
  ``result`` (what the evaluator returned), ``warnings`` (their texts), ``wall_s`` [s]
  and ``worker`` (host and process). It is the authoritative record.
* ``results.csv`` - the same as a table (one row per point, latest record of each),
  rewritten atomically when the sweep ends or stops, and while it runs at most every
  :data:`TABLE_EVERY` seconds (a rewrite costs the whole table: after every point, a sweep
  of many short points would spend its time rewriting it): ``point_id``, ``status``, the
  point's values, the results, ``error``, ``warnings``, ``wall_s``.

A write that fails (a full disk) stops the sweep with one message; every point recorded
before it stays in the log, and running the same command again resumes from there.

Resume: a sweep started on a folder whose manifest names the same label, fingerprint
and points skips every point the log holds (a failed point too, unless it is retried)
and appends the rest. A last log line cut off by a crash is dropped and its point runs
again, so no point is lost or counted twice. A manifest of a different sweep is refused.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import atomic_write, check_output_dir, json_text

MANIFEST = "sweep.json"
LOG = "results.jsonl"
TABLE = "results.csv"
FORMAT = 1  # version of the folder layout
RESERVED = ("point_id", "status", "error", "warnings", "wall_s")
TABLE_EVERY = 10.0  # [s] least time between two rewrites of results.csv while the sweep runs

Value = float | int | str | bool


def point_id(index: int, point: Mapping[str, Value]) -> str:
    """Id of a point: its index and a short hash of its values (``00012-3fa2c1d0``)."""
    text = json.dumps(dict(point), sort_keys=True)
    return f"{index:05d}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"


def point_count(points: Any) -> int:
    """How many points ``points`` holds: its ``n_points`` (a lazy design, which may be too many for
    ``len``) or ``len``; without either, refused.

    Raises:
        CepsError: not a sized collection of points.
    """
    n = getattr(points, "n_points", None)
    if isinstance(n, int):
        return n
    sized = isinstance(points, Iterable) and hasattr(points, "__len__")
    if isinstance(points, (str, bytes, Mapping)) or not sized:
        raise CepsError("sweep points: expected a list (or a sized iterable) of dicts, one per point")
    return len(points)


def check_points(
    points: Iterable[Mapping[str, Any]], budget: Callable[[int, list[str]], Any] | None = None
) -> list[dict[str, Value]]:
    """The points as plain dicts of floats/ints/strings/bools; anything else is refused.

    ``points``: a list, or any iterable with a known length (:func:`point_count`; a lazy
    design builds its points only here). ``budget(n, keys)`` is called once before the
    points are built (with the design's ``point_keys`` where it has them, else the keys of
    the first point) and may refuse the sweep.

    Raises:
        CepsError: not a sized collection of dicts, an empty one, a key that is not a string
            or is reserved, or a value that is not a finite number or a string.
    """
    n = point_count(points)
    if not n:
        raise CepsError("sweep points: the list is empty; a sweep needs at least one point")
    keys = getattr(points, "point_keys", None)
    if budget is not None and keys is not None:
        budget(n, list(keys))
        budget = None
    out = []
    for i, pt in enumerate(points):
        if not isinstance(pt, Mapping):
            raise CepsError(f"sweep point {i}: expected a dict of parameter values, got {type(pt).__name__}")
        clean: dict[str, Value] = {}
        for k, v in pt.items():
            if not isinstance(k, str) or not k:
                raise CepsError(f"sweep point {i}: key {k!r} must be a non-empty string")
            if k in RESERVED:
                raise CepsError(f"sweep point {i}: key {k!r} is reserved ({', '.join(RESERVED)})")
            clean[k] = _value(v, f"sweep point {i}: {k}")
        if budget is not None:
            budget(n, list(clean))
            budget = None
        out.append(clean)
    if len(out) != n:
        raise CepsError(f"sweep points: {len(out)} points came, their length said {n}")
    return out


def _value(v: Any, where: str) -> Value:
    if isinstance(v, (bool, str)):
        return v
    if isinstance(v, int):
        return int(v)
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise CepsError(f"{where}: {v!r} is neither a number nor a string") from None
    if x != x or x in (float("inf"), float("-inf")):
        raise CepsError(f"{where}: {v!r} is not finite")
    return x


def clean_result(result: Any, point: Mapping[str, Value]) -> dict[str, Value | None]:
    """An evaluator's return value as a flat dict (NaN kept as None); raise ValueError otherwise."""
    if not isinstance(result, Mapping):
        raise ValueError(f"the evaluator returned {type(result).__name__}, not a dict of results")
    out: dict[str, Value | None] = {}
    for k, v in result.items():
        if not isinstance(k, str) or not k:
            raise ValueError(f"result key {k!r} must be a non-empty string")
        if k in RESERVED or k in point:
            raise ValueError(f"result key {k!r} clashes with a reserved column or a point key")
        if isinstance(v, (bool, str)) or v is None:
            out[k] = v
            continue
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"result {k!r} = {v!r} is neither a number nor a string") from None
        out[k] = None if x != x else x
    return out


@dataclass
class SweepResult:
    """What a sweep produced: one row per point (latest record), in point order.

    Attributes:
        rows: per point ``{"point_id", "status", **point, **result, "error", "warnings", "wall_s"}``.
        folder: the sweep's folder; ``table`` its ``results.csv``, ``log`` its ``results.jsonl``.
        resumed: points that were already recorded when this run started.
    """

    rows: list[dict[str, Any]]
    folder: Path
    resumed: int = 0
    label: str = ""

    @property
    def table(self) -> Path:
        return self.folder / TABLE

    @property
    def log(self) -> Path:
        return self.folder / LOG

    @property
    def ok(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "ok"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]

    def column(self, name: str) -> list[Any]:
        """Values of one column over all rows (None where a row lacks it)."""
        return [r.get(name) for r in self.rows]


@dataclass
class SweepStore:
    """The folder of one sweep (module docstring)."""

    folder: Path
    label: str
    fingerprint: str
    points: list[dict[str, Value]]
    ids: list[str] = field(default_factory=list)
    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    resumed: int = 0
    table_at: float = -math.inf  # time.monotonic() of the last rewrite of results.csv [s]

    @classmethod
    def open(
        cls, folder: str | Path, label: str, fingerprint: str, points: list[dict[str, Value]]
    ) -> SweepStore:
        """Create the sweep's folder and manifest, or resume the sweep recorded there.

        Raises:
            CepsError: the folder cannot be written, or holds another sweep or a log
                without a manifest, or a log line in the middle that does not parse.
        """
        folder = Path(folder)
        check_output_dir(folder, "sweep output folder")
        st = cls(folder, label, fingerprint, points, [point_id(i, p) for i, p in enumerate(points)])
        man = folder / MANIFEST
        if man.exists():
            st._check_manifest(man)
            st.records = st._read_log()
            st.resumed = sum(1 for i in st.ids if i in st.records)
        else:
            # the manifest is the sweep's record of its files: without it, any file of theirs is the user's
            foreign = [n for n in (LOG, TABLE) if (folder / n).exists() or (folder / n).is_symlink()]
            if foreign:
                raise CepsError(
                    f"{folder} holds {', '.join(foreign)} without {MANIFEST}: not a sweep folder this "
                    "program wrote, and a sweep would replace them; choose another folder or move them away"
                )
            atomic_write(man, json_text(st._manifest()), claim=False)
        return st

    def _manifest(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "label": self.label,
            "fingerprint": self.fingerprint,
            "points": [
                {"id": i, "index": k, "point": p}
                for k, (i, p) in enumerate(zip(self.ids, self.points, strict=True))
            ],
        }

    def _check_manifest(self, man: Path) -> None:
        try:
            old = json.loads(man.read_text())
        except (OSError, ValueError) as exc:
            raise CepsError(f"{man}: cannot read the sweep manifest ({exc}); choose another folder") from None
        if not isinstance(old, dict) or old.get("format") != FORMAT:
            raise CepsError(f"{man} is not a sweep manifest this program wrote; choose another folder")
        why = []
        if old.get("label") != self.label:
            why.append(f"label {old.get('label')!r}, not {self.label!r}")
        if old.get("fingerprint") != self.fingerprint:
            why.append("another evaluation (studies, metrics or their settings differ)")
        old_ids = [e.get("id") for e in old.get("points", []) if isinstance(e, dict)]
        if old_ids != self.ids:
            why.append(f"{len(old_ids)} other points (this sweep has {len(self.ids)})")
        if why:
            raise CepsError(
                f"{self.folder} holds a different sweep ({'; '.join(why)}); resume needs the same spec: "
                "choose another output folder or remove that one"
            )

    def _read_log(self) -> dict[str, dict[str, Any]]:
        """The records of the log, read line by line (a long log is not held twice in memory).

        A last line cut off by a crash is removed (its point runs again); a complete last
        record without its newline gets one.
        """
        path = self.folder / LOG
        if not path.exists():
            return {}
        ids = set(self.ids)
        records: dict[str, dict[str, Any]] = {}
        good_end = 0
        cut = False
        with open(path, "rb") as fh:
            n = 0
            for line in fh:
                n += 1
                if not line.strip():
                    good_end += len(line)
                    continue
                try:
                    rec = json.loads(line)
                    if not isinstance(rec, dict) or rec.get("id") not in ids:
                        raise ValueError("not a record of this sweep")
                except ValueError as exc:
                    if not line.endswith(b"\n") and not fh.read(1):  # the last line, cut off: runs again
                        cut = True
                        break
                    raise CepsError(
                        f"{path}: line {n} is not a sweep record ({exc}); the log is damaged"
                    ) from None
                records[rec["id"]] = rec
                good_end += len(line)
                if not line.endswith(b"\n"):  # complete JSON but no newline: finish the line
                    with open(path, "ab") as out:
                        out.write(b"\n")
                    good_end += 1
        if cut:
            with open(path, "r+b") as fh:
                fh.truncate(good_end)
        return records

    def pending(self, retry_failed: bool = False) -> list[tuple[str, int, dict[str, Value]]]:
        """``(id, index, point)`` of the points still to evaluate, in order."""
        out = []
        for k, (i, p) in enumerate(zip(self.ids, self.points, strict=True)):
            rec = self.records.get(i)
            if rec is None or (retry_failed and rec.get("status") == "failed"):
                out.append((i, k, p))
        return out

    def append(self, record: dict[str, Any]) -> None:
        """Append one point's record to the log (synced to disk); refresh the table now and then.

        Raises:
            CepsError: the record cannot be written (a full disk): the message says how many
                points are recorded and that the same command resumes.
        """
        line = json.dumps(record, allow_nan=False) + "\n"
        try:
            with open(self.folder / LOG, "a", encoding="utf-8") as fh:
                fh.write(line)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            # a line cut off here is dropped when the sweep resumes (_read_log): its point runs again
            raise CepsError(self.stopped(f"cannot record point {record['id']} in {self.folder / LOG}: "
                                         f"{exc.strerror or exc}")) from None  # fmt: skip
        self.records[record["id"]] = record
        if time.monotonic() - self.table_at >= TABLE_EVERY:
            try:
                self.write_table()
            except CepsError as exc:
                raise CepsError(self.stopped(str(exc))) from None

    def stopped(self, why: str) -> str:
        """``why``, then what is kept: the points recorded in the log and how to resume."""
        done = sum(1 for i in self.ids if i in self.records)
        return (f"{why}; the sweep stopped with {done} of {len(self.ids)} points recorded in "
                f"{self.folder / LOG}; free the space and run the same command again to resume")  # fmt: skip

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for i in self.ids:
            rec = self.records.get(i)
            if rec is None:
                continue
            row: dict[str, Any] = {"point_id": i, "status": rec["status"]}
            row.update(rec.get("point", {}))
            row.update(rec.get("result", {}))
            row["error"] = rec.get("error", "")
            row["warnings"] = " | ".join(rec.get("warnings", []))
            row["wall_s"] = rec.get("wall_s")
            out.append(row)
        return out

    def write_table(self) -> Path:
        """Rewrite ``results.csv`` (atomically) from the records."""
        self.table_at = time.monotonic()
        rows = self.rows()
        cols: dict[str, None] = dict.fromkeys(["point_id", "status"])
        for p in self.points[:1]:
            cols.update(dict.fromkeys(p))
        for r in rows:
            cols.update(dict.fromkeys(k for k in r if k not in ("error", "warnings", "wall_s")))
        cols.update(dict.fromkeys(["error", "warnings", "wall_s"]))
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(cols), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(
                {k: ("" if v is None else (f"{v:.10g}" if isinstance(v, float) else v)) for k, v in r.items()}
            )
        return atomic_write(self.folder / TABLE, buf.getvalue(), claim=False)

    def result(self) -> SweepResult:
        return SweepResult(self.rows(), self.folder, self.resumed, self.label)
