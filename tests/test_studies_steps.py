"""Column-steps and rack-steps studies against hand calculations (reduced resolution).

Static stick bands by hand: a mesh at rest with friction coefficient at most
``mu_ba`` holds ``|F| <= mu_ba (N_1 + N_2)``, where ``N_1 + N_2 = 2 k_c h0`` while both
flanks touch and ``|N_n| / cos(beta)`` once one lifts. With A's tangential load
``a`` [N] (``N_n n_a + F t_a = a``) the force passed to B is
``F_b = (a - F t_a) n_b / n_a + F t_b``: the preload part is an interval in ``F``,
the loaded part is the closed-form efficiency band ``[eta_AB, 1 / eta_BA]`` times the
ideal ``a n_b / n_a`` (:func:`plant.components.mesh.efficiency_closed_form` at
``mu_ba``). A step response that sticks must settle inside the union of both.
The worm's preload deflection is ``worm.h0``; the rack's follows from the yoke
preload ``P_y`` by the radial balance, ``2 k_c h0 sin(beta) = P_y``, and the guide
carries ``max(P_y, (N_1 + N_2) sin(beta))``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant.ceps import friction_contacts, load_params
from plant.components.mesh import efficiency_closed_form, worm_geometry
from studies.standard import _steps, column_steps, rack_steps
from studies.standard._steps import step_metrics

TINY_MU = 1e-6  # [1] "frictionless": every contact's mu_c = mu_ba


@pytest.fixture(scope="module")
def plant():
    return load_params()


def frictionless(p):
    """The parameter set with every LuGre contact at ``mu = TINY_MU`` and no bristle damping."""
    out = p
    for path, f in friction_contacts(p).items():
        g = dataclasses.replace(f, mu_c=TINY_MU, mu_ba=TINY_MU, sigma1=0.0, sigma2=0.0)
        out = _replace_path(out, path.split("."), g)
    return out


def _replace_path(obj, parts, value):
    if len(parts) == 1:
        return dataclasses.replace(obj, **{parts[0]: value})
    return dataclasses.replace(obj, **{parts[0]: _replace_path(getattr(obj, parts[0]), parts[1:], value)})


def rack_h0(p) -> float:
    """Rack mesh flank deflection from the yoke preload, ``P_y / (2 k_c sin(beta))`` [m] (module doc)."""
    return p.yoke.preload / (2 * p.rack_pinion.mesh.k_c * math.sin(p.rack_pinion.mesh.beta))


def mesh_band(geo, mesh, h0: float, a: float) -> tuple[float, float]:
    """Static range of ``F_b`` [N] the mesh can hold at rest with A's load ``a`` [N] (module doc)."""
    s_a, c_a, s_b, c_b = (float(v) for v in (geo.n_a, geo.t_a, geo.n_b, geo.t_b))
    mu = mesh.friction.mu_ba

    def f_b(F: float) -> float:
        return (a - F * c_a) * s_b / s_a + F * c_b

    F_pre = mu * 2 * mesh.k_c * h0
    pre = [f_b(-F_pre), f_b(F_pre)]
    eta_ab, eta_ba = efficiency_closed_form(geo, mesh.beta, mu)
    ideal = a * s_b / s_a
    load = sorted([ideal * eta_ab, ideal / eta_ba])
    return min(pre + load), max(pre + load)


def max_normal(geo, mesh, h0: float, a: float) -> float:
    """Upper bound of ``N_1 + N_2`` [N] while stuck with A's load ``a`` [N]."""
    s_a, c_a = float(geo.n_a), float(geo.t_a)
    mu, cb = mesh.friction.mu_ba, math.cos(mesh.beta)
    return max(2 * mesh.k_c * h0, abs(a) / (s_a * cb - mu * abs(c_a)))


def bearing_hold(b, load: float) -> float:
    """Largest torque [N m] a bearing holds at rest: ``r_b mu_ba (P + R)``."""
    return b.r_b * b.friction.mu_ba * (b.preload + load)


