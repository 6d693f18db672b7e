"""The index page of `study all` and the run's progress lines (fake studies: no simulation)."""

from __future__ import annotations

import dataclasses
import hashlib
import re

import numpy as np
import pytest

from plant.ceps import default_params_path
from studies import index as index_page
from studies import study as study_mod
from studies.cli import main


@pytest.fixture
def two_studies(monkeypatch):
    """The registry holds two quick studies on motor-quadrants' scenario; each writes a few metrics."""
    real = study_mod.registry()["motor-quadrants"]

    def run(ctx):
        return study_mod.StudyResult(
            tables={"t": study_mod.Table({"x": np.arange(3.0)}, {"x": "m"})},
            metrics={f"m{i}": study_mod.Metric(float(i), "N*m", f"metric {i} |H|") for i in range(12)},
            notes=["a note"],
        )

    fakes = {n: dataclasses.replace(real, name=n, title=f"{n} title", run=run) for n in ("alpha", "beta")}
    monkeypatch.setattr(study_mod, "registry", lambda: fakes)
    return fakes


def test_study_all_reports_progress_and_indexes_run_time_parameters_metrics(tmp_path, capsys, two_studies):
    assert main(["study", "all", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    # overall progress: k/N before and after each study, with the time elapsed since the start
    assert re.search(r"^\[1/2\] alpha: alpha title \.\.\. \(elapsed \d+ s\)$", err, re.M)
    assert re.search(r"^\[2/2\] beta done in \d+\.\d s \(elapsed \d+ s\) -> ", err, re.M)
    page = (tmp_path / "index.md").read_text()
    assert page.startswith(index_page.TITLE + "\n")
    assert re.search(r"run time \d+ s\.", page)
    src = str(default_params_path())
    sha = hashlib.sha256(default_params_path().read_bytes()).hexdigest()[:12]
    assert f"Parameter set: `{src}` (sha256 {sha})." in page
    assert re.search(r"^\| \[alpha\]\(#alpha\) \| \d+\.\d \|", page, re.M)  # per-study run time [s]
    # no HEADLINE in the fakes' module: the first FIRST_METRICS metrics, with units, the rest counted
    rows = [ln for ln in page.splitlines() if ln.startswith("| m")]
    assert len(rows) == 2 * index_page.FIRST_METRICS
    assert rows[0] == r"| m0 | 0 | N*m | metric 0 \|H\| |"  # a "|" in a cell is escaped
    assert f"{12 - index_page.FIRST_METRICS} more metrics in [alpha/metrics.json]" in page
    assert "- a note" in page


def test_headline_metrics_follow_the_study_module():
    """lissajous names its headline metrics by pattern: the law's torque hysteresis per frequency
    comes first and the loop-closure check is not a headline."""
    metrics = {k: {"value": 1.0, "unit": "N*m"} for k in (
        "loop_closure_0_5Hz", "torque_width_at_zero_angle_0_5Hz", "torque_width_at_zero_angle_1Hz",
        "torque_width_at_zero_angle_0_5Hz_frictionless", "angle_width_at_zero_torque_0_5Hz",
        "peak_angle_0_5Hz")}
    keys, rest = index_page.headline("lissajous", metrics)
    assert keys[:2] == ["torque_width_at_zero_angle_0_5Hz", "torque_width_at_zero_angle_1Hz"]
    assert "loop_closure_0_5Hz" not in keys and rest == 1
    assert set(keys) == set(metrics) - {"loop_closure_0_5Hz"}
