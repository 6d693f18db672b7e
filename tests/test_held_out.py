"""Designed on one bench, judged on others: a design reads only the design bench and the law's own file.

Every file a design procedure reads goes through :func:`ceps_ctrl.params.read_toml`. Recorded while
laws are designed, the files read are ``controllers/params/design.toml``, the law's own tuning file
and the shipped map it builds on, never a comparison scenario (``studies/scenarios/``); the layering
rule keeps the design procedures from importing the comparison at all (``tests/test_layering.py``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ceps_ctrl import params as param_sets
from controllers import registry
from plant.ceps import load_params

PARAMS = Path(registry.__file__).parent / "params"


def test_every_law_kind_tunes_from_its_own_file_beside_the_bench():
    for name in registry.names():
        spec = registry.get(name)
        if spec.tuning is not None:
            path = Path(spec.tuning.default_path()).resolve()
            assert path.parent == PARAMS.resolve() and path.name == f"{name}.toml", name


@pytest.mark.parametrize("law", ["map", "static"])
def test_a_design_reads_the_bench_and_its_tuning_only(law, monkeypatch):
    p = load_params()
    read = []
    original = param_sets.read_toml

    def recording(path):
        read.append(Path(path).resolve())
        return original(path)

    monkeypatch.setattr(param_sets, "read_toml", recording)
    registry.design(law, p)
    assert PARAMS.resolve() / "design.toml" in read
    # the bench, the law's own tuning and the shipped map every map-based law builds on
    allowed = {PARAMS.resolve() / n for n in ("design.toml", f"{law}.toml", "standard_map.toml")}
    assert set(read) <= allowed, set(read) - allowed
