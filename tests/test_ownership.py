"""Nothing of the user's is overwritten: a command replaces only what it wrote.

The rule lives in :mod:`ceps_ctrl.results` (the folder's manifest of the files this program
wrote), so every command that writes through it keeps it; each command also checks the
names it will write before it does any work. Also: an empty ``--out``, a dangling link as
``--out``, SIGTERM during a write, and temporaries left by a killed run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ceps_ctrl import results
from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import TimeSeries
from ceps_ctrl.signals import EXIT_TERMINATED
from studies import study as study_mod
from studies.cli import main
from studies.standard._rigsim import RigIntegration

SCENARIO = Path(__file__).resolve().parents[1] / "studies" / "scenarios" / "sine_steer.toml"
RULE = "a command replaces only what it wrote: move them away or choose another folder"


def _errors(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]


def _series(*_args, **_kw) -> TimeSeries:
    t = np.arange(20) * 1e-3
    names = ["T_sw", "T_tb", "theta_sw", "i_m", "x_r"]
    return TimeSeries(t=t, signals={n: np.cos(t * (i + 1)) for i, n in enumerate(names)},
                      units=dict.fromkeys(names, "1"))  # fmt: skip


@pytest.fixture
def fake_simulate(monkeypatch):
    """``simulate`` returns a short synthetic series and records its calls."""
    import studies.runner

    calls = []

    def sim(*a, **k):
        calls.append(a)
        return _series()

    monkeypatch.setattr(studies.runner, "simulate", sim)
    return calls


# ---------------------------------------------------------------------- the rule itself
def test_write_files_refuses_the_users_files_naming_all_and_writes_nothing(tmp_path):
    (tmp_path / "a.csv").write_text("the user's a")
    (tmp_path / "c.txt").write_text("the user's c")
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(CepsError) as err:
        results.write_files({tmp_path / n: "new" for n in ("a.csv", "b.json", "c.txt")})
    assert str(err.value) == (
        f"{tmp_path} holds files that this command would replace: a.csv (not written by ceps-ctrl); "
        f"c.txt (not written by ceps-ctrl); {RULE}"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # b.json not written either
    assert (tmp_path / "a.csv").read_text() == "the user's a"


def test_own_files_are_replaced_and_an_edited_one_is_refused(tmp_path):
    results.write_files({tmp_path / "a.csv": "1", tmp_path / "b.csv": "2"})
    results.write_files({tmp_path / "a.csv": "10", tmp_path / "b.csv": "20"})  # its own: replaced
    assert (tmp_path / "a.csv").read_text() == "10"
    (tmp_path / "b.csv").write_text("21")  # the user edits one
    with pytest.raises(CepsError, match=r"b\.csv \(changed since ceps-ctrl wrote it\); a command replaces"):
        results.write_files({tmp_path / "a.csv": "100", tmp_path / "b.csv": "200"})
    assert (tmp_path / "b.csv").read_text() == "21" and (tmp_path / "a.csv").read_text() == "10"


def test_a_touched_but_unchanged_file_is_still_its_own(tmp_path):
    """Only the time changed (``touch``, a copy with new times): the content's SHA-256 decides."""
    results.write_files({tmp_path / "a.csv": "same"})
    st = os.stat(tmp_path / "a.csv")
    os.utime(tmp_path / "a.csv", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    results.write_files({tmp_path / "a.csv": "next"})
    assert (tmp_path / "a.csv").read_text() == "next"


def test_a_crash_between_the_renames_leaves_every_file_its_own(tmp_path, monkeypatch):
    """The manifest is renamed first and lists old and new entries: whichever file each is, it is ours."""
    results.write_files({tmp_path / "a": "old a", tmp_path / "b": "old b"})
    real = os.replace
    seen = []

    def crash_before_b(src, dst):
        if Path(dst).name == "b":
            raise KeyboardInterrupt  # killed between the renames
        seen.append(Path(dst).name)
        return real(src, dst)

    monkeypatch.setattr(results.os, "replace", crash_before_b)
    with pytest.raises(KeyboardInterrupt):
        results.write_files({tmp_path / "a": "new a", tmp_path / "b": "new b"})
    monkeypatch.undo()
    assert seen == [results.OWNERSHIP, "a"]
    assert (tmp_path / "a").read_text() == "new a" and (tmp_path / "b").read_text() == "old b"
    results.write_files({tmp_path / "a": "third a", tmp_path / "b": "third b"})  # both still its own
    assert (tmp_path / "b").read_text() == "third b"
    listed = json.loads((tmp_path / results.OWNERSHIP).read_text())["files"]
    assert sorted(listed) == ["a", "b"]


def test_a_foreign_file_under_the_manifest_name_is_not_taken_over(tmp_path):
    (tmp_path / results.OWNERSHIP).write_text("my notes")
    with pytest.raises(CepsError, match="is not the list of files this program wrote there"):
        results.write_files({tmp_path / "a": "x"})
    assert (tmp_path / results.OWNERSHIP).read_text() == "my notes"


# ---------------------------------------------------------------------- each command, before work
def test_simulate_refuses_a_users_timeseries_before_simulating(tmp_path, capsys, fake_simulate):
    out = tmp_path / "run"
    out.mkdir()
    (out / "timeseries.csv").write_text("my measurement")
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 2
    assert _errors(capsys) == [
        f"error: --out {out} holds files that this command would replace: timeseries.csv (not written by "
        f"ceps-ctrl); {RULE}"
    ]
    assert fake_simulate == [] and (out / "timeseries.csv").read_text() == "my measurement"
    (out / "timeseries.csv").unlink()
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 0
    assert main(["simulate", str(SCENARIO), "--out", str(out)]) == 0  # its own files: replaced
    assert len(fake_simulate) == 2


def test_linearize_refuses_a_users_file_before_linearising(tmp_path, capsys, monkeypatch):
    import studies.linear.command as linear_command
    calls = []
    monkeypatch.setattr(linear_command, "operating_point", lambda *a, **k: calls.append(a))
    (tmp_path / "eigenvalues.json").write_text("{}")
    assert main(["linearize", "--out", str(tmp_path)]) == 2
    assert _errors(capsys) == [
        f"error: --out {tmp_path} holds files that this command would replace: eigenvalues.json (not "
        f"written by ceps-ctrl); {RULE}"
    ]
    assert calls == []


def test_identify_refuses_a_users_params_before_reading_the_data(tmp_path, capsys, monkeypatch):
    import studies.identify.command as command
    calls = []
    monkeypatch.setattr(command, "read_record", lambda *a: calls.append(a))
    (tmp_path / "params.toml").write_text("# my set\n")
    (tmp_path / "fit_record2.png").write_bytes(b"png")
    rec = tmp_path / "r.csv"
    rec.write_text("t [s],V [V],i_m [A],T_shaft [N*m]\n")
    assert main(["identify", "motor", str(rec), str(rec), "--out", str(tmp_path)]) == 2
    assert _errors(capsys) == [
        f"error: --out {tmp_path} holds files that this command would replace: params.toml (not written by "
        f"ceps-ctrl); fit_record2.png (not written by ceps-ctrl); {RULE}"
    ]
    assert calls == []


def test_a_sweep_refuses_a_users_table_in_a_folder_without_its_manifest(tmp_path):
    from studies.sweep import run_sweep

    (tmp_path / "results.csv").write_text("my table")
    with pytest.raises(CepsError) as err:
        run_sweep([{"x": 1.0}], _square, tmp_path, progress=False)
    assert str(err.value) == (
        f"{tmp_path} holds results.csv without sweep.json: not a sweep folder this program wrote, and a "
        "sweep would replace them; choose another folder or move them away"
    )
    assert (tmp_path / "results.csv").read_text() == "my table"


def _square(point: dict) -> dict:
    return {"y": point["x"] ** 2}


# ---------------------------------------------------------------------- --out itself
@pytest.mark.parametrize("argv", [
    ["simulate", str(SCENARIO)], ["study", "motor-quadrants"], ["linearize"], ["identify", "motor", "x.csv"],
])  # fmt: skip
def test_an_empty_out_is_refused(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", ""]) == 2
    assert _errors(capsys) == [
        "error: --out '': an empty path; name a folder ('.' for the working directory)"
    ]
    assert list(tmp_path.iterdir()) == []


def test_a_dangling_link_as_out_is_refused_before_simulating(tmp_path, capsys, fake_simulate):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    assert main(["simulate", str(SCENARIO), "--out", str(link)]) == 2
    assert _errors(capsys) == [
        f"error: --out {link}: cannot write there: {link} is a symbolic link to {tmp_path / 'gone'}, which "
        "does not exist; remove the link or create its target"
    ]
    deeper = link / "a" / "b"
    assert main(["simulate", str(SCENARIO), "--out", str(deeper)]) == 2
    assert f"{link} is a symbolic link to {tmp_path / 'gone'}, which does not exist" in _errors(capsys)[0]
    assert fake_simulate == []
    assert not (tmp_path / "gone").exists()


# ---------------------------------------------------------------------- SIGTERM and stale temporaries
def _fake_study() -> tuple[study_mod.Study, study_mod.StudyContext, study_mod.StudyResult]:
    tol = RigIntegration(rtol=1e-6, atol=1e-8)
    study = study_mod.Study("probe", "probe study", RigIntegration, "motor-quadrants.toml", lambda ctx: None)
    res = study_mod.StudyResult(tables={"a": study_mod.Table({"x": np.arange(3.0)}, {"x": "m"})})
    return study, study_mod.StudyContext(plant=tol, scenario=tol), res


def test_sigterm_while_a_study_is_written_cleans_up_and_exits_143(tmp_path, capsys, monkeypatch):
    """SIGTERM arrives while the study's folder is being built: the temporary goes, status 143."""
    study, ctx, res = _fake_study()
    real = study_mod.atomic_write

    def write_then_terminate(path, *a, **k):
        out = real(path, *a, **k)
        assert any(p.name.startswith(".probe.") for p in tmp_path.iterdir())  # the temporary exists
        os.kill(os.getpid(), signal.SIGTERM)
        return out

    monkeypatch.setattr(study_mod, "atomic_write", write_then_terminate)
    fake = study_mod.Study(study.name, study.title, RigIntegration, study.scenario_file, lambda c: res)
    monkeypatch.setattr(study_mod, "registry", lambda: {"probe": fake})
    monkeypatch.setattr(study_mod.Study, "scenario", lambda self, o=None: ctx.scenario)
    rc = main(["study", "probe", "--out", str(tmp_path)])
    assert rc == EXIT_TERMINATED == 143
    err = capsys.readouterr().err
    assert "terminated (SIGTERM)" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the command's handler is gone again


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_temporaries_of_a_killed_run_are_removed_by_the_next_one(tmp_path):
    study, ctx, res = _fake_study()
    host = results.temp_prefix("x").split("@")[1].rstrip(".")
    dead = tmp_path / f".probe.{_dead_pid()}@{host}.k3j2"
    dead.mkdir()
    (dead / "half.csv").write_text("1,2")
    dead_file = tmp_path / f".other.csv.{_dead_pid()}@{host}.a1.tmp"
    dead_file.write_text("x")
    alive = tmp_path / f".probe.{os.getppid()}@{host}.q9"  # a run that still goes on: left alone
    alive.mkdir()
    other_host = tmp_path / f".probe.{_dead_pid()}@elsewhere.z1"  # another machine's: not judged here
    other_host.mkdir()
    study_mod.write_result(study, ctx, res, tmp_path, "src")
    assert not dead.exists()
    assert alive.exists() and other_host.exists() and dead_file.exists()  # .other.csv is not the study's
    results.write_files({tmp_path / "other.csv": "y"})
    assert not dead_file.exists()
