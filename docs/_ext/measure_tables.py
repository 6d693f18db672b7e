"""The ``metric-table`` and ``compare-columns`` directives: the studies' loop metrics and the
comparison's columns, read from their declarations so the pages cannot drift from the code.

Usage (MyST)::

    ```{metric-table}
    ```

    ```{compare-columns}
    ```

``metric-table`` lists :data:`studies.loops.METRICS` (name, SI unit, meaning, sign convention,
the figure it is read on); ``compare-columns`` lists :data:`studies.compare.table.COLUMNS` (key
of ``compare.csv``, header of ``compare.md``, displayed unit, SI unit of the CSV).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

if TYPE_CHECKING:
    from sphinx.application import Sphinx


def _cell(text: str, literal: bool) -> nodes.entry:
    para = nodes.paragraph()
    para += nodes.literal(text, text) if literal and text else nodes.Text(text)
    return nodes.entry("", para)


def table(
    columns: tuple[tuple[str, int], ...], body: list[tuple[str, ...]], literal: set[int]
) -> nodes.table:
    """A docutils table of ``body`` rows under ``columns`` (title, relative width)."""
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


class MetricTable(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        from studies.loops import METRICS

        rows = [(m.name, m.unit, m.meaning, m.sign, m.figure) for m in METRICS.values()]
        cols = (("metric", 18), ("SI unit", 8), ("meaning", 40), ("sign", 22), ("read on", 22))
        return [table(cols, rows, {0, 1})]


class CompareColumns(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        from studies.compare.table import COLUMNS

        rows = [(c.key, c.header, c.unit or "1", c.si_unit) for c in COLUMNS]
        cols = (("compare.csv key", 20), ("compare.md header", 44), ("shown in", 10), ("SI unit (CSV)", 10))
        return [table(cols, rows, {0, 3})]


def setup(app: Sphinx) -> dict[str, bool]:
    app.add_directive("metric-table", MetricTable)
    app.add_directive("compare-columns", CompareColumns)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
