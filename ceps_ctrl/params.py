"""Parameter sets: frozen dataclasses whose fields carry unit, meaning and range.

A parameter class is an ordinary frozen dataclass whose leaf fields are declared
with :func:`param` (a float in an SI unit), :func:`int_param` or :func:`choice`,
and whose other fields are nested parameter classes. :func:`load` turns a TOML
tree into such an object, checking every key; :func:`flatten` gives the float
leaves in a fixed order (the CasADi parameter vector); :func:`symbolic` builds the
same tree with CasADi symbols as leaves, so model code reads ``p.worm.lead``
whether it is evaluated or built symbolically.

Design note: no field has a default. A parameter set names every value, so a
missing key is an error and never a silent default.

Two kinds of range: the hard bounds (``gt``, ``ge``, ``lt``, ``le``) say what is
physically possible, and a value outside them is an error. The plausible range
(``typical=(lo, hi)``, inclusive, SI) says what a passenger-car C-EPS has; a value
outside it loads, with a :class:`~ceps_ctrl.errors.PlausibilityWarning` naming the
key (``worm.r_wg = 11 m`` is a typo, not a worm).
"""

from __future__ import annotations

import dataclasses
import itertools
import re
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import casadi as ca

from ceps_ctrl.errors import ParameterError, PlausibilityWarning
from ceps_ctrl.units import UnitProblem, format_si, to_si

T = TypeVar("T")


@dataclass(frozen=True)
class Spec:
    """What a leaf field means: SI unit, meaning and allowed range.

    Attributes:
        unit: SI unit as a pint expression ("1" for dimensionless).
        doc: meaning in a few words.
        gt, ge, lt, le: bounds (strict/inclusive), None where unbounded.
        kind: "float", "int", "array" or "choice".
        choices: allowed strings for kind "choice".
        typical: plausible range ``(lo, hi)`` in SI (inclusive) of a passenger-car C-EPS,
            None where not declared; outside it a value loads with a warning.
        ndim: number of dimensions of an "array" field, None when not fixed.
    """

    unit: str
    doc: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    kind: str = "float"
    choices: tuple[str, ...] = ()
    typical: tuple[float, float] | None = None
    ndim: int | None = None

    def __post_init__(self) -> None:
        if self.typical is not None:
            lo, hi = self.typical
            if not lo <= hi or self.check(lo) or self.check(hi):
                raise ValueError(f"typical range {self.typical} of {self.doc!r} is empty or not allowed")

    def range_text(self) -> str:
        parts = []
        if self.gt is not None:
            parts.append(f"> {self.gt:g}")
        if self.ge is not None:
            parts.append(f">= {self.ge:g}")
        if self.lt is not None:
            parts.append(f"< {self.lt:g}")
        if self.le is not None:
            parts.append(f"<= {self.le:g}")
        return " and ".join(parts) if parts else "any finite value"

    def check(self, v: float) -> str | None:
        """Return a problem text when ``v`` is out of range, else None."""
        bad = (
            (self.gt is not None and not v > self.gt)
            or (self.ge is not None and not v >= self.ge)
            or (self.lt is not None and not v < self.lt)
            or (self.le is not None and not v <= self.le)
        )
        if bad:
            u = "" if self.unit == "1" else f" {self.unit}"  # a pure number carries no unit text
            return f"{v:g}{u} is out of range: allowed {self.range_text()}{u}"
        return None

    def plausible(self, v: float) -> bool:
        """Whether ``v`` lies in the plausible range (always, where none is declared)."""
        return self.typical is None or self.typical[0] <= v <= self.typical[1]

    def show(self, v: float) -> str:
        """``v`` as readable text in the field's unit ("11 mm", "10 deg", "0.07")."""
        return str(int(v)) if self.kind == "int" else format_si(v, self.unit)

    def typical_text(self) -> str:
        assert self.typical is not None
        return f"{self.show(self.typical[0])} .. {self.show(self.typical[1])}"


def param(
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    typical: tuple[float, float] | None = None,
) -> Any:
    """A float field in SI unit ``unit`` with meaning ``doc``, hard bounds and plausible range."""
    return dataclasses.field(metadata={"spec": Spec(unit, doc, gt, ge, lt, le, typical=typical)})


