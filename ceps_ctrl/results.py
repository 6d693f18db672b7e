"""Named time series and their files: CSV data plus JSON metadata, written atomically."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl.errors import SignalError


@dataclass
class TimeSeries:
    """Signals sampled on a common time grid ``t`` [s]; every signal has a unit."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    meta: dict[str, Any] = field(default_factory=dict)
    final_state: dict[str, float] = field(default_factory=dict)
    states: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise SignalError(name, "signal", list(self.signals)) from None

    def names(self) -> list[str]:
        return list(self.signals)

    def write(self, folder: str | Path, stem: str, columns: list[str] | None = None) -> tuple[Path, Path]:
        """Write ``stem.csv`` (header ``name [unit]``) and ``stem.json`` (metadata) atomically."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        cols = columns or self.names()
        header = ",".join(["t [s]"] + [f"{c} [{self.units[c]}]" for c in cols])
        data = np.column_stack([self.t] + [self[c] for c in cols])
        lines = [header] + [",".join(f"{v:.10g}" for v in row) for row in data]
        csv = atomic_write(folder / f"{stem}.csv", "\n".join(lines) + "\n")
        meta = dict(self.meta)
        meta["columns"] = {c: self.units[c] for c in cols}
        js = atomic_write(folder / f"{stem}.json", json.dumps(meta, indent=2, default=_json_default) + "\n")
        return csv, js


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_write(path: str | Path, text: str | bytes) -> Path:
    """Write ``path`` via a temporary file in the same folder and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(text, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(path: str | Path, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return atomic_write(path, json.dumps(obj, indent=2, default=_json_default) + "\n")
