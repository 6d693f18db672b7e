"""Rig records: CSV files with the unit of every column in the header, one documented format per rig.

A record is a UTF-8 CSV file::

    # ceps-ctrl rig record: motor            <- comment lines start with '#'
    # k_load = 2000 N*m/rad                  <- a rig constant, where the format has some
    t [s],V [V],i_m [A],T_shaft [N*m]        <- header: every column "name [unit]"
    0,0,0,0
    1e-05,0.6,0.01,0.0005
    ...

Columns may come in any order; a unit may be any unit of the column's dimension
(``mN*m``, ``ms``, ``mm/s``) and is converted to SI. Columns that the format does
not name are ignored (said on stderr). Refused, each with a message naming what is
wrong: a missing or duplicated column, a header cell without a unit or with a unit
of the wrong dimension, a missing rig constant, a row with a missing, non-numeric or
NaN value, a time column that does not increase strictly, fewer rows than
:data:`MIN_ROWS`.

The formats (:data:`FORMATS`, ``ceps-ctrl identify RIG --describe`` prints them):

* ``friction`` - one friction contact: slip ``v`` [m/s], normal load ``N`` [N] and the
  friction force along the slip ``F`` [N] (a rotary contact of radius ``r``: ``v = r
  omega``, ``F = T / r``; a gear mesh: the slip along the tooth, the tooth normal load
  summed over the flanks and the tangential friction force). The coefficient is
  ``mu = F / N``. The static curve needs constant-speed plateaus in both directions;
  the presliding part needs speed steps or small-amplitude motion.
* ``motor`` - locked shaft: winding voltage ``V`` [V] (the bridge output), motor current
  ``i_m`` [A] and the shaft torque at the lock ``T_shaft`` [N m], through current (torque)
  steps.
* ``column-step`` - the power column of the column-steps study (input shaft on the
  torsion bar, motor and worm free, output shaft on a load spring to ground): torque on
  the input shaft ``T_in`` [N m] and the load-spring torque ``T_load`` [N m], from rest;
  constants ``k_load`` [N m/rad] and ``c_load`` [N m s/rad] of the load spring.
"""

from __future__ import annotations

import io
import math
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from ceps_ctrl.errors import CepsError
from ceps_ctrl.input_files import InputFileError, check_regular
from ceps_ctrl.progress import bar as progress_bar
from ceps_ctrl.results import atomic_write, available_memory, format_bytes
from ceps_ctrl.units import UnitProblem, to_si

MIN_ROWS = 10  # rows a record needs at least
LIST_AT_MOST = 5  # rows named in a message at most
BLOCK_ROWS = 50_000  # data rows parsed at a time (bounds the text held in memory)
SAMPLE_BYTES = 1 << 16  # bytes read to estimate the length of a row
# Memory of an identification per row and column of the record: 400 B, measured as the growth of
# the peak resident size of `identify motor` (4 columns) from 100 000 to 400 000 rows (1.5 kB per
# row: the arrays, the fit's data and Jacobian, the figures and tables of the record)
BYTES_PER_ROW_VALUE = 400
MEMORY_SHARE = 0.5  # share of the available memory an identification may take
PROGRESS_BYTES = 8 << 20  # files larger than this show a progress bar while read (about a second)
_CELL = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*$")
_CONST = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.+?)\s*$")


