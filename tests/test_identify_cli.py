"""``ceps-ctrl identify``: record formats, bad data refused with one clear message, the written files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from plant.ceps import load_params
from studies.cli import main
from studies.identify import synthetic
from studies.identify.data import FORMATS, DataError, read_record, write_record
from studies.identify.report import toml_text
from studies.standard._rigsim import RigIntegration

SIM = RigIntegration(rtol=1e-8, atol=1e-10)

GOOD = "t [s],V [V],i_m [A],T_shaft [N*m]\n" + "".join(
    f"{k * 1e-3},{1.0},{k * 0.1},{k * 0.005}\n" for k in range(12)
)


def _write(tmp_path: Path, text: str, name: str = "rec.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    return err


def test_header_units_are_converted_to_si(tmp_path) -> None:
    text = "# a comment\nT_shaft [mN*m],t [ms],i_m [mA],V [V],extra [1]\n"
    text += "".join(f"{k * 5.0},{k * 1.0},{k * 100.0},2.0,7\n" for k in range(12))
    rec = read_record(_write(tmp_path, text), FORMATS["motor"])
    assert rec.t[3] == pytest.approx(3e-3)
    assert rec["i_m"][3] == pytest.approx(0.3)
    assert rec["T_shaft"][3] == pytest.approx(0.015)
    assert "extra" not in rec.data


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("t [s],V [V],i_m [A]\n" + "0,1,2\n" * 12, "missing column(s) T_shaft [N*m]"),
        (GOOD.replace("T_shaft [N*m]", "T_shaft [A]"), "column 'T_shaft' [A]: wrong unit"),
        (GOOD.replace("i_m [A]", "i_m"), "column 'i_m' has no unit"),
        (GOOD.replace("0.004,1.0", "0.002,1.0"), "time does not increase"),
        (GOOD.replace("0.005,1.0,0.5,0.025", "0.005,1.0,nan,0.025"), "NaN"),
        (GOOD.replace("0.005,1.0,0.5,0.025", "0.005,1.0,,0.025"), "column 'i_m' at line(s) 7"),
        (GOOD.replace("0.005,1.0,0.5,0.025", "0.005,1.0,x,0.025"), "'x' is not a number"),
        ("t [s],V [V],i_m [A],T_shaft [N*m]\n0,1,1,1\n", "needs at least"),
        (GOOD.replace("V [V],i_m [A]", "V [V],V [V]"), "appears twice"),
    ],
)
def test_bad_records_are_refused_naming_the_problem(tmp_path, capsys, text, needle) -> None:
    path = _write(tmp_path, text)
    err = _error(capsys, ["identify", "motor", str(path), "--out", str(tmp_path / "o")])
    assert needle in err, err
    assert not (tmp_path / "o").exists()


def test_column_step_needs_its_rig_constants(tmp_path, capsys) -> None:
    text = "# k_load = 2000 N*m/rad\n# J_in = 1e-3 kg*m^2\nt [s],T_in [N*m],T_load [N*m]\n" + "".join(
        f"{k},1,1\n" for k in range(12)
    )
    err = _error(
        capsys, ["identify", "column-step", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")]
    )
    assert "missing rig constant c_load" in err
    bad = text.replace("2000 N*m/rad", "2000 N*m")
    err = _error(
        capsys, ["identify", "column-step", str(_write(tmp_path, bad)), "--out", str(tmp_path / "o")]
    )
    assert "constant k_load" in err


def test_friction_needs_a_known_contact_and_positive_load(tmp_path, capsys) -> None:
    text = "t [s],v [m/s],N [N],F [N]\n" + "".join(f"{k},0.01,{20 - 3 * k},1\n" for k in range(12))
    path = str(_write(tmp_path, text))
    out = str(tmp_path / "o")
    assert "--contact is required" in _error(capsys, ["identify", "friction", path, "--out", out])
    err = _error(capsys, ["identify", "friction", path, "--out", out, "--contact", "worm.mesh"])
    assert "not a LuGre contact" in err and "worm.mesh.friction" in err
    err = _error(capsys, ["identify", "friction", path, "--out", out, "--contact", "worm.mesh.friction"])
    assert "normal load N must be > 0" in err


def test_friction_plateaus_in_one_direction_only(tmp_path, capsys) -> None:
    t = np.arange(400) * 1e-3
    v = np.repeat([1e-3, 5e-3, 2e-2, 1e-1], 100)
    path = write_record(tmp_path / "f.csv", FORMATS["friction"], t, {"v": v, "N": 0 * t + 20, "F": 0 * t + 1})
    err = _error(capsys, ["identify", "friction", str(path), "--out", str(tmp_path / "o"),
                          "--contact", "worm.mesh.friction"])  # fmt: skip
    assert "no constant-speed plateau at negative slip" in err


def test_describe_prints_the_format(capsys) -> None:
    assert main(["identify", "column-step", "--describe"]) == 0
    out = capsys.readouterr().out
    assert "T_load [N*m]" in out and "k_load [N*m/rad]" in out and "J_in [kg*m^2]" in out


def test_toml_writer_round_trips_a_parameter_set(default_params, tmp_path) -> None:
    text = toml_text(param_sets.to_tree(default_params), {"worm.mesh.friction.mu_c": "a comment"}, "header")
    path = _write(tmp_path, text, "p.toml")
    assert param_sets.flatten(load_params(path)) == param_sets.flatten(default_params)
    assert "mu_c = 0.05  # a comment" in text


def test_identify_motor_writes_a_loadable_set_with_the_estimates(default_params, tmp_path, capsys) -> None:
    truth = param_sets.replace(default_params, **{"motor.R_m": 0.07, "motor.L_m": 1.2e-4, "motor.k_t": 0.055})
    rec = synthetic.motor_record(
        truth, [10.0, -10.0, 20.0], 0.005, 2e-5, synthetic.Noise({"i_m": 0.05, "T_shaft": 0.005}, 7), SIM
    )
    data = write_record(tmp_path / "m.csv", FORMATS["motor"], rec.t, rec.data)
    out = tmp_path / "out"
    assert main(["identify", "motor", str(data), "--out", str(out)]) == 0
    fitted = load_params(out / "params.toml")
    meta = json.loads((out / "identification.json").read_text())
    for name, truth_value in (("motor.R_m", 0.07), ("motor.L_m", 1.2e-4), ("motor.k_t", 0.055)):
        e = meta["estimates"][name]
        assert e["status"] == "identified"
        group, leaf = name.split(".")
        assert getattr(getattr(fitted, group), leaf) == pytest.approx(e["value"], rel=1e-12)
        assert e["interval"][0] <= truth_value <= e["interval"][1]
    kb = meta["estimates"]["motor.k_bemf"]
    assert kb["value"] is None and kb["status"] == "not identified"
    assert fitted.motor.k_bemf == default_params.motor.k_bemf
    assert fitted.worm == default_params.worm  # everything else is the start set
    assert (out / "fit_record1.png").stat().st_size > 0
    assert "motor.R_m" in capsys.readouterr().out


def test_read_record_reports_the_file(tmp_path) -> None:
    with pytest.raises(DataError, match="cannot read"):
        read_record(tmp_path / "absent.csv", FORMATS["motor"])
