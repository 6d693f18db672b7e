"""Parameter loading: units, SI conversion and one clear message per bad input."""

from __future__ import annotations

import copy
import functools
import json
import math
import tomllib
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import ParameterError, PlausibilityWarning
from plant.ceps import default_params_path, load_params
from plant.parameters import CepsParams
from studies import cli


@pytest.fixture(scope="module")
def default_tree() -> dict[str, Any]:
    """The shipped default set as a raw TOML tree (values still with units)."""
    return tomllib.loads(default_params_path().read_text())


def _tree(default_tree: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """A deep copy of the raw tree with dotted keys set (value None deletes the key)."""
    tree = copy.deepcopy(default_tree)
    for dotted, value in changes.items():
        node = tree
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node[part]
        if value is None:
            del node[leaf]
        else:
            node[leaf] = value
    return tree


def _problems(tree: dict[str, Any], cls: type = CepsParams) -> list[str]:
    """The problem lines that loading ``tree`` as ``cls`` reports (fails if it loads)."""
    with pytest.raises(ParameterError) as info:
        param_sets.load(cls, tree)
    return info.value.problems


def test_default_set_loads_with_expected_si_values() -> None:
    """The shipped set loads, and its unit-bearing values are in SI (docs/physics/parameters.md)."""
    p = load_params()
    assert p.worm.gamma == pytest.approx(math.radians(10.0), rel=1e-15)
    assert p.worm.r_wg == pytest.approx(0.011, rel=1e-15)
    assert p.worm.h0 == pytest.approx(5e-6, rel=1e-15)
    assert p.rack_pinion.r_p == pytest.approx(7.5e-3, rel=1e-15)
    assert p.worm.mesh.friction.v_sb == pytest.approx(5e-3, rel=1e-15)
    assert p.torsion_bar.k_tb == pytest.approx(143.0, rel=1e-15)
    # the wheel's pitch radius follows from n_w = r_ww / (r_wg tan gamma)
    assert p.worm.r_ww == pytest.approx(20.5 * 0.011 * math.tan(math.radians(10.0)), rel=1e-14)


@pytest.mark.parametrize(
    ("key", "text", "si"),
    [
        ("worm.gamma", "10 deg", math.radians(10.0)),
        ("worm.r_wg", "11 mm", 0.011),
        ("torsion_bar.k_tb", "2.5 N*m/deg", 2.5 * 180.0 / math.pi),
        ("steering_wheel.J_sw", "400 kg*cm^2", 0.04),
        ("power_stage.i_max", "70000 mA", 70.0),
    ],
)
def test_units_convert_to_si(default_tree: dict[str, Any], key: str, text: str, si: float) -> None:
    """A value written with a unit is converted to the field's SI unit."""
    p = param_sets.load(CepsParams, _tree(default_tree, **{key: text}))
    assert attrgetter(key)(p) == pytest.approx(si, rel=1e-12)


def test_bare_number_is_si(default_tree: dict[str, Any]) -> None:
    """A bare number is taken to be in the field's SI unit (rad, m, N*m/rad)."""
    p = param_sets.load(
        CepsParams,
        _tree(default_tree, **{"worm.gamma": 0.2, "worm.r_wg": 0.012, "torsion_bar.k_tb": 150}),
    )
    assert p.worm.gamma == 0.2
    assert p.worm.r_wg == 0.012
    assert p.torsion_bar.k_tb == 150.0


def test_unknown_key_is_named(default_tree: dict[str, Any]) -> None:
    """An unknown key is reported with its dotted name and the allowed keys."""
    tree = _tree(default_tree, **{"worm.mesh.k_cc": "1e7 N/m"})
    problems = _problems(tree)
    assert len(problems) == 1
    assert problems[0].startswith("worm.mesh.k_cc:")
    assert "unknown" in problems[0] and "k_c" in problems[0]


def test_missing_key_is_named(default_tree: dict[str, Any]) -> None:
    """A missing value is an error naming the dotted key, never a silent default."""
    problems = _problems(_tree(default_tree, **{"rack_pinion.mesh.friction.sigma0": None}))
    assert len(problems) == 1
    assert problems[0].startswith("rack_pinion.mesh.friction.sigma0:")
    assert "missing" in problems[0]


def test_missing_table_is_named(default_tree: dict[str, Any]) -> None:
    """A missing whole table is reported by its dotted name."""
    problems = _problems(_tree(default_tree, **{"bearings.pinion": None}))
    assert problems == [problems[0]]
    assert problems[0].startswith("bearings.pinion:") and "missing" in problems[0]


@pytest.mark.parametrize(
    ("key", "bad", "says"),
    [
        ("worm.gamma", "5 kg", ("dimension", "rad")),  # a mass for an angle: the expected unit
        ("motor.L_m", "1e-4", ("no unit",)),  # a quoted number without a unit for a dimensional field
        *[("torsion_bar.k_tb", b, ("finite",))  # NaN and infinities, bare or with a unit
          for b in (math.nan, math.inf, -math.inf, "nan N*m/rad", "inf N*m/rad")],
        ("worm.J_ww", "-2e-3 kg*m^2", ("out of range", "> 0")),  # a negative inertia: the allowed range
    ],
)
def test_a_bad_value_is_one_line_naming_its_key(
    default_tree: dict[str, Any], key: str, bad: Any, says: tuple[str, ...]
) -> None:
    """A value of the wrong dimension, without a unit, not finite or out of range is rejected in one
    line that names the key and says what is wrong."""
    problems = _problems(_tree(default_tree, **{key: bad}))
    assert len(problems) == 1
    assert problems[0].startswith(f"{key}:")
    assert all(word in problems[0] for word in says)


def test_every_problem_is_reported_at_once(default_tree: dict[str, Any]) -> None:
    """Several bad inputs give one line each, each naming its own key."""
    tree = _tree(
        default_tree,
        **{
            "steering_wheel.J_sw": "-1 kg*m^2",
            "motor.k_t": "5 kg",
            "yoke.preload": None,
            "numerics.v_eps": math.nan,
            "rack_port.extra": 1.0,
        },
    )
    problems = _problems(tree)
    keys = sorted(line.split(":")[0] for line in problems)
    assert keys == sorted(
        ["steering_wheel.J_sw", "motor.k_t", "yoke.preload", "numerics.v_eps", "rack_port.extra"]
    )


def _self_locking_lead(mu: float, beta: float) -> float:
    """Lead angle below which the worm wheel cannot back-drive the worm (docs/physics/column.md, worm stage).

    Wheel driving, ``eta = (cos(an) - mu cot(l)) / (cos(an) + mu tan(l))`` is zero at
    ``tan(l) = mu / cos(an)``.
    """
    return math.atan(mu / math.cos(beta))


def test_worm_lead_at_or_below_self_locking_is_rejected(default_tree: dict[str, Any]) -> None:
    """Worm.validate rejects a lead angle at or below the self-locking limit, naming worm.gamma."""
    p = load_params()
    lock = _self_locking_lead(p.worm.mesh.friction.mu_ba, p.worm.mesh.beta)
    # backward efficiency is zero at the limit (hand formula), positive just above
    cot = 1.0 / math.tan(lock)
    eta_back = (math.cos(p.worm.mesh.beta) - p.worm.mesh.friction.mu_ba * cot) / (
        math.cos(p.worm.mesh.beta) + p.worm.mesh.friction.mu_ba * math.tan(lock)
    )
    assert abs(eta_back) < 1e-12
    for gamma in (lock * 0.5, lock * (1.0 - 1e-9), lock):
        problems = _problems(_tree(default_tree, **{"worm.gamma": gamma}))
        assert len(problems) == 1
        assert problems[0].startswith("worm.gamma:")
        assert "self-locking" in problems[0]
    with pytest.warns(PlausibilityWarning, match="worm.gamma"):  # allowed, but below 5 deg
        ok = param_sets.load(CepsParams, _tree(default_tree, **{"worm.gamma": lock * 1.01}))
    assert ok.worm.gamma == pytest.approx(lock * 1.01)


def test_invalid_toml_is_a_parameter_error(tmp_path: Path) -> None:
    """A TOML syntax error is reported as a ParameterError naming the file."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[worm]\ngamma = = 10\n")
    with pytest.raises(ParameterError) as info:
        param_sets.load_toml(CepsParams, bad)
    assert len(info.value.problems) == 1
    assert "not valid TOML" in info.value.problems[0]
    assert str(bad) in str(info.value)


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_unreadable_file_is_a_parameter_error(tmp_path: Path, kind: str) -> None:
    """A file that cannot be read (absent, or a directory) is a ParameterError naming it."""
    path = tmp_path / "absent.toml" if kind == "missing" else tmp_path
    with pytest.raises(ParameterError) as info:
        param_sets.load_toml(CepsParams, path)
    expected = "cannot read file (No such file or directory)" if kind == "missing" else (
        "a folder, not a regular file; give the path of a file")
    assert info.value.problems == [expected]
    assert str(path) in str(info.value)


def test_replace_range_checks(default_tree: dict[str, Any]) -> None:
    """replace() changes a leaf in SI and range-checks it like a loaded set."""
    p = load_params()
    q = param_sets.replace(p, **{"torsion_bar.k_tb": 200.0})
    assert q.torsion_bar.k_tb == 200.0 and p.torsion_bar.k_tb == 143.0
    with pytest.raises(ParameterError) as info:
        param_sets.replace(p, **{"motor.J_m": -1.0})
    assert info.value.problems[0].startswith("motor.J_m:")
    with pytest.raises(ParameterError) as info:
        param_sets.replace(p, **{"motor.J_x": 1.0})
    assert info.value.problems[0].startswith("motor.J_x:")


def test_flatten_matches_leaf_order() -> None:
    """flatten() gives the float leaves in float_leaves order (the model's p vector)."""
    p = load_params()
    names = [n for n, _ in param_sets.float_leaves(CepsParams, p)]
    values = param_sets.flatten(p)
    assert len(names) == len(values)
    assert values[names.index("worm.gamma")] == pytest.approx(math.radians(10.0))
    assert values[names.index("rack_pinion.r_p")] == pytest.approx(7.5e-3)


def test_cli_check_bad_file_reports_each_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`params check BADFILE` exits 2 with one `error:` line per problem and no traceback."""
    text = default_params_path().read_text()
    text = text.replace('J_sw = "0.04 kg*m^2"', 'J_sw = "0.04 kg"')  # wrong dimension
    text = text.replace('gamma = "10 deg"', 'gamma = "3 deg"')  # self-locking
    text = text.replace('k_tb = "143 N*m/rad"', 'k_tb = "143"')  # no unit
    text = text.replace("[motor]\n", "[motor]\nk_x = 1.0\n")  # unknown key
    assert text.count('"0.04 kg"') == 1 and "k_x = 1.0" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    capsys.readouterr()
    rc = cli.main(["params", "check", str(bad)])
    out, err = capsys.readouterr()
    assert rc == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert all(line.startswith("error: ") for line in lines), err
    assert "Traceback" not in err and "Traceback" not in out
    keys = sorted(line.split(": ")[2].split(":")[0] for line in lines)
    assert keys == sorted(["steering_wheel.J_sw", "worm.gamma", "torsion_bar.k_tb", "motor.k_x"])


def test_cli_check_invalid_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`params check` on invalid TOML and on a missing file exits 2 with one error line."""
    bad = tmp_path / "bad.toml"
    bad.write_text("this is not toml ===")
    for path in (bad, tmp_path / "nope.toml"):
        capsys.readouterr()
        rc = cli.main(["params", "check", str(path)])
        _, err = capsys.readouterr()
        assert rc == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ")
        assert "Traceback" not in err


def test_cli_check_default_ok(capsys: pytest.CaptureFixture[str]) -> None:
    """`params check` on the shipped set exits 0 without warnings (every contact passive)."""
    capsys.readouterr()
    rc = cli.main(["params", "check"])
    out, err = capsys.readouterr()
    assert rc == 0
    assert "ok" in out
    assert "warning" not in err


def test_cli_show_json_is_si_with_units(capsys: pytest.CaptureFixture[str]) -> None:
    """`params show --json` prints the resolved tree in SI, each leaf with its unit."""
    capsys.readouterr()
    rc = cli.main(["params", "show", "--json"])
    out, _ = capsys.readouterr()
    assert rc == 0
    tree = json.loads(out)
    assert tree["worm"]["gamma"]["value"] == pytest.approx(math.radians(10.0), rel=1e-15)
    assert tree["worm"]["gamma"]["unit"] == "rad"
    assert tree["worm"]["r_wg"]["value"] == pytest.approx(0.011, rel=1e-15)
    assert tree["worm"]["r_wg"]["unit"] == "m"
    assert tree["worm"]["h0"]["value"] == pytest.approx(5e-6, rel=1e-15)
    assert tree["torsion_bar"]["k_tb"]["unit"] == "N*m/rad"
    # the resolved tree is loadable again and gives the same set
    values = _values_only(tree)
    assert param_sets.load(CepsParams, values) == load_params()


def _values_only(tree: dict[str, Any]) -> dict[str, Any]:
    """Strip ``{"value", "unit", "doc"}`` leaves down to their SI value."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        out[k] = v["value"] if isinstance(v, dict) and "value" in v and "unit" in v else _values_only(v)
    return out


def test_params_check_warns_for_a_non_passive_contact(tmp_path, capsys):
    """A worm-mesh damping that decays too slowly (v_d = 10 m/s) breaks sigma1(v)|v| <= 4 g(v)."""
    from plant.ceps import default_params_path
    from studies.cli import main

    text = default_params_path().read_text()
    bad = text.replace('sigma1 = "5 s/m"\nv_d = "10 mm/s"', 'sigma1 = "5 s/m"\nv_d = "10 m/s"')
    assert bad != text
    path = tmp_path / "slow_decay.toml"
    path.write_text(bad)
    assert main(["params", "check", str(path)]) == 0
    err = capsys.readouterr().err
    warn = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    passivity = [ln for ln in warn if "passive" in ln]
    assert len(passivity) == 1 and "worm.mesh.friction" in passivity[0]
    # 10 m/s is also far outside the decay velocities of a C-EPS contact
    rest = [ln for ln in warn if ln not in passivity]
    assert len(rest) == 1 and "worm.mesh.friction.v_d: 10 m/s is outside the plausible range" in rest[0]


# --- every declared unit parses; the shipped files give the SI values of pint's stock registry ---------

SCENARIOS = Path(__file__).resolve().parents[1] / "studies" / "scenarios"


def _shipped() -> list[tuple[Path, type]]:
    """Every shipped parameter or scenario file with the class that reads it."""
    from controllers.standard_map import StandardMapParams
    from controllers.standard_map import default_params_path as map_path
    from studies.linear.command import LinearizeScenario
    from studies.scenario import Scenario
    from studies.study import registry

    out = [(default_params_path(), CepsParams), (map_path(), StandardMapParams)]
    out += [(SCENARIOS / s.scenario_file, s.scenario_cls) for s in registry().values()]
    out += [(SCENARIOS / "sine_steer.toml", Scenario), (SCENARIOS / "linearize.toml", LinearizeScenario)]
    from studies.sequences import Sequences

    out.append((SCENARIOS / "export-sequences.toml", Sequences))
    return out


def _classes(cls: type, seen: set[type]) -> set[type]:
    """``cls`` and every parameter class nested in it."""
    import dataclasses
    import typing

    seen.add(cls)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if param_sets.spec_of(f) is None and hints[f.name] not in seen:
            _classes(hints[f.name], seen)
    return seen


def _all_specs(classes: set[type]) -> list[tuple[str, param_sets.Spec]]:
    import dataclasses

    return [
        (f"{c.__name__}.{f.name}", param_sets.spec_of(f))
        for c in classes
        for f in dataclasses.fields(c)
        if param_sets.spec_of(f) is not None
    ]


def test_every_shipped_file_has_a_reader() -> None:
    """The walk below covers every scenario file in studies/scenarios (the Monte Carlo's tolerances
    file has a reader of its own, tested in tests/test_tolerances.py)."""
    covered = {path.name for path, _ in _shipped() if path.parent == SCENARIOS} | {"tolerances.toml"}
    assert covered == {p.name for p in SCENARIOS.glob("*.toml")}


def test_every_declared_unit_parses() -> None:
    """Each field unit of every class reachable from a shipped set or scenario is a unit of the registry."""
    from ceps_ctrl.units import check_unit, to_si

    classes: set[type] = set()
    for _, cls in _shipped():
        _classes(cls, classes)
    specs = _all_specs(classes)
    assert len(classes) > 20 and len(specs) > 100
    for name, spec in specs:
        if spec.kind == "choice":
            assert spec.choices, name
            continue
        check_unit(spec.unit)
        assert to_si(f"1 {spec.unit}", spec.unit) == pytest.approx(1.0, rel=1e-15), name


@functools.lru_cache(maxsize=1)
def _stock_registry() -> Any:
    import pint

    return pint.UnitRegistry(autoconvert_offset_to_baseunit=True)


def _stock_si(raw: Any, unit: str) -> float:
    """SI value by pint's stock registry (radian dimensionless): what the loader gave before."""
    if not isinstance(raw, str):
        return float(raw)
    return float(_stock_registry().Quantity(raw).to(unit).magnitude)


def _compare(cls: type, tree: dict[str, Any], obj: Any, prefix: str, seen: list[str]) -> None:
    import dataclasses
    import typing

    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        spec, raw, v, key = param_sets.spec_of(f), tree[f.name], getattr(obj, f.name), prefix + f.name
        if spec is None:
            _compare(hints[f.name], raw, v, key + ".", seen)
        elif spec.kind == "float":
            assert v == pytest.approx(_stock_si(raw, spec.unit), rel=1e-14, abs=0.0), key
            seen.append(key)
        elif spec.kind == "array":
            unit = raw.get("unit") if isinstance(raw, dict) else None
            values = raw["values"] if isinstance(raw, dict) else raw
            flat_raw = np.ravel(np.array(values, dtype=float))
            expect = [_stock_si(f"{float(x)!r} {unit}" if unit else float(x), spec.unit) for x in flat_raw]
            assert np.ravel(np.array(v)) == pytest.approx(expect, rel=1e-14, abs=0.0), key
            seen.append(key)
        elif isinstance(raw, list):
            assert list(v) == raw, key
        else:
            assert v == raw, key


@pytest.mark.parametrize("path_cls", _shipped(), ids=lambda pc: pc[0].name)
def test_shipped_file_loads_with_the_same_si_values(path_cls: tuple[Path, type]) -> None:
    """Every shipped file loads, and each value equals its conversion by pint's stock registry.

    Angle as a dimension changes what is refused, never the SI number of an accepted value.
    """
    path, cls = path_cls
    obj = param_sets.load_toml(cls, path)
    seen: list[str] = []
    _compare(cls, tomllib.loads(path.read_text()), obj, "", seen)
    assert seen


# --- angles in parameter files ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "text", "si"),
    [
        ("current_controller.omega_c", "159.15494309189535 Hz", 1000.0),
        ("current_controller.omega_c", "9549.296585513721 rpm", 1000.0),
        ("torsion_bar.c_tb", "1e-3 N*m*s/deg", 1e-3 * 180.0 / math.pi),
        ("motor.k_bemf", "5.235987755982989 V/krpm", 0.05),
        ("sensors.T_tb.rate", "2 kHz", 2000.0),
    ],
)
def test_angular_units_in_a_set(default_tree: dict[str, Any], key: str, text: str, si: float) -> None:
    """A frequency converts to an angular-rate field with 2 pi; per-degree and per-rpm units convert."""
    p = param_sets.load(CepsParams, _tree(default_tree, **{key: text}))
    assert attrgetter(key)(p) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize(
    ("key", "text", "expected"),
    [
        ("torsion_bar.k_tb", "143 N*m", "write 143 N*m/rad if that is meant"),
        ("torsion_bar.c_tb", "0.05 N*m*s", "write 0.05 N*m*s/rad"),
        ("motor.k_bemf", "0.05 N*m/A", "write 0.05 V*s/rad"),
        ("motor.k_t", "0.05 V*s/rad", "write 0.05 N*m/A"),
        ("current_controller.K_aw", "1000 rad/s", "angular rate"),
        ("sensors.T_tb.rate", "6283.19 rad/s", "write 1000 Hz"),
        (
            "sensors.theta_m.noise_std",
            "0.1 deg",
            "dimensionless (a bare number) (angle is a dimension here): write 0.00174533",
        ),
        ("worm.gamma", "10 1/s", "wrong dimension"),
    ],
)
def test_angle_mismatch_in_a_set_is_named(
    default_tree: dict[str, Any], key: str, text: str, expected: str
) -> None:
    """A unit whose angle does not match the field is one problem naming the key, its unit and the fix."""
    problems = _problems(_tree(default_tree, **{key: text}))
    assert len(problems) == 1
    assert problems[0].startswith(f"{key}: '{text}'")
    assert expected in problems[0]


def test_angular_rate_for_the_map_rate_is_refused() -> None:
    """The controller's sample rate (Hz) refuses an angular rate, naming the key and the Hz value."""
    tree = _map_tree()
    tree["sample_rate"] = "6283.185307179586 rad/s"
    problems = _map_problems(tree)
    assert len(problems) == 1
    assert problems[0].startswith("sample_rate:") and "write 1000 Hz" in problems[0]


# --- plausible ranges ---------------------------------------------------------------------------------
# Ranges bracket the literature values the shipped set cites (plant/params/default.toml,
# docs/physics/parameters.md):
# Parmar & Hung 2004 (J_sw 0.04 kg m^2, J_m 4.5e-4 kg m^2, k_t 0.0345 N m/A, R 0.035 ohm, L 90 uH),
# Pang et al. 2005 (k_t 0.0533, R 0.1 ohm, L 100 uH), MathWorks systune example (k_tb 143 N m/rad,
# J_sw 0.044), production worm ratios ~20.5, rack gain 43-50 mm/rev (r_p ~ 7-9 mm at 25 deg helix),
# 12 V board nets 9-16 V, gear pressure angles 14.5-25 deg, ECU rates ~1 kHz.


def _plant_and_map_classes() -> set[type]:
    from controllers.standard_map import StandardMapParams

    return _classes(CepsParams, set()) | _classes(StandardMapParams, set())


def test_every_plant_and_map_field_declares_a_plausible_range() -> None:
    """Each numeric field of the plant and controller classes has a plausible range inside its hard bounds."""
    specs = _all_specs(_plant_and_map_classes())
    numeric = [(n, s) for n, s in specs if s.kind != "choice"]
    assert len(numeric) > 60
    missing = [n for n, s in numeric if s.typical is None]
    assert missing == []
    for name, s in numeric:
        lo, hi = s.typical
        assert lo <= hi and s.check(lo) is None and s.check(hi) is None, name


def test_spec_refuses_an_impossible_typical_range() -> None:
    """A plausible range outside the hard bounds (or empty) is a programming error at declaration."""
    with pytest.raises(ValueError, match="typical range"):
        param_sets.param("m", "radius", gt=0, typical=(-1.0, 1.0))
    with pytest.raises(ValueError, match="typical range"):
        param_sets.param("m", "radius", gt=0, typical=(2.0, 1.0))


def test_shipped_defaults_are_plausible() -> None:
    """The shipped plant and controller sets load without one plausibility warning."""
    import warnings

    from controllers.standard_map import load_params as load_map

    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        p, c = load_params(), load_map()
    for obj in (p, c):
        for name, spec, v in param_sets.leaves(obj):
            if spec.kind in ("float", "int"):
                assert spec.plausible(v), name
            elif spec.kind == "array":
                assert all(spec.plausible(x) for x in np.ravel(np.array(v))), name


def test_implausible_value_warns_with_key_value_and_range(default_tree: dict[str, Any]) -> None:
    """worm.r_wg = 11 m is allowed (positive) but a typo: one warning naming key, value and range."""
    with pytest.warns(PlausibilityWarning) as rec:
        p = param_sets.load(CepsParams, _tree(default_tree, **{"worm.r_wg": "11 m"}), "set.toml")
    assert p.worm.r_wg == 11.0
    assert len(rec) == 1
    w = rec[0].message
    assert str(w) == (
        "set.toml: worm.r_wg: 11 m is outside the plausible range 2 mm .. 30 mm of a passenger-car C-EPS"
    )
    assert (w.key, w.value, w.unit) == ("worm.r_wg", 11.0, "m")


@pytest.mark.parametrize(
    ("key", "value", "text"),
    [
        ("worm.r_wg", 11, "worm.r_wg: 11 m is outside"),  # a bare number is SI: a forgotten "mm"
        ("worm.n_w", 205.0, "worm.n_w: 205 is outside the plausible range 10 .. 30"),
        ("worm.gamma", "40 deg", "worm.gamma: 40 deg is outside the plausible range 5 deg .. 30 deg"),
        ("motor.R_m", "6 ohm", "motor.R_m: 6 ohm is outside the plausible range 10 mohm .. 500 mohm"),
        ("power_stage.V_bat", "48 V", "power_stage.V_bat: 48 V is outside the plausible range 9 V .. 16 V"),
        (
            "sensors.v_veh.rate",
            "1 MHz",
            "sensors.v_veh.rate: 1 MHz is outside the plausible range 10 Hz .. 20 kHz",
        ),
        ("sensors.T_tb.seed", 2**40, f"sensors.T_tb.seed: {2**40} is outside"),
        (
            "numerics.v_eps",
            "1 mm/s",
            "numerics.v_eps: 1 mm/s is outside the plausible range 1 nm/s .. 100 um/s",
        ),
    ],
)
def test_implausible_fields_are_named(default_tree: dict[str, Any], key: str, value: Any, text: str) -> None:
    """Dimensional, dimensionless, angle and integer fields each warn once: dotted key, readable units."""
    with pytest.warns(PlausibilityWarning) as rec:
        param_sets.load(CepsParams, _tree(default_tree, **{key: value}))
    assert len(rec) == 1
    assert str(rec[0].message).startswith(text)
    assert str(rec[0].message).endswith("of a passenger-car C-EPS")


def test_implausible_array_warns_once_per_field() -> None:
    """A boost table with assist beyond 100 N m warns once, naming the worst element and the count."""
    from controllers.standard_map import StandardMapParams

    tree = _map_tree()
    tree["boost"]["T_assist"][0][5] = 400.0
    tree["boost"]["T_assist"][0][6] = 400.0
    tree["boost"]["T_assist"][1][6] = 150.0
    with pytest.warns(PlausibilityWarning) as rec:
        param_sets.load(StandardMapParams, tree)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert msg.startswith("boost.T_assist: 400 N*m (at boost.T_assist[0][6]) is outside the plausible range")
    assert "0 N*m .. 100 N*m" in msg and "3 of 28 values are outside it" in msg


def test_replace_gives_no_plausibility_warning() -> None:
    """Code that derives a deliberate variant (frictionless, stiff rig) is not warned; bounds still hold."""
    import warnings

    p = load_params()
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        q = param_sets.replace(p, **{"worm.mesh.friction.mu_c": 5e-5, "worm.mesh.friction.mu_ba": 7e-5})
    assert q.worm.mesh.friction.mu_c == 5e-5


def test_cli_check_prints_one_warning_line_per_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`params check` exits 0 for implausible values and prints one `warning:` line per field."""
    text = default_params_path().read_text()
    text = text.replace('r_wg = "11 mm"', 'r_wg = "11 m"').replace('m_r = "2.5 kg"', 'm_r = "250 kg"')
    path = tmp_path / "typo.toml"
    path.write_text(text)
    capsys.readouterr()
    assert cli.main(["params", "check", str(path)]) == 0
    out, err = capsys.readouterr()
    assert "ok" in out
    tail = "is outside the plausible range"
    assert err.splitlines() == [
        f"warning: {path}: worm.r_wg: 11 m {tail} 2 mm .. 30 mm of a passenger-car C-EPS",
        f"warning: {path}: rack_pinion.m_r: 250 kg {tail} 1 kg .. 8 kg of a passenger-car C-EPS",
    ]


def test_cli_check_impossible_value_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An impossible value (negative radius) stays an error: exit 2, an `error:` line, no warning."""
    path = tmp_path / "neg.toml"
    path.write_text(default_params_path().read_text().replace('r_wg = "11 mm"', 'r_wg = "-11 mm"'))
    capsys.readouterr()
    assert cli.main(["params", "check", str(path)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"error: {path}: worm.r_wg: -0.011 m is out of range: allowed > 0 m")


# --- validate() only on sets whose fields passed; ragged tables --------------------------------------


@pytest.mark.parametrize("contact", ["worm.mesh.friction", "rack_pinion.mesh.friction"])
def test_validate_does_not_run_on_failed_fields(default_tree: dict[str, Any], contact: str) -> None:
    """mu_ba = 0 is one range error; no cross-field rule divides by it (it raised ZeroDivisionError)."""
    problems = _problems(_tree(default_tree, **{f"{contact}.mu_ba": 0.0}))
    assert problems == [f"{contact}.mu_ba: 0 is out of range: allowed > 0"]


def test_failed_child_rule_skips_the_parent_rule(default_tree: dict[str, Any]) -> None:
    """mu_ba < mu_c fails LuGre.validate; Worm.validate (which uses mu_ba) does not add to it."""
    problems = _problems(_tree(default_tree, **{"worm.mesh.friction.mu_ba": 0.01, "worm.gamma": "0.1 deg"}))
    assert problems == ["worm.mesh.friction.mu_ba: 0.01 must be >= mu_c (0.05)"]


def _map_tree() -> dict[str, Any]:
    from controllers.standard_map import default_params_path as map_path

    return tomllib.loads(map_path().read_text())


def _map_problems(tree: dict[str, Any]) -> list[str]:
    from controllers.standard_map import StandardMapParams

    return _problems(tree, StandardMapParams)


def test_map_rules_skip_failed_fields() -> None:
    """A negative lead pole is one range error; Lead and Nyquist rules do not also report it."""
    tree = _map_tree()
    tree["lead"]["f_p"] = "-80 Hz"
    assert _map_problems(tree) == ["lead.f_p: -80 Hz is out of range: allowed > 0 Hz"]


def test_ragged_table_is_refused_by_key_with_its_shape() -> None:
    """boost.T_assist with a short row: one problem naming the key and the row lengths it had."""
    tree = _map_tree()
    tree["boost"]["T_assist"][2] = tree["boost"]["T_assist"][2][:6]
    assert _map_problems(tree) == [
        "boost.T_assist: ragged array: its 4 rows have lengths 7, 7, 6, 7; "
        "every row must have the same length"
    ]


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("T_tb", [0.0, [0.8, 1.5]], "boost.T_tb: mixes numbers and arrays"),
        ("T_tb", [[0.0, 0.8], [1.5, 2.5]], "boost.T_tb: expected a 1-D array, got one of shape 2x2"),
        ("T_assist", [0.0, 0.0, 6.0], "boost.T_assist: expected a 2-D array, got one of shape 3"),
        ("T_assist", [[], [0.0]], "boost.T_assist[0]: empty array"),
        ("v_veh", {"unit": 3, "values": [0, 30]}, "boost.v_veh: 'unit' must be a string"),
    ],
)
def test_malformed_table_is_named(key: str, value: Any, expected: str) -> None:
    """Mixed, wrongly-dimensioned or empty tables are one problem each, by key."""
    tree = _map_tree()
    tree["boost"][key] = value
    problems = _map_problems(tree)
    assert len(problems) == 1 and problems[0].startswith(expected), problems


