"""Lissajous study: metric definitions against closed forms, the overlays, the centre crossing.

A loop ``T = A sin(w t)``, ``theta = B sin(w t - phi)`` (an ellipse) has, by hand:
torque hysteresis at zero angle ``T(theta rising) - T(theta falling) = 2 A sin(phi)``, angle
hysteresis at zero torque
``theta(falling) - theta(rising) = 2 B sin(phi)`` (negative for ``phi < 0``: the angle
leads, the loop is traversed the other way round), peak-to-peak slope ``A / B``, area
``pi A B |sin(phi)|``, and inside the centre window ``|theta| <= d`` the torque spans
``2 A sin(phi + asin(d / B))``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from controllers import standard_map
from controllers.standard_map import load_params as load_map
from plant.ceps import load_params
from plant.friction import frictionless
from studies import loops
from studies.standard import lissajous
from studies.study import StudyContext


@pytest.fixture(scope="module")
def plant():
    return load_params()


@pytest.mark.parametrize("phi", [0.3, -0.2])
def test_loop_metrics_of_an_ellipse(phi):
    A, B, f = 3.0, 0.4, 0.5
    t = np.linspace(0.0, 3.0 / f, 30001)
    w = 2 * np.pi * f
    T, th = A * np.sin(w * t), B * np.sin(w * t - phi)
    d = math.radians(1.0)
    m = lissajous.loop_metrics(t, T, th, f, d)
    assert m["torque_width_at_zero_angle"] == pytest.approx(2 * A * math.sin(phi), rel=1e-4)
    assert m["angle_width_at_zero_torque"] == pytest.approx(2 * B * math.sin(phi), rel=1e-4)
    assert m["loop_stiffness"] == pytest.approx(A / B, rel=1e-4)
    assert m["loop_area"] == pytest.approx(math.pi * A * B * abs(math.sin(phi)), rel=1e-3)
    # the area pi A B sin(phi) over the span 2 B, signed: negative when the angle leads the torque
    assert m["mean_torque_width"] == pytest.approx(0.5 * math.pi * A * math.sin(phi), rel=1e-3)
    assert m["peak_angle"] == pytest.approx(B, rel=1e-6)
    centre = 2 * A * math.sin(abs(phi) + math.asin(d / B))  # the torque range of |theta| <= d on the ellipse
    assert m["torque_range_in_centre_window"] == pytest.approx(centre, rel=2e-3)
    assert m["loop_closure"] < 2 * w * (t[1] - t[0])  # periodic: the periods differ by a sample's shift only
    # one name per metric, each in the vocabulary (no aliases)
    assert set(m) <= set(loops.METRICS)


def test_lissajous_figure_overlays_references_and_splits_panels(plant):
    """Reduced run: one panel per frequency (the paper's named as such), each with the law, the
    frictionless reference (the same runs as plant.friction.frictionless with the same map) and the
    unassisted column; a last row draws the unassisted loops at their own angle scale, grouped as
    the paper's and the higher frequencies; metrics named for what they are, with units."""
    sc = lissajous.STUDY.scenario({"frequencies": [0.5, 3.0], "paper_frequencies": [0.5], "settle": "3 s"})
    res = lissajous.run(StudyContext(plant=plant, scenario=sc, progress=False))
    fig = res.figures["lissajous"]
    assert len(fig.axes) == 4  # two frequency panels, two unassisted panels
    ref = lissajous.run_all(frictionless(plant, sc.frictionless_scale), sc, show=False)
    unassisted = lissajous.run_all(plant, sc, show=False, law=standard_map.no_assist())
    assert [a.get_title() for a in fig.axes] == [
        "0.5 Hz (paper Fig. 12)", "3 Hz (above the paper's)",
        "unassisted column, paper Fig. 12 frequencies: its own angle scale",
        "unassisted column, higher frequencies: its own angle scale",
    ]
    for ax, i, f in ((fig.axes[0], 0, 0.5), (fig.axes[1], 1, 3.0)):
        lines = {ln.get_label(): ln for ln in ax.lines}
        law = lines[f"{f:g} Hz, assist law in the loop"]
        fr = lines[f"{f:g} Hz, frictionless reference (same law)"]
        na = lines[f"{f:g} Hz, unassisted column"]
        assert np.allclose(fr.get_ydata(), ref[i]["T"])
        assert np.allclose(fr.get_xdata(), np.degrees(ref[i]["theta"]))
        assert np.allclose(na.get_xdata(), np.degrees(unassisted[i]["theta"]))
        assert ax.get_xlabel() == "steering-wheel angle [deg]"
        assert ax.get_ylabel() == "steering-wheel torque [N m]"
        assert len(ax.lines) == 3 + 2  # the three loops and the axis lines
        own = {ln.get_label(): ln for ln in fig.axes[2 + i].lines}[f"{f:g} Hz, unassisted column"]
        assert np.allclose(own.get_xdata(), np.degrees(unassisted[i]["theta"]))
        # unassisted, quasi-statically the 3 N m twist the torsion bar, the shafts and the rack spring
        # at most (friction only holds back): theta <= A (1/k_tb + 1/k_col + 1/k_int + 1/k_ps + 1/(k G^2))
        if f == 0.5:
            p = plant
            comp = (1 / p.torsion_bar.k_tb + 1 / p.column_shaft.k + 1 / p.intermediate_shaft.k
                    + 1 / p.pinion_shaft.k + 1 / (sc.load.k_ld * p.rack_pinion.G ** 2))
            assert np.max(np.abs(na.get_xdata())) < math.degrees(sc.torque_amplitude * comp)
            assert np.max(np.abs(law.get_xdata())) > 3 * np.max(np.abs(na.get_xdata()))  # the assist
            # so its own panel's angle range is the unassisted loop's, not the assisted one's
            lo, hi = fig.axes[2].get_xlim()
            assert hi - lo < 0.5 * np.ptp(law.get_xdata())
    units = {"torque_width_at_zero_angle": "N*m", "angle_width_at_zero_torque": "deg",
             "torque_range_in_centre_window": "N*m",
             "loop_stiffness": "N*m/deg", "peak_angle": "deg", "loop_area": "J"}
    for name, unit in units.items():
        m = res.metrics[f"{name}_0_5Hz"]
        assert m.unit == unit
    assert not any(k.startswith(("deadband_", "hysteresis_")) for k in res.metrics)
    assert res.metrics["torque_width_at_zero_angle_0_5Hz_frictionless"].unit == "N*m"
    assert "Fig. 12" in fig._suptitle.get_text()
    assert any("Cause of a crossing" in n for n in res.notes)


def test_lissajous_centre_crossing_cause(plant):
    """The 0.5 Hz loop at 5 MN/m crosses itself (angle hysteresis < 0): the column, released by the
    map's deadband, swings past the centre, assisted through the wheel's inertia reaction on the
    torsion bar and poorly damped. Removing the cause removes the crossing: four times the
    motor-speed damping, or a boost curve without deadband (gain 12 from zero); a light wheel
    (J_sw = 1e-3 kg m^2) shrinks it by an order of magnitude; no motor-speed damping enlarges it;
    the frictionless plant crosses too (friction is not the cause)."""
    sc = lissajous.STUDY.scenario({"frequencies": [0.5], "load.k_ld": "5 MN/m"})
    cp = load_map()
    gain = 12.0
    no_db = tuple(tuple(min(gain * t, cp.T_max) for t in cp.boost.T_tb) for _ in cp.boost.v_veh)
    cases = {
        "map": (plant, None),
        "damped": (plant, standard_map.law(param_sets.replace(cp, **{"damping.K_d": 4 * cp.damping.K_d}))),
        "no_deadband": (plant, standard_map.law(param_sets.replace(cp, **{"boost.T_assist": no_db}))),
        "light_wheel": (param_sets.replace(plant, **{"steering_wheel.J_sw": 1e-3}), None),
        "undamped": (plant, standard_map.law(param_sets.replace(cp, **{"damping.K_d": 0.0}))),
        "frictionless": (frictionless(plant, sc.frictionless_scale), None),
    }
    h = {k: lissajous.run_all(p, sc, show=False, law=law)[0]["metrics"]["angle_width_at_zero_torque"]
         for k, (p, law) in cases.items()}
    assert h["map"] < 0
    assert h["damped"] > 0 and h["no_deadband"] > 0
    assert abs(h["light_wheel"]) < 0.1 * abs(h["map"])
    assert h["undamped"] < h["map"]
    assert h["frictionless"] < 0
