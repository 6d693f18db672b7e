"""Bad input to ``ceps-ctrl study``: one-line error, exit status 2, nothing written."""

from __future__ import annotations

from studies.cli import main


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [e for e in err if e.startswith("error:")]
    assert len(errors) == 1, err
    return errors[0]


def test_unknown_study(tmp_path, capsys):
    assert main(["study", "no-such-study", "--out", str(tmp_path / "o")]) == 2
    assert "no-such-study" in _one_error(capsys)
    assert not (tmp_path / "o").exists()


def test_unknown_set_key(tmp_path, capsys):
    assert main(["study", "worm-efficiency", "--out", str(tmp_path / "o"), "--set", "wheel_sped=1"]) == 2
    assert "wheel_sped" in _one_error(capsys)
    assert not (tmp_path / "o").exists()


def test_wrong_unit(tmp_path, capsys):
    assert main(["study", "worm-efficiency", "--out", str(tmp_path / "o"), "--set", 'wheel_speed="3 N"']) == 2
    assert "wheel_speed" in _one_error(capsys)
    assert not (tmp_path / "o").exists()


def test_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rc = main(["study", "motor-quadrants", "--out", str(blocker / "o"), "--set", "speeds=11"])
    assert rc == 2
    assert "cannot write" in _one_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
