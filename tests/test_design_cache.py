"""The design's cached Functions give the design that rebuilding them per call gives.

``ceps_ctrl.fncache`` keeps the operating-point residuals, the unrolled controller and ``y'``
once per model structure, and the margins are read from the exact response instead of
python-control's interpolated samples; :func:`ceps_ctrl.fncache.rebuilding` takes the
reference path (Functions built per call, the margins from :func:`control.stability_margins`
on sampled data). Two laws designed both ways at reduced design points (one torque, one
speed; two production candidates) must agree in every margin and gain to 1e-6 relative
(``benchmarks/bench_design.py`` checks every default law at the full points).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ceps_ctrl import fncache
from ceps_ctrl import params as param_sets
from controllers import design, production, registry
from plant.ceps import load_params


def _leaves(tree, path=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, f"{path}.{k}")
    elif isinstance(tree, (list, tuple)):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, tree


def _design_both(name: str, opts) -> tuple[design.Design, design.Design]:
    p = load_params()
    out = []
    for rebuild in (True, False):
        production._chosen.cache_clear()
        fncache.clear()
        if rebuild:
            with fncache.rebuilding():
                out.append(registry.design(name, p, opts))
        else:
            out.append(registry.design(name, p, opts))
    return out[0], out[1]


@pytest.mark.parametrize("name", ["map", "comp"])
def test_cached_design_equals_the_rebuilt_one(name):
    opts = design.load_options()
    opts = param_sets.replace(
        opts,
        **{"points.T_tb": (3.0,), "points.v_veh": (0.0,), "production.inertia_fractions": (0.25,),
           "production.K_td": (0.0, 0.01)},
    )  # fmt: skip
    before, after = _design_both(name, opts)
    a, b = dict(_leaves(before.report)), dict(_leaves(after.report))
    assert a.keys() == b.keys()
    numbers = 0
    for k, x in a.items():
        y = b[k]
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            assert x == y, k
        elif math.isfinite(x):
            assert y == pytest.approx(x, rel=1e-6), k
            numbers += 1
        else:
            assert x == y, k
    assert numbers >= 4  # the margins (pm, gm of the point and their minima) at least
    np.testing.assert_allclose(after.law.pc, before.law.pc, rtol=1e-6)
