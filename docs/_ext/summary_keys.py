"""The ``summary-keys`` directive: the keys of the comparison's ``summary.json``, read from their
declarations so the tutorial cannot drift from the code.

Usage (MyST)::

    ```{summary-keys}
    ```

One row per key of :data:`studies.compare.report.SUMMARY`: the key, its unit as ``summary.json``
gives it, the header of the table column it comes from (:data:`studies.compare.table.COLUMNS`)
and whether that column is on the scorecard of ``compare.md``
(:data:`studies.compare.table.SCORECARD`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from docutils import nodes
from measure_tables import table
from sphinx.util.docutils import SphinxDirective

if TYPE_CHECKING:
    from sphinx.application import Sphinx

# keys written by summary.json that are no column of the table
EXTRA = {"removed_worst_point": "driver-torque amplitude and frequency of the worst grid point"}


def summary_rows() -> list[tuple[str, str, str, str]]:
    """``[(key, unit, column header, on the scorecard), ...]`` in ``summary.json``'s order."""
    from studies.compare.report import SUMMARY
    from studies.compare.table import COLUMNS, SCORECARD

    headers = {c.key: c.header for c in COLUMNS}
    card = {c.key for c in SCORECARD}
    rows = []
    for key, (source, unit) in SUMMARY.items():
        meaning = headers.get(source) or EXTRA.get(key, "")
        rows.append((key, unit, meaning, "yes" if source in card else ""))
    return rows


class SummaryKeys(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        cols = (("summary.json key", 22), ("unit", 10), ("meaning", 50),
                ("scorecard", 8))
        return [table(cols, summary_rows(), {0, 1})]


def setup(app: Sphinx) -> dict[str, bool]:
    app.add_directive("summary-keys", SummaryKeys)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