class DataError(CepsError):
    """A rig record cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True)
class Column:
    """A column (or rig constant) of a format: name, SI unit, meaning."""

    name: str
    unit: str
    doc: str

    def header(self) -> str:
        return f"{self.name} [{self.unit}]"


@dataclass(frozen=True)
class RigFormat:
    """The CSV format of one rig: its columns (``t`` first) and its constants."""

    rig: str
    doc: str
    columns: tuple[Column, ...]
    constants: tuple[Column, ...] = ()

    def describe(self) -> str:
        lines = [
            f"{self.rig}: {self.doc}",
            "  columns (header cells 'name [unit]', any unit of that dimension):",
        ]
        lines += [f"    {c.header():<24} {c.doc}" for c in self.columns]
        if self.constants:
            lines.append("  constants (comment lines '# name = value unit' before the header):")
            lines += [f"    {c.header():<24} {c.doc}" for c in self.constants]
        return "\n".join(lines)


T = Column("t", "s", "time, strictly increasing")
FORMATS = {
    "friction": RigFormat(
        "friction",
        "one friction contact at imposed slip (plateaus both ways, then steps or small motion)",
        (T, Column("v", "m/s", "slip velocity"), Column("N", "N", "normal load (> 0)"),
         Column("F", "N", "friction force along the slip")),
    ),
    "motor": RigFormat(
        "motor",
        "assist motor with its shaft locked, current (torque) steps",
        (T, Column("V", "V", "winding voltage (bridge output)"), Column("i_m", "A", "motor current"),
         Column("T_shaft", "N*m", "shaft torque at the lock")),
    ),
    "column-step": RigFormat(
        "column-step",
        "power column from rest: torque on the input shaft, output shaft on a load spring",
        (T, Column("T_in", "N*m", "torque applied to the input shaft"),
         Column("T_load", "N*m", "load-spring torque at the output shaft")),
        (Column("k_load", "N*m/rad", "load-spring stiffness"),
         Column("c_load", "N*m*s/rad", "load-spring damping"),
         Column("J_in", "kg*m^2", "inertia of the bench's input shaft (shaft, transducer, drive)")),
    ),
}  # fmt: skip


@dataclass
class Record:
    """A rig record in SI: ``t`` [s], each column by name, the rig constants."""

    source: str
    t: np.ndarray
    data: dict[str, np.ndarray]
    constants: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]


def _rows_text(rows: list[int]) -> str:
    shown = ", ".join(str(r) for r in rows[:LIST_AT_MOST])
    return shown + (f" and {len(rows) - LIST_AT_MOST} more" if len(rows) > LIST_AT_MOST else "")


def _decode(line: bytes, src: str, offset: int, lineno: int) -> str:
    """A line of the file as text; NUL bytes and bytes that are not UTF-8 are refused with their offset."""
    nul = line.find(b"\x00")
    if nul >= 0:
        raise DataError(f"{src}: a binary file, not a CSV text (NUL byte at offset {offset + nul})")
    try:
        return line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{src}: not a UTF-8 text file (byte 0x{line[exc.start]:02x} at offset "
                        f"{offset + exc.start}, line {lineno})") from None  # fmt: skip


def _parse_slow(lines: list[tuple[int, str]], names: list[str], factors: list[float], src: str,
                bad_rows: dict[str, list[int]]) -> np.ndarray:  # fmt: skip
    """The rows ``(line number, text)`` cell by cell: the exact message for a bad cell or row."""
    values = np.full((len(lines), len(names)), np.nan)
    for r, (lineno, ln) in enumerate(lines):
        parts = ln.split(",")
        if len(parts) != len(names):
            raise DataError(f"{src}: line {lineno}: {len(parts)} values, the header has {len(names)} columns")
        for j, part in enumerate(parts):
            if math.isnan(factors[j]):
                continue
            cell = part.strip()
            try:
                x = float(cell) if cell else math.nan
            except ValueError:
                raise DataError(
                    f"{src}: line {lineno}: column {names[j]!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(x):
                bad_rows.setdefault(names[j], []).append(lineno)
            values[r, j] = x * factors[j]
    return values


def _parse_block(lines: list[tuple[int, str]], names: list[str], factors: list[float], src: str,
                 bad_rows: dict[str, list[int]]) -> np.ndarray:  # fmt: skip
    """The rows of a block in SI: numpy's parser for the usual clean block, else cell by cell."""
    used = [j for j, f in enumerate(factors) if not math.isnan(f)]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # an empty block or a short row is a problem here, not a warning
            block = np.loadtxt(io.StringIO("\n".join(ln for _, ln in lines)), delimiter=",", ndmin=2,
                               usecols=used, comments=None)  # fmt: skip
        if block.shape == (len(lines), len(used)) and np.all(np.isfinite(block)):
            widths = {ln.count(",") for _, ln in lines}
            if widths == {len(names) - 1}:
                values = np.full((len(lines), len(names)), np.nan)
                values[:, used] = block * np.array([factors[j] for j in used])
                return values
    except (ValueError, UserWarning):
        pass
    return _parse_slow(lines, names, factors, src, bad_rows)