def array_param(
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    typical: tuple[float, float] | None = None,
    ndim: int | None = None,
) -> Any:
    """An array of floats in SI unit ``unit`` (a TOML array, possibly nested, rectangular).

    Written as a bare array (SI) or as ``{unit = "km/h", values = [...]}``. Its shape
    is structural: a model built for one shape serves every set of that shape.
    Bounds and ``typical`` apply to every element; ``ndim`` fixes the number of dimensions.
    """
    spec = Spec(unit, doc, gt=gt, ge=ge, kind="array", typical=typical, ndim=ndim)
    return dataclasses.field(metadata={"spec": spec})


def int_param(
    doc: str, *, ge: float | None = None, le: float | None = None, typical: tuple[float, float] | None = None
) -> Any:
    """An integer field (not part of the model's float parameter vector)."""
    return dataclasses.field(metadata={"spec": Spec("1", doc, ge=ge, le=le, kind="int", typical=typical)})


def choice(doc: str, choices: tuple[str, ...]) -> Any:
    """A string field restricted to ``choices``."""
    return dataclasses.field(metadata={"spec": Spec("", doc, kind="choice", choices=choices)})


def names(doc: str, choices: tuple[str, ...] | Callable[[], tuple[str, ...]]) -> Any:
    """A non-empty list of distinct strings, each one of ``choices`` (a tuple in the object).

    ``choices`` may be a function returning them, asked when a file is loaded (a registry that
    grows at run time, such as the assist laws').
    """
    if callable(choices):
        return dataclasses.field(metadata={"spec": Spec("", doc, kind="names"), "choices": choices})
    return dataclasses.field(metadata={"spec": Spec("", doc, kind="names", choices=choices)})


def spec_of(f: dataclasses.Field) -> Spec | None:
    return f.metadata.get("spec")


def _is_group(f: dataclasses.Field) -> bool:
    return spec_of(f) is None


def _field_type(cls: type, f: dataclasses.Field) -> type:
    import typing

    hints = typing.get_type_hints(cls)
    return hints[f.name]


def load(cls: type[T], tree: dict[str, Any], source: str = "", *, plausibility: bool = True) -> T:
    """Build a parameter object of class ``cls`` from a (TOML) tree.

    Every problem (unknown key, missing key, wrong unit, NaN, out of range, ragged
    array, a failed cross-field rule) is collected and raised together as one
    :class:`ParameterError`, one line per problem naming the dotted key. A class's
    ``validate()`` (cross-field rules) runs only when its fields passed their own
    checks, so a rule never sees a value that is already known to be wrong.

    When the set loads, every value outside its plausible range gives one
    :class:`PlausibilityWarning` (unless ``plausibility`` is False).
    """
    problems: list[str] = []
    notes: list[PlausibilityWarning] = []
    wrong = _wrong_kind(cls, tree)
    if wrong:
        raise ParameterError([wrong], source)
    obj = _load(cls, tree, "", problems, notes)
    if problems:
        raise ParameterError(problems, source)
    assert obj is not None
    if plausibility:
        for w in notes:
            w.source = source
            warnings.warn(w, stacklevel=2)
    return obj


# parameter classes -> what a user calls a file of that class ("plant parameter set")
_KINDS: dict[type, str] = {}
SHOWN_KEYS = 4  # top-level keys named in a wrong-kind message at most


def register_kind(cls: type, what: str) -> None:
    """Name the kind of file that holds a ``cls`` (e.g. "plant parameter set").

    :func:`load` uses the registered kinds to say which kind of file a tree looks like
    when it is given where another kind is expected (a plant set given as a scenario).
    """
    _KINDS[cls] = what


def kind_of(cls: type) -> str:
    """The registered name of the kind of file holding a ``cls`` (else the class name)."""
    return _KINDS.get(cls, cls.__name__)


def _keys_text(keys: list[str]) -> str:
    shown = ", ".join(keys[:SHOWN_KEYS])
    return shown + (f" and {len(keys) - SHOWN_KEYS} more" if len(keys) > SHOWN_KEYS else "")


