"""The ``parameter-table`` directive: every field of a parameter set, read from its declarations.

Usage (MyST)::

    ```{parameter-table} plant.ceps.load_params
    ```

The argument names a function that returns a loaded parameter object (the shipped
set). For each top-level group the directive emits a heading and a table of its leaves
in field order: the dotted key, the shipped value in a readable unit, the SI unit, the
meaning, the hard bounds and the plausible range, all taken from the fields'
:func:`ceps_ctrl.params.param` declarations. The page cannot drift from the code.

The extension also lists, under the docstring of every parameter class in the API
pages, each declared field with its unit, meaning and range (:func:`field_lines`).
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import TYPE_CHECKING, Any

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

from ceps_ctrl import params as param_sets

if TYPE_CHECKING:
    from sphinx.application import Sphinx

COLUMNS = (("key", 22), ("shipped value", 12), ("SI unit", 10), ("meaning", 40), ("allowed", 14),
           ("plausible", 16))


def _load(path: str) -> Any:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)()


def rows(obj: Any) -> list[tuple[str, list[tuple[str, ...]]]]:
    """``[(group, [(key, value, unit, meaning, allowed, plausible), ...]), ...]`` of ``obj``."""
    groups: dict[str, list[tuple[str, ...]]] = {}
    for key, spec, value in param_sets.leaves(obj):
        group = key.split(".")[0]
        if spec.kind == "choice":
            shown, allowed = str(value), " or ".join(spec.choices)
        elif spec.kind == "array":
            shown, allowed = "(table)", spec.range_text()
        else:
            shown, allowed = spec.show(value), spec.range_text()
        bounded = any(b is not None for b in (spec.gt, spec.ge, spec.lt, spec.le))
        if spec.kind in ("float", "array") and spec.unit not in ("1", "") and bounded:
            allowed = " and ".join(f"{part} {spec.unit}" for part in allowed.split(" and "))
        plausible = spec.typical_text() if spec.typical is not None else ""
        unit = spec.unit if spec.kind in ("float", "array") else ""
        groups.setdefault(group, []).append((key, shown, unit, spec.doc, allowed, plausible))
    return list(groups.items())


def _cell(text: str, literal: bool) -> nodes.entry:
    para = nodes.paragraph()
    para += nodes.literal(text, text) if literal and text else nodes.Text(text)
    return nodes.entry("", para)


def table(
    columns: tuple[tuple[str, int], ...], body: list[tuple[str, ...]], literal: set[int]
) -> nodes.table:
    """A docutils table of ``body`` rows under ``columns`` (title, relative width); the columns
    numbered in ``literal`` set as code (the parameter and the measure tables alike)."""
    out = nodes.table(classes=["parameter-table"])
    group = nodes.tgroup(cols=len(columns))
    out += group
    for _, width in columns:
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    row = nodes.row()
    for title, _ in columns:
        row += _cell(title, False)
    head += row
    group += head
    tbody = nodes.tbody()
    for r in body:
        row = nodes.row()
        for i, text in enumerate(r):
            row += _cell(text, i in literal)
        tbody += row
    group += tbody
    return out


def field_lines(cls: type) -> list[str]:
    """``:param name: meaning [unit]; range`` for each declared leaf field of the dataclass ``cls``."""
    out = []
    for f in dataclasses.fields(cls):
        spec = param_sets.spec_of(f)
        if spec is None:
            continue
        text = spec.doc.replace("|", r"\|")
        if spec.kind == "choice":
            text += " (one of " + ", ".join(f"``{c}``" for c in spec.choices) + ")"
        elif spec.unit:
            text += f" [``{spec.unit}``]"
        bounds = spec.range_text()
        if spec.kind in ("float", "array", "int") and bounds != "any finite value":
            text += f"; allowed {bounds}"
        if spec.typical is not None:
            text += f"; plausible {spec.typical_text()}"
        out.append(f":param {f.name}: {text}")
    return out


def _document_fields(
    app: Sphinx, what: str, name: str, obj: object, options: object, lines: list[str]
) -> None:
    if what == "class" and dataclasses.is_dataclass(obj) and isinstance(obj, type):
        fields = field_lines(obj)
        if fields:
            lines.extend(["", *fields])


class ParameterTable(SphinxDirective):
    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        out: list[nodes.Node] = []
        for group, body_rows in rows(_load(self.arguments[0])):
            out.append(nodes.rubric(text=f"[{group}]"))
            out.append(table(COLUMNS, body_rows, {0, 2}))
        return out


def setup(app: Sphinx) -> dict[str, bool]:
    app.add_directive("parameter-table", ParameterTable)
    app.connect("autodoc-process-docstring", _document_fields, priority=700)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