def column_band(p, T_direct: float, T_m: float) -> tuple[float, float]:
    """Hand range of the load-spring torque [N m]: ``T_direct + r_ww F_b`` with the worm band
    at worm load ``a = T_m / r_wg`` widened by the three bearings' holding torques."""
    w, b = p.worm, p.bearings
    geo = worm_geometry(w.gamma)
    a = T_m / w.r_wg
    R = (1 + w.mesh.friction.mu_ba) * max_normal(geo, w.mesh, w.h0, a)
    da = (bearing_hold(b.motor, 0.0) + bearing_hold(b.worm, R)) / w.r_wg
    lo = min(mesh_band(geo, w.mesh, w.h0, a - da)[0], mesh_band(geo, w.mesh, w.h0, a + da)[0])
    hi = max(mesh_band(geo, w.mesh, w.h0, a - da)[1], mesh_band(geo, w.mesh, w.h0, a + da)[1])
    dT = bearing_hold(b.worm_wheel, R)
    return T_direct + w.r_ww * lo - dT, T_direct + w.r_ww * hi + dT


def two_dof_eigenvalues(J1: float, k1: float, c1: float, J2: float, k12: float, c12: float) -> np.ndarray:
    """Eigenvalues [1/s] (upper half plane, by frequency) of J1 on (k1, c1) to ground and J2 joined
    to J1 by (k12, c12): those of ``[[0, I], [-M^-1 K, -M^-1 C]]``."""
    K = np.array([[k1 + k12, -k12], [-k12, k12]])
    C = np.array([[c1 + c12, -c12], [-c12, c12]])
    Mi = np.diag([1 / J1, 1 / J2])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    return lam[np.argsort(lam.imag)]


def two_dof_frequencies(J1: float, k1: float, c1: float, J2: float, k12: float, c12: float) -> np.ndarray:
    """Damped natural frequencies [Hz] of :func:`two_dof_eigenvalues`."""
    return two_dof_eigenvalues(J1, k1, c1, J2, k12, c12).imag / (2 * np.pi)


# ---------------------------------------------------------------- column-steps


@pytest.fixture(scope="module")
def column_default(plant):
    sc = column_steps.STUDY.scenario({
        "input.duration": "4 s", "input.samples": 2001,
        "output.duration": "2 s", "output.samples": 1001,
        "motor.duration": "0.6 s", "motor.samples": 1201,
    })
    runs = column_steps.simulate(plant, sc, show=False)
    return sc, runs, column_steps.evaluate(plant, sc, runs)


def test_column_steps_settle_inside_the_hand_stick_band(plant, column_default):
    sc, runs, m = column_default
    n_w = plant.worm.n_w
    T_m = sc.motor.step
    # motor -> output: worm driven by T_m, the torsion bar carries nothing at rest
    lo, hi = column_band(plant, 0.0, T_m)
    assert lo < m["motor_up_settled"].value < hi
    # the band is the efficiency band around the ideal ratio: it brackets n_w T_m
    eta_f, eta_b = efficiency_closed_form(worm_geometry(plant.worm.gamma), plant.worm.mesh.beta,
                                          plant.worm.mesh.friction.mu_ba)
    assert lo <= eta_f * n_w * T_m * 1.001 and hi >= n_w * T_m / eta_b * 0.999
    # released: the spring back-drives the free motor until the preload friction holds it
    lo0, hi0 = column_band(plant, 0.0, 0.0)
    assert lo0 < m["motor_down_settled"].value < hi0
    # input -> output and output -> input: the torsion bar carries the step, the free
    # worm holds at most its preload friction (worm load 0)
    for name in ("input", "output"):
        step = getattr(sc, name).step
        lo, hi = column_band(plant, step, 0.0)
        assert lo < m[f"{name}_up_settled"].value < hi
        assert lo0 < m[f"{name}_down_settled"].value < hi0
    assert hi0 - lo0 < sc.input.step  # the preload band (about +-1.7 N m) is narrower than the step


