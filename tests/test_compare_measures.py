"""The comparison's measures cannot be won by gain or by over-compensation (``compare --law``).

One reduced comparison (a grid of 3 amplitudes x 2 frequencies, one vehicle speed, no weave) of
the standard map, the designed LuGre law, the same law at ``kappa = 1.5``, the map with its
deadband removed and the map with its assist doubled, the last three brought by the user
(``--law NAME:KIND=FILE``).
"""

from __future__ import annotations

import json

import pytest

from ceps_ctrl import params as param_sets
from controllers import registry, standard_map
from plant.ceps import load_params
from studies.cli import main
from studies.compare.compare import STUDY
from studies.compare.scenario import with_noise
from studies.compare.table import grid_key

REDUCED = {
    "weave": "no",
    "lissajous.amplitudes": [1.0, 3.0, 5.0],
    "lissajous.frequencies": [0.5, 2.0],
    "lissajous.old_frequency": 2.0,
    "inverse.frequencies": [10.0],
    "vehicle.speeds": [27.7778],
}


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("measures")
    mp = standard_map.load_params()
    b = mp.boost
    # the deadband removed: the boost starts at once, the rest of the table moved down by 0.8 N m
    shift = b.T_tb[1]
    no_deadband = param_sets.replace(
        mp, **{"boost.T_tb": (0.0, 1e-4) + tuple(x - shift + 1e-4 for x in b.T_tb[2:])}
    )
    doubled = param_sets.replace(
        mp, **{"boost.T_assist": tuple(tuple(2 * v for v in row) for row in b.T_assist)}
    )
    sc = STUDY.scenario(REDUCED)
    lugre = registry.design("lugre", with_noise(load_params(), sc.sensors))
    over = param_sets.replace(lugre.params, **{"compensation.kappa": 1.5})
    files = {}
    for name, params in (("nodeadband", no_deadband), ("doubled", doubled), ("lugre15", over)):
        files[name] = tmp / f"{name}.toml"
        files[name].write_text(param_sets.dump_toml(params, name))
    args = ["compare", "--controllers", "lugre", "--out", str(tmp / "c"), "--jobs", "2",
            "--law", f"nodeadband:map={files['nodeadband']}", "--law", f"doubled:map={files['doubled']}",
            "--law", f"lugre15:lugre={files['lugre15']}"]  # fmt: skip
    for k, v in REDUCED.items():
        args += ["--set", f"{k}={json.dumps(v)}"]
    assert main(args) == 0
    rows = json.loads((tmp / "c" / "compare" / "compare_table.json").read_text())["rows"]
    summary = json.loads((tmp / "c" / "compare" / "summary.json").read_text())
    return {r["law"]: r for r in rows}, summary, sc, lugre


def test_more_assist_is_not_friction_removed(compared):
    """The map without its deadband and with its assist doubled change the steering characteristic by
    more than 10 % of its range and are marked so; they score no friction removed at any grid point
    (the doubled assist does lower the loop's width at some points: more boost divides the friction
    the driver feels, which is why a changed assist is not scored)."""
    rows, summary, sc, _ = compared
    for n in ("nodeadband", "doubled"):
        r = rows[n]
        assert r["changes_assist"] and r["characteristic_deviation"] > 0.10, n
        assert all(r[grid_key(A, f)] == 0.0 for A, f in sc.lissajous.points()), n
        assert summary["laws"][n]["removed_median"] == 0.0 and summary["laws"][n]["changes_assist"]
    raw = [rows["doubled"].get("raw_" + grid_key(A, f), 0.0) for A, f in sc.lissajous.points()]
    assert max(raw) > 0.0
    # the map itself keeps its characteristic
    assert not rows["map"]["changes_assist"] and rows["map"]["characteristic_deviation"] < 0.10


def test_over_compensation_counts_against_a_law(compared):
    """The LuGre law at kappa = 1.5 over-compensates at the old point (3 N m, 2 Hz here): its mean torque
    width falls below the frictionless loop's. The signed measure counts that against it, exactly as
    an equal under-compensation: its share there is ``1 - (W_ref - W) / (W_map - W_ref)``, below 1 (the
    first comparison's measure of magnitudes would have scored it above 1).

    Measured, and left as it is: the designed kappa (0.8) under-compensates on this plant (the lumped
    element fitted to the design model's sliding friction underestimates the loaded worm's friction at
    the reversals), so kappa = 1.5 is nearer the frictionless loop at most grid points and scores higher
    at the median than the designed law; it is not a gain that wins a wrong measure."""
    rows, summary, sc, lugre = compared
    assert lugre.params.compensation.kappa < 1.5
    over = rows["lugre15"]
    W, W_map, W_ref = over["mean_width"], over["mean_width_map"], over["mean_width_ref"]
    assert W < W_ref < W_map  # over-compensated at the old point
    assert over["removed_at_old_point"] == pytest.approx(1 - (W_ref - W) / (W_map - W_ref), rel=1e-9)
    assert over["removed_at_old_point"] < 1.0
    assert summary["laws"]["lugre15"]["removed_worst"] < 1.0


def test_the_summary_carries_the_keys_with_units(compared):
    rows, summary, _, _ = compared
    need = ("removed_median", "removed_worst", "characteristic_deviation", "loop_distance_deg",
            "hands_off_damping_min", "pm_min_deg")  # fmt: skip
    for k in need:
        assert k in summary["units"]
        assert k in summary["laws"]["lugre"], k
    assert summary["units"]["removed_median"] == "1" and summary["units"]["loop_distance_deg"] == "deg"
    assert 0.0 < summary["laws"]["lugre"]["removed_median"] <= 1.0