def estimated_bytes(path: str | Path, fmt: RigFormat) -> tuple[int, int]:
    """``(rows, bytes of memory)`` an identification from the record ``path`` needs, estimated [1, bytes].

    Rows from the file size and the length of its first lines; memory :data:`BYTES_PER_ROW_VALUE`
    per row and column of the format (measured, module docstring).
    """
    size = check_regular(path).st_size
    with open(path, "rb") as fh:
        head = fh.read(SAMPLE_BYTES)
    lines = [ln for ln in head.split(b"\n") if ln.strip() and not ln.lstrip().startswith(b"#")]
    per_line = (sum(len(ln) + 1 for ln in lines[1:]) / max(len(lines) - 1, 1)) if len(lines) > 1 else 1.0
    rows = int(size / max(per_line, 1.0))
    return rows, rows * len(fmt.columns) * BYTES_PER_ROW_VALUE


def check_memory(path: str | Path, fmt: RigFormat) -> None:
    """Refuse a record whose identification would need more memory than is available (with the sizes).

    Raises:
        DataError: the estimate (:func:`estimated_bytes`) exceeds :data:`MEMORY_SHARE` of the
            available memory; or the file is not a regular file.
    """
    src = str(path)
    try:
        rows, need = estimated_bytes(path, fmt)
    except InputFileError as exc:
        raise DataError(f"{src}: {exc}") from None
    free = available_memory()
    if free is not None and need > MEMORY_SHARE * free:
        size = format_bytes(Path(path).stat().st_size)
        fit = int(MEMORY_SHARE * free / (len(fmt.columns) * BYTES_PER_ROW_VALUE))
        raise DataError(
            f"{src}: {size}, about {rows:,} rows: identifying it needs about {format_bytes(need)} of memory, "
            f"more than {MEMORY_SHARE:.0%} of the {format_bytes(free)} available; at most about {fit:,} rows "
            "fit: cut the record or keep every k-th row before identifying"
        )


def read_record(path: str | Path, fmt: RigFormat, progress: bool = False) -> Record:
    """Read and check a rig record (module docstring); values converted to SI.

    The file is streamed: read in blocks of :data:`BLOCK_ROWS` rows (numpy's parser, cell by
    cell only for a block with a problem, for its message), with a progress bar by bytes on
    stderr when ``progress`` and the file is larger than :data:`PROGRESS_BYTES`; nothing is
    decimated.

    Raises:
        DataError: one message naming the file and what is wrong (line numbers are the file's).
    """
    path = Path(path)
    src = str(path)
    try:
        size = check_regular(path).st_size
        fh = open(path, "rb")  # noqa: SIM115 (closed below, after the streamed read)
    except (InputFileError, OSError) as exc:
        why = str(exc) if isinstance(exc, InputFileError) else f"cannot read ({exc.strerror})"
        raise DataError(f"{src}: {why}") from None
    show = progress and size > PROGRESS_BYTES
    with fh, progress_bar(size, f"reading {path.name}", "B", show, unit_scale=True) as bar:
        return _read(fh, fmt, src, bar)


def _read(fh: IO[bytes], fmt: RigFormat, src: str, bar: Any) -> Record:
    offset, lineno = 0, 0
    first = fh.read(4)
    if first.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DataError(f"{src}: a UTF-16 text file; save it as UTF-8 (records are UTF-8)")
    fh.seek(0)

    def next_line() -> str | None:
        nonlocal offset, lineno
        raw = fh.readline()
        if not raw:
            return None
        lineno += 1
        text = _decode(raw, src, offset, lineno)
        offset += len(raw)
        bar.update(len(raw))
        return text.removeprefix("\ufeff") if lineno == 1 else text

    consts: dict[str, float] = {}
    want_c = {c.name: c for c in fmt.constants}
    header = None
    while (ln := next_line()) is not None:
        if ln.lstrip().startswith("#") or not ln.strip():
            m = _CONST.match(ln.strip())
            if m and m.group(1) in want_c:
                c = want_c[m.group(1)]
                try:
                    consts[c.name] = to_si(m.group(2), c.unit)
                except UnitProblem as exc:
                    raise DataError(f"{src}: line {lineno}: constant {c.name}: {exc}") from None
            continue
        header = ln
        break
    for c in fmt.constants:
        if c.name not in consts:
            raise DataError(f"{src}: missing rig constant {c.name} ({c.doc}): add a line "
                            f"'# {c.name} = <value> {c.unit}' before the header")  # fmt: skip
    if header is None:
        raise DataError(f"{src}: no header line; the {fmt.rig} format starts with "
                        + ",".join(c.header() for c in fmt.columns))  # fmt: skip
    header_line = lineno
    names, factors = _header(header.rstrip("\r\n"), fmt, src, header_line)
    want = {c.name for c in fmt.columns}
    blocks: list[np.ndarray] = []
    rows: list[int] = []  # the file's line number of every data row, for messages
    bad_rows: dict[str, list[int]] = {}
    pending: list[tuple[int, str]] = []
    while True:
        ln = next_line()
        if ln is not None and ln.strip() and not ln.lstrip().startswith("#"):
            pending.append((lineno, ln.rstrip("\r\n")))
        if pending and (len(pending) >= BLOCK_ROWS or ln is None):
            blocks.append(_parse_block(pending, names, factors, src, bad_rows))
            rows += [n for n, _ in pending]
            pending = []
        if ln is None:
            break
    if bad_rows:
        where = "; ".join(f"column {n!r} at line(s) {_rows_text(r)}" for n, r in bad_rows.items())
        raise DataError(f"{src}: missing, NaN or infinite values ({where}); remove or repair those rows")
    if len(rows) < MIN_ROWS:
        raise DataError(f"{src}: {len(rows)} data rows; a record needs at least {MIN_ROWS}")
    values = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    col = {n: values[:, j].copy() for j, n in enumerate(names) if n in want}
    t = col["t"]
    dt = np.diff(t)
    if np.any(dt <= 0):
        r = int(np.argmax(dt <= 0)) + 1
        raise DataError(
            f"{src}: line {rows[r]}: time does not increase (t = {t[r]:.9g} s after {t[r - 1]:.9g} s); "
            "the time column must increase strictly"
        )
    return Record(src, t, {n: v for n, v in col.items() if n != "t"}, consts)