def test_column_motor_step_down_is_less_damped_than_up(column_default):
    """Paper Fig. 8: step up drives the worm forward (eta_fwd), the released spring
    back-drives it (eta_back); the step down rings far more."""
    _, _, m = column_default
    assert m["motor_down_overshoot"].value > m["motor_up_overshoot"].value + 0.2
    # the worm stops the released motion within a cycle: friction, not a damper, ends it, so no
    # damping ratio is claimed (70 % overshoot would read zeta 0.3 from the decrement)
    assert m["motor_down_friction_arrested"].value == 1.0
    assert math.isnan(m["motor_down_zeta"].value) and math.isnan(m["motor_zeta_difference"].value)


def test_column_frictionless_motor_step_ratio_frequency_and_mirror(plant):
    """Small motor step (both worm flanks stay in contact: linear), friction off, the load
    spring damped (about 15 % of critical) so that the step settles."""
    p = frictionless(plant)
    sc = column_steps.STUDY.scenario({"motor.step": "0.05 N*m", "motor.duration": "0.6 s",
                                      "motor.samples": 2401, "motor.c_load": "5 N*m*s/rad",
                                      "metrics.tail": 0.5})
    run = column_steps.run_case(column_steps.ColumnRun(p, sc.motor, sc.integration, sc.bench.J_in))
    w, tb = p.worm, p.torsion_bar
    up = step_metrics(run.t, run.up.y["T_spring_out"], 0.0, sc.metrics)
    ideal = w.n_w * sc.motor.step
    assert up["settled"] == pytest.approx(ideal, rel=5e-3)
    # hand modes: output shaft with the reflected worm and motor, J_o = J_ww + n^2 (J_m + J_wg),
    # on the load spring in series with the two-flank mesh (2 k_c cos(beta) cos(gamma)^2 r_ww^2)
    # and the reflected coupling n^2 k_cpl; the bench input shaft J_in hangs on the torsion bar
    k_mesh = 2 * w.mesh.k_c * math.cos(w.mesh.beta) * math.cos(w.gamma) ** 2 * w.r_ww**2
    k_o = 1 / (1 / sc.motor.k_load + 1 / k_mesh + 1 / (w.n_w**2 * p.motor_coupling.k))
    J_o = w.J_ww + w.n_w**2 * (p.motor.J_m + w.J_wg)
    lam_out, lam_fix = two_dof_eigenvalues(J_o, k_o, sc.motor.c_load, sc.bench.J_in, tb.k_tb, tb.c_tb)
    # the fixture mode is far above the output mode: the step rings at the output mode
    assert lam_fix.imag > 3 * lam_out.imag
    assert up["f_ring"] == pytest.approx(lam_out.imag / (2 * np.pi), rel=0.02)
    # and the damping ratio derived from the half-cycle decrement is that mode's -Re(lam)/|lam|,
    # here from the eigenvalues of the rig's exact Jacobian at rest (friction x 1e-6: the
    # presliding springs too; the hand model above leaves out where the damper sits)
    from ceps_ctrl.linearize import linearize
    from plant import rigs
    from plant.friction import frictionless as scale_all

    m = rigs.column_step_rig(sc.bench.J_in)
    pl = scale_all(plant, 1e-6)
    lin = linearize(m, m.vector("state", {}), m.vector("input", {"k_out": sc.motor.k_load,
                                                                  "c_out": sc.motor.c_load}), m.pvec(pl))
    lam = np.linalg.eigvals(np.asarray(lin.A))
    lam = lam[lam.imag > 1.0]
    mode = lam[np.argmin(abs(lam.imag - lam_out.imag))]
    assert up["f_ring"] == pytest.approx(mode.imag / (2 * np.pi), rel=0.01)
    assert up["zeta"] == pytest.approx(-mode.real / abs(mode), rel=0.03)
    # mirror: in a linear plant y_down(t) = y_up(T + t) - y_up(t); the up run has settled,
    # so the step down is the step up reflected about the settled value
    dn = step_metrics(run.t, run.down.y["T_spring_out"], float(run.up.y["T_spring_out"][-1]),
                                   sc.metrics)
    assert dn["overshoot"] == pytest.approx(up["overshoot"], abs=0.03)
    assert dn["f_ring"] == pytest.approx(up["f_ring"], rel=0.01)
    assert dn["zeta"] == pytest.approx(up["zeta"], rel=0.03)
    mirror = run.up.y["T_spring_out"][-1] - run.up.y["T_spring_out"]
    assert np.max(np.abs(run.down.y["T_spring_out"] - mirror)) < 0.1 * ideal


