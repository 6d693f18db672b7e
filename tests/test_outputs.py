"""Result files: a study replaces only its own folder, atomically, with the user's umask; ``--out``
is checked before any work; a full disk leaves the old result and no partial files."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ceps_ctrl import results
from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import TimeSeries
from studies import study as study_mod
from studies.cli import main
from studies.standard._rigsim import RigIntegration

SCENARIO = Path("studies/scenarios/sine_steer.toml")


# ---------------------------------------------------------------- helpers
def _one_error(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    errors = [e for e in err if e.startswith("error:")]
    assert len(errors) == 1, err
    return errors[0]


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _fake_study(
    tables: dict[str, list[float]],
) -> tuple[study_mod.Study, study_mod.StudyContext, study_mod.StudyResult]:
    tol = RigIntegration(rtol=1e-6, atol=1e-8)
    study = study_mod.Study("probe", "probe study", RigIntegration, "motor-quadrants.toml", lambda ctx: None)
    res = study_mod.StudyResult(
        tables={k: study_mod.Table({"x": np.array(v)}, {"x": "m"}) for k, v in tables.items()}
    )
    return study, study_mod.StudyContext(plant=tol, scenario=tol), res


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o027
    os.umask(old)


@pytest.fixture
def read_only_dir(tmp_path) -> Path:
    """A folder that takes no new files: /sys (even for root), else a chmod 0o555 folder."""
    for cand in (Path("/sys"),):
        if cand.is_dir():
            try:
                fd, probe = tempfile.mkstemp(dir=cand)
            except OSError:
                return cand
            os.close(fd)
            os.unlink(probe)
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    if os.access(d, os.W_OK):
        pytest.skip("no read-only folder available (running as root without /sys)")
    return d


@pytest.fixture
def recorded_study(monkeypatch):
    """The registry holds motor-quadrants and compare (the demo's), with their scenarios and a run
    that records its calls."""
    calls = []
    reg = study_mod.registry()

    def run(ctx):
        calls.append(ctx.jobs)
        return study_mod.StudyResult(tables={"t": study_mod.Table({"x": np.arange(3.0)}, {"x": "m"})})

    fakes = {n: dataclasses.replace(reg[n], run=run) for n in ("motor-quadrants", "compare")}
    monkeypatch.setattr(study_mod, "registry", lambda: fakes)
    return calls


# ------------------------------------------------------- study folder ownership
def test_rerun_replaces_the_study_files_and_drops_its_stale_ones(tmp_path):
    study, ctx, res = _fake_study({"a": [1, 2], "b": [3]})
    folder = study_mod.write_result(study, ctx, res, tmp_path, "src")
    assert sorted(_tree(folder)) == ["a.csv", "b.csv", "metrics.json"]
    assert json.loads((folder / "metrics.json").read_text())["files"] == ["a.csv", "b.csv"]
    _, _, res2 = _fake_study({"a": [7, 8, 9]})
    study_mod.write_result(study, ctx, res2, tmp_path, "src")
    # b.csv was the study's own (listed in metrics.json): a new run that no longer writes it removes it
    assert sorted(_tree(folder)) == ["a.csv", "metrics.json"]
    assert (folder / "a.csv").read_text().splitlines()[1:] == ["7", "8", "9"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["probe"]  # no temporary folders left


def test_foreign_files_are_named_and_nothing_is_deleted(tmp_path):
    study, ctx, res = _fake_study({"a": [1]})
    folder = study_mod.write_result(study, ctx, res, tmp_path, "src")
    (folder / "my notes.txt").write_text("keep me")
    (folder / "plots").mkdir()
    (folder / "plots" / "mine.png").write_bytes(b"png")
    before = _tree(folder)
    with pytest.raises(CepsError) as err:
        study_mod.write_result(study, ctx, _fake_study({"a": [5]})[2], tmp_path, "src")
    msg = str(err.value)
    assert "did not write: my notes.txt, plots/" in msg and str(folder) in msg
    assert _tree(folder) == before


def test_a_folder_without_metrics_is_all_foreign(tmp_path):
    """A folder the user made at DIR/NAME (no metrics.json of this study) is refused as it is."""
    study, ctx, res = _fake_study({"a": [1]})
    (tmp_path / "probe").mkdir()
    (tmp_path / "probe" / "a.csv").write_text("the user's own a.csv")
    with pytest.raises(CepsError, match=r"did not write: a\.csv"):
        study_mod.write_result(study, ctx, res, tmp_path, "src")
    assert (tmp_path / "probe" / "a.csv").read_text() == "the user's own a.csv"


def test_failed_write_keeps_the_old_result_whole(tmp_path, monkeypatch):
    """A full disk while the new result is built leaves the old one byte for byte, no temporaries."""
    study, ctx, res = _fake_study({"a": [1], "b": [2]})
    folder = study_mod.write_result(study, ctx, res, tmp_path, "src")
    before = _tree(folder)
    real = results._stage

    def full_disk(path, content):
        if path.name == "b.csv":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path, content)

    monkeypatch.setattr(results, "_stage", full_disk)
    with pytest.raises(CepsError, match="No space left on device"):
        study_mod.write_result(study, ctx, _fake_study({"a": [5], "b": [6]})[2], tmp_path, "src")
    assert _tree(folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["probe"]


def test_results_get_the_umask(tmp_path, umask_027):
    study, ctx, res = _fake_study({"a": [1]})
    folder = study_mod.write_result(study, ctx, res, tmp_path, "src")
    assert stat.S_IMODE(os.stat(folder).st_mode) == 0o750
    for f in ("a.csv", "metrics.json"):
        assert stat.S_IMODE(os.stat(folder / f).st_mode) == 0o640
    ts = TimeSeries(t=np.arange(3.0), signals={"x": np.ones(3)}, units={"x": "m"})
    csv, js = ts.write(tmp_path / "new" / "deeper", "ts")
    assert stat.S_IMODE(os.stat(tmp_path / "new").st_mode) == 0o750
    assert stat.S_IMODE(os.stat(csv).st_mode) == 0o640 == stat.S_IMODE(os.stat(js).st_mode)


def test_umask_is_read_without_changing_it():
    old = os.umask(0o077)
    try:
        assert results.umask() == 0o077 and results.file_mode() == 0o600 and results.dir_mode() == 0o700
        assert os.umask(0o077) == 0o077  # still set
    finally:
        os.umask(old)


@pytest.mark.parametrize("exchange", [True, False])
def test_replace_dir_swaps_a_folder_in_place(tmp_path, monkeypatch, exchange):
    """With the one-step exchange (Linux) and with the two-rename fallback (elsewhere)."""
    if not exchange:
        monkeypatch.setattr(results, "_exchange", lambda a, b: False)
    old, new = tmp_path / "res", tmp_path / ".res.new"
    old.mkdir()
    (old / "f").write_text("old")
    new.mkdir()
    (new / "f").write_text("new")
    (new / "g").write_text("new too")
    results.replace_dir(new, old)
    assert _tree(old) == {"f": b"new", "g": b"new too"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_replace_dir_fallback_puts_the_old_folder_back_on_failure(tmp_path, monkeypatch):
    """Fallback: old renamed aside, then the rename of the new one fails: the old one is back."""
    monkeypatch.setattr(results, "_exchange", lambda a, b: False)
    old, new = tmp_path / "res", tmp_path / ".res.new"
    for d, text in ((old, "old"), (new, "new")):
        d.mkdir()
        (d / "f").write_text(text)
    real, calls = os.rename, []

    def rename(a, b):
        calls.append((Path(a), Path(b)))
        if (Path(a), Path(b)) == (new, old) and len(calls) > 1:
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(a, b)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(CepsError, match="cannot write"):
        results.replace_dir(new, old)
    assert len(calls) == 4  # new->old (not empty), old->aside, new->old (fails), aside->old
    assert _tree(old) == {"f": b"old"} and _tree(new) == {"f": b"new"}


# ------------------------------------------------------ --out refused up front
@pytest.mark.parametrize("cmd", ["study", "demo"])
def test_study_and_demo_refuse_a_file_as_out_before_running(tmp_path, capsys, recorded_study, cmd):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = (
        ["study", "motor-quadrants", "--out", str(blocker)]
        if cmd == "study"
        else ["demo", "--out", str(blocker)]
    )
    assert main(argv) == 2
    assert f"--out {blocker}: cannot write there: {blocker} is a file, not a folder" in _one_error(capsys)
    assert recorded_study == []  # the study never ran
    assert blocker.read_text() == "x"


def test_study_refuses_a_read_only_place(read_only_dir, capsys, recorded_study):
    out = read_only_dir / "o"
    assert main(["study", "motor-quadrants", "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert f"--out {out}: cannot write there (no new file in {read_only_dir})" in err
    assert recorded_study == []


def test_study_refuses_foreign_files_before_running(tmp_path, capsys, recorded_study):
    (tmp_path / "motor-quadrants").mkdir()
    (tmp_path / "motor-quadrants" / "thesis.tex").write_text("years of work")
    assert main(["study", "motor-quadrants", "--out", str(tmp_path)]) == 2
    assert "did not write: thesis.tex" in _one_error(capsys)
    assert recorded_study == []
    assert (tmp_path / "motor-quadrants" / "thesis.tex").read_text() == "years of work"


def test_study_runs_again_over_its_own_folder(tmp_path, capsys, recorded_study):
    assert main(["study", "motor-quadrants", "--out", str(tmp_path)]) == 0
    assert main(["study", "motor-quadrants", "--out", str(tmp_path)]) == 0
    assert recorded_study == [1, 1]
    assert sorted(_tree(tmp_path / "motor-quadrants")) == ["metrics.json", "t.csv"]


def test_demo_refuses_an_index_it_did_not_write(tmp_path, capsys, recorded_study):
    (tmp_path / "index.md").write_text("# my own index\n")
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert _one_error(capsys) == (
        f"error: --out {tmp_path} holds files that this command would replace: index.md (not written by "
        "ceps-ctrl); a command replaces only what it wrote: move them away or choose another folder"
    )
    assert recorded_study == []
    # its own index is replaced
    (tmp_path / "index.md").unlink()
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "index.md").read_text().startswith("# ceps-ctrl studies\n")


def test_simulate_refuses_bad_out_before_simulating(tmp_path, capsys, monkeypatch, read_only_dir):
    import studies.runner

    calls = []
    monkeypatch.setattr(studies.runner, "simulate", lambda *a, **k: calls.append(a))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, expect in (
        (blocker, f"--out {blocker}: cannot write there: {blocker} is a file, not a folder"),
        (blocker / "sub", f"--out {blocker / 'sub'}: cannot write there: {blocker} is a file, not a folder"),
        (read_only_dir / "o", f"--out {read_only_dir / 'o'}: cannot write there (no new file in"),
    ):
        assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 2
        assert expect in _one_error(capsys)
    assert calls == []


def test_linearize_refuses_bad_out_before_linearising(tmp_path, capsys, monkeypatch):
    import studies.linear.command as linear_command

    calls = []
    monkeypatch.setattr(linear_command, "operating_point", lambda *a, **k: calls.append(a))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["linearize", "--out", str(blocker / "o")]) == 2
    assert f"--out {blocker / 'o'}: cannot write there: {blocker} is a file" in _one_error(capsys)
    assert calls == []


# ------------------------------------------------------------- full disk
def _synthetic_series(*_args, **_kw) -> TimeSeries:
    t = np.arange(50) * 1e-3
    names = ["T_sw", "T_tb", "theta_sw", "i_m", "x_r"]
    return TimeSeries(
        t=t, signals={n: np.sin(t * (i + 1)) for i, n in enumerate(names)}, units=dict.fromkeys(names, "1")
    )


def _full_disk_on(monkeypatch, name: str) -> None:
    """The write of ``name`` fails part-way with ENOSPC (after some bytes went to its temporary)."""
    real = results._stage

    def stage(path, content):
        if path.name != name:
            return real(path, content)

        def partial(fh):
            fh.write(b"{ half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return real(path, partial)

    monkeypatch.setattr(results, "_stage", stage)


def test_simulate_full_disk_is_one_error_and_no_partial_result(tmp_path, capsys, monkeypatch):
    import studies.runner

    monkeypatch.setattr(studies.runner, "simulate", _synthetic_series)
    out = tmp_path / "run"
    _full_disk_on(monkeypatch, "timeseries.json")
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert err == f"error: cannot write {out / 'timeseries.json'}: No space left on device"
    assert not out.exists()  # the folder it made is gone again, with the staged CSV
    # over an earlier result: the old files stay as they were, no temporaries appear
    monkeypatch.undo()
    monkeypatch.setattr(studies.runner, "simulate", _synthetic_series)
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 0
    (out / "mine.txt").write_text("user file")
    before = _tree(out)
    _full_disk_on(monkeypatch, "timeseries.png")
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 2
    assert "timeseries.png: No space left on device" in _one_error(capsys)
    assert _tree(out) == before


def test_write_files_is_all_or_nothing(tmp_path, monkeypatch):
    results.write_files({tmp_path / "a": "old a"})
    _full_disk_on(monkeypatch, "b")
    with pytest.raises(CepsError, match=r"cannot write .*b: No space left on device"):
        results.write_files({tmp_path / "a": "new a", tmp_path / "b": "new b"})
    assert {k: v for k, v in _tree(tmp_path).items() if k != results.OWNERSHIP} == {"a": b"old a"}


def test_csv_is_written_in_blocks_with_the_same_text(tmp_path, monkeypatch):
    """Block-wise formatting (for long runs) gives the rows ``%.10g`` would give in one piece."""
    monkeypatch.setattr(results, "CSV_BLOCK_ROWS", 7)
    t = np.arange(23) * 0.1
    x = np.exp(t) / 3
    csv, _ = TimeSeries(t=t, signals={"x": x}, units={"x": "m"}).write(tmp_path, "s")
    lines = csv.read_text().splitlines()
    assert lines[0] == "t [s],x [m]" and len(lines) == 24
    assert lines[1:] == [f"{a:.10g},{b:.10g}" for a, b in zip(t, x, strict=True)]
