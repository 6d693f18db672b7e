"""Sweeps are bounded before they start and stop cleanly: the points counted and weighed first,
grids built lazily, a Dask address parsed before use, a full disk said in one line with the points
kept, metric names checked against what the studies declare, a sweep that learnt nothing non-zero."""

from __future__ import annotations

import errno
import itertools
import json
import os
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from sweep_spec import write_spec

from ceps_ctrl.errors import CepsError, ParameterError
from studies.cli import main
from studies.sweep import budget, run_sweep, store
from studies.sweep.spec import load_spec

GIB = 2**30
METRICS = '"worm-efficiency.eta_fwd_max_load"'


def _spec(tmp_path: Path, kind="lhs", design="points = 8\nseed = 3", levels="", metrics=METRICS) -> Path:
    return write_spec(tmp_path, "bounds", metrics, "", kind, design, levels)


def _errors(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]


def square(point: dict) -> dict:
    return {"y": point["x"] ** 2}


@pytest.fixture
def eight_gib(monkeypatch):
    """The machine has 8 GiB available (the message's numbers do not depend on the test host)."""
    import studies.sweep.budget as budget

    monkeypatch.setattr(budget, "available_memory", lambda: 8 * GIB)


# ---------------------------------------------------------------------- counted before built
def test_a_billion_point_design_is_refused_before_any_point_exists(tmp_path, capsys, eight_gib):
    t0 = time.perf_counter()
    assert main(["sweep", str(_spec(tmp_path, design="points = 1000000000\nseed = 1"))]) == 2
    per = budget.plan_bytes(["worm.mesh.friction.mu_c", "yoke.preload"], 1)
    fit = int(budget.MEMORY_SHARE * 8 * GIB // per)
    assert _errors(capsys) == [
        f"error: sweep bounds: 1,000,000,000 points would need about {budget.format_bytes(1e9 * per)} of "
        f"memory for the plan and the results ({budget.format_bytes(per)} per point), more than 50% of the "
        f"8.0 GiB available; at most {fit:,} points fit: use fewer points or levels, or split the sweep"
    ]
    assert not (tmp_path / "out").exists()
    assert time.perf_counter() - t0 < 60  # nothing was sampled (1e9 x 2 doubles would take minutes)


def test_a_grid_of_1e10_points_is_counted_not_built(tmp_path, capsys, eight_gib):
    spec = load_spec(_spec(tmp_path, "grid", "", ", levels = 100000"))
    pts = spec.points()
    assert pts.n_points == 10**10 and pts.point_keys == ["worm.mesh.friction.mu_c", "yoke.preload"]
    assert main(["sweep", str(_spec(tmp_path, "grid", "", ", levels = 100000"))]) == 2
    assert _errors(capsys)[0].startswith("error: sweep bounds: 10,000,000,000 points would need about")
    assert not (tmp_path / "out").exists()


def test_a_lazy_grid_is_the_full_product_in_order(tmp_path):
    spec = load_spec(_spec(tmp_path, "grid", "", ", levels = 3"))
    pts = spec.points()
    grids = [d.grid() for d in spec.dimensions]
    product = [{d.key: float(v) for d, v in zip(spec.dimensions, c, strict=True)}
               for c in itertools.product(*grids)]  # fmt: skip
    assert len(pts) == 9 and list(pts) == product and pts == product
    assert pts[-1] == product[-1] and pts[2:4] == product[2:4]


def test_a_lazy_sized_iterable_runs_like_a_list(tmp_path):
    class Lazy:
        def __len__(self) -> int:
            return 4

        def __iter__(self):
            return ({"x": float(i)} for i in range(4))

    res = run_sweep(Lazy(), square, tmp_path / "s", progress=False)
    assert [r["y"] for r in res.rows] == [0.0, 1.0, 4.0, 9.0]
    with pytest.raises(CepsError, match="expected a list"):
        run_sweep((p for p in [{"x": 1.0}]), square, tmp_path / "t", progress=False)  # no length


def test_the_memory_estimate_covers_what_a_sweep_holds(tmp_path):
    """Measured with tracemalloc over a whole sweep (points built inside, results kept): the estimate
    is not below the peak, and not far above it."""
    keys = [f"group{j}.sub.param_{j}" for j in range(3)]
    n = 1500

    class Points:
        n_points = n
        point_keys = keys

        def __len__(self) -> int:
            return n

        def __iter__(self):
            return ({k: 0.05 + i * 1e-7 + j for j, k in enumerate(keys)} for i in range(n))

    tracemalloc.start()
    try:
        run_sweep(Points(), three_results, tmp_path / "m", progress=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = n * budget.plan_bytes(keys, 3)
    assert peak <= estimate <= 3 * peak, (peak, estimate)


def three_results(point: dict) -> dict:
    return {"a": 1.0, "b": 2.0, "c": point["group0.sub.param_0"]}


# ---------------------------------------------------------------------- a full disk
def test_a_full_disk_stops_with_one_message_and_the_sweep_resumes(tmp_path, monkeypatch):
    real = os.fsync
    calls = {"n": 0}

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(store.LOG):
            calls["n"] += 1
            if calls["n"] == 3:  # the third point's record
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(store.os, "fsync", fsync)
    monkeypatch.setattr(store, "TABLE_EVERY", 1e9)  # only the record's write fails here
    points = [{"x": float(i)} for i in range(5)]
    folder = tmp_path / "s"
    with pytest.raises(CepsError) as err:
        run_sweep(points, square, folder, progress=False)
    pid = store.point_id(2, points[2])
    log = folder / store.LOG
    assert str(err.value) == (
        f"cannot record point {pid} in {log}: No space left on device; the sweep stopped with 2 "
        f"of 5 points recorded in {log}; free the space and run the same command again to resume"
    )
    # the record written before the failure may be whole or cut: resume keeps the two before it
    monkeypatch.undo()
    res = run_sweep(points, square, folder, progress=False)
    assert res.resumed in (2, 3) and [r["y"] for r in res.rows] == [float(i * i) for i in range(5)]
    ids = [json.loads(ln)["id"] for ln in (folder / store.LOG).read_text().splitlines()]
    assert sorted(set(ids)) == sorted(store.point_id(i, p) for i, p in enumerate(points)) and len(ids) == 5


def test_a_full_disk_through_the_command_is_one_error_line(tmp_path, capsys, monkeypatch):
    from studies.sweep import evaluators

    monkeypatch.setattr(evaluators.StudyEvaluator, "__call__", lambda self, p: {"worm-efficiency.x": 1.0})
    monkeypatch.setattr(evaluators.StudyEvaluator, "prepare", lambda self: None)

    def full(self, record):
        raise CepsError(self.stopped("cannot record point X: No space left on device"))

    monkeypatch.setattr(store.SweepStore, "append", full)
    rc = main(["sweep", str(_spec(tmp_path, metrics="")), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert lines == [f"error: cannot record point X: No space left on device; the sweep stopped with 0 of 8 "
                     f"points recorded in {tmp_path / 'out' / store.LOG}; free the space and run the same "
                     "command again to resume"]  # fmt: skip


# ---------------------------------------------------------------------- --dask
@pytest.mark.parametrize(("address", "message"), [
    ("notanaddress", "--dask 'notanaddress': not a scheduler address; expected 'local' or [tcp://]HOST:PORT, "
                     "e.g. tcp://scheduler:8786"),
    ("tcp://localhost:99999", "--dask 'tcp://localhost:99999': port 99999 is out of range (1..65535)"),
    ("tcp://h:port", "--dask 'tcp://h:port': the port 'port' is not a number; expected 'local' or "
                     "[tcp://]HOST:PORT, e.g. tcp://scheduler:8786"),
    ("http://h:80", "--dask 'http://h:80': unknown transport 'http' (one of tcp, tls, ws, wss, ucx); "
                    "expected 'local' or [tcp://]HOST:PORT, e.g. tcp://scheduler:8786"),
])  # fmt: skip
def test_a_bad_dask_address_is_one_line_before_anything(tmp_path, capsys, address, message):
    assert main(["sweep", str(_spec(tmp_path)), "--dask", address]) == 2
    assert _errors(capsys) == [f"error: {message}"]
    assert not (tmp_path / "out").exists()


def test_a_scheduler_that_is_not_running_is_said_at_once(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    import socket

    with socket.socket() as s:  # a port on this host that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    assert main(["sweep", str(_spec(tmp_path)), "--dask", f"tcp://127.0.0.1:{port}"]) == 2
    assert time.perf_counter() - t0 < 15  # not the client's 20 s timeout
    assert _errors(capsys) == [f"error: --dask tcp://127.0.0.1:{port}: cannot reach the Dask scheduler at "
                               f"127.0.0.1:{port} (Connection refused)"]  # fmt: skip
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------- metric names
def test_a_metric_the_study_does_not_declare_is_refused_before_the_first_point(tmp_path):
    path = _spec(tmp_path, metrics='"worm-efficiency.eta_fwd_max"')
    with pytest.raises(ParameterError) as err:
        load_spec(path)
    assert len(err.value.problems) == 1
    assert err.value.problems[0].startswith(
        "evaluate.metrics: 'worm-efficiency.eta_fwd_max' is not a metric of study worm-efficiency (with this "
        "spec's [evaluate.set]); closest: eta_fwd_max_load"
    )


def test_the_check_reads_what_the_study_declares_at_run_time(tmp_path, monkeypatch):
    """A study that renames its metrics needs no edit of the sweep: its declaration is read."""
    import dataclasses

    from studies import study as study_mod

    reg = study_mod.registry()
    renamed = dataclasses.replace(reg["worm-efficiency"], metric_names=lambda sc: ["efficiency_forward_*"])
    monkeypatch.setattr(study_mod, "registry", lambda: {**reg, "worm-efficiency": renamed})
    assert load_spec(_spec(tmp_path, metrics='"worm-efficiency.efficiency_forward_max_load"')).metrics
    with pytest.raises(ParameterError, match="'worm-efficiency.eta_fwd_max_load' is not a metric"):
        load_spec(_spec(tmp_path))


def test_lissajous_metrics_follow_the_scenario_frequencies(tmp_path):
    from studies.study import declared_metrics, registry

    st = registry()["lissajous"]
    names = declared_metrics(st, st.scenario({"frequencies": [1.0, 2.5]}))
    assert "torque_width_at_zero_angle_1Hz" in names
    assert "angle_width_at_zero_torque_2_5Hz_frictionless" in names
    assert not any(n.startswith(("hysteresis", "deadband", "torque_hysteresis")) for n in names)


def test_the_shipped_example_names_only_declared_metrics():
    spec = load_spec(Path(__file__).resolve().parents[1] / "studies" / "sweep" / "specs" /
                     "friction-robustness.toml")  # fmt: skip
    assert spec.metrics and all(m.split(".", 1)[0] in spec.studies for m in spec.metrics)


# ---------------------------------------------------------------------- nothing learnt
def test_a_sweep_whose_every_point_failed_exits_non_zero(tmp_path, capsys, monkeypatch):
    from studies.sweep import evaluators

    def fails(self, point):
        raise ValueError("the study could not run here")

    monkeypatch.setattr(evaluators.StudyEvaluator, "__call__", fails)
    monkeypatch.setattr(evaluators.StudyEvaluator, "prepare", lambda self: None)
    assert main(["sweep", str(_spec(tmp_path)), "--no-progress"]) == 1
    captured = capsys.readouterr()
    assert "bounds: 0 points ok, 8 failed, of 8" in captured.out
    errors = [ln for ln in captured.err.splitlines() if ln.startswith("error:")]
    assert errors == ["error: sweep bounds: every one of its 8 points failed (first: ValueError: the study "
                      f"could not run here (at test_sweep_bounds.py:{_line(fails)}))"]  # fmt: skip


def _line(fn) -> int:
    return fn.__code__.co_firstlineno + 1


def test_grid_values_are_numpy_s(tmp_path):
    """The lazy grid gives the same values as numpy's linspace and geomspace (point ids stay stable)."""
    spec = load_spec(_spec(tmp_path, "grid", "", ", levels = 5"))
    mu = sorted({p["worm.mesh.friction.mu_c"] for p in spec.points()})
    pre = sorted({p["yoke.preload"] for p in spec.points()})
    assert mu == list(np.linspace(0.03, 0.06, 5)) and pre == list(np.geomspace(500.0, 1100.0, 5))