def _header(line: str, fmt: RigFormat, src: str, header_line: int) -> tuple[list[str], list[float]]:
    """Column names and SI factors (NaN: a column the format does not use) of the header line."""
    names: list[str] = []
    factors: list[float] = []
    want = {c.name: c for c in fmt.columns}
    for j, cell in enumerate(line.split(",")):
        m = _CELL.match(cell)
        if not m:
            raise DataError(
                f"{src}: line {header_line}: header cell {j + 1} {cell.strip()!r} is not 'name [unit]'"
            )
        name, unit = m.group(1), m.group(2)
        if name in names:
            raise DataError(f"{src}: line {header_line}: column {name!r} appears twice")
        names.append(name)
        if name not in want:
            factors.append(math.nan)
            continue
        exp = want[name]
        if unit is None or not unit.strip():
            raise DataError(f"{src}: line {header_line}: column {name!r} has no unit; write {exp.header()!r} "
                            "(or another unit of that dimension)")  # fmt: skip
        try:
            factors.append(to_si(f"1 {unit.strip()}", exp.unit))
        except UnitProblem as exc:
            raise DataError(
                f"{src}: line {header_line}: column {name!r} [{unit.strip()}]: wrong unit for "
                f"{exp.doc} (expected {exp.unit}): {exc}"
            ) from None
    missing = [c for c in fmt.columns if c.name not in names]
    if missing:
        raise DataError(
            f"{src}: missing column(s) {', '.join(c.header() + ' (' + c.doc + ')' for c in missing)}; "
            f"the {fmt.rig} format has " + ", ".join(c.header() for c in fmt.columns)
        )
    extra = [n for n in names if n not in want]
    if extra:
        print(
            f"note: {src}: ignored column(s) not in the {fmt.rig} format: {', '.join(extra)}", file=sys.stderr
        )
    return names, factors


def write_record(
    path: str | Path,
    fmt: RigFormat,
    t: np.ndarray,
    data: dict[str, np.ndarray],
    constants: dict[str, float] | None = None,
    comment: str = "",
) -> Path:
    """Write a record in ``fmt`` (SI units in the header), atomically."""
    lines = [f"# ceps-ctrl rig record: {fmt.rig}"]
    if comment:
        lines += [f"# {ln}" for ln in comment.splitlines()]
    for c in fmt.constants:
        lines.append(f"# {c.name} = {(constants or {})[c.name]:.10g} {c.unit}")
    lines.append(",".join(c.header() for c in fmt.columns))
    cols = [np.asarray(t, float)] + [np.asarray(data[c.name], float) for c in fmt.columns[1:]]
    block = np.column_stack(cols)
    lines += [",".join(f"{v:.10g}" for v in row) for row in block]
    return atomic_write(path, "\n".join(lines) + "\n")