def test_column_bench_fixture_has_no_mode_below_20_hz(plant):
    """The bench's input shaft (J_in on the torsion bar) must not ring inside the column's band:
    linearised rig (input case: output shaft on its spring), friction off. A bench mode is one
    whose kinetic energy sits mostly in the fixture (J_in |v_in|^2 against the sum over the
    bodies): there is one, at the hand fixture mode sqrt(k_tb / J_red) / 2 pi above 20 Hz, and
    in every mode below 20 Hz the fixture holds under 1 % of the energy."""
    from ceps_ctrl.linearize import linearize
    from plant import rigs
    from plant.friction import frictionless as scale_all

    sc = column_steps.STUDY.scenario()
    p = scale_all(plant, 1e-3)
    m = rigs.column_step_rig(sc.bench.J_in)
    x0 = m.vector("state", {})
    u0 = m.vector("input", {"k_out": sc.input.k_load})
    lin = linearize(m, x0, u0, m.pvec(p))
    lam, vec = np.linalg.eig(np.asarray(lin.A))
    inertia = {"theta_in": sc.bench.J_in, "theta_m": p.motor.J_m, "theta_wg": p.worm.J_wg,
               "theta_ww": p.worm.J_ww}
    idx = {n: m.state_names.index(n) for n in inertia}
    bench_modes = []
    for k in np.flatnonzero(lam.imag > 1.0):
        e = {n: inertia[n] * abs(vec[idx[n], k]) ** 2 for n in inertia}
        share = e["theta_in"] / sum(e.values())
        f = abs(lam[k]) / (2 * np.pi)
        if f < 20.0:
            assert share < 0.01, f"mode at {f:.1f} Hz: the fixture holds {share:.1%} of its energy"
        if share > 0.5:
            bench_modes.append(f)
    w, tb = p.worm, p.torsion_bar
    J_o = w.J_ww + w.n_w**2 * (p.motor.J_m + w.J_wg)
    J_red = sc.bench.J_in * J_o / (sc.bench.J_in + J_o)
    f_hand = math.sqrt(tb.k_tb / J_red) / (2 * math.pi)
    assert f_hand > 20.0
    assert len(bench_modes) == 1 and bench_modes[0] == pytest.approx(f_hand, rel=0.02)
    # the study reports the same mode and says so in the figure title
    f_rep, _ = column_steps.fixture_mode(p, sc.bench.J_in)
    assert f_rep == pytest.approx(f_hand, rel=1e-9)


def test_step_metrics_of_a_damped_mode_are_consistent():
    """A single second-order mode, y = 1 - exp(-zeta w t) (cos(w_d t) + zeta/sqrt(1-zeta^2) sin(w_d t)):
    the overshoot is exp(-zeta pi / sqrt(1 - zeta^2)), and zeta, f_ring from the half-cycle
    decrement are the mode's (closed forms), whatever the overshoot."""
    spec = column_steps.STUDY.scenario().metrics
    for zeta, f_n in ((0.02, 9.5), (0.2, 18.0), (0.5, 4.0)):
        w = 2 * np.pi * f_n
        wd = w * math.sqrt(1 - zeta**2)
        t = np.linspace(0.0, 14.0 / (zeta * w), 40001)  # the tail (settled value) within 1e-5
        y = 1 - np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
        m = step_metrics(t, 3.0 * y, 0.0, spec)
        assert m["overshoot"] == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-3)
        assert m["zeta"] == pytest.approx(zeta, rel=2e-3)
        assert m["f_ring"] == pytest.approx(wd / (2 * np.pi), rel=2e-3)
        d = m["log_dec"]
        assert m["zeta"] == pytest.approx(d / math.sqrt(math.pi**2 + d**2), rel=1e-12)


