"""Scenario values that the ECU's sampling or double precision make meaningless, refused or warned
before the simulation: a run shorter than one sample, a decimation that keeps one row, a tolerance
below round-off, and an input that starts after the run ends."""

from __future__ import annotations

from pathlib import Path

import pytest

from ceps_ctrl.integrators import MIN_RTOL
from studies.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "studies" / "scenarios" / "sine_steer.toml"


@pytest.fixture
def no_simulation(monkeypatch):
    import studies.runner

    calls = []
    monkeypatch.setattr(studies.runner, "simulate", lambda *a, **k: calls.append(a) or (_ for _ in ()).throw(
        AssertionError("simulated")))  # fmt: skip
    return calls


def _scenario(tmp_path: Path, old: str, new: str) -> Path:
    text = SCENARIO.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "sc.toml"
    path.write_text(text.replace(old, new))
    return path


def _errors(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]


def _refused(tmp_path: Path, capsys, old: str, new: str) -> tuple[Path, list[str]]:
    """The scenario with ``old`` replaced by ``new``, simulated: exit status 2; its path and error lines."""
    path = _scenario(tmp_path, old, new)
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    return path, _errors(capsys)


def test_a_run_shorter_than_one_ecu_sample_is_refused(tmp_path, capsys, no_simulation):
    path, errors = _refused(tmp_path, capsys, 'duration = "10 s"', 'duration = "0.4 ms"')
    assert errors == [
        f"error: {path}: duration: 400 us is shorter than one ECU sample (1 ms): the run would hold the "
        "t = 0 row alone; allowed duration >= 1 ms"
    ]
    assert no_simulation == []


def test_a_decimation_that_keeps_one_row_is_refused(tmp_path, capsys, no_simulation):
    """10 s at the 1 kHz ECU rate are 10 000 samples: every 1e8-th keeps only t = 0."""
    path, errors = _refused(tmp_path, capsys, "decimate = 1 ", "decimate = 100000000 ")
    assert errors == [
        f"error: {path}: output.decimate: 100000000 is more than the run's 10000 ECU samples: the series "
        "would keep the t = 0 row alone; allowed decimate <= 10000"
    ]


def test_a_tolerance_below_round_off_is_refused_before_the_run(tmp_path, capsys, no_simulation):
    path, errors = _refused(tmp_path, capsys, "rtol = 1e-3", "rtol = 1e-16")
    assert MIN_RTOL == pytest.approx(100 * 2.220446049250313e-16)
    assert errors == [
        f"error: {path}: integration.rtol: 1e-16 is below what the integrator can reach in double precision: "
        "under 2.2e-14 (100 machine epsilons) its error estimate is round-off and the step shrinks until the "
        "run fails; allowed rtol >= 2.2e-14"
    ]


def test_a_rig_tolerance_below_round_off_is_refused_by_the_study(tmp_path, capsys):
    argv = ["study", "worm-efficiency", "--out", str(tmp_path / "o"), "--set", "integration.rtol=1e-17"]
    assert main(argv) == 2
    errors = _errors(capsys)
    assert len(errors) == 1 and "integration.rtol: 1e-17 is below what the integrator can reach" in errors[0]


def test_a_step_after_the_end_of_the_run_is_warned(tmp_path, capsys, monkeypatch):
    """A rack-force step at 50 s in a 10 s run would never act: said once, and the run goes on."""
    import studies.runner

    text = SCENARIO.read_text()
    text = text.replace('[rack.force]\nkind = "constant"\namplitude = "0 N"', '[rack.force]\nkind = "step"\n'
                        'amplitude = "500 N"')  # fmt: skip
    head, sep, tail = text.partition("[rack.force]")
    tail = tail.replace('t_start = "0 s"', 't_start = "50 s"', 1)
    path = tmp_path / "late.toml"
    path.write_text(head + sep + tail)
    ran = []

    def fake(*a, **k):
        ran.append(a)
        raise KeyboardInterrupt  # the check passed: stop here

    monkeypatch.setattr(studies.runner, "simulate", fake)
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 130
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    assert warnings == [
        f"warning: {path}: rack.force.t_start: the step starts at 50 s, at or after the end of the run "
        "(10 s): it never applies"
    ]
    assert len(ran) == 1
