"""Input files that mean nothing are refused in one line before anything is read or run.

Special files (a device, a FIFO without a writer, a folder), a file far larger than any
parameter file, an empty file, a key given twice, a number that underflows, a wrong unit
on an array table, and a file of another kind (a plant set given as a scenario).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import ParameterError
from plant.ceps import default_params_path
from studies import file_kinds
from studies.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "studies" / "scenarios" / "sine_steer.toml"
MAP = Path(__file__).resolve().parents[1] / "controllers" / "params" / "standard_map.toml"


def _errors(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]


def test_a_device_is_refused_without_reading_it(capsys):
    """/dev/zero is endless: refused from its stat, as a character device."""
    assert main(["params", "check", "/dev/zero"]) == 2
    assert _errors(capsys) == [
        "error: /dev/zero: a character device, not a regular file; give the path of a file"
    ]


def test_a_fifo_without_writer_does_not_block(tmp_path):
    """Opening a FIFO with no writer blocks forever: it must be refused before any open."""
    fifo = tmp_path / "params.toml"
    os.mkfifo(fifo)
    outcome: list[BaseException] = []

    def read() -> None:
        try:
            param_sets.read_toml(fifo)
        except BaseException as exc:  # noqa: BLE001 (handed to the test thread)
            outcome.append(exc)

    th = threading.Thread(target=read, daemon=True)
    th.start()
    th.join(20)
    if th.is_alive():  # release the blocked open before failing
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
        pytest.fail("reading a FIFO without a writer blocked")
    assert len(outcome) == 1 and isinstance(outcome[0], ParameterError)
    assert outcome[0].problems == ["a FIFO (named pipe), not a regular file; give the path of a file"]


def test_a_huge_file_is_refused_with_its_size(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(param_sets.TOML_MAX_BYTES + 1024 * 1024)  # sparse: no disk used
    assert main(["params", "check", str(big)]) == 2
    assert _errors(capsys) == [
        f"error: {big}: 17.0 MiB, larger than the 16.0 MiB an input of this kind may have; "
        "is it the right file?"
    ]


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n\n# and another\n"])
def test_an_empty_file_is_said_once(tmp_path, capsys, text):
    path = tmp_path / "empty.toml"
    path.write_text(text)
    assert main(["params", "check", str(path)]) == 2
    assert _errors(capsys) == [f"error: {path}: empty file: no key is set (only blank or comment lines)"]


def test_a_duplicated_key_is_named_with_its_table(tmp_path, capsys):
    text = default_params_path().read_text()
    head, sep, rest = text.partition("[torsion_bar]\n")
    first = rest.splitlines()[0]  # the table's first key, given again on the next line
    path = tmp_path / "dup.toml"
    path.write_text(head + sep + first + "\n" + rest)
    line = (head + sep).count("\n") + 2
    key = first.split("=")[0].strip()
    assert main(["params", "check", str(path)]) == 2
    assert _errors(capsys) == [
        f"error: {path}: key {key} in table [torsion_bar] is given twice (the second time at line {line}); "
        "each key may appear once"
    ]


def test_a_table_declared_twice_is_named(tmp_path, capsys):
    path = tmp_path / "twice.toml"
    path.write_text("[motor]\nR_m = 0.1\n\n[motor]\nL_m = 1e-4\n")
    assert main(["params", "check", str(path)]) == 2
    assert _errors(capsys) == [
        f"error: {path}: table [motor] is declared twice (the second time at line 4); merge the two"
    ]


def test_an_underflowing_number_is_not_called_zero(tmp_path, capsys):
    """1e-400 is no double: the value would be 0, which the range check would call out of range."""
    text = default_params_path().read_text()
    lines = text.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("J_sw ="))
    lines[k] = 'J_sw = "1e-400 kg*m^2"'
    path = tmp_path / "tiny.toml"
    path.write_text("\n".join(lines) + "\n")
    assert main(["params", "check", str(path)]) == 2
    assert _errors(capsys) == [
        f"error: {path}: steering_wheel.J_sw: '1e-400 kg*m^2' underflows to 0: a double holds no magnitude "
        "below 5e-324; check the exponent"
    ]


def test_a_wrong_unit_on_an_array_table_is_said_once(tmp_path, capsys):
    """The map's speed table in Hz: one line for its unit, not one per element."""
    text = MAP.read_text()
    assert text.count('v_veh = { unit = "km/h"') == 1
    path = tmp_path / "map.toml"
    path.write_text(text.replace('v_veh = { unit = "km/h"', 'v_veh = { unit = "Hz"'))
    assert main(["simulate", str(SCENARIO), "--controller", str(path), "--out", str(tmp_path / "o")]) == 2
    assert _errors(capsys) == [
        f"error: {path}: boost.v_veh.unit: unit 'Hz' has the wrong dimension: expected m/s "
        "([length] / [time]), got Hz (1 / [time])"
    ]
    assert not (tmp_path / "o").exists()


PLANT_LOOK = (
    "this looks like a plant parameter set (top-level keys steering_wheel, torsion_bar, motor, power_stage"
)


@pytest.mark.parametrize("where", ["scenario", "controller"])
def test_a_plant_file_given_as_another_kind_says_what_it_looks_like(tmp_path, capsys, where):
    plant = str(default_params_path())
    args = [plant] if where == "scenario" else [str(SCENARIO), "--controller", plant]
    assert main(["simulate", *args, "--out", str(tmp_path / "o")]) == 2
    errors = _errors(capsys)
    want = "simulate scenario" if where == "scenario" else "parameter file of the 'map' law"
    assert len(errors) == 1
    assert errors[0].startswith(f"error: {plant}: {PLANT_LOOK}")
    assert errors[0].endswith(f"and 14 more), not a {want}")


def test_a_plant_file_as_design_options_says_what_it_looks_like():
    from controllers import design

    file_kinds.register()
    with pytest.raises(ParameterError) as info:
        param_sets.load_toml(design.DesignOptions, default_params_path())
    assert len(info.value.problems) == 1
    assert info.value.problems[0].startswith(PLANT_LOOK)
    assert info.value.problems[0].endswith("not a design options file (--options)")


def test_a_scenario_given_as_a_plant_set_says_so(capsys):
    assert main(["params", "check", str(SCENARIO)]) == 2
    errors = _errors(capsys)
    assert len(errors) == 1
    assert "this looks like a simulate scenario (top-level keys duration" in errors[0]
    assert errors[0].endswith("not a plant parameter set")


def test_a_file_of_no_known_kind_lists_its_keys_once(tmp_path, capsys):
    path = tmp_path / "other.toml"
    path.write_text('colour = "red"\nsize = 3\n')
    assert main(["params", "check", str(path)]) == 2
    errors = _errors(capsys)
    assert len(errors) == 1
    assert errors[0].startswith(
        f"error: {path}: not a plant parameter set: 2 of its 2 top-level keys (colour, size) are not keys of "
        "a plant parameter set, which has steering_wheel, torsion_bar"
    )