def _coulomb_step(c: float, f_n: float, t: np.ndarray) -> np.ndarray:
    """Unit step of an undamped oscillator with Coulomb friction ``c`` (per unit step), closed form.

    Each half cycle is a cosine about the friction-shifted centre ``1 - c sign(v)``: its
    amplitude drops by ``2 c`` per half cycle, and the motion sticks at the first extremum
    that lies within ``c`` of the spring's rest (1).
    """
    w = 2 * np.pi * f_n
    y = np.empty_like(t)
    start, e, k = 0.0, -1.0, 0  # time, deviation from 1 at the start of the half cycle
    while True:
        centre = -c if e < 0 else c  # friction opposes the motion: it moves towards +e when e < 0
        seg = (t >= start) & (t < start + np.pi / w)
        y[seg] = 1 + centre + (e - centre) * np.cos(w * (t[seg] - start))
        e, start, k = 2 * centre - e, start + np.pi / w, k + 1
        if abs(e) <= c or start >= t[-1]:
            y[t >= start] = 1 + e
            return y


def test_friction_arrested_steps_claim_no_damping_ratio():
    """Coulomb friction takes 2c per half cycle (closed form above): the first swing overshoots far,
    the next extremum is small, and the decrement does not describe a damper: friction-arrested,
    zeta NaN, while overshoot and ringing frequency are still the response's. A viscous mode of the
    same overshoot is not arrested."""
    spec = column_steps.STUDY.scenario().metrics
    f_n, c = 20.0, 0.15
    t = np.linspace(0.0, 0.5, 20001)
    y = _coulomb_step(c, f_n, t)
    m = step_metrics(t, y, 0.0, spec)
    y_f = 1 + (1 - 6 * c)  # extrema 1 - 2c, -(1 - 4c), 1 - 6c (= 0.1 <= c: sticks there)
    assert m["settled"] == pytest.approx(y_f, rel=1e-9)
    assert m["overshoot"] == pytest.approx((2 - 2 * c - y_f) / y_f, rel=1e-3)
    assert m["f_ring"] == pytest.approx(f_n, rel=1e-2)
    assert m["friction_arrested"] == 1.0 and math.isnan(m["zeta"])
    zeta = -math.log(m["overshoot"]) / math.sqrt(math.pi**2 + math.log(m["overshoot"]) ** 2)
    w = 2 * np.pi * f_n
    wd = w * math.sqrt(1 - zeta**2)
    tv = np.linspace(0.0, 14.0 / (zeta * w), 40001)
    yv = 1 - np.exp(-zeta * w * tv) * (np.cos(wd * tv) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tv))
    mv = step_metrics(tv, yv, 0.0, spec)
    assert mv["overshoot"] == pytest.approx(m["overshoot"], rel=1e-3)
    assert mv["friction_arrested"] == 0.0 and mv["zeta"] == pytest.approx(zeta, rel=2e-3)
    assert _steps.response_text(m) == f"OS {100 * m['overshoot']:.0f} %, ring {m['f_ring']:.3g} Hz, " \
        "zeta friction-arrested"


