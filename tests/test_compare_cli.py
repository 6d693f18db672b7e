"""``ceps-ctrl design`` and ``ceps-ctrl compare`` from the command line: outputs and refusals."""

from __future__ import annotations

import csv
import json

import pytest

from ceps_ctrl import params as param_sets
from controllers import design as bench_design
from controllers import registry, standard_map
from studies.cli import main


def test_compare_refuses_an_unknown_law_before_any_work(tmp_path, capsys):
    assert main(["compare", "--controllers", "map,lqr", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown law 'lqr'" in err and "known laws: map, comp, static, lugre, ekf" in err
    assert not (tmp_path / "o").exists()


def test_design_reports_missed_margins_and_exits_1(tmp_path, capsys):
    """The shipped map has about 33 deg of phase margin, not 60: the design says so (status 1),
    and still writes its report, whose worst margin equals the one printed."""
    tree = param_sets.read_toml(bench_design.default_options_path())
    tree["points"]["pm_min"] = "60 deg"
    opts = tmp_path / "design.toml"
    opts.write_text(param_sets.dump_toml(param_sets.load(bench_design.DesignOptions, tree, "test")))
    out = tmp_path / "d"
    assert main(["design", "map", "--options", str(opts), "--out", str(out)]) == 1
    cap = capsys.readouterr()
    assert "required margins are not met" in cap.err
    rep = json.loads((out / "map-design.json").read_text())
    assert rep["margins"]["pass"] is False and rep["margins"]["required"]["pm_deg"] == pytest.approx(60.0)
    assert f"phase margin {rep['margins']['pm_min_deg']:.1f} deg" in cap.out
    assert "margins NOT met" in (out / "map-design.md").read_text()
    assert (
        registry.load("map", out / "map.toml").params == standard_map.load_params()
    )  # the map is the shipped one


def _nmpc_tuning(tmp_path, section: str, key: str, value: object):
    from controllers import nmpc

    tree = param_sets.read_toml(nmpc.default_tuning_path())
    tree[section][key] = value
    path = tmp_path / "nmpc-tuning.toml"
    path.write_text(_toml(tree))
    return path


def _toml(tree: dict, path: str = "") -> str:
    """A TOML text of a tree of tables (strings, numbers and lists as JSON, which TOML reads alike)."""
    body = [f"{k} = {json.dumps(v)}" for k, v in tree.items() if not isinstance(v, dict)]
    lines = ([f"[{path}]"] if path and body else []) + body
    for k, v in tree.items():
        if isinstance(v, dict):
            lines.append(_toml(v, f"{path}.{k}" if path else k))
    return "\n".join(lines) + "\n"


def test_design_nmpc_refuses_an_infeasible_or_malformed_tuning_naming_the_key(tmp_path, capsys):
    """``design nmpc --tuning``: a horizon of 0 and a weight of the wrong sign are refused by key
    (exit 2) before any design work; a current limit of 2 A, below the map's current at rest at
    the largest design torque, is refused at design time naming ``limits.i_max``; a tuning for a
    law that is not the NMPC is refused; a valid tuning file is the one the design uses."""
    mp = standard_map.load_params()
    T_max = max(bench_design.load_options().points.T_tb)
    assert (
        float(standard_map.command(standard_map.boost(T_max, 0.0, mp.boost), mp)["i_tgt"]) > 2.0
    )  # so 2 A is infeasible
    out = tmp_path / "d"
    bad = (("horizon", "N", 0), ("weights", "w_T", "-1 1/(N*m)^2"), ("limits", "i_max", "2 A"))
    for sec, key, val in bad:
        path = _nmpc_tuning(tmp_path, sec, key, val)
        assert main(["design", "nmpc", "--tuning", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"{sec}.{key}" in err, err
        assert not (out / "nmpc.toml").exists()
    assert main(["design", "comp", "--tuning", str(path), "--out", str(out)]) == 2
    assert "law comp takes no tuning file" in capsys.readouterr().err
    # another law's tuning file is refused in one line saying which kind of file it is
    assert main(["design", "lugre", "--tuning", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "this looks like a tuning file of the 'nmpc' law (--tuning)" in err, err
    assert err.count("error:") == 1 and "not a tuning file of the 'lugre' law (--tuning)" in err
    # a valid tuning is the one designed with: its horizon reaches the report and the law's TOML
    good = _nmpc_tuning(tmp_path, "horizon", "N", 10)
    assert main(["design", "nmpc", "--tuning", str(good), "--out", str(out)]) in (0, 1)
    rep = json.loads((out / "nmpc-design.json").read_text())
    assert rep["gains"]["N"]["value"] == 10 and rep["tuning"] == str(good)
    assert registry.load("nmpc", out / "nmpc.toml").params.tuning.horizon.N == 10


REDUCED_COMPARE = ("weave=no", "lissajous.amplitudes=[3.0]", "lissajous.frequencies=[1.0]",
                   "inverse.frequencies=[10.0]", "vehicle.speeds=[27.7778]")  # fmt: skip


def test_compare_static_on_one_frequency(tmp_path, capsys):
    """A reduced comparison (the static law, one grid point, no weave): the table has the map, the law
    and the frictionless reference. The frictionless loop is the narrowest and the map's the widest:
    the static feedforward takes the loop part of the way (its mean torque width between the two,
    so its share removed is between 0 and 1 and is the documented formula of the three widths),
    and its designed TOML lies beside the table."""
    out = tmp_path / "c"
    args = ["compare", "--controllers", "static", "--out", str(out), "--jobs", "2"]
    for kv in REDUCED_COMPARE:
        args += ["--set", kv]
    assert main(args) == 0
    rows = {r["law"]: r for r in csv.DictReader((out / "compare" / "compare.csv").open())}
    assert list(rows) == ["map", "static", "frictionless"]
    s = rows["static"]
    W, W_map, W_ref = (float(s[f"{k} [N*m]"]) for k in ("mean_width", "mean_width_map", "mean_width_ref"))
    assert W_ref < W < W_map
    assert float(s["removed_median [1]"]) == pytest.approx(1 - abs(W - W_ref) / (W_map - W_ref), rel=1e-9)
    assert 0.3 < float(s["removed_median [1]"]) < 1.0
    assert float(rows["frictionless"]["loop_distance_median [rad]"]) == 0.0
    back = registry.load("static", out / "compare" / "static.toml")
    assert back.params.compensation.kappa > 0
    assert "compare.md" in capsys.readouterr().out
