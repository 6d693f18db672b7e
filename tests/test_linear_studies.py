"""Linear studies (bode-direct, bode-inverse, step-linear, margins, reduced-models) against hand physics.

Reduced resolution throughout; every study is also run from the CLI and its metrics parsed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from controllers import standard_map
from plant import operating_points
from plant.ceps import load_params
from studies.cli import main
from studies.linear.common import plant_linear, response


@pytest.fixture(scope="module")
def plant():
    return load_params()


def _run(tmp_path, name: str, *sets: str) -> dict:
    argv = ["study", name, "--out", str(tmp_path)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    d = json.loads((tmp_path / name / "metrics.json").read_text())
    for k, m in d["metrics"].items():
        assert m["unit"] != "SI", k
    assert all(isinstance(m["value"], float) for m in d["metrics"].values())
    return {k: m["value"] for k, m in d["metrics"].items()}


def sc_rack_load() -> float:
    """The rack spring of the step-linear scenario as shipped [N/m]."""
    from studies.linear import step_linear

    return step_linear.STUDY.scenario().rack_load


def _map_slope_at_2nm() -> float:
    """The boost curve's slope at 2 N m, 0 km/h [1]: the map is a monotone cubic (PCHIP) through the
    table, so its slope there comes from scipy's independent PCHIP (about 12.5; the table's secant
    between the 1.5 and 2.5 N m breakpoints is 12)."""
    from scipy.interpolate import PchipInterpolator

    cp = standard_map.load_params()
    return float(PchipInterpolator(cp.boost.T_tb, cp.boost.T_assist[0]).derivative()(2.0))


def test_step_linear_final_value_is_static_balance(tmp_path):
    """At a steady state the input shaft does not accelerate: T_tb = T_drv, so a unit step ends at 1."""
    m = _run(tmp_path, "step-linear")
    p = load_params()
    assert m["stable"] == 1.0
    assert m["T_tb_static"] == pytest.approx(1.0, rel=1e-3)
    assert m["T_tb_final"] == pytest.approx(m["T_tb_static"], rel=0.03)
    # the torsion bar twists by T_tb / k_tb; the column below it can only add to the shaft angle
    assert m["theta_sw_static"] >= (1.0 - 1e-6) / p.torsion_bar.k_tb
    # the rack moves the way the driver turns, at most as far as driver plus assist
    # (1 + K_a) T_drv push it into the rack spring alone
    assert 0 < m["x_r_static"] < (1 + _map_slope_at_2nm()) / (p.rack_pinion.G * sc_rack_load())
    csv = (tmp_path / "step-linear" / "step.csv").read_text().splitlines()
    assert len(csv) == 1 + round(1.0 / 1e-3)  # header + one row per ECU sample over 1 s


def test_step_linear_bench_fixture_not_the_steering_wheel(plant):
    """The input shaft is the bench fixture: its mode on the torsion bar sqrt(k_tb / J_in) / 2 pi
    lies above 20 Hz (the wheel's, sqrt(k_tb / J_sw) / 2 pi, is below 10 Hz), the T_tb step has
    died out after 0.1 s, the figure names the fixture and labels every axis with a unit."""
    from studies.linear import step_linear
    from studies.study import StudyContext

    sc = step_linear.STUDY.scenario({"duration": "0.3 s"})
    res = step_linear.run(StudyContext(plant=plant, scenario=sc, progress=False))
    J_in, k_tb = sc.bench.J_in, plant.torsion_bar.k_tb
    assert math.sqrt(k_tb / plant.steering_wheel.J_sw) / (2 * math.pi) < 10.0
    f_fix = math.sqrt(k_tb / J_in) / (2 * math.pi)
    assert f_fix > 20.0 and res.metrics["fixture_mode_f"].value == pytest.approx(f_fix, rel=1e-12)
    fig = res.figures["step"]
    t, y = fig.axes[0].lines[0].get_data()

    def ring(t0: float, t1: float) -> float:
        """Amplitude of the fixture mode in T_tb over [t0, t1] (least squares beside a slow quadratic)."""
        s = (t > t0) & (t < t1)
        tt = t[s]
        A = np.column_stack([np.sin(2 * np.pi * f_fix * tt), np.cos(2 * np.pi * f_fix * tt), np.ones_like(tt),
                             tt, tt**2])  # fmt: skip
        c = np.linalg.lstsq(A, y[s], rcond=None)[0]
        return float(np.hypot(c[0], c[1]))

    assert ring(0.1, 0.3) < 0.02 * ring(0.0, 0.05)  # the fixture ringing has died out after 0.1 s
    assert np.max(np.abs(y[t > 0.1] - 1.0)) < 0.1  # what is left is the slower column on the rack spring
    assert f"J_in = {J_in:g} kg m^2" in fig.axes[0].get_title()
    _check_axes(fig)


def _check_axes(fig) -> None:
    """Every axis of a linear study: physical name and [unit], no 'SI', no bare signal symbol, a grid."""
    for ax in fig.axes:
        for label in (ax.get_ylabel(), ax.get_xlabel()):
            if label:
                assert "[" in label and "]" in label, label
                assert "SI" not in label and "T_tb" not in label and "T_sw" not in label, label
        assert ax.get_ylabel()
        assert any(gl.get_visible() for gl in ax.xaxis.get_gridlines()), ax.get_ylabel()


def test_bode_direct_rack_spring_statics_and_antiresonance(plant):
    """Frictionless reference (every friction force x 1e-3), rack on its spring (the scenario's), sliding
    through the centre. Quasi-statically every torque reaches the rack: x_r / T_sw = 1 / (k G)
    assist off and (1 + K_a) / (k G) with the map; the wheel-angle antiresonance is the column
    on torsion bar and spring with the wheel held, sqrt((k_tb + k_s) / J_o) / 2 pi, with
    J_o = J_ww + n_w^2 (J_m + J_wg) and k_s the shafts in series with k G^2 (about 5.5 Hz)."""
    from plant.friction import frictionless
    from studies.linear import bode
    from studies.study import StudyContext

    pf = frictionless(plant, 1e-3)
    sc = bode.STUDY.scenario({"f_min": "0.02 Hz", "f_points": 200})
    f = bode.frequencies(sc)
    assert np.allclose(np.diff(np.log(f)), np.log(f[1] / f[0]))  # log-spaced
    assert np.count_nonzero((f >= 5.0) & (f <= 10.0)) >= 10
    res = bode.run(StudyContext(plant=pf, scenario=sc, progress=False))
    m = {k: v.value for k, v in res.metrics.items()}
    assert m["closed_stable"] == 1.0 and m["open_stable"] == 1.0
    k, G = sc.rack_load, plant.rack_pinion.G
    assert m["x_r_T_drv_open_low_f_mag"] == pytest.approx(1 / (k * G), rel=0.01)
    assert m["x_r_T_drv_closed_low_f_mag"] == pytest.approx((1 + _map_slope_at_2nm()) / (k * G), rel=0.03)
    w, p = pf.worm, pf
    J_o = w.J_ww + w.n_w**2 * (p.motor.J_m + w.J_wg)
    k_s = 1 / (1 / p.column_shaft.k + 1 / p.intermediate_shaft.k + 1 / p.pinion_shaft.k + 1 / (k * G**2))
    f_anti = math.sqrt((p.torsion_bar.k_tb + k_s) / J_o) / (2 * math.pi)
    assert 5.0 < f_anti < 10.0
    assert m["theta_sw_T_drv_open_antiresonance_f"] == pytest.approx(f_anti, rel=0.03)
    _check_axes(res.figures["bode"])
    for name, mt in res.metrics.items():
        assert mt.unit != "SI", name


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_bode_direct_unstable_loop_is_flagged_not_drawn(plant):
    """The map without its lead compensator and motor-speed damping limit-cycles (NOTES: a gain-12
    map at 1 kHz): the closed-loop linearisation has |z| > 1. It is reported unstable, its
    response metrics are NaN and no curve of it is drawn."""
    from controllers.standard_map import load_params as load_map
    from studies.linear import bode
    from studies.linear.margins import without_lead
    from studies.study import StudyContext

    law = standard_map.law(param_sets.replace(without_lead(load_map()), **{"damping.K_d": 0.0}))
    sc = bode.STUDY.scenario({"f_points": 20})
    res = bode.run(StudyContext(plant=plant, scenario=sc, law=law, progress=False))
    assert res.metrics["closed_stable"].value == 0.0 and res.metrics["closed_rho"].value > 1.0
    assert math.isnan(res.metrics["x_r_T_drv_closed_peak_mag"].value)
    fig = res.figures["bode"]
    for ax in fig.axes:
        drawn = [ln for ln in ax.lines if len(ln.get_xdata()) > 0]
        assert not any(ln.get_label().startswith("assist law") for ln in drawn)
    flagged = [ln.get_label() for ln in fig.axes[0].lines if "UNSTABLE" in ln.get_label()]
    assert flagged and "assist law" in flagged[0]
    assert any("UNSTABLE" in n for n in res.notes)


def test_design_model_inertia_and_torsion_mode(plant):
    """Frictionless two-inertia model, assist off: the column inertia is the hand reflection
    ``J_ww + n_w^2 (J_m + J_wg) + J_u1 + J_u2 + J_p + m_r G^2`` and the wheel-on-torsion-bar
    mode is ``w^2 = k_tb (1/J_sw + 1/J_c)`` (``G = r_p cos(helix_p)/cos(helix_r)``)."""
    from ceps_ctrl import params as param_sets
    from ceps_ctrl.linearize import linearize, modes
    from plant.ceps import design_model
    from plant.friction import frictionless

    p = param_sets.replace(frictionless(plant, 1e-9), **{"torsion_bar.c_tb": 0.0})
    w, rp, ish = p.worm, p.rack_pinion, p.intermediate_shaft
    G = rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r)
    J_c = w.J_ww + w.n_w**2 * (p.motor.J_m + w.J_wg) + ish.J_u1 + ish.J_u2 + rp.J_p + rp.m_r * G**2
    m = design_model("two_inertia")
    assert m.mechanism.reflected_inertia("ww", p) == pytest.approx(J_c, rel=1e-12)
    op = operating_points.at_rest(p, model=m, T_drv=0.0)
    lin = linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(p))
    f_hand = math.sqrt(p.torsion_bar.k_tb * (1 / p.steering_wheel.J_sw + 1 / J_c)) / (2 * math.pi)
    f_osc = [md.f_n for md in modes(lin) if abs(md.lam.imag) > 1.0 and md.f_n < 100.0]
    assert min(f_osc, key=lambda f: abs(f - f_hand)) == pytest.approx(f_hand, rel=1e-3)


def test_design_model_friction_in_sliding_matches_the_full_plant(plant):
    """Steady sliding with 2 N m at the wheel: the friction the driver overcomes,
    ``T_drv - F_ld G`` reflected to the wheel, is the same in the design models (rigid meshes,
    constraint force estimated) and in the full plant (compliant meshes) within 2 %."""
    from plant.ceps import design_model

    G = plant.rack_pinion.G
    full = operating_points.sliding(plant, 3.0, T_drv=2.0)
    loss_full = 2.0 - full.u["F_ld"] * G
    assert loss_full > 0.5  # friction is a large part of the 2 N m
    for kind in ("two_inertia", "three_inertia"):
        red = operating_points.sliding(plant, 3.0, T_drv=2.0, model=design_model(kind))
        assert 2.0 - red.u["F_ld"] * G == pytest.approx(loss_full, rel=0.02)


def test_held_wheel_static_gain_is_lever_and_full_model_loses_to_efficiency(plant):
    """Wheel held, assist off: the frictionless design model passes F_ld G to the rig; the
    full model in sliding (rack back-driving) beyond the yoke preload (one flank loaded:
    ``F_ld cos(beta) > P_y / sin(beta)``) passes less, by the mesh efficiency and the guide."""
    from ceps_ctrl.linearize import linearize
    from plant.ceps import design_model
    from plant.friction import frictionless

    r = plant.rack_pinion.r_p * math.cos(plant.rack_pinion.helix_p) / math.cos(plant.rack_pinion.helix_r)
    pf = frictionless(plant, 1e-9)
    m = design_model("two_inertia", "angle")
    op = operating_points.at_rest(pf, "angle", model=m, F_ld=100.0)
    held = linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(pf))
    H = response(held, "T_sw", "F_ld", np.array([1e-3]))[0]
    assert abs(H) == pytest.approx(r, rel=1e-3)
    F_one_flank = 1.5 * plant.yoke.preload / (math.sin(plant.rack_pinion.mesh.beta) * math.cos(
        plant.rack_pinion.mesh.beta))
    opf = operating_points.sliding(plant, -3.0, "angle", F_ld=F_one_flank)
    assert opf.x["v_r"] < 0  # the load drives the rack back
    # well below the column's mode on the torsion bar (about 5 Hz), which would amplify
    Hf = response(plant_linear(plant, opf, "angle"), "T_sw", "F_ld", np.array([0.02]))[0]
    assert 0.80 * r < abs(Hf) < 0.99 * r


def test_bode_inverse_against_nonlinear(tmp_path):
    """Presliding (rest) holds the mechanism on the bristle springs: far stiffer than the
    nonlinear run, whose rack swing exceeds the presliding range; the ratios in the metrics
    equal the magnitudes of the comparison table. A linearisation whose closed loop is
    unstable (the sliding one here) is reported, and its comparison is NaN, not a number."""
    m = _run(tmp_path, "bode-inverse", "f_min=1.0", "f_max=5.0", "f_points=5")
    assert m["rest_stable"] == 1.0
    assert m["rest_ratio_lowest_f"] < 0.2
    rows = (tmp_path / "bode-inverse" / "comparison.csv").read_text().splitlines()
    head = [h.split(" [")[0] for h in rows[0].split(",")]
    first = dict(zip(head, map(float, rows[1].split(",")), strict=True))
    assert first["rest_ratio"] == pytest.approx(first["rest_mag"] / first["nonlinear_mag"], rel=1e-9)
    assert m["rest_ratio_lowest_f"] == pytest.approx(first["rest_ratio"], rel=1e-9)
    # the quasi-static lever bounds every linear low-frequency response from above
    r = load_params().rack_pinion.G
    assert first["rest_mag"] < r
    for regime in ("rest", "sliding"):
        if m[f"{regime}_stable"] == 0.0:
            assert math.isnan(m[f"{regime}_ratio_lowest_f"]) and math.isnan(m[f"{regime}_ratio_worst_f"])
            assert math.isnan(m[f"{regime}_mag_lowest_f"])
    # the describing function (each contact the spring and damper of its first harmonics in the run)
    # follows the nonlinear points at every frequency, where the presliding one is 5x and more off
    assert m["df_unstable_points"] == 0.0
    cmp = [dict(zip(head, map(float, r.split(",")), strict=True)) for r in rows[1:]]
    assert all(0.75 < c["df_ratio"] < 1.33 for c in cmp), [c["df_ratio"] for c in cmp]
    assert all(abs(c["df_dphase"]) < 15.0 for c in cmp)
    assert m["rest_ratio_lowest_f"] < 0.2 * m["df_ratio_lowest_f"]


def test_describing_plant_takes_each_contact_from_its_first_harmonics(plant):
    """A contact whose force first harmonic is ``(c + k / (j w)) V_1`` becomes the spring k and the damper
    c: ``sigma0 = k / N``, ``sigma1 = c / N``, ``sigma2 = 0``; one that hardly slipped keeps its bristles."""
    from plant.ceps import contacts
    from studies.linear.bode_inverse import describing_plant

    f, N, k, c = 5.0, 800.0, 2.0e5, 300.0
    w = 2 * math.pi * f
    V1 = 0.01 - 0.02j
    fh = {ct.key: {"F1": (c + k / (1j * w)) * V1, "V1": V1, "N": N} for ct in contacts()}
    stuck = contacts()[0]
    fh[stuck.key] = {"F1": 1.0 + 0.0j, "V1": 1e-15 + 0.0j, "N": N}  # no slip: Y would be enormous
    df = describing_plant(plant, fh, f)
    for ct in contacts()[1:]:
        lg = ct.params(df)
        assert lg.sigma0 * N == pytest.approx(k, rel=1e-9) and lg.sigma1 * N == pytest.approx(c, rel=1e-9)
        assert lg.sigma2 == 0.0
    orig, got = stuck.params(plant), stuck.params(df)
    assert got.sigma0 == pytest.approx(orig.sigma0, rel=1e-9)  # its presliding impedance, not more
    assert got.sigma1 == pytest.approx(orig.sigma1 + orig.sigma2, rel=1e-9)


def test_margins_and_reduced_models_run(tmp_path):
    mm = _run(tmp_path, "margins", "T_tb=[2.0]", "v_veh=[0.0]", "regimes=\"sliding\"")
    assert mm["lead_sliding_all_stable"] == 1.0
    assert mm["lead_sliding_unstable_points"] == 0.0 and mm["lead_sliding_no_point"] == 0.0
    # three listed frequencies alone miss the lightly damped 4.9 Hz mode; the dense grid finds it there
    bands = ("f_direct=[0.5, 2.0, 5.0]", "f_inverse=[1.0, 10.0, 15.0]")
    sparse = _run(tmp_path / "sparse", "reduced-models", *bands, "f_points=0")
    rm = _run(tmp_path, "reduced-models", *bands, "f_points=120")
    key = "direct_two_inertia_theta_sw_T_drv"
    assert rm[f"{key}_mag_err_max"] > 2 * sparse[f"{key}_mag_err_max"]
    assert 4.0 < rm[f"{key}_err_worst_f"] < 5.0 and sparse[f"{key}_err_worst_f"] in (0.5, 2.0, 5.0)
    # away from the mode the design models hold 10 %: the rack travel and the torsion-bar torque
    assert rm["direct_two_inertia_x_r_T_drv_mag_err_max"] < 10.0
    assert rm["direct_two_inertia_T_tb_i_tgt_mag_err_max"] < 10.0
    assert rm["goal_met"] == float(all(rm[k] <= 10.0 for k in rm if k.endswith("_err_max")))


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_margins_figure_marks_unstable_points_and_missing_crossings(plant):
    """Map without motor-speed damping (K_d = 0): without its lead it limit-cycles, so some points
    are unstable. No unstable point is drawn as a margin value: its margin lines hold NaN there
    and an 'unstable' marker sits at the axis edge; at rest |L| < 1 everywhere (no gain
    crossover): the phase margin is infinite, marked 'no crossing' at the top edge, not drawn as
    a number; every vehicle speed of the scenario is in the figure; both limits are labelled."""
    from controllers.standard_map import load_params as load_map
    from studies.linear import margins
    from studies.study import StudyContext

    law = standard_map.law(param_sets.replace(load_map(), **{"damping.K_d": 0.0}))
    sc = margins.STUDY.scenario({"T_tb": [2.0, 3.0], "v_veh": [0.0, 100.0 / 3.6], "wheel": "free"})
    res = margins.run(StudyContext(plant=plant, scenario=sc, law=law, progress=False))
    fig = res.figures["margins"]
    ax = np.array(fig.axes[:4]).reshape(2, 2)
    n_unstable = 0
    for j, regime in enumerate(("rest", "sliding")):
        for vname in ("lead", "no_lead"):
            t = res.tables[f"{vname}_{regime}"]
            g = t.columns
            for v in sc.v_veh:
                label = f"{margins.VARIANT_NAMES[vname]}, {v * 3.6:g} km/h"
                sel = np.isclose(g["v_veh"], v)
                for row, name in ((0, "pm"), (1, "gm_db")):
                    lines = {ln.get_label(): ln for ln in ax[row, j].lines}
                    y = np.asarray(lines[label].get_ydata(), float)
                    st, val = g["status"][sel], g[name][sel]
                    bad = (st != margins.STABLE) | ~np.isfinite(val)
                    assert np.all(np.isnan(y[bad])), (regime, vname, v, name)
                    assert np.allclose(y[~bad], val[~bad])
                    if np.any(st == margins.UNSTABLE):
                        m = lines[f"unstable: {label}"]
                        assert len(m.get_xdata()) == int(np.sum(st == margins.UNSTABLE))
                        assert np.allclose(m.get_ydata(), 0.03)  # axes fraction: the bottom edge
                    if np.any((st == margins.STABLE) & np.isinf(val)):
                        assert np.allclose(lines[f"no crossing: {label}"].get_ydata(), 0.97)
                n_unstable += int(np.sum(g["status"][sel] == margins.UNSTABLE))
    assert n_unstable > 0
    assert res.metrics["no_lead_sliding_unstable_points"].value > 0
    assert np.all(np.isinf(res.tables["lead_rest"].columns["pm"]))  # at rest: no gain crossover
    texts = [t.get_text() for a in fig.axes for t in a.texts]
    assert "required 30 deg" in texts and "required 6 dB" in texts
    assert fig._suptitle.get_text()


def test_margins_point_without_operating_point_is_reported_not_judged(plant, monkeypatch):
    """A point whose operating point is not found is counted, named in the notes and drawn as 'no
    operating point' at the bottom edge; it neither stops the study nor decides the verdict."""
    from ceps_ctrl.operating_point import OperatingPointError
    from studies.linear import margins
    from studies.study import StudyContext

    real = margins.operating_point

    def failing(p, spec, law, **over):
        if over["T_drv"] == 3.0:
            raise OperatingPointError("operating point not found (test)")
        return real(p, spec, law, **over)

    monkeypatch.setattr(margins, "operating_point", failing)
    sc = margins.STUDY.scenario({"T_tb": [2.0, 3.0], "v_veh": [100.0 / 3.6], "regimes": "sliding",
                                 "wheel": "free"})  # fmt: skip
    res = margins.run(StudyContext(plant=plant, scenario=sc, progress=False))
    g = res.tables["lead_sliding"].columns
    assert list(g["status"]) == [margins.STABLE, margins.NO_POINT]
    assert res.metrics["lead_sliding_no_point"].value == 1.0
    assert res.metrics["lead_sliding_pass"].value == 1.0  # judged on the analysed point
    assert any("no operating point at T_tb = 3 N m, v = 100 km/h" in n for n in res.notes)
    lines = {ln.get_label(): ln for ln in res.figures["margins"].axes[0].lines}
    assert np.isnan(lines["with lead, 100 km/h"].get_ydata()[1])
    assert len(lines["no operating point: with lead, 100 km/h"].get_xdata()) == 1


def test_margins_check_the_held_wheel_and_draw_min_1_plus_L(plant):
    """The held wheel (angle rig, rack force solved for T_tb) closes another loop: at 0 km/h and
    3.5 N m, sliding back-driven, the shipped law's closed loop is unstable there (as bode-inverse's
    sliding loop): counted, failed, drawn as a black cross (no speed is drawn in black). Each held
    point's torsion-bar torque is the asked one. The third row draws min|1 + L|, finite at rest
    where the phase margin has no crossing."""
    from studies.linear import margins
    from studies.study import StudyContext

    sc = margins.STUDY.scenario({"T_tb": [1.0, 3.5], "v_veh": [0.0], "wheel": "held"})
    res = margins.run(StudyContext(plant=plant, scenario=sc, progress=False))
    held = res.tables["held_sliding"].columns
    assert list(held["status"]) == [margins.STABLE, margins.UNSTABLE]
    assert res.metrics["held_sliding_unstable_points"].value == 1.0
    assert res.metrics["held_sliding_pass"].value == 0.0
    spec = param_sets.replace(sc.op, regime="sliding", driver_port="angle", rate=-abs(sc.op.rate))
    op = margins.held_point(plant, spec, standard_map.law(), 3.5, 0.0)
    assert plant.torsion_bar.k_tb * (op.x["theta_sw"] - op.x["theta_ww"]) == pytest.approx(3.5, abs=2e-3)
    assert op.u["F_ld"] > 0  # the rack pushes, the held wheel reacts
    assert op.x["omega_sw"] == pytest.approx(-abs(sc.op.rate), rel=1e-9)  # the rig yields: back-driven
    fig = res.figures["margins"]
    ax = np.array(fig.axes[:6]).reshape(3, 2)
    crosses = [ln for ln in ax[0, 1].lines if ln.get_label().startswith("unstable: with lead, wheel held")]
    assert len(crosses) == 1 and crosses[0].get_color() == "k" and crosses[0].get_marker() == "x"
    sm_rest = {ln.get_label(): ln for ln in ax[2, 0].lines}["with lead, wheel held, 0 km/h"]
    assert np.allclose(sm_rest.get_ydata(), res.tables["held_rest"].columns["sm"])
    assert np.all(np.isfinite(sm_rest.get_ydata()))
    assert np.all(np.isinf(res.tables["held_rest"].columns["pm"]))
    assert ax[2, 0].get_ylabel() == "stability margin min|1 + L| [1]"
