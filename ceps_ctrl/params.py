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
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import casadi as ca

from ceps_ctrl.errors import ParameterError
from ceps_ctrl.units import UnitProblem, to_si

T = TypeVar("T")


@dataclass(frozen=True)
class Spec:
    """What a leaf field means: SI unit, meaning and allowed range.

    Attributes:
        unit: SI unit as a pint expression ("1" for dimensionless).
        doc: meaning in a few words.
        gt, ge, lt, le: bounds (strict/inclusive), None where unbounded.
        kind: "float", "int" or "choice".
        choices: allowed strings for kind "choice".
    """

    unit: str
    doc: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    kind: str = "float"
    choices: tuple[str, ...] = ()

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
            return f"{v:g} {self.unit} is out of range: allowed {self.range_text()} {self.unit}"
        return None


def param(
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A float field in SI unit ``unit`` with meaning ``doc`` and bounds."""
    return dataclasses.field(metadata={"spec": Spec(unit, doc, gt, ge, lt, le)})


def array_param(unit: str, doc: str, *, gt: float | None = None, ge: float | None = None) -> Any:
    """An array of floats in SI unit ``unit`` (a TOML array, possibly nested).

    Written as a bare array (SI) or as ``{unit = "km/h", values = [...]}``. Its shape
    is structural: a model built for one shape serves every set of that shape.
    """
    return dataclasses.field(metadata={"spec": Spec(unit, doc, gt=gt, ge=ge, kind="array")})


def int_param(doc: str, *, ge: float | None = None, le: float | None = None) -> Any:
    """An integer field (not part of the model's float parameter vector)."""
    return dataclasses.field(metadata={"spec": Spec("1", doc, ge=ge, le=le, kind="int")})


def choice(doc: str, choices: tuple[str, ...]) -> Any:
    """A string field restricted to ``choices``."""
    return dataclasses.field(metadata={"spec": Spec("", doc, kind="choice", choices=choices)})


def spec_of(f: dataclasses.Field) -> Spec | None:
    return f.metadata.get("spec")


def _is_group(f: dataclasses.Field) -> bool:
    return spec_of(f) is None


def _field_type(cls: type, f: dataclasses.Field) -> type:
    import typing

    hints = typing.get_type_hints(cls)
    return hints[f.name]


def load(cls: type[T], tree: dict[str, Any], source: str = "") -> T:
    """Build a parameter object of class ``cls`` from a (TOML) tree.

    Every problem (unknown key, missing key, wrong unit, NaN, out of range,
    a failed cross-field rule) is collected and raised together as one
    :class:`ParameterError`, one line per problem naming the dotted key.
    """
    problems: list[str] = []
    obj = _load(cls, tree, "", problems)
    if problems:
        raise ParameterError(problems, source)
    assert obj is not None
    return obj


def _load(cls: type, tree: Any, prefix: str, problems: list[str]) -> Any:
    where = prefix.rstrip(".") or "<top>"
    if not isinstance(tree, dict):
        problems.append(f"{where}: expected a table of {cls.__name__} fields")
        return None
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in tree:
        if key not in fields:
            problems.append(
                f"{prefix}{key}: unknown key; allowed here: {', '.join(sorted(fields))}"
            )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        key = prefix + name
        if name not in tree:
            spec = spec_of(f)
            what = f"{spec.doc} [{spec.unit}]" if spec is not None else "table"
            problems.append(f"{key}: missing ({what})")
            continue
        raw = tree[name]
        spec = spec_of(f)
        if spec is None:
            values[name] = _load(_field_type(cls, f), raw, key + ".", problems)
            continue
        if spec.kind == "choice":
            if raw not in spec.choices:
                problems.append(f"{key}: {raw!r} is not one of {', '.join(spec.choices)}")
            values[name] = raw
            continue
        if spec.kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                problems.append(f"{key}: expected an integer, got {raw!r}")
                continue
            msg = spec.check(float(raw))
            if msg:
                problems.append(f"{key}: {msg}")
            values[name] = raw
            continue
        if spec.kind == "array":
            values[name] = _load_array(raw, spec, key, problems)
            continue
        try:
            v = to_si(raw, spec.unit)
        except UnitProblem as exc:
            problems.append(f"{key}: {exc}")
            continue
        msg = spec.check(v)
        if msg:
            problems.append(f"{key}: {msg}")
        values[name] = v
    if len(values) != len(fields) or any(v is None for v in values.values()):
        return None
    obj = cls(**values)
    rule = getattr(obj, "validate", None)
    if callable(rule):
        for msg in rule():
            problems.append(f"{prefix}{msg}")
    return obj


def _load_array(raw: Any, spec: Spec, key: str, problems: list[str]) -> Any:
    unit_text = None
    if isinstance(raw, dict):
        extra = set(raw) - {"unit", "values"}
        if extra or "values" not in raw:
            problems.append(f"{key}: an array table takes 'values' and optionally 'unit'")
            return None
        unit_text, raw = raw.get("unit"), raw["values"]
    if not isinstance(raw, (list, tuple)) or not raw:
        problems.append(f"{key}: expected a non-empty array of numbers in {spec.unit}")
        return None

    def conv(v: Any, where: str) -> Any:
        if isinstance(v, (list, tuple)):
            return tuple(conv(e, f"{where}[{i}]") for i, e in enumerate(v))
        try:
            x = to_si(f"{v} {unit_text}" if unit_text and not isinstance(v, bool) else v, spec.unit)
        except UnitProblem as exc:
            problems.append(f"{where}: {exc}")
            return float("nan")
        msg = spec.check(x)
        if msg:
            problems.append(f"{where}: {msg}")
        return x

    out = conv(raw, key)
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


def load_toml(cls: type[T], path: str | Path) -> T:
    """Read a TOML file and :func:`load` it; a syntax error is a ParameterError too."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError([f"cannot read file ({exc.strerror})"], str(path)) from None
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError([f"not valid TOML: {exc}"], str(path)) from None
    return load(cls, tree, str(path))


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
            out.extend(float_leaves(hints[f.name], sub, prefix + f.name + "."))
        elif spec.kind == "float":
            out.append((prefix + f.name, spec))
        elif spec.kind == "array":
            if sub is None:
                raise ValueError(f"{prefix}{f.name}: array shape needs a concrete parameter set")
            import itertools

            for idx in itertools.product(*[range(n) for n in array_shape(sub)]):
                out.append((prefix + f.name + "".join(f"[{i}]" for i in idx), spec))
    return out


def flatten(obj: Any) -> list[float]:
    """The float leaves of ``obj`` in :func:`float_leaves` order (the p vector)."""
    out: list[float] = []
    for _, s, v in leaves(obj):
        if s.kind == "float":
            out.append(float(v))
        elif s.kind == "array":
            out.extend(float(e) for e in _flat(v))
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
            values[f.name] = _build(hints[f.name], p, it, sub)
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

    Values are SI floats; the result is range-checked like a loaded set.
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
    return load(type(obj), tree)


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