def test_column_steps_figure_draws_the_worm_band_and_names_the_bench(plant):
    """The motor panel shades [eta_fwd, 1/eta_back] x n_w T_m with the worm closed forms at mu_ba
    (written out here), every panel shows the ideal, and the title names the bench fixture."""
    from studies.study import StudyContext

    sc = column_steps.STUDY.scenario({"input.duration": "0.1 s", "input.samples": 401,
                                      "motor.duration": "0.1 s", "motor.samples": 401,
                                      "output.duration": "0.1 s", "output.samples": 401})
    res = column_steps.run(StudyContext(plant=plant, scenario=sc, progress=False))
    fig = res.figures["column_steps"]
    w = plant.worm
    mu, b, g = w.mesh.friction.mu_ba, w.mesh.beta, w.gamma
    eta_f = (math.cos(b) - mu * math.tan(g)) / (math.cos(b) + mu / math.tan(g))
    eta_b = (math.cos(b) - mu / math.tan(g)) / (math.cos(b) + mu * math.tan(g))
    ideal = w.n_w * sc.motor.step
    ax = fig.axes[1]  # motor -> output
    band = [c for c in ax.collections if "worm band" in c.get_label()]
    assert len(band) == 1
    ys = band[0].get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(eta_f * ideal, rel=1e-9)
    assert ys.max() == pytest.approx(ideal / eta_b, rel=1e-9)
    for ax in fig.axes:
        labels = [ln.get_label() for ln in ax.lines]
        assert "model" in labels and "ideal (frictionless static)" in labels
        assert any("preload hold" in c.get_label() for c in ax.collections)
    assert f"J_in = {sc.bench.J_in:g} kg m^2" in fig._suptitle.get_text()
    assert "Fig. 8" in fig._suptitle.get_text()
    for k, m in res.metrics.items():  # the damping ratio follows from the decrement shown beside it
        if not k.endswith("_log_dec"):
            continue
        if math.isfinite(m.value) and not res.metrics[k.replace("_log_dec", "_friction_arrested")].value:
            z = res.metrics[k.replace("_log_dec", "_zeta")].value
            assert z == pytest.approx(m.value / math.sqrt(math.pi**2 + m.value**2), rel=1e-12)


# ---------------------------------------------------------------- rack-steps


def rack_geometry(p):
    from plant.components.mesh import crossed_helical_geometry

    rp = p.rack_pinion
    return crossed_helical_geometry(rp.helix_p, rp.helix_r)


def test_rack_steps_settle_inside_the_hand_stick_band(plant):
    sc = rack_steps.STUDY.scenario({"pinion.duration": "0.15 s", "pinion.samples": 1501,
                                    "rack.duration": "0.05 s", "rack.samples": 1001})
    runs = rack_steps.simulate(plant, sc, show=False)
    m = rack_steps.evaluate(plant, sc, runs)
    rp, y, bp = plant.rack_pinion, plant.yoke, plant.bearings.pinion
    geo = rack_geometry(plant)
    G = rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r)
    assert m["G"].value == pytest.approx(G, rel=1e-12)
    # pinion torque T_p: mesh band at a = T_p / r_p widened by the pinion bearing, and the
    # rack guide holding up to mu_y (P_y + N sin(beta))
    a = sc.pinion.step / rp.r_p
    h0 = rack_h0(plant)
    N = max_normal(geo, rp.mesh, h0, a)
    da = bearing_hold(bp, (1 + rp.mesh.friction.mu_ba) * N) / rp.r_p
    F_gr = y.friction.mu_ba * max(y.preload, N * math.sin(rp.mesh.beta))
    lo = min(mesh_band(geo, rp.mesh, h0, a - da)[0], mesh_band(geo, rp.mesh, h0, a + da)[0]) - F_gr
    hi = max(mesh_band(geo, rp.mesh, h0, a - da)[1], mesh_band(geo, rp.mesh, h0, a + da)[1]) + F_gr
    assert lo < m["pinion_up_settled"].value < hi
    assert lo < sc.pinion.step / G < hi
    # released: only preload friction and the guide hold the rack
    N0 = 2 * rp.mesh.k_c * h0
    F_gr0 = y.friction.mu_ba * y.preload
    da0 = bearing_hold(bp, (1 + rp.mesh.friction.mu_ba) * N0) / rp.r_p
    lo0 = mesh_band(geo, rp.mesh, h0, -da0)[0] - F_gr0
    hi0 = mesh_band(geo, rp.mesh, h0, da0)[1] + F_gr0
    assert lo0 < m["pinion_down_settled"].value < hi0
    # rack force F_r into the pinion spring: settles near G F_r, within the guide's hold
    # and the reversed efficiency band [eta_BA, 1/eta_AB]
    eta_ab, eta_ba = efficiency_closed_form(geo, rp.mesh.beta, rp.mesh.friction.mu_ba)
    F = sc.rack.step
    N_r = F / (math.cos(rp.mesh.beta) - rp.mesh.friction.mu_ba * math.tan(rp.helix_p))
    F_gr_r = y.friction.mu_ba * max(y.preload, N_r * math.sin(rp.mesh.beta))
    T_b = bearing_hold(bp, (1 + rp.mesh.friction.mu_ba) * N_r)
    lo_r = G * (F - F_gr_r) * eta_ba - T_b
    hi_r = G * (F + F_gr_r) / eta_ab + T_b
    assert lo_r < m["rack_up_settled"].value < hi_r
    # the band the figure shades (every contact at mu_ba) holds what the simulation settles to,
    # and brackets the ideal, for both ports
    for name in ("pinion", "rack"):
        b = rack_steps.band(plant, name, getattr(sc, name))
        assert b.lo < m[f"{name}_up_settled"].value < b.hi
        assert b.lo < m[f"{name}_ideal"].value < b.hi
    # the pinion step overshoots 86 % and the guide's friction then holds the rack: no damping
    # ratio (the decrement would read 0.68); the rack's 480 Hz ring decays like a viscous mode
    assert m["pinion_up_overshoot"].value > 0.8 and m["pinion_up_friction_arrested"].value == 1.0
    assert m["rack_up_friction_arrested"].value == 0.0 and 0.0 < m["rack_up_zeta"].value < 0.1


