"""``identify`` at its limits: records streamed in blocks (same values and line numbers as one
piece), a record too large for the memory refused with its size before any is read, special
files refused, the winding scan equal to its recurrence, identified values outside their
plausible range warned about as ``params check`` does, and a run that identified nothing non-zero."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.results import format_bytes
from studies.cli import main
from studies.identify import data, synthetic
from studies.identify import motor as motor_id
from studies.identify.data import FORMATS, DataError, read_record, write_record
from studies.standard._rigsim import RigIntegration

SIM = RigIntegration(rtol=1e-8, atol=1e-10)
HEADER = "t [s],V [V],i_m [A],T_shaft [N*m]"


def _errors(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]


def _rows(n: int, start: int = 0) -> str:
    return "".join(f"{k * 1e-4:.6g},{math.sin(k):.6g},{math.cos(k):.6g},{0.05 * math.cos(k):.6g}\n"
                   for k in range(start, start + n))  # fmt: skip


# ---------------------------------------------------------------------- streaming
def test_a_record_read_in_blocks_is_the_record_read_whole(tmp_path, monkeypatch):
    text = "# a comment\n" + HEADER + "\n" + _rows(20) + "# a comment inside\n\n" + _rows(25, 20)
    path = tmp_path / "r.csv"
    path.write_text(text)
    whole = read_record(path, FORMATS["motor"])
    monkeypatch.setattr(data, "BLOCK_ROWS", 7)
    blocks = read_record(path, FORMATS["motor"])
    assert np.array_equal(whole.t, blocks.t)
    for k in ("V", "i_m", "T_shaft"):
        assert np.array_equal(whole[k], blocks[k])
    assert len(whole.t) == 45 and whole.t[30] == pytest.approx(30e-4)
    assert whole["V"][5] == pytest.approx(math.sin(5), abs=1e-6)


def test_a_bad_cell_in_a_later_block_is_named_by_its_line(tmp_path, monkeypatch):
    monkeypatch.setattr(data, "BLOCK_ROWS", 8)
    lines = [HEADER] + _rows(40).splitlines()
    lines[30] = lines[30].replace(lines[30].split(",")[2], "nan", 1)  # file line 31
    lines[35] = lines[35].rsplit(",", 1)[0] + ",x"  # file line 36
    path = tmp_path / "r.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as err:
        read_record(path, FORMATS["motor"])
    assert str(err.value) == f"{path}: line 36: column 'T_shaft': 'x' is not a number"
    lines[35] = lines[35].rsplit(",", 1)[0] + ",0.1"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as err:
        read_record(path, FORMATS["motor"])
    assert str(err.value) == (f"{path}: missing, NaN or infinite values (column 'i_m' at line(s) 31); remove "
                              "or repair those rows")  # fmt: skip


def test_a_row_with_an_extra_value_in_a_block_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(data, "BLOCK_ROWS", 8)
    lines = [HEADER] + _rows(20).splitlines()
    lines[12] += ",7"
    path = tmp_path / "r.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"line 13: 5 values, the header has 4 columns"):
        read_record(path, FORMATS["motor"])


@pytest.mark.parametrize(("path", "kind"), [("/dev/zero", "a character device")])
def test_a_special_file_is_refused_before_reading(tmp_path, capsys, path, kind):
    assert main(["identify", "motor", path, "--out", str(tmp_path / "o")]) == 2
    assert _errors(capsys) == [f"error: {path}: {kind}, not a regular file; give the path of a file"]


def test_a_record_too_large_for_the_memory_is_refused_with_its_size(tmp_path, capsys, monkeypatch):
    path = tmp_path / "big.csv"
    path.write_text(HEADER + "\n" + _rows(2000))
    calls = []
    monkeypatch.setattr("studies.identify.command.read_record", lambda *a, **k: calls.append(a))
    monkeypatch.setattr(data, "available_memory", lambda: 2**20)  # 1 MiB free
    rows, need = data.estimated_bytes(path, FORMATS["motor"])
    assert rows == pytest.approx(2000, rel=0.02) and need == rows * 4 * data.BYTES_PER_ROW_VALUE
    assert main(["identify", "motor", str(path), "--out", str(tmp_path / "o")]) == 2
    fit = int(0.5 * 2**20 / (4 * data.BYTES_PER_ROW_VALUE))
    assert _errors(capsys) == [
        f"error: {path}: {format_bytes(path.stat().st_size)}, about {rows:,} rows: identifying it needs "
        f"about {format_bytes(need)} of memory, more than 50% of the 1.0 MiB available; at most about "
        f"{fit:,} rows fit: cut the record or keep every k-th row before identifying"
    ]
    assert calls == []


# ---------------------------------------------------------------------- the winding scan
def test_the_winding_scan_is_the_documented_recurrence():
    """The scan (one CasADi step mapped over the samples) against the module docstring's recurrence
    written out in numpy, on an uneven grid with a voltage jump."""
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(1e-5, 3e-5, 60))
    V = np.where(t > t[25], 2.0, 0.3) + 0.01 * np.sin(1e4 * t)
    R, L, i0, jump = 0.06, 1.1e-4, 0.4, 0.1
    got = np.array(ca.evalf(motor_id.simulate_current(t, V, ca.DM(i0), ca.DM(R), ca.DM(L), jump))).ravel()
    lam = R / L
    want = [i0]
    for k in range(len(t) - 1):
        h = t[k + 1] - t[k]
        e = math.exp(-lam * h)
        phi0 = (1 - e) / lam
        phi1 = (h * phi0 - (1 - e * (1 + lam * h)) / lam**2) / h
        Vn = V[k] if abs(V[k + 1] - V[k]) > jump * np.ptp(V) else V[k + 1]
        want.append(e * want[-1] + (V[k] * phi0 + (Vn - V[k]) * phi1) / L)
    assert got == pytest.approx(np.array(want), rel=1e-12, abs=1e-15)


# ---------------------------------------------------------------------- what the values mean
@pytest.fixture(scope="module")
def motor_truth(default_params):
    truth = param_sets.replace(default_params, **{"motor.R_m": 0.07, "motor.L_m": 1.2e-4, "motor.k_t": 0.055})
    return synthetic.motor_record(truth, [10.0, -10.0, 20.0], 0.005, 2e-5,
                          synthetic.Noise({"i_m": 0.05, "T_shaft": 0.005}, 7), SIM)  # fmt: skip


def test_relabelled_header_units_warn_like_params_check(tmp_path, capsys, motor_truth):
    """The numbers in SI, the header saying ms, mV, mA, N*cm: k_t comes out 10 x (0.55 N m/A) and
    L_m 1e-3 x (0.12 uH), both outside their plausible ranges: warned as params check warns."""
    rec = motor_truth
    path = write_record(tmp_path / "m.csv", FORMATS["motor"], rec.t, rec.data)
    text = path.read_text().replace(HEADER, "t [ms],V [mV],i_m [mA],T_shaft [N*cm]")
    path.write_text(text)
    assert main(["identify", "motor", str(path), "--out", str(tmp_path / "out")]) == 0
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    fitted = param_sets.load(
        type(rec_plant()), param_sets.read_toml(tmp_path / "out" / "params.toml"), plausibility=False
    )
    assert fitted.motor.k_t == pytest.approx(0.55, rel=0.02)
    assert fitted.motor.L_m == pytest.approx(1.2e-7, rel=0.05)
    spec_kt = param_sets.spec_of(next(f for f in _fields(fitted.motor) if f.name == "k_t"))
    spec_L = param_sets.spec_of(next(f for f in _fields(fitted.motor) if f.name == "L_m"))
    tail = "of a passenger-car C-EPS (identified: check the units in the data's header)"
    assert warnings == [
        f"warning: identified set: motor.k_t: {spec_kt.show(fitted.motor.k_t)} is outside the plausible "
        f"range {spec_kt.typical_text()} {tail}",
        f"warning: identified set: motor.L_m: {spec_L.show(fitted.motor.L_m)} is outside the plausible "
        f"range {spec_L.typical_text()} {tail}",
    ]


def rec_plant():
    from plant.ceps import load_params

    return load_params()


def _fields(obj):
    import dataclasses

    return dataclasses.fields(obj)


def test_a_record_that_identifies_nothing_exits_non_zero(tmp_path, capsys):
    path = tmp_path / "zero.csv"
    path.write_text(HEADER + "\n" + "".join(f"{k * 1e-4:g},0,0,0\n" for k in range(50)))
    out = tmp_path / "out"
    assert main(["identify", "motor", str(path), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "motor.R_m                        unidentifiable" in captured.out
    assert _errors_of(captured.err) == [
        f"error: identify motor: nothing was identified from the data (every value unidentifiable, see "
        f"{out / 'identification.json'}); the parameter set written is the start set"
    ]
    assert (out / "identification.json").exists()


def _errors_of(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("error:")]


def test_synthetic_record_written_and_read_back_is_the_same(tmp_path, motor_truth):
    path = write_record(tmp_path / "m.csv", FORMATS["motor"], motor_truth.t, motor_truth.data)
    back = read_record(Path(path), FORMATS["motor"])
    assert back.t == pytest.approx(motor_truth.t, rel=1e-9)
    assert back["i_m"] == pytest.approx(motor_truth["i_m"], rel=1e-9, abs=1e-12)
