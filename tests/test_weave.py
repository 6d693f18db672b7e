"""The on-centre weave study (studies/vehicle/weave.py): its loop analysis, closed forms, the
frictionless reference, trends, and a friction scale the set cannot run at.

Runs are reduced (half a period of settling, one analysed period, a coarser amplitude
tolerance); the compiled simulator runs each in a fraction of a second.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from controllers import standard_map
from plant.ceps import load_params
from plant.friction import frictionless
from studies.cli import main
from studies.loops import slope_at, width_at
from studies.vehicle import common as vehicle_common
from studies.vehicle import weave

G_N = 9.80665
REDUCED = {"settle": "2.5 s", "periods": 1, "amplitude_iterations": 3, "amplitude_tolerance": 0.02}


# ------------------------------------------------------------------------------- loop analysis
def _parallelogram(F: float = 0.7, k: float = 3.0, A: float = 2.0, f: float = 0.2):
    """``x = A sin(w t)``, ``y = k x + F sign(x')``: a Coulomb loop with known widths and slope."""
    t = np.arange(0.0, 3.0 / f, 1e-3)
    x = A * np.sin(2 * math.pi * f * t)
    y = k * x + F * np.sign(np.cos(2 * math.pi * f * t))
    return t, x, y


def test_loop_widths_and_slopes_of_a_coulomb_loop() -> None:
    """Width of y at x = 0 is 2F, of x at y = 0 is 2F/k, the branch slope is k."""
    t, x, y = _parallelogram()
    assert width_at(t, x, 0.0, y) == pytest.approx(2 * 0.7, rel=1e-9)
    assert abs(width_at(t, y, 0.0, x)) == pytest.approx(2 * 0.7 / 3.0, rel=1e-3)
    assert slope_at(t, x, 0.0, 0.2, x, y) == pytest.approx(3.0, rel=1e-9)
    assert slope_at(t, x, 1.0, 0.2, x, y) == pytest.approx(3.0, rel=1e-9)


def test_first_harmonic_and_lag_of_a_shifted_sine() -> None:
    """``y = B sin(w (t - tau))`` lags ``x = sin(w t)`` by tau; its first harmonic has amplitude B."""
    f, tau = 0.2, 0.137
    t = np.linspace(0.0, 10.0, 10001)
    x, y = np.sin(2 * math.pi * f * t), 2.5 * np.sin(2 * math.pi * f * (t - tau))
    assert vehicle_common.lag(t, x, y, f) == pytest.approx(tau, abs=1e-6)
    assert vehicle_common.first_harmonic(t, y, f)[0] == pytest.approx(2.5, rel=1e-4)


def test_amplitude_search_reaches_the_target() -> None:
    """A response ``peak = g A^1.1`` (slightly nonlinear) is hit within the tolerance."""
    found = vehicle_common.find_amplitude(2.0, 1.0, lambda A: (None, 1.5 * A**1.1), 1e-3, 10)
    assert found.converged and found.peak == pytest.approx(2.0, rel=1e-3)
    assert len(found.history) < 6


# ------------------------------------------------------------------------------------ closed form
def test_frictionless_unassisted_weave_follows_the_single_track_model() -> None:
    """No friction, no assist, lag-free tyres: the weave loop is the single-track model's ellipse.

    Oracle: the two-degree-of-freedom single-track model (Rajamani 2012, ch. 2), written here
    as its 2 x 2 matrices, at 0.2 Hz: the front-axle force per lateral acceleration
    ``F_yf / a_y`` gives the hands' torque ``T = G (k_z (t_p + t_m) F_yf + k_w delta) / l_sa``
    per ``a_y`` (complex); the torque gradient at 0 g of an ellipse is its real part, the
    torque at 0 g its imaginary part times the peak lateral acceleration; the yaw rate lags
    the road-wheel angle by the phase of ``r / delta_w``. The column's inertia (about 1 %) is
    what the plant adds. The column mode is left 10 s to decay (without friction it is barely
    damped; see tests/test_vehicle.py).
    """
    p = param_sets.replace(
        frictionless(load_params(), 1e-3), **{"vehicle.front.sigma": 1e-3, "vehicle.rear.sigma": 1e-3}
    )
    sc = weave.STUDY.scenario(REDUCED | {"settle": "10 s", "friction_scales": [1.0]})
    res = weave.run_case(weave.WeaveCase(p, sc, standard_map.no_assist(), 1.0))
    m, w = res["metrics"], res["window"]
    veh, geo, u = p.vehicle, p.vehicle.steering, sc.v_veh
    a, b, Cf, Cr, mass, I_z = veh.l_f, veh.l_r, veh.front.C_alpha, veh.rear.C_alpha, veh.m, veh.I_z
    A = np.array(
        [
            [-(Cf + Cr) / (mass * u), -u - (a * Cf - b * Cr) / (mass * u)],
            [-(a * Cf - b * Cr) / (I_z * u), -(a * a * Cf + b * b * Cr) / (I_z * u)],
        ]
    )
    B = np.array([Cf / mass, a * Cf / I_z])
    v_y, r = np.linalg.solve(2j * math.pi * 0.2 * np.eye(2) - A, B)  # per radian of delta_w
    F_yf = Cf * (1.0 - (v_y + a * r) / u)
    a_y = (F_yf + Cr * (-(v_y - b * r) / u)) / mass
    kz = 1.0 / math.sqrt(1.0 + math.tan(geo.kingpin) ** 2 + math.tan(geo.caster) ** 2)
    k_w = 149.6  # N m/rad, the weight centring stiffness by hand (tests/test_vehicle.py)
    T_per_a = p.rack_pinion.G * (kz * (geo.t_p + geo.t_m) * F_yf + k_w / kz) / geo.l_sa / a_y
    assert m["peak_lateral_acceleration"] == pytest.approx(0.2 * G_N, rel=0.02)
    assert m["torque_gradient_0g"] == pytest.approx(T_per_a.real, rel=0.02)
    assert m["torque_gradient_01g"] == pytest.approx(T_per_a.real, rel=0.03)
    assert m["torque_at_0g"] == pytest.approx(abs(T_per_a.imag) * m["peak_lateral_acceleration"], rel=0.05)
    assert vehicle_common.lag(w["t"], w["delta_w"], w["omega_z"], 0.2) == pytest.approx(
        -np.angle(r) / (2 * math.pi * 0.2), abs=2e-3
    )


# ---------------------------------------------------------------------- reference, trends
@pytest.fixture(scope="module")
def weaves() -> dict[float, dict]:
    """Reduced weaves with the standard map at friction x0.5, x1 and x2 (100 km/h, 0.2 Hz, 0.2 g), and
    the frictionless reference (key 0.0)."""
    p, sc, law = load_params(), weave.STUDY.scenario(REDUCED), standard_map.law()
    out = {k: weave.run_case(weave.WeaveCase(p, sc, law, k)) for k in (0.5, 1.0, 2.0)}
    out[0.0] = weave.run_case(
        weave.WeaveCase(frictionless(p, sc.frictionless_scale), sc, law, 1.0, "frictionless")
    )
    return out


def test_friction_is_what_widens_the_loops_beyond_the_frictionless_reference(weaves) -> None:
    """The reference reaches the same 0.2 g with the vehicle's own sensitivity; its widths are what
    the dynamics alone give, and every friction scale adds to them."""
    ref = weaves[0.0]["metrics"]
    assert weaves[0.0]["label"] == "frictionless"
    assert ref["peak_lateral_acceleration"] == pytest.approx(0.2 * G_N, rel=0.02)
    for name in ("torque_deadband", "torque_hysteresis", "angle_deadband"):
        assert ref[name] < weaves[0.5]["metrics"][name], name
    assert ref["torque_hysteresis"] < 0.2 * weaves[1.0]["metrics"]["torque_hysteresis"]
    sens = weaves[1.0]["metrics"]["steering_sensitivity"]
    assert sens == pytest.approx(ref["steering_sensitivity"], rel=0.1)


def test_reversal_ring_reads_a_decaying_ripple() -> None:
    """A 12 Hz ripple on a slow sine after the largest angle: read as 12 Hz; none: NaN."""
    t = np.arange(0.0, 5.0, 1e-3)
    theta = np.sin(2 * math.pi * 0.2 * t)
    t_rev = 1.25
    after = np.clip(t - t_rev, 0.0, None)
    ripple = 0.05 * np.exp(-after / 0.4) * np.sin(2 * math.pi * 12.0 * after) * (t > t_rev)
    w = {"t": t, "theta": theta, "T_m": 0.3 * theta + ripple}
    assert weave.reversal_ring(w) == pytest.approx(12.0, rel=0.03)
    assert math.isnan(weave.reversal_ring({**w, "T_m": 0.3 * theta}))


def test_a_friction_scale_the_set_cannot_run_is_marked_and_the_others_run(tmp_path, default_params) -> None:
    """Worm friction x1.5 in the set: the study's x2 would lock the worm. x1 runs, x2 is NaN with
    ``ran_friction_x2 = 0``, and the notes and the figures say why."""
    w = default_params.worm.mesh.friction
    raised = param_sets.replace(default_params, **{"worm.mesh.friction.mu_c": 1.5 * w.mu_c,
                                          "worm.mesh.friction.mu_ba": 1.5 * w.mu_ba})  # fmt: skip
    path = tmp_path / "raised.toml"
    path.write_text(param_sets.dump_toml(raised))
    argv = ["study", "weave", "--out", str(tmp_path / "o"), "--params", str(path),
            "--set", "friction_scales=[1.0, 2.0]"]  # fmt: skip
    for k, v in REDUCED.items():
        argv += ["--set", f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}"]
    assert main(argv) == 0
    meta = json.loads((tmp_path / "o" / "weave" / "metrics.json").read_text())
    m = meta["metrics"]
    assert m["ran_friction_x1"]["value"] == 1.0 and m["ran_friction_x2"]["value"] == 0.0
    assert m["torque_at_0g"]["value"] > 0 and math.isnan(m["torque_at_0g_friction_x2"]["value"])
    assert "self-locking" in m["ran_friction_x2"]["doc"]
    (note,) = [n for n in meta["notes"] if n.startswith("friction x2: not run")]
    assert "worm.gamma: lead angle 10 deg is at or below self-locking" in note


def test_more_friction_widens_the_loops(weaves) -> None:
    """Friction x0.5 -> x1 -> x2: larger torque at 0 g, deadband and hysteresis, longer lag.

    The steering sensitivity is the vehicle's (within 10 %), and the wheel angle needed for
    0.2 g grows (more of it is lost in the friction band).
    """
    m = {k: r["metrics"] for k, r in weaves.items()}
    for name in (
        "torque_at_0g",
        "torque_deadband",
        "torque_hysteresis",
        "lateral_acceleration_deadband",
        "angle_deadband",
        "yaw_rate_lag",
        "steering_amplitude",
    ):
        assert m[0.5][name] < m[1.0][name] < m[2.0][name], name
    sens = [m[k]["steering_sensitivity"] for k in (0.5, 1.0, 2.0)]
    assert max(sens) / min(sens) < 1.1
    assert m[2.0]["torque_hysteresis"] > 1.5 * m[1.0]["torque_hysteresis"]


# ------------------------------------------------------------------------------------------- CLI
def test_weave_from_the_cli_at_another_speed(tmp_path) -> None:
    """``study weave --set v_veh="80 km/h"`` writes the figures, the data and the metrics."""
    sets = [
        'v_veh="80 km/h"',
        'settle="2.5 s"',
        "periods=1",
        "amplitude_iterations=2",
        "friction_scales=[1.0]",
    ]
    argv = ["study", "weave", "--out", str(tmp_path)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    folder = tmp_path / "weave"
    meta = json.loads((folder / "metrics.json").read_text())
    assert meta["scenario"]["v_veh"]["value"] == pytest.approx(80 / 3.6, rel=1e-12)
    assert {
        "torque_vs_lateral_acceleration.png",
        "torque_vs_angle.png",
        "lateral_acceleration_vs_angle.png",
        "weave.csv",
        "metrics.json",
    } <= {f.name for f in folder.iterdir()}
    assert meta["metrics"]["torque_gradient_0g"]["unit"] == "N*m/g_n"
    header = (folder / "weave.csv").read_text().splitlines()[0]
    assert "T_sw_x1 [N*m]" in header and "a_y_x1 [m/s^2]" in header


def test_weave_at_standstill_is_refused(tmp_path, capsys) -> None:
    """``v_veh = 0`` has no lateral acceleration to find: one error line naming the key, exit 2."""
    assert main(["study", "weave", "--out", str(tmp_path / "o"), "--set", 'v_veh="0 km/h"']) == 2
    err = [e for e in capsys.readouterr().err.splitlines() if e.startswith("error:")]
    assert len(err) == 1 and "v_veh" in err[0]
    assert not (tmp_path / "o").exists()
