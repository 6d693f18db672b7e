"""Packaging metadata in the form current setuptools reads without a deprecation notice."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_the_license_is_an_spdx_expression_and_setuptools_can_read_it():
    """A ``{ text = ... }`` table makes every fresh install print setuptools' deprecation block; the
    SPDX string form needs setuptools 77 or later in the build requirements."""
    meta = tomllib.loads(PYPROJECT.read_text())
    assert meta["project"]["license"] == "MIT"
    (req,) = [r for r in meta["build-system"]["requires"] if r.startswith("setuptools")]
    m = re.fullmatch(r"setuptools>=(\d+)(?:\.\d+)*", req)
    assert m is not None and int(m.group(1)) >= 77