def _wrong_kind(cls: type, tree: Any) -> str | None:
    """One line when most top-level keys of ``tree`` are not fields of ``cls`` (another kind of file).

    It names the registered kind whose fields the keys are, where one holds at least half
    of them; else it lists the keys and the fields ``cls`` has. None when the keys mostly fit.
    """
    if not isinstance(tree, dict) or not tree or not dataclasses.is_dataclass(cls):
        return None
    keys = list(tree)
    fields = [f.name for f in dataclasses.fields(cls)]
    if 2 * sum(k in fields for k in keys) >= len(keys):
        return None
    best, score = None, 0
    for other, what in _KINDS.items():
        if other is cls:
            continue
        n = sum(k in {f.name for f in dataclasses.fields(other)} for k in keys)
        if n > score:
            best, score = what, n
    want = kind_of(cls)
    if best is not None and 2 * score >= len(keys):
        return f"this looks like a {best} (top-level keys {_keys_text(keys)}), not a {want}"
    return (f"not a {want}: {len(keys) - sum(k in fields for k in keys)} of its {len(keys)} top-level keys "
            f"({_keys_text([k for k in keys if k not in fields])}) are not keys of a {want}, which has "
            f"{_keys_text(fields)}")  # fmt: skip


def _implausible(key: str, spec: Spec, v: float, where: str = "") -> PlausibilityWarning:
    assert spec.typical is not None
    at = f" (at {where})" if where else ""
    return PlausibilityWarning(
        f"{key}: {spec.show(v)}{at} is outside the plausible range {spec.typical_text()} "
        "of a passenger-car C-EPS",
        key=key,
        value=v,
        unit=spec.unit,
        typical=spec.typical,
    )


def _load(cls: type, tree: Any, prefix: str, problems: list[str], notes: list[PlausibilityWarning]) -> Any:
    where = prefix.rstrip(".") or "<top>"
    if not isinstance(tree, dict):
        problems.append(f"{where}: expected a table of {cls.__name__} fields")
        return None
    start = len(problems)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in tree:
        if key not in fields:
            problems.append(f"{prefix}{key}: unknown key; allowed here: {', '.join(sorted(fields))}")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        key = prefix + name
        spec = spec_of(f)
        if name not in tree:
            what = f"{spec.doc} [{spec.unit}]" if spec is not None else "table"
            problems.append(f"{key}: missing ({what})")
            continue
        raw = tree[name]
        if spec is None:
            values[name] = _load(_field_type(cls, f), raw, key + ".", problems, notes)
        elif spec.kind == "choice":
            if isinstance(raw, str) and raw in spec.choices:
                values[name] = raw
            else:
                problems.append(f"{key}: {raw!r} is not one of {', '.join(spec.choices)}")
        elif spec.kind == "names":
            allowed = f.metadata["choices"]() if "choices" in f.metadata else spec.choices
            items = raw if isinstance(raw, (list, tuple)) else None
            bad = [] if items else [raw]
            bad += [v for v in items or () if not isinstance(v, str) or v not in allowed]
            if bad or len(set(items)) != len(items):
                what = f"unknown {', '.join(map(repr, bad))}; " if bad else "repeated names; "
                problems.append(
                    f"{key}: {what}allowed: a list of distinct names among {', '.join(allowed)}"
                )
            else:
                values[name] = tuple(items)
        elif spec.kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                problems.append(f"{key}: expected an integer, got {raw!r}")
                continue
            msg = spec.check(float(raw))
            if msg:
                problems.append(f"{key}: {msg}")
            elif not spec.plausible(raw):
                notes.append(_implausible(key, spec, raw))
            values[name] = raw
        elif spec.kind == "array":
            values[name] = _load_array(raw, spec, key, problems, notes)
        else:
            try:
                v = to_si(raw, spec.unit)
            except UnitProblem as exc:
                problems.append(f"{key}: {exc}")
                continue
            msg = spec.check(v)
            if msg:
                problems.append(f"{key}: {msg}")
            elif not spec.plausible(v):
                notes.append(_implausible(key, spec, v))
            values[name] = v
    if len(problems) > start:
        return None  # validate() must not see a value that failed its own check
    obj = cls(**values)
    rule = getattr(obj, "validate", None)
    if callable(rule):
        for msg in rule():
            problems.append(f"{prefix}{msg}")
    return obj


def _shape_text(shape: tuple[int, ...]) -> str:
    return str(shape[0]) if len(shape) == 1 else "x".join(map(str, shape))


def _rectangular(v: Any, key: str, problems: list[str]) -> tuple[int, ...] | None:
    """Shape of a nested list, or None (with a problem) when it is empty, mixed or ragged."""
    if not isinstance(v, (list, tuple)):
        return ()
    if not v:
        problems.append(f"{key}: empty array")
        return None
    nested = [isinstance(e, (list, tuple)) for e in v]
    if any(nested) and not all(nested):
        problems.append(f"{key}: mixes numbers and arrays; an array must be rectangular")
        return None
    subs = [_rectangular(e, f"{key}[{i}]", problems) for i, e in enumerate(v)]
    if any(s is None for s in subs):
        return None
    if len(set(subs)) > 1:
        lengths = ", ".join(_shape_text(s) for s in subs)  # type: ignore[arg-type]
        problems.append(
            f"{key}: ragged array: its {len(v)} rows have lengths {lengths}; every row must have "
            "the same length"
        )
        return None
    return (len(v), *subs[0])  # type: ignore[misc]


