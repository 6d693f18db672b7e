"""Sensitivity study: local sensitivities against closed forms, Morris indices against a linear model."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ceps_ctrl import lugre
from plant.components.mesh import efficiency_closed_form, worm_geometry
from studies.analysis import metrics as standard_metrics
from studies.analysis import sensitivity
from studies.study import StudyContext, registry, write_result

REDUCED = {  # the worm group, worm efficiency only: rig runs of a few ms each
    "parameters": "worm",
    "metrics.lissajous": 0,
    "metrics.inverse_input": 0,
    "metrics.rack_efficiency": 0,
    "metrics.weave": 0,
}


def _eta(mu: float, gamma: float, beta: float) -> tuple[float, float]:
    return efficiency_closed_form(worm_geometry(gamma), beta, mu)


@pytest.fixture(scope="module")
def worm_result(default_params):
    study = registry()["sensitivity"]
    sc = study.scenario({**REDUCED, "screening.top": 4, "screening.trajectories": 4})
    ctx = StudyContext(plant=default_params, scenario=sc, jobs=1, progress=False)
    return ctx, study.run(ctx)


def _local(result) -> dict[str, dict[str, float]]:
    tab = result.tables["local"]
    out = {}
    for i, name in enumerate(tab.labels):
        out[name] = {k[2:-1]: float(v[i]) for k, v in tab.columns.items() if k.startswith("S[")}
    return out


def test_worm_efficiency_sensitivities_match_the_closed_form(worm_result, default_params) -> None:
    """S = d ln(eta) / d ln(x) of the constant-mu closed form at mu = mu_ss(v_s) (docs/physics/mesh.md,
    efficiency at constant friction)."""
    _, res = worm_result
    S = _local(res)
    w = default_params.worm
    f = w.mesh.friction
    v_s = w.r_ww * 15 * 2 * math.pi / 60 / math.sin(w.gamma)  # slip of the 15 rpm wheel
    mu = float(lugre.steady_state(v_s, f))
    h = 1e-6
    for k, key in ((0, "worm.eta_fwd"), (1, "worm.eta_back")):
        d_mu = (
            math.log(_eta(mu * (1 + h), w.gamma, w.mesh.beta)[k])
            - math.log(_eta(mu * (1 - h), w.gamma, w.mesh.beta)[k])
        ) / (2 * h)
        d_g = (
            math.log(_eta(mu, w.gamma * (1 + h), w.mesh.beta)[k])
            - math.log(_eta(mu, w.gamma * (1 - h), w.mesh.beta)[k])
        ) / (2 * h)
        assert S["worm.mesh.friction.mu_c"][key] == pytest.approx(d_mu * f.mu_c / mu, rel=0.03)
        # the lead angle also moves the bearing loads that the mesh-only closed form leaves out
        assert S["worm.gamma"][key] == pytest.approx(d_g, rel=0.05)
        # the wheel speed is imposed: its inertia has no effect in steady state
        assert S["worm.J_ww"][key] == 0.0
    assert res.metrics["local worm.eta_fwd #1 worm.mesh.friction.mu_c"].value < 0  # friction lowers it


def test_morris_ranks_the_lead_angle_and_friction_first(worm_result) -> None:
    pytest.importorskip("SALib", reason="SALib is an optional extra (ceps-ctrl[sweep])")
    _, res = worm_result
    tab = res.tables["morris"]
    assert set(tab.labels[:2]) == {"worm.gamma", "worm.mesh.friction.mu_c"}
    assert any(k.startswith("global #1 ") for k in res.metrics)


def test_morris_indices_of_a_linear_model_are_its_coefficients() -> None:
    """For y = sum a_i u_i every elementary effect is a_i: mu* = |a_i|, sigma = 0."""
    pytest.importorskip("SALib", reason="SALib is an optional extra (ceps-ctrl[sweep])")
    spec = sensitivity.ScreeningSpec(method="morris", trajectories=6, levels=4, range=0.2, top=0, seed=3)
    a = np.array([2.0, -0.5, 0.0, 7.0])
    problem, U = sensitivity.morris(["a", "b", "c", "d"], spec)
    mu, sig = sensitivity.morris_indices(problem, U, U @ a, spec)
    assert mu == pytest.approx(np.abs(a), abs=1e-12)
    assert sig == pytest.approx(np.zeros(4), abs=1e-12)


def test_morris_points_span_the_relative_range() -> None:
    pts = sensitivity.morris_points(np.array([[0.0, 1.0], [0.5, 0.25]]), [("x", 2.0), ("y", -4.0)], 0.2)
    assert pts == [{"x": pytest.approx(1.6), "y": pytest.approx(-3.2)},  # u runs from the low end up
                   {"x": pytest.approx(2.0), "y": pytest.approx(-4.4)}]  # fmt: skip


def test_breakaway_below_coulomb_is_raised_to_it(default_params) -> None:
    p = standard_metrics.fix_constraints({"worm.mesh.friction.mu_c": 0.08}, default_params)
    assert p == {"worm.mesh.friction.mu_c": 0.08, "worm.mesh.friction.mu_ba": 0.08}
    assert standard_metrics.fix_constraints({"worm.mesh.friction.mu_c": 0.06}, default_params) == {
        "worm.mesh.friction.mu_c": 0.06
    }


def test_weave_metrics_are_taken_when_the_weave_study_exists(default_params) -> None:
    ev = standard_metrics.StandardMetrics(False, False, False, False, True, 1.0, 10.0, 10.0, 3000.0)
    out = ev({})
    if standard_metrics.weave_available():
        assert "weave.torque_at_0g" in out and "weave.peak_lateral_acceleration" not in out
        assert 0.0 < out["weave.torque_at_0g"] < 10.0
    else:
        assert out == {}


def test_study_writes_the_ranking_and_names_the_top_parameters(worm_result, tmp_path) -> None:
    ctx, res = worm_result
    folder = write_result(registry()["sensitivity"], ctx, res, tmp_path, "default")
    meta = json.loads((folder / "metrics.json").read_text())
    assert "local worm.eta_back #1 worm.gamma" in meta["metrics"]
    assert (folder / "tornado_local.png").stat().st_size > 0
    head = (folder / "local.csv").read_text().splitlines()
    assert head[0].startswith("parameter,rank [1],nominal [SI],S[worm.eta_fwd] [1]")
    assert any(line.startswith("worm.mesh.friction.mu_c,") for line in head)
    ev = sensitivity.evaluator(ctx.scenario)
    pts = sensitivity.local_points(sensitivity.parameters(ctx.plant, "worm"), ctx.scenario.local.step)
    assert not sensitivity._folder(
        "local", ctx.plant, ev, pts
    ).exists()  # the records go once the study is done


def test_a_side_outside_the_allowed_range_makes_the_difference_one_sided(default_params) -> None:
    """``ff_bemf = 1`` may not grow: its up point is the nominal value, its range stops at 1."""
    params = [("current_controller.ff_bemf", 1.0), ("motor.R_m", 0.06)]
    sp = sensitivity.specs(default_params)
    pts = sensitivity.local_points(params, 0.05, sp)
    assert pts[1:] == [{"current_controller.ff_bemf": 1.0}, {"current_controller.ff_bemf": 0.95},
                       {"motor.R_m": pytest.approx(0.063)}, {"motor.R_m": pytest.approx(0.057)}]  # fmt: skip
    rows = [{"status": "ok", "m": 2.0}] + [
        {"status": "ok", "m": 2.0 + 10 * (next(iter(p.values())) - x), **p}
        for p, x in zip(pts[1:], (1.0, 1.0, 0.06, 0.06), strict=True)
    ]
    m0, S = sensitivity.local_sensitivities(rows, params, ["m"], 0.05)
    # m = 2 + 10 (x - x0): S = 10 x0 / 2 by either difference
    assert S[:, 0] == pytest.approx([5.0, 0.3])
    assert sensitivity.morris_ranges(params, 0.2, sp) == [(0.8, 1.0), pytest.approx((0.048, 0.072))]


def test_the_evaluator_perturbs_the_studys_own_set(default_params) -> None:
    """``study sensitivity --params FILE`` perturbs FILE's set, not the shipped one: with the worm's
    Coulomb and breakaway coefficients doubled, the nominal worm efficiencies the evaluator
    measures drop (more mesh friction, lower efficiency both ways), and without a set it is the
    shipped one."""
    from ceps_ctrl import params as param_sets

    sc = registry()["sensitivity"].scenario(REDUCED)
    f = default_params.worm.mesh.friction
    key = "worm.mesh.friction"
    rough = param_sets.replace(default_params, **{f"{key}.mu_c": 2 * f.mu_c, f"{key}.mu_ba": 2 * f.mu_ba})
    shipped = sensitivity.evaluator(sc)({})
    own = sensitivity.evaluator(sc, rough)({})
    assert sensitivity.evaluator(sc, default_params)({}) == shipped
    assert own["worm.eta_fwd"] < shipped["worm.eta_fwd"]
    assert own["worm.eta_back"] < shipped["worm.eta_back"]