def test_rack_frictionless_pinion_step_ratio_frequency_and_mirror(plant):
    p = frictionless(plant)
    sc = rack_steps.STUDY.scenario({"pinion.duration": "0.2 s", "pinion.samples": 4001,
                                    "pinion.c_load": "600 N*s/m", "metrics.tail": 0.5})
    run = rack_steps.run_case(rack_steps.RackRun(p, "pinion", sc.pinion, sc.integration))
    rp = p.rack_pinion
    G = rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r)
    y_up, y_dn = run.up.y["F_spring_r"], run.down.y["F_spring_r"]
    up = step_metrics(run.t, y_up, 0.0, sc.metrics)
    assert up["settled"] == pytest.approx(sc.pinion.step / G, rel=2e-3)
    # hand modes: rack on its spring, the pinion as an equivalent mass J_p / G^2 at the
    # rack, joined by the one-flank mesh k_c cos(beta) cos(helix_r)^2 (loads >> preload)
    k_mesh = rp.mesh.k_c * math.cos(rp.mesh.beta) * math.cos(rp.helix_r) ** 2
    m_eff = rp.m_r + rp.J_p / G**2
    f_lo, _ = two_dof_frequencies(rp.m_r, sc.pinion.k_load, sc.pinion.c_load, rp.J_p / G**2, k_mesh, 0.0)
    zeta = sc.pinion.c_load / (2 * math.sqrt(sc.pinion.k_load * m_eff))
    f_1dof = math.sqrt(sc.pinion.k_load / m_eff * (1 - zeta**2)) / (2 * np.pi)
    assert f_lo == pytest.approx(f_1dof, rel=0.02)  # the stiff mesh barely matters
    assert up["f_ring"] == pytest.approx(f_lo, rel=0.015)
    dn = step_metrics(run.t, y_dn, float(y_up[-1]), sc.metrics)
    assert dn["overshoot"] == pytest.approx(up["overshoot"], abs=0.03)
    assert np.max(np.abs(y_dn - (y_up[-1] - y_up))) < 0.05 * sc.pinion.step / G