def _load_array(raw: Any, spec: Spec, key: str, problems: list[str], notes: list[PlausibilityWarning]) -> Any:
    unit_text = None
    if isinstance(raw, dict):
        extra = set(raw) - {"unit", "values"}
        if extra or "values" not in raw:
            problems.append(f"{key}: an array table takes 'values' and optionally 'unit'")
            return None
        unit_text, raw = raw.get("unit"), raw["values"]
        if unit_text is not None and not isinstance(unit_text, str):
            problems.append(f"{key}: 'unit' must be a string such as \"km/h\", got {unit_text!r}")
            return None
    if not isinstance(raw, (list, tuple)) or not raw:
        problems.append(f"{key}: expected a non-empty array of numbers in {spec.unit}")
        return None
    shape = _rectangular(raw, key, problems)
    if shape is None:
        return None
    if spec.ndim is not None and len(shape) != spec.ndim:
        problems.append(f"{key}: expected a {spec.ndim}-D array, got one of shape {_shape_text(shape)}")
        return None
    if unit_text is not None:
        try:  # a wrong unit is the table's, said once and not for every element
            to_si(f"1 {unit_text}", spec.unit)
        except UnitProblem as exc:
            problems.append(f"{key}.unit: {str(exc).replace(repr(f'1 {unit_text}'), f'unit {unit_text!r}')}")
            return None
    worst: list[tuple[float, str, float]] = []  # (distance outside, index, value)

    def conv(v: Any, where: str) -> Any:
        if isinstance(v, (list, tuple)):
            return tuple(conv(e, f"{where}[{i}]") for i, e in enumerate(v))
        try:
            x = to_si(f"{v} {unit_text}" if unit_text and not isinstance(v, bool) else v, spec.unit)
        except UnitProblem as exc:
            problems.append(f"{key}{where}: {exc}")
            return float("nan")
        msg = spec.check(x)
        if msg:
            problems.append(f"{key}{where}: {msg}")
        elif not spec.plausible(x):
            assert spec.typical is not None
            lo, hi = spec.typical
            worst.append((max(lo - x, x - hi), where, x))
        return x

    out = conv(raw, "")
    if worst:
        _, where, x = max(worst)
        w = _implausible(key, spec, x, f"{key}{where}")
        if len(worst) > 1:
            w = PlausibilityWarning(
                f"{w.args[0]}; {len(worst)} of {len(_flat(out))} values are outside it",
                key=key,
                value=x,
                unit=spec.unit,
                typical=spec.typical,
            )
        notes.append(w)
    return out


def array_shape(v: Any) -> tuple[int, ...]:
    """Shape of a nested tuple array."""
    shape: list[int] = []
    while isinstance(v, tuple):
        shape.append(len(v))
        v = v[0]
    return tuple(shape)


def _flat(v: Any) -> list[Any]:
    if isinstance(v, tuple):
        return [e for sub in v for e in _flat(sub)]
    return [v]


# Parameter, scenario and spec files are kilobytes; a file past this bound is not one of them
# (and reading an endless one would exhaust the memory).
TOML_MAX_BYTES = 16 * 2**20
_OVERWRITE = re.compile(r"^Cannot overwrite a value \(at line (\d+), column \d+\)$")
_TWICE = re.compile(r"^Cannot declare \((.*)\) twice \(at line (\d+), column \d+\)$")
_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def read_toml(path: str | Path) -> dict[str, Any]:
    """The TOML tree of the file ``path``; every way it can fail is a ParameterError naming the file.

    The file must be a regular file of at most :data:`TOML_MAX_BYTES` (a FIFO, a device
    such as ``/dev/zero`` or a folder is refused before anything is read) holding UTF-8
    text (TOML 1.0); a leading byte-order mark is allowed. A binary or otherwise encoded
    file is reported with the first offending byte and its offset, a key given twice by
    its name and line, a file without any key as empty.
    """
    from ceps_ctrl.input_files import InputFileError, read_bounded

    path = Path(path)
    try:
        data = read_bounded(path, TOML_MAX_BYTES)
    except InputFileError as exc:
        raise ParameterError([str(exc)], str(path)) from None
    text = _utf8_text(data, str(path))
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError([_toml_problem(str(exc), text)], str(path)) from None
    if not tree:
        raise ParameterError(["empty file: no key is set (only blank or comment lines)"], str(path))
    return tree


