"""One law spec: a law kind declared in this file alone is designed, compared and reported with its counter.

The toy law is the standard map that also counts its ECU samples (a per-sample flag ``tick``,
always 1, declared as a counter of its spec). Registered here, it needs no edit of any other
file: ``design`` and ``compare`` read its spec. The counter it reports over a comparison is
checked against the samples the comparison's runs have, computed by hand from the scenario.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass

import numpy as np
import pytest

from ceps_ctrl.model import Signal
from controllers import design as bench_design
from controllers import registry, standard_map
from controllers.base import Counter, LawSpec
from studies.cli import main


@dataclass(frozen=True)
class TickParams:
    map: standard_map.StandardMapParams


OUTPUTS = standard_map.OUTPUTS + (Signal("tick", "1", "1 at every ECU sample"),)


def update(xc, m, p: TickParams):
    nxt, out = standard_map.update(xc, m, p.map)
    return nxt, {**out, "tick": 1.0 + 0.0 * m.T_tb_s}


def tick_law(params: TickParams):
    return standard_map.map_law_model(
        "tick_law", standard_map.STATES + standard_map.SLEW, OUTPUTS, TickParams, update, params.map, params
    )


def design(p, bench, tuning, base):
    law = SPEC.law(TickParams(base or standard_map.load_params()))
    return bench_design.Design(
        law, law.params, {"law": "tick", "gains": {}, "margins": bench_design.checked(p, law, bench.points)}
    )


SPEC = LawSpec(
    name="tick",
    title="the map, counting its samples",
    param_cls=TickParams,
    build=tick_law,
    design=design,
    sensors=tuple(s.name for s in standard_map.INPUTS),
    counters=(Counter("tick", "1", "ECU samples run", per_run="sum"),),
)


@pytest.fixture(scope="module", autouse=True)
def registered():
    registry.register(SPEC)
    yield
    registry._SPECS.pop("tick")  # leave the registry as the other tests know it


def test_the_toy_law_is_designed_through_its_spec(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["design", "tick", "--out", str(out)]) == 0
    rep = json.loads((out / "tick-design.json").read_text())
    assert rep["law"] == "tick" and rep["margins"]["pass"]
    back = registry.load("tick", out / "tick.toml")
    assert back.spec is SPEC and back.params == TickParams(standard_map.load_params())


def test_the_toy_law_is_compared_and_reports_its_counter(tmp_path):
    """Its counter column is the number of ECU samples of its runs at 1 kHz: one Lissajous run at 1 Hz
    (``settle + periods / f``), one inverse-input run at 10 Hz (``settle + periods / f``), the
    hands-off return (``duration``), the ramp and hold (``2 t_pre + t_ramp + t_down + t_hold``), the
    characteristic (``5 A / rate``), the hold with the arms (``hold_duration``) and the vehicle's two
    releases (``t_release + after``, ``t_pulse + after``; the turn's torque search keeps its last run)."""
    from studies.compare.compare import STUDY

    out = tmp_path / "c"
    sets = (
        "weave=no",
        "lissajous.amplitudes=[3.0]",
        "lissajous.frequencies=[1.0]",
        "inverse.frequencies=[10.0]",
        "inverse.f_feel=10.0",
        "vehicle.speeds=[27.7778]",
    )
    args = ["compare", "--controllers", "tick", "--out", str(out), "--jobs", "1"]
    for kv in sets:
        args += ["--set", kv]
    assert main(args) == 0
    sc = STUDY.scenario({})
    L, inv, ho, rh, ch, arm, vr = (
        sc.lissajous,
        sc.inverse,
        sc.hands_off,
        sc.ramp_hold,
        sc.characteristic,
        sc.arm,
        sc.vehicle,
    )
    seconds = (L.settle + L.periods / 1.0) + (inv.settle + inv.periods / 10.0) + ho.duration
    seconds += 2 * rh.t_pre + rh.t_ramp + rh.t_down + rh.t_hold  # the ramp and hold
    seconds += 5 * ch.amplitude / ch.rate + arm.hold_duration  # the characteristic, the hold with the arms
    seconds += (vr.t_release + vr.after) + (vr.t_pulse + vr.after)  # the vehicle's turn and pulse releases
    fs = standard_map.load_params().sample_rate
    rows = {r["law"]: r for r in csv.DictReader((out / "compare" / "compare.csv").open())}
    assert list(rows) == ["map", "tick", "frictionless"]
    assert float(rows["tick"]["count_tick [1]"]) == pytest.approx(seconds * fs, abs=10)
    # the map declares no counter: its cell is empty, not zero
    assert rows["map"]["count_tick [1]"] == ""
    # the same law as the map: the same loop, so the same torque width
    width = {n: float(rows[n]["mean_width [N*m]"]) for n in ("tick", "map")}
    assert width["tick"] == pytest.approx(width["map"], rel=1e-9)
    md = (out / "compare" / "compare.md").read_text()
    assert "ECU samples run (all tests)" in md
    assert np.isfinite(float(rows["tick"]["removed_median [1]"]))
