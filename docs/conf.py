"""Sphinx configuration of the ceps-ctrl documentation (``make docs``).

The pages are Markdown (MyST); the API pages are generated at build time from the
docstrings of every public module of the four packages (:func:`write_api_pages`), so
a new module appears without an edit here.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "ceps-ctrl"
author = "the ceps-ctrl authors"
copyright = "the ceps-ctrl authors, MIT licence"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "plaintext_docstrings",
    "parameter_tables",
    "measure_tables",
    "law_pages",
    "summary_keys",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
root_doc = "index"

# plain-text displays in docstrings (literal blocks) are not Python: no highlighting
highlight_language = "text"

# MyST: $...$ and $$...$$ math (MathJax), (label)= targets, ::: fences
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# docstrings are Google style with ``literals``, ``::`` blocks and Sphinx roles
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # "Attributes:" as fields, not duplicate attribute entries
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# every public member, also where a module's __all__ lists only its main entry points
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_preserve_defaults = True

html_theme = "alabaster"
html_title = "ceps-ctrl"
html_theme_options = {"page_width": "1100px", "sidebar_width": "240px"}

PACKAGES = ("ceps_ctrl", "plant", "controllers", "studies")
API_DIR = Path(__file__).parent / "api" / "generated"


def public_modules(package: str) -> list[str]:
    """Dotted names of ``package`` and of every module below it whose name has no leading ``_``."""
    pkg = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def write_api_pages(app: Sphinx) -> None:
    """One page per public module (``api/generated/<module>.md``), rewritten only when it changes."""
    API_DIR.mkdir(parents=True, exist_ok=True)
    wanted = set()
    for package in PACKAGES:
        for name in public_modules(package):
            page = API_DIR / f"{name}.md"
            text = f"# `{name}`\n\n```{{eval-rst}}\n.. automodule:: {name}\n```\n"
            wanted.add(page.name)
            if not page.exists() or page.read_text() != text:
                page.write_text(text)
    for old in API_DIR.glob("*.md"):
        if old.name not in wanted:
            old.unlink()


def setup(app: Sphinx) -> dict[str, bool]:
    app.connect("builder-inited", write_api_pages)
    return {"parallel_read_safe": True}