def _toml_problem(msg: str, text: str) -> str:
    """tomllib's message, with the key it is about where tomllib does not name it."""
    lines = text.splitlines()
    m = _OVERWRITE.match(msg)
    if m and int(m.group(1)) <= len(lines):
        n = int(m.group(1))
        key = lines[n - 1].split("=", 1)[0].strip()
        table = next((h.group(1) for ln in reversed(lines[: n - 1]) if (h := _HEADER.match(ln))), None)
        where = f" in table [{table}]" if table else ""
        return f"key {key}{where} is given twice (the second time at line {n}); each key may appear once"
    m = _TWICE.match(msg)
    if m:
        name = ".".join(part.strip().strip("'\"") for part in m.group(1).split(",") if part.strip())
        return f"table [{name}] is declared twice (the second time at line {m.group(2)}); merge the two"
    return f"not valid TOML: {msg}"


def _utf8_text(data: bytes, source: str) -> str:
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ParameterError(["a UTF-16 text file; save it as UTF-8 (TOML files are UTF-8)"], source)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ParameterError([f"a binary file, not TOML text (NUL byte at offset {nul})"], source)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ParameterError(
            [f"not a UTF-8 text file (byte 0x{data[exc.start]:02x} at offset {exc.start}, line {line})"],
            source,
        ) from None
    return text.removeprefix("\ufeff")


def load_toml(cls: type[T], path: str | Path) -> T:
    """Read a TOML file (:func:`read_toml`) and :func:`load` it; every failure is a ParameterError."""
    return load(cls, read_toml(path), str(Path(path)))


def leaves(obj: Any, prefix: str = "") -> list[tuple[str, Spec, Any]]:
    """All leaves of a parameter object as (dotted name, spec, value), in field order."""
    out: list[tuple[str, Spec, Any]] = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        spec = spec_of(f)
        if spec is None:
            out.extend(leaves(v, prefix + f.name + "."))
        else:
            out.append((prefix + f.name, spec, v))
    return out


def float_leaves(cls: type, concrete: Any = None, prefix: str = "") -> list[tuple[str, Spec]]:
    """Names and specs of the float leaves of a parameter class, in field order.

    Array fields contribute one entry per element (``name[i]`` / ``name[i][j]``);
    their shapes are taken from ``concrete``, which is required when ``cls`` has arrays.
    """
    import typing

    hints = typing.get_type_hints(cls)
    out: list[tuple[str, Spec]] = []
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        sub = getattr(concrete, f.name) if concrete is not None else None
        if spec is None:
            out.extend(float_leaves(_group_class(hints[f.name], sub), sub, prefix + f.name + "."))
        elif spec.kind == "float":
            out.append((prefix + f.name, spec))
        elif spec.kind == "array":
            if sub is None:
                raise ValueError(f"{prefix}{f.name}: array shape needs a concrete parameter set")
            for idx in itertools.product(*[range(n) for n in array_shape(sub)]):
                out.append((prefix + f.name + "".join(f"[{i}]" for i in idx), spec))
    return out


def _group_class(annotated: Any, concrete: Any) -> type:
    """The class of a nested group: its annotation, or the concrete value's class where the annotation
    is not a parameter class (a group of any law's parameters, annotated ``Any``)."""
    if dataclasses.is_dataclass(annotated):
        return annotated
    if concrete is not None and dataclasses.is_dataclass(concrete):
        return type(concrete)
    raise ValueError(f"group annotated {annotated!r} needs a concrete parameter set to take its class from")


def flatten(obj: Any) -> list[Any]:
    """The float leaves of ``obj`` in :func:`float_leaves` order (the p vector), array elements in
    row order. The values are taken as they are: floats for a concrete set, CasADi expressions for
    a symbolic one (:func:`symbolic`), so one function serves both."""
    out: list[Any] = []
    for _, s, v in leaves(obj):
        if s.kind == "float":
            out.append(v)
        elif s.kind == "array":
            out.extend(_flat(v))
    return out


