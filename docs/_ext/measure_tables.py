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
from parameter_tables import table
from sphinx.util.docutils import SphinxDirective

if TYPE_CHECKING:
    from sphinx.application import Sphinx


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
