"""The ``law-table`` and ``law-sections`` directives: the assist laws, read from the law registry
so the page follows the code.

Usage (MyST)::

    ```{law-table}
    ```

    ```{law-sections}
    ```

Both walk :func:`controllers.registry.names`, so a law registered there (or with
:func:`controllers.registry.register` by a module the build imports) appears without an edit to
the page. ``law-table`` gives one row per law: its name, title, the sensor channels it reads and
the counters and estimates it reports (:class:`controllers.base.LawSpec`). ``law-sections`` gives
one section per law: its module's docstring (what the law computes, its equations), its parameter
class and tuning file, and the docstring of its design function, the design procedure (the module
is the one that defines ``LawSpec.design``). The docstrings are pulled in by autodoc with
``:no-index:``, as the API pages hold their index entries.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import TYPE_CHECKING

from docutils import nodes
from docutils.statemachine import StringList
from measure_tables import table
from sphinx.util.docutils import SphinxDirective

if TYPE_CHECKING:
    from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parents[2]


def section_id(name: str) -> str:
    """The anchor of law ``name``'s section (``law-lugre``)."""
    return nodes.make_id(f"law-{name}")


def _listed(items: tuple[str, ...]) -> str:
    return ", ".join(items) if items else "-"


def law_rows() -> list[tuple[str, ...]]:
    """``[(name, title, sensors, counters, estimates), ...]`` of every registered law, in order."""
    from controllers import registry

    rows = []
    for name in registry.names():
        spec = registry.get(name)
        counters = tuple(f"{c.name} ({c.meaning})" for c in spec.counters)
        estimates = tuple(f"{e.name} of {e.truth} [{e.unit}]" for e in spec.estimates)
        rows.append((name, spec.title, _listed(spec.sensors), _listed(counters), _listed(estimates)))
    return rows


def section_text(name: str) -> list[str]:
    """The MyST source of law ``name``'s section body: module docstring, parameters, design."""
    from controllers import registry

    spec = registry.get(name)
    module = spec.design.__module__
    design = f"{module}.{spec.design.__qualname__}"
    params = f"{spec.param_cls.__module__}.{spec.param_cls.__qualname__}"
    if spec.tuning is not None:
        path = Path(spec.tuning.default_path()).resolve()
        shown = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else path.name
        tuning = f"its tuning file is `{shown}`"
    else:
        tuning = "it has no tuning file of its own (its design reads the design bench only)"
    source = Path(inspect.getfile(spec.design)).resolve()
    where = source.relative_to(ROOT).as_posix() if source.is_relative_to(ROOT) else source.name
    return [
        f"Module {{py:mod}}`{module}` (`{where}`). `ceps-ctrl design {name}` writes its parameters "
        f"({{py:class}}`{params}`) as `{name}.toml`; {tuning}.",
        "",
        "```{eval-rst}",
        f".. automodule:: {module}",
        "   :no-members:",
        "   :no-index:",
        "```",
        "",
        "```{rubric} Design procedure",
        "```",
        "",
        "```{eval-rst}",
        f".. autofunction:: {design}",
        "   :no-index:",
        "```",
    ]


class LawTable(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        cols = (("law", 10), ("title", 40), ("sensors", 22), ("counters", 16), ("estimates", 16))
        out = table(cols, law_rows(), {0, 2})
        # each name links to its section on the same page
        for row in out.traverse(nodes.row):
            entry = row.children[0]
            literal = next(iter(entry.traverse(nodes.literal)), None)
            if literal is not None and literal.astext() != "law":
                ref = nodes.reference("", "", internal=True, refid=section_id(literal.astext()))
                literal.replace_self(ref)
                ref += literal
        return [out]


class LawSections(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        from controllers import registry

        out: list[nodes.Node] = []
        for name in registry.names():
            anchor = section_id(name)
            section = nodes.section(ids=[anchor], names=[anchor])
            title = nodes.title()
            title += nodes.literal(name, name)
            title += nodes.Text(f" \N{EM DASH} {registry.get(name).title}")
            section += title
            self.state.nested_parse(StringList(section_text(name), source=f"law-sections:{name}"),
                                    self.content_offset, section)
            out.append(section)
        return out


def setup(app: Sphinx) -> dict[str, bool]:
    app.add_directive("law-table", LawTable)
    app.add_directive("law-sections", LawSections)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