def symbolic(cls: type[T], p: ca.SX | ca.MX, concrete: Any = None) -> T:
    """The parameter tree of ``cls`` whose float leaves are the entries of ``p``.

    Non-float leaves (ints, choices) are structural: they are taken from
    ``concrete`` when given, else left as None.
    """
    names = float_leaves(cls, concrete)
    if p.shape[0] != len(names):
        raise ValueError(f"parameter vector has {p.shape[0]} entries, {cls.__name__} needs {len(names)}")
    it = iter(range(len(names)))
    return _build(cls, p, it, concrete)


def _build(cls: type, p: Any, it: Any, concrete: Any) -> Any:
    import typing

    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        sub = getattr(concrete, f.name) if concrete is not None else None
        if spec is None:
            values[f.name] = _build(_group_class(hints[f.name], sub), p, it, sub)
        elif spec.kind == "float":
            values[f.name] = p[next(it)]
        elif spec.kind == "array":
            values[f.name] = _fill(sub, p, it)
        else:
            values[f.name] = sub
    # bypass validate(): symbols have no truth value
    obj = object.__new__(cls)
    for k, v in values.items():
        object.__setattr__(obj, k, v)
    return obj


def _fill(shape_like: Any, p: Any, it: Any) -> Any:
    if isinstance(shape_like, tuple):
        return tuple(_fill(e, p, it) for e in shape_like)
    return p[next(it)]


def replace(obj: T, **changes: float) -> T:
    """A copy of ``obj`` with dotted leaves changed, e.g. ``replace(p, **{"worm.lead": 0.2})``.

    Values are SI floats; the result is range-checked like a loaded set. It gives no
    plausibility warnings: code derives variants outside the plausible ranges on purpose
    (frictionless references, stiff rigs), and the file it started from was checked.
    """
    tree = to_tree(obj)
    for dotted, v in changes.items():
        node = tree
        parts = dotted.split(".")
        for part in parts[:-1]:
            if part not in node or not isinstance(node[part], dict):
                raise ParameterError([f"{dotted}: unknown key"])
            node = node[part]
        if parts[-1] not in node:
            raise ParameterError([f"{dotted}: unknown key"])
        node[parts[-1]] = v
    return load(type(obj), tree, plausibility=False)


def to_tree(obj: Any) -> dict[str, Any]:
    """The parameter object as a nested dict of SI values (loadable again)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = to_tree(v) if spec_of(f) is None else v
    return out


def describe(obj: Any) -> dict[str, Any]:
    """Nested dict in which every leaf is ``{"value", "unit", "doc"}`` (SI)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        spec = spec_of(f)
        if spec is None:
            out[f.name] = describe(v)
        else:
            out[f.name] = {"value": v, "unit": spec.unit, "doc": spec.doc}
    return out


def dump_toml(obj: Any, header: str = "") -> str:
    """``obj`` as a TOML parameter file that :func:`load` reads back to the same values.

    Every float is written with its field's SI unit (``"0.05 N*m/A"``, shortest exact repr);
    dimensionless floats, integers and choices bare; arrays as ``{ unit = ..., values = [...] }``.
    ``header`` becomes leading comment lines.
    """

    def scalar(spec: Spec, v: Any) -> str:
        if spec.kind == "choice":
            return f'"{v}"'
        if spec.kind == "names":
            return "[" + ", ".join(f'"{x}"' for x in v) + "]"
        if spec.kind == "int":
            return str(int(v))
        if spec.kind == "array":

            def arr(a: Any) -> str:
                return "[" + ", ".join(arr(e) if isinstance(e, tuple) else repr(float(e)) for e in a) + "]"

            return f'{{ unit = "{spec.unit}", values = {arr(v)} }}'
        if spec.unit in ("1", ""):
            return repr(float(v))
        return f'"{float(v)!r} {spec.unit}"'

    lines = [f"# {h}" if h else "#" for h in header.splitlines()]

    def table(o: Any, path: str) -> None:
        subs = []
        body = []
        for f in dataclasses.fields(o):
            spec = spec_of(f)
            v = getattr(o, f.name)
            if spec is None:
                subs.append((f.name, v))
            else:
                body.append(f"{f.name} = {scalar(spec, v)}")
        if body:
            if path:
                lines.extend(["", f"[{path}]"])
            lines.extend(body)
        for name, v in subs:
            table(v, f"{path}.{name}" if path else name)

    table(obj, "")
    return "\n".join(lines).lstrip("\n") + "\n"
