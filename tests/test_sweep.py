"""Sweeps: every point recorded once, failures recorded and passed over, resume, workers, Dask, specs."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from sweep_spec import write_spec

from ceps_ctrl.errors import CepsError, ParameterError
from studies.sweep import run_sweep
from studies.sweep.store import LOG, TABLE

# --- evaluators (module level: they pickle to worker processes) ---------------------------------


def square(point: dict) -> dict:
    """``y = x^2``, ``label`` passed through."""
    return {"y": point["x"] ** 2, "tag": f"x={point['x']:g}"}


def fails_on_negative(point: dict) -> dict:
    if point["x"] < 0:
        raise ValueError(f"negative x {point['x']:g}")
    return {"y": point["x"] ** 2}


def slow_square(point: dict) -> dict:
    time.sleep(0.2)
    return {"y": point["x"] ** 2, "pid": float(os.getpid())}


def dies_on_three(point: dict) -> dict:
    if point["x"] == 3:
        os._exit(3)  # a crash in compiled code kills the worker the same way
    return {"y": point["x"] ** 2}


@dataclass(frozen=True)
class Counting:
    """Logs every call in ``log`` and raises KeyboardInterrupt at call number ``stop_at`` (0: never)."""

    log: str
    stop_at: int = 0

    def fingerprint(self) -> str:
        return "counting-square"

    def __call__(self, point: dict) -> dict:
        with open(self.log, "a") as fh:
            fh.write(f"{point['x']}\n")
        calls = len(Path(self.log).read_text().split())
        if self.stop_at and calls == self.stop_at:
            raise KeyboardInterrupt
        return {"y": point["x"] ** 2}


POINTS = [{"x": float(x)} for x in range(6)]


def _log(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / LOG).read_text().splitlines()]


# --- in this process ------------------------------------------------------------------------------


def test_results_in_point_order_with_values_and_table(tmp_path) -> None:
    res = run_sweep(POINTS, square, tmp_path / "s", label="sq", progress=False)
    assert [r["y"] for r in res.rows] == [x**2 for x in range(6)]
    assert [r["x"] for r in res.rows] == [float(x) for x in range(6)]
    assert {r["status"] for r in res.rows} == {"ok"}
    lines = (tmp_path / "s" / TABLE).read_text().splitlines()
    assert lines[0].split(",")[:5] == ["point_id", "status", "x", "y", "tag"]
    assert lines[3].split(",")[1:5] == ["ok", "2", "4", "x=2"]
    assert len(_log(tmp_path / "s")) == 6


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path, capsys) -> None:
    pts = [{"x": x} for x in (1.0, -2.0, 3.0)]
    res = run_sweep(pts, fails_on_negative, tmp_path / "s", label="f")
    assert [r["status"] for r in res.rows] == ["ok", "failed", "ok"]
    assert res.rows[1]["error"].startswith("ValueError: negative x -2")
    assert res.rows[2]["y"] == 9.0
    assert "failed 1" in capsys.readouterr().err  # the progress bar counts failures


def test_interrupted_sweep_resumes_without_losing_or_repeating_points(tmp_path) -> None:
    out, calls = tmp_path / "s", tmp_path / "calls.txt"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(POINTS, Counting(str(calls), stop_at=4), out, label="c", progress=False)
    assert [r["point"]["x"] for r in _log(out)] == [0.0, 1.0, 2.0]  # the 4th was interrupted, not recorded
    res = run_sweep(POINTS, Counting(str(calls)), out, label="c", progress=False)
    assert res.resumed == 3
    assert [r["y"] for r in res.rows] == [x**2 for x in range(6)]
    assert calls.read_text().split() == [str(float(x)) for x in (0, 1, 2, 3, 3, 4, 5)]
    assert sorted(r["id"] for r in _log(out)) == sorted(set(r["id"] for r in _log(out)))  # no duplicate
    again = run_sweep(POINTS, Counting(str(calls)), out, label="c", progress=False)
    assert again.resumed == 6 and len(calls.read_text().split()) == 7  # nothing left to do


def test_a_record_cut_off_by_a_crash_is_evaluated_again(tmp_path) -> None:
    out = tmp_path / "s"
    run_sweep(POINTS[:3], square, out, label="t", progress=False)
    log = out / LOG
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])  # half a line, no newline
    res = run_sweep(POINTS[:3], square, out, label="t", progress=False)
    assert res.resumed == 2
    assert [r["y"] for r in res.rows] == [0.0, 1.0, 4.0]
    assert len(_log(out)) == 3


def test_retry_failed_evaluates_failed_points_again(tmp_path) -> None:
    pts = [{"x": x} for x in (1.0, -2.0)]
    run_sweep(pts, fails_on_negative, tmp_path / "s", label="r", progress=False)
    res = run_sweep(pts, fails_on_negative, tmp_path / "s", label="r", progress=False, retry_failed=True)
    assert [r["status"] for r in res.rows] == ["ok", "failed"]
    assert len(_log(tmp_path / "s")) == 3  # the retry appended a record; the table keeps the latest
    assert len((tmp_path / "s" / TABLE).read_text().splitlines()) == 3


def test_another_sweep_in_the_folder_is_refused(tmp_path) -> None:
    run_sweep(POINTS, square, tmp_path / "s", label="a", progress=False)
    with pytest.raises(CepsError, match="holds a different sweep"):
        run_sweep(POINTS[:2], square, tmp_path / "s", label="a", progress=False)
    with pytest.raises(CepsError, match="label 'a', not 'b'"):
        run_sweep(POINTS, square, tmp_path / "s", label="b", progress=False)


@pytest.mark.parametrize(
    ("points", "needle"),
    [
        ([], "empty"),
        ([{"x": float("nan")}], "not finite"),
        ([{"status": 1.0}], "reserved"),
        ([{"x": [1]}], "neither"),
    ],
)
def test_bad_points_are_refused(tmp_path, points, needle) -> None:
    with pytest.raises(CepsError, match=needle):
        run_sweep(points, square, tmp_path / "s", progress=False)


# --- local worker processes -----------------------------------------------------------------------


def test_two_local_workers_give_the_same_rows_from_other_processes(tmp_path) -> None:
    res = run_sweep(POINTS, slow_square, tmp_path / "s", workers=2, label="w", progress=False)
    assert [r["y"] for r in res.rows] == [x**2 for x in range(6)]
    pids = {r["pid"] for r in res.rows}
    assert float(os.getpid()) not in pids and len(pids) == 2


def test_a_worker_that_dies_fails_its_point_only(tmp_path) -> None:
    pts = [{"x": float(x)} for x in range(1, 6)]
    res = run_sweep(pts, dies_on_three, tmp_path / "s", workers=2, label="d", progress=False)
    status = {r["x"]: r["status"] for r in res.rows}
    assert status == {1.0: "ok", 2.0: "ok", 3.0: "failed", 4.0: "ok", 5.0: "ok"}
    assert "worker process died" in res.rows[2]["error"]


# --- Dask -----------------------------------------------------------------------------------------


def test_dask_local_cluster_gives_the_same_rows(tmp_path) -> None:
    pytest.importorskip(
        "dask.distributed", reason="dask[distributed] is an optional extra (ceps-ctrl[sweep])"
    )
    res = run_sweep(POINTS[:4], square, tmp_path / "s", workers=2, dask="local", label="k", progress=False)
    assert [r["y"] for r in res.rows] == [0.0, 1.0, 4.0, 9.0]
    assert {r["status"] for r in res.rows} == {"ok"}


def test_without_dask_the_message_says_how_to_install_it(tmp_path, monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    with pytest.raises(CepsError, match=r"pip install 'ceps-ctrl\[sweep\]'"):
        run_sweep(POINTS[:2], square, tmp_path / "s", dask="local", progress=False)


# --- the spec -------------------------------------------------------------------------------------

METRICS = '"worm-efficiency.eta_fwd_max_load", "worm-efficiency.eta_fwd_closed_form"'
EVALUATE_SET = """[evaluate.set]
"worm-efficiency.loads" = [10.0]"""


def _spec(tmp_path: Path, kind: str = "lhs", design: str = "points = 8\nseed = 3", levels: str = "") -> Path:
    return write_spec(tmp_path, "worm", METRICS, EVALUATE_SET, kind, design, levels)


def test_latin_hypercube_has_one_point_per_stratum_in_each_dimension(tmp_path) -> None:
    from studies.sweep.spec import load_spec

    pts = load_spec(_spec(tmp_path)).points()
    mu = np.array([p["worm.mesh.friction.mu_c"] for p in pts])
    pre = np.array([p["yoke.preload"] for p in pts])
    assert sorted(np.floor((mu - 0.03) / 0.03 * 8).astype(int)) == list(range(8))
    u = np.log(pre / 500.0) / np.log(1100.0 / 500.0)  # log scale: uniform in log
    assert sorted(np.floor(u * 8).astype(int)) == list(range(8))
    assert pts == load_spec(_spec(tmp_path)).points()  # the seed makes it reproducible


def test_grid_is_the_full_product(tmp_path) -> None:
    from studies.sweep.spec import load_spec

    pts = load_spec(_spec(tmp_path, "grid", "", ", levels = 3")).points()
    assert len(pts) == 9
    assert [p["worm.mesh.friction.mu_c"] for p in pts[:3]] == [0.03] * 3  # first key slowest
    assert [p["yoke.preload"] for p in pts[:3]] == pytest.approx([500.0, np.sqrt(500.0 * 1100.0), 1100.0])


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (
            lambda s: s.replace("worm.mesh.friction.mu_c", "worm.mesh.mu"),
            "worm.mesh.mu: not a float parameter",
        ),
        (lambda s: s.replace("seed = 3", ""), "design.seed: a lhs design needs seed"),
        (lambda s: s.replace("[0.03, 0.06]", "[0.06, 0.03]"), "must be above lo"),
        (lambda s: s.replace('"500 N"', '"500 N*m"'), "yoke.preload.range[0]"),
        (lambda s: s.replace('["worm-efficiency"]', '["worm-eff"]'), "unknown study 'worm-eff'"),
        (lambda s: s.replace("[output]", "[outputs]"), "outputs: unknown key"),
        (lambda s: s.replace('kind = "lhs"', 'kind = "sobol"'), "design.kind: 'sobol' is not one of"),
    ],
)
def test_bad_specs_name_the_key(tmp_path, edit, needle) -> None:
    from studies.sweep.spec import load_spec

    path = _spec(tmp_path)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ParameterError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        load_spec(path)


def test_sweep_command_runs_a_study_per_point(tmp_path, capsys) -> None:
    """Worm efficiency falls with the mesh friction, as the constant-mu closed form (docs/physics/mesh.md)."""
    from studies.cli import main

    path = _spec(tmp_path, "grid", "", ", levels = 2")
    text = path.read_text().replace(
        '"yoke.preload" = { range = ["500 N", "1.1 kN"], levels = 2, scale = "log" }\n', ""
    )
    path.write_text(text)
    assert main(["sweep", str(path), "--no-progress"]) == 0
    assert "2 points ok, 0 failed" in capsys.readouterr().out
    import csv

    rows = list(csv.DictReader((tmp_path / "out" / TABLE).open()))
    eta = [float(r["worm-efficiency.eta_fwd_max_load"]) for r in rows]
    cf = [float(r["worm-efficiency.eta_fwd_closed_form"]) for r in rows]
    assert eta[1] < eta[0]
    assert eta == pytest.approx(cf, rel=0.03)
    assert [float(r["worm.mesh.friction.mu_c"]) for r in rows] == [0.03, 0.06]
    assert main(["sweep", str(path), "--no-progress"]) == 0  # resumes: nothing to do
    assert "2 points ok" in capsys.readouterr().out


def test_sweep_command_refuses_dask_without_it(tmp_path, capsys, monkeypatch) -> None:
    import sys

    from studies.cli import main

    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    monkeypatch.setitem(sys.modules, "dask", None)
    assert main(["sweep", str(_spec(tmp_path)), "--dask", "local"]) == 2
    err = capsys.readouterr().err
    assert "error: --dask needs dask.distributed" in err and "pip install" in err


def test_shipped_sweep_specs_load() -> None:
    from studies.sweep.spec import load_spec

    specs = sorted((Path(__file__).resolve().parents[1] / "studies" / "sweep" / "specs").glob("*.toml"))
    assert specs
    for path in specs:
        spec = load_spec(path)
        assert len(spec.points()) > 1 and spec.studies
