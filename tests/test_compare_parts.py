"""Two parts of the comparison checked on their own: the safer-tuning search of the robustness
sweep (studies.compare.robustness.safer_tunings) and the replayed solve times
(studies.compare.bench.solve_times)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from quick_laws import quick_laws

from controllers import design as bench_design
from plant.ceps import load_params
from studies.compare import bench, robustness
from studies.compare import compare as comparison

KAPPA_HOLDS = 0.45  # the stand-in robustness check holds at and below this compensated share


@pytest.fixture(scope="module")
def laws():
    return quick_laws(load_params())


def test_the_safer_tuning_is_the_first_kappa_down_the_ladder_that_holds(laws, monkeypatch):
    """With a check that holds for kappa <= 0.45: from the static law's 0.8, the ladder of
    design.toml (x0.8 per step) tries 0.64, 0.512, 0.4096 and stops at 0.4096, the first that holds;
    the law that never failed is not searched; the nominal share removed is the formula's with the
    widths the runs give."""
    opts = bench_design.load_options()
    static = laws["static"]
    des = {
        "map": bench_design.Design(laws["map"], laws["map"].params, {}),
        "static": bench_design.Design(static, static.params, {}),
    }
    robust = [
        {"law": "static", "case": "friction x0.7", "stable": True, "limit_cycle": True},
        {"law": "map", "case": "friction x0.7", "stable": True, "limit_cycle": False},
    ]

    def fake_sweep(cases, jobs, label, progress):
        return [
            SimpleNamespace(
                ok=True, envelope_inside=True, limit_cycle=c.law.spec.kappa(c.law.params) > KAPPA_HOLDS
            )
            for c in cases
        ]

    class FakeCase:
        def __init__(self, test, row, plant, law, sc, point):
            self.law = law

        def run(self):
            return SimpleNamespace(ok=True, law=self.law)

    # the safer law's mean torque width: 0.2 N m above the reference's 0.1 (the map's 0.6)
    monkeypatch.setattr(robustness, "sweep_cases", fake_sweep)
    monkeypatch.setattr(robustness, "Case", FakeCase)
    monkeypatch.setattr(robustness, "friction_width", lambda r: 0.3)
    widths = {"nominal|map": 0.6, f"nominal|{robustness.REFERENCE}": 0.1}
    sc = comparison.STUDY.scenario({"weave": "no"})
    plants = {"friction x0.7": None}
    rows = robustness.safer_tunings(None, des, robust, plants, sc, opts, 1, False, widths.__getitem__)
    assert [r["law"] for r in rows] == ["static"]
    (row,) = rows
    kappas = [t["kappa"] for t in row["tried"]]
    assert kappas == pytest.approx([0.64, 0.512, 0.4096], rel=1e-12)
    assert [t["holds"] for t in row["tried"]] == [False, False, True]
    assert row["holds"] and row["kappa_safer"] == pytest.approx(0.4096, rel=1e-12)
    assert row["removed_nominal"] == pytest.approx(1 - (0.3 - 0.1) / (0.6 - 0.1), rel=1e-12)


def test_the_solve_times_are_the_replays_per_sample_times(laws):
    """The map replayed on 2000 samples: the median is at most the 99th percentile, which is at
    most the largest; each is positive and below the 1 ms ECU sample (the map is a few hundred
    operations)."""
    law = laws["map"]
    m = law.model
    n = 2000
    t = np.arange(n) / 1000.0
    ts = {"T_tb_s": 2.0 * np.sin(2 * math.pi * t), "theta_m_s": 0.0 * t, "v_veh_s": 0.0 * t}
    s = bench.solve_times(law, {k: ts[k] for k in m.input_names})
    assert 0.0 < s["solve_median"] <= s["solve_p99"] <= s["solve_max"]
    assert s["solve_median"] < 1e-3


def _row(law, p05, bad, chatter=False, median=0.8):
    return {
        "law": law, "removed_median": median, "removed_worst": 0.6, "removed_worst_point": [3.0, 1.0],
        "mc_removed_p05": p05, "mc_plants": 50, "mc_bad_plants": bad, "unstable_or_cycling": f"{bad} of 50",
        "stable_runs": True, "limit_cycle": False, "chatter": chatter, "hands_off_damping_min": 0.5,
        "margins_pass": True, "unsettled": 0,
    }  # fmt: skip


def test_the_verdict_prefers_a_sound_law_to_one_that_scores_higher_on_troubled_plants():
    """A law that removes more on its worst 5 % of plants but chatters in a nominal run and misbehaves
    on 39 of 50 plants is not named best while a sound law (3 of 50, at most 10 %) exists; with no
    sound law at all, the best score is named, and what holds it back says why."""
    from studies.compare import report

    mp = {**_row("map", 0.0, 0, median=0.0), "hands_off_damping_min": 0.45}
    rows = [mp, _row("lugre", 0.44, 3), _row("ekf", 0.56, 39, chatter=True)]
    assert report.verdict(rows, mc=object()).startswith("On this evidence **lugre** is best")
    rows = [mp, _row("ekf", 0.56, 39, chatter=True), _row("nmpc", 0.47, 39)]
    text = report.verdict(rows, mc=object())
    assert text.startswith("On this evidence **ekf** is best") and "on 39 of 50 plants" in text