# --- files that are not UTF-8 text ---------------------------------------------------------------------

LATIN1 = b'[worm]\nr_wg = "11 \xb5m"\n'  # "um" written as latin-1 micro sign
BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR"
UTF16 = "[worm]\n".encode("utf-16")
LATIN1_AT, BINARY_NUL = LATIN1.index(b"\xb5"), BINARY.index(b"\x00")


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (LATIN1, f"not a UTF-8 text file (byte 0xb5 at offset {LATIN1_AT}, line 2)"),
        (BINARY, f"a binary file, not TOML text (NUL byte at offset {BINARY_NUL})"),
        (UTF16, "a UTF-16 text file; save it as UTF-8 (TOML files are UTF-8)"),
    ],
)
@pytest.mark.parametrize("command", ["params", "study", "simulate-params", "simulate-scenario", "linearize"])
def test_non_utf8_file_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes, expected: str, command: str
) -> None:
    """Each command that reads a TOML file reports a non-text file in one `error:` line, exit 2."""
    bad = tmp_path / "bad.toml"
    bad.write_bytes(data)
    out = str(tmp_path / "out")
    sine = str(SCENARIOS / "sine_steer.toml")
    argv = {
        "params": ["params", "check", str(bad)],
        "study": ["study", "motor-quadrants", "--params", str(bad), "--out", out],
        "simulate-params": ["simulate", sine, "--params", str(bad), "--out", out],
        "simulate-scenario": ["simulate", str(bad), "--out", out],
        "linearize": ["linearize", "--op", str(bad), "--out", out],
    }[command]
    capsys.readouterr()
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"error: {bad}: {expected}"]


def test_non_utf8_through_a_subprocess(tmp_path: Path) -> None:
    """`python -m studies.cli params check` on a latin-1 file: exit 2, one error line, no traceback."""
    import os
    import subprocess
    import sys

    bad = tmp_path / "latin1.toml"
    bad.write_bytes(LATIN1)
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run(
        [sys.executable, "-m", "studies.cli", "params", "check", str(bad)],
        cwd=root,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(root)},
        check=False,
    )
    assert r.returncode == 2
    assert r.stderr.splitlines() == [
        f"error: {bad}: not a UTF-8 text file (byte 0xb5 at offset {LATIN1_AT}, line 2)"
    ]


def test_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    """A UTF-8 file saved with a byte-order mark loads as the same set."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + default_params_path().read_bytes())
    assert param_sets.load_toml(CepsParams, path) == load_params()
