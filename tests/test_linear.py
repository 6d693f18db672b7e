"""Linearisation, operating points and loop analysis: checks against independent calculations."""

from __future__ import annotations

import math

import casadi as ca
import control as ct
import numpy as np
import pytest

from ceps_ctrl import lugre
from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError, SignalError
from ceps_ctrl.linearize import (
    drop_conserved,
    linearize,
    linearize_discrete,
    loop_analysis,
    modes,
    plant_matrices,
    residualize,
    sampled_loop,
    select,
    zoh,
)
from ceps_ctrl.operating_point import OperatingPointError, SteadySpec, find_steady
from ceps_ctrl.smooth import abs_s
from controllers import standard_map
from plant import operating_points
from plant.ceps import ceps_model, load_params, state_scales
from plant.friction import frictionless
from plant.sensors import SENSOR_SOURCES
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, plant_linear


@pytest.fixture(scope="module")
def plant():
    return load_params()


@pytest.fixture(scope="module")
def ctrl():
    """The shipped standard map as an assist law."""
    return standard_map.law()


@pytest.fixture(scope="module")
def points(plant, ctrl):
    loop = operating_points.controller_loop(ctrl.model, ctrl.pc, 200)
    return {
        "rest": operating_points.at_rest(plant, T_drv=1.5),
        "rest_cl": operating_points.at_rest(plant, T_drv=2.5, controller=loop),
        "sliding": operating_points.sliding(plant, 3.0, T_drv=2.0),
        "sliding_cl": operating_points.sliding(plant, -3.0, T_drv=-2.0, controller=loop, theta_sw=0.4),
    }


def _fd_jacobian(fn, z0: np.ndarray, scale: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    """Central differences with one Richardson step (error O(h^4)), step ``rel * scale``."""

    def central(i: int, h: float) -> np.ndarray:
        zp, zm = z0.copy(), z0.copy()
        zp[i] += h
        zm[i] -= h
        return (fn(zp) - fn(zm)) / (2 * h)

    cols = []
    for i in range(z0.size):
        h = rel * scale[i]
        cols.append((4 * central(i, h / 2) - central(i, h)) / 3)
    return np.column_stack(cols)


@pytest.mark.parametrize("name", ["rest", "rest_cl", "sliding", "sliding_cl"])
def test_jacobians_equal_finite_differences(plant, points, name):
    m = ceps_model("torque")
    op = points[name]
    x0, u0, p = op.x_vec(m), op.u_vec(m), m.pvec(plant)
    A, B, C, D = plant_matrices(m, x0, u0, p)
    xs = m.vector("state", state_scales(plant))
    us = np.ones(m.nu)
    f = lambda x: np.array(m.f(x, u0, p)).ravel()  # noqa: E731
    h = lambda x: np.array(m.h(x, u0, p)).ravel()  # noqa: E731
    Afd, Cfd = _fd_jacobian(f, x0, xs), _fd_jacobian(h, x0, xs)
    Bfd = _fd_jacobian(lambda u: np.array(m.f(x0, u, p)).ravel(), u0, us)
    for exact, fd in ((A, Afd), (C, Cfd), (B, Bfd)):
        err = np.abs(exact - fd)
        assert np.all(
            err <= 1e-5 * np.abs(exact) + 1e-6 * np.max(np.abs(exact), axis=1, keepdims=True) + 1e-4
        )


def test_controller_jacobian_equals_finite_differences(ctrl):
    """The map's Jacobian at a point where the last current sent is this sample's command (as at
    every steady operating point: the rate limit's slew is then inside its band, gain 1)."""
    cm, pc = ctrl.model, ctrl.pc
    m0 = cm.vector("input", {"T_tb_s": 2.2, "theta_m_s": 0.31, "v_veh_s": 5.0})
    state = {"T_prev": 2.1, "T_lead": 2.0, "theta_m_prev": 0.3, "omega_f": 4.0, "i_sent": 0.0}
    i_tgt = cm.output_names.index("i_tgt")
    for _ in range(10):  # the slew reaches the command within a few samples
        state["i_sent"] = float(np.array(cm.F(cm.vector("state", state), m0, pc)[1]).ravel()[i_tgt])
    xc0 = cm.vector("state", state)
    K = linearize_discrete(cm, xc0, m0, pc)
    F = lambda xc, m: np.concatenate([np.array(v).ravel() for v in cm.F(xc, m, pc)])  # noqa: E731
    n = len(xc0)
    J = _fd_jacobian(lambda z: F(z[:n], z[n:]), np.concatenate([xc0, m0]), np.ones(n + len(m0)))
    exact = np.block([[K.A, K.B], [K.C, K.D]])
    assert np.allclose(exact, J, rtol=1e-5, atol=1e-6)
    assert K.dt == pytest.approx(1.0 / ctrl.params.sample_rate)


def test_names_and_signal_errors(plant, points):
    G = plant_linear(plant, points["sliding"], "torque")
    sub = G["T_tb", "T_drv"]
    assert sub.ninputs == 1 and sub.noutputs == 1
    # same numbers as selecting by index
    i, j = list(G.output_labels).index("T_tb"), list(G.input_labels).index("T_drv")
    w = 2 * np.pi * 3.0
    assert complex(sub(1j * w)) == pytest.approx(complex(G(1j * w)[i, j]))
    with pytest.raises(SignalError) as e:
        select(G, "T_bogus", "T_drv")
    assert "T_tb" in str(e.value) and "T_bogus" in str(e.value)
    with pytest.raises(SignalError):
        select(G, "T_tb", "F_bogus")


def test_rest_regime_is_presliding_spring(plant, points):
    """At rest each bristle state integrates its slip (dp'/dp = 0) and F = sigma0 N p: a spring."""
    m = ceps_model("torque")
    op = points["rest"]
    G = plant_linear(plant, op, "torque")
    st, out = list(G.state_labels), list(G.output_labels)
    A, C = np.asarray(G.A), np.asarray(G.C)
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(plant))).ravel())
    f = plant.yoke.friction
    iy, ip, iv = st.index("p_yk"), out.index("F_f_yk"), st.index("v_r")
    assert A[iy, iy] == 0.0  # integrator of slip
    assert A[iy, iv] == pytest.approx(1.0)
    assert C[ip, iy] == pytest.approx(f.sigma0 * float(y["N_yk"]), rel=1e-9)
    assert C[ip, iv] == pytest.approx((f.sigma1 + f.sigma2) * float(y["N_yk"]), rel=1e-9)
    assert all(r == "rest" for r in op.regime.values())
    # the conserved combinations (bristle minus slip) are the eigenvalues at 0
    n_zero = sum(abs(md.lam) < 1e-6 for md in modes(G))
    assert G.nstates - drop_conserved(G).nstates == n_zero >= len(operating_points.bristles(m)) - 1


def test_sliding_regime_is_stribeck_slope(plant, points):
    """Sliding: the bristle pole is -sigma0 |v| / g(v); eliminating it leaves N d(mu_ss)/dv."""
    m = ceps_model("torque")
    op = points["sliding"]
    assert all(r == "sliding" for r in op.regime.values())
    G = plant_linear(plant, op, "torque")
    st, out = list(G.state_labels), list(G.output_labels)
    f, v = plant.yoke.friction, op.x["v_r"]
    iy = st.index("p_yk")
    assert np.asarray(G.A)[iy, iy] == pytest.approx(-f.sigma0 * abs(v) / float(lugre.g(v, f)), rel=1e-4)
    Gq = residualize(G, ["p_yk"])
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(plant))).ravel())
    eps = plant.numerics.v_eps

    def mu_ss(vv: float) -> float:  # steady state with the model's smooth |v|: g v / abs_s(v) + sigma2 v
        return float(lugre.g(vv, f)) * vv / abs_s(vv, eps) + f.sigma2 * vv

    dv = 1e-6
    slope = (mu_ss(v + dv) - mu_ss(v - dv)) / (2 * dv)
    # the exact-|v| curve differs from the smooth one by ~g eps^2 / |v|^3 in slope, no more
    exact = (lugre.steady_state(v + dv, f) - lugre.steady_state(v - dv, f)) / (2 * dv)
    assert abs(slope - exact) < 1.5 * float(lugre.g(v, f)) * eps**2 / abs(v) ** 3 + 1e-9
    iv = list(Gq.state_labels).index("v_r")
    got = np.asarray(Gq.C)[out.index("F_f_yk"), iv]
    # F = mu_ss(v) N(v): the normal load also moves with v_r through the mesh damping
    mu = float(y["F_f_yk"]) / float(y["N_yk"])
    want = float(y["N_yk"]) * float(slope) + mu * np.asarray(Gq.C)[out.index("N_yk"), iv]
    assert got == pytest.approx(want, rel=1e-3)
    # the operating point is steady: accelerations, currents and bristles still
    for n in m.state_names:
        if n not in m.mechanism.positions:
            assert abs(op.xdot[n]) < 1e-6 * max(1.0, abs(state_scales(plant)[n]) * 1e6)


def test_operating_point_with_controller_balances_assist(plant, ctrl, points):
    """Closed-loop rest point: rack force = (driver + assist torque) through the ideal ratio (no slip)."""
    op = points["rest_cl"]
    rp = plant.rack_pinion
    T_assist = op.c["T_assist"]
    cp = ctrl.params
    T_map = float(np.interp(2.5, cp.boost.T_tb, cp.boost.T_assist[0]))
    assert T_assist == pytest.approx(T_map, rel=1e-9)  # 2.5 N m is a breakpoint
    k_t_ratio = plant.motor.k_t * plant.worm.n_w / (cp.k_t * cp.n_w)
    F = (2.5 + T_assist * k_t_ratio) / (rp.r_p * math.cos(rp.helix_p))
    assert op.u["F_ld"] == pytest.approx(F, rel=2e-3)


def test_operating_point_errors(plant):
    with pytest.raises(OperatingPointError, match="k_ld"):
        operating_points.sliding(param_sets.replace(plant, **{"rack_port.k_ld": 1e5}), 1.0)
    m = ceps_model("torque")
    spec = SteadySpec(
        fixed_states={"theta_sw": 0.0},
        free_inputs=["F_ld"],
        zero_rates=[n for n in m.state_names if n not in m.mechanism.positions],
        steady_outputs=m.mechanism.steady_outputs(),
        targets={"omega_sw": 3.0},
    )
    with pytest.raises(OperatingPointError) as e:
        find_steady(
            m, {}, {"T_drv": 2.0}, m.pvec(plant), spec, state_scales(plant), {"F_ld": 800.0}, max_iter=1
        )
    msg = str(e.value)
    assert isinstance(e.value, CepsError)
    assert "iteration" in msg and "largest scaled residual" in msg and "F_ld =" in msg
    with pytest.raises(OperatingPointError, match="equations for"):
        find_steady(m, {}, {}, m.pvec(plant), SteadySpec(zero_rates=["omega_sw"]), {}, {})


def test_rigid_limit_hands_off_mode(plant):
    """Friction off: the lowest oscillation is the steering wheel on the torsion bar against the
    reflected column, motor and rack inertia, ``w^2 = k_tb (1/J_sw + 1/J_rest)``."""
    pf = frictionless(plant, 1e-9)
    G = plant_linear(pf, operating_points.at_rest(pf), "torque")
    osc = [md for md in modes(G) if md.lam.imag > 1e-3 and md.f_n > 1.0]  # not the tiny presliding springs
    w, rp, ish = pf.worm, pf.rack_pinion, pf.intermediate_shaft
    J_rest = (
        w.J_ww
        + (pf.motor.J_m + w.J_wg) * w.n_w**2
        + ish.J_u1
        + ish.J_u2
        + rp.J_p
        + rp.m_r * (rp.r_p * math.cos(rp.helix_p)) ** 2
    )
    f_hand = math.sqrt(pf.torsion_bar.k_tb * (1 / pf.steering_wheel.J_sw + 1 / J_rest)) / (2 * math.pi)
    assert osc[0].f_n == pytest.approx(f_hand, rel=0.01)
    zeta_hand = pf.torsion_bar.c_tb * (1 / pf.steering_wheel.J_sw + 1 / J_rest) / (2 * 2 * math.pi * f_hand)
    assert osc[0].zeta == pytest.approx(zeta_hand, rel=0.25)
    # the rigid body itself: one more eigenvalue at 0 than with friction
    assert sum(abs(md.lam) < 1e-6 for md in modes(G)) >= 1


def test_zoh_matches_integration(plant, points):
    """The ZOH plant equals the exact step response over one sample (independent: CasADi cvodes)."""
    m = ceps_model("torque")
    op = points["sliding"]
    G = plant_linear(plant, op, "torque")
    Ts = 1e-3
    Gd = zoh(G, Ts)
    A, B = np.asarray(G.A), np.asarray(G.B)
    x = ca.SX.sym("x", m.nx)
    du = np.zeros(m.nu)
    du[m.index("input", "T_drv")] = 1.0
    F = ca.integrator(
        "F",
        "cvodes",
        {"x": x, "ode": ca.mtimes(ca.DM(A), x) + ca.DM(B @ du)},
        0.0,
        Ts,
        {"abstol": 1e-14, "reltol": 1e-12},
    )
    xT = np.array(F(x0=np.zeros(m.nx))["xf"]).ravel()
    assert np.allclose(np.asarray(Gd.B) @ du, xT, rtol=1e-6, atol=1e-12 * np.max(np.abs(xT)))


def test_python_control_functions_on_results(plant, ctrl, points):
    op = points["sliding_cl"]
    al = assist_loop(plant, ctrl, op, "torque", f_drift=0.2)
    G = plant_linear(plant, points["sliding"], "torque")
    fr = ct.frequency_response(G["omega_sw", "T_drv"], [2 * np.pi * 3.0])
    H3 = complex(G["omega_sw", "T_drv"](6j * np.pi))
    assert complex(np.asarray(fr.complex).ravel()[0]) == pytest.approx(H3)
    # a steady slide: the wheel cannot accelerate, so the closed loop's T_tb / T_drv step settles at 1
    resp = ct.step_response(al.closed["T_tb", "T_drv"], T=np.arange(0, 3.0, 1e-3))
    assert float(np.asarray(resp.outputs).ravel()[-1]) == pytest.approx(1.0, rel=0.02)
    gm, pm, sm, *_ = ct.stability_margins(al.loop.L)
    assert gm == pytest.approx(al.loop.gm, rel=1e-6) and sm == pytest.approx(al.loop.sm, rel=1e-3)
    # the closed loop equals the hand block form of the sampled interconnection
    # (plant x+ = Ad x + Bd u, sensors m = C_s x, controller xc+ = Ac xc + Bc m, i_tgt = Cc xc + Dc m):
    # [x; xc]+ = [[Ad + B_i Dc C_s, B_i Cc], [Bc C_s, Ac]] [x; xc] + [B_T; 0] T_drv
    cm = ctrl.model
    Gd, K, Ad, Bd, Cd, C_s, Ac, Bc, Cc, Dc = _sampled_blocks(plant, ctrl, op)
    outs, ins = list(Gd.output_labels), list(Gd.input_labels)
    B_i, B_T = Bd[:, [ins.index("i_tgt")]], Bd[:, [ins.index("T_drv")]]
    A = np.block([[Ad + B_i @ Dc @ C_s, B_i @ Cc], [Bc @ C_s, Ac]])
    B = np.vstack([B_T, np.zeros((Ac.shape[0], 1))])
    C = np.hstack([Cd[[outs.index("T_tb")]], np.zeros((1, Ac.shape[0]))])
    hand = ct.ss(A, B, C, 0.0, cm.Ts)
    mine = sampled_loop(Gd, K, {n: SENSOR_SOURCES[n][0] for n in cm.input_names})["T_tb", "T_drv"]
    z = np.exp(1j * 2 * np.pi * np.array([1.0, 10.0, 50.0]) * cm.Ts)
    assert np.allclose([complex(hand(zz)) for zz in z], [complex(mine(zz)) for zz in z], rtol=1e-6)


def test_sampled_loop_requires_same_timebase(plant, ctrl, points):
    G = plant_linear(plant, points["sliding"], "torque")
    cm = ctrl.model
    K = linearize_discrete(cm, np.zeros(len(cm.state_names)), np.zeros(len(cm.input_names)), ctrl.pc)
    with pytest.raises(ValueError, match="same sample period"):
        sampled_loop(G, K, {n: SENSOR_SOURCES[n][0] for n in cm.input_names})


def test_default_map_margins_in_both_regimes(plant, ctrl):
    """The truth about the shipped map, at one point per regime (the study scans the boost curve)."""
    out = {}
    for regime in ("rest", "sliding"):
        spec = OperatingPointSpec(
            regime=regime,
            driver_port="torque",
            T_drv=2.0,
            theta_ref=0.0,
            rate=3.0,
            F_ld=0.0,
            v_veh=0.0,
            k_ld=0.0,
            controller="law",
            n_settle=200,
        )
        op = operating_point(plant, spec, ctrl)
        out[regime] = assist_loop(plant, ctrl, op, "torque", f_drift=0.2).loop
    assert out["rest"].stable and out["sliding"].stable
    # presliding holds the mechanism: the loop gain at rest is far smaller than when sliding
    assert out["rest"].sm > out["sliding"].sm
    assert out["sliding"].gm_db > 6.0


def test_gain_margin_of_a_high_order_loop_against_its_closed_form():
    """``L(z) = K ((1 - a) / (z - a))^m`` (m = 30): its phase ``-m arg(e^{jw} - a)`` is -180 deg
    where ``arg(e^{jw} - a) = pi / m``; the gain margin is ``1 / |L|`` there. Polynomial root
    finding on a loop of this order reports spurious crossings; the margin must be the one."""
    a, m, K, dt = 0.9, 30, 0.5, 1e-3
    pole = ct.ss([[a]], [[1.0]], [[1 - a]], [[0.0]], dt)
    L = ct.series(*([pole] * m)) * K  # a chain of states, well conditioned (a polynomial is not)
    open_loop = ct.ss(L.A, L.B, -np.asarray(L.C), -np.asarray(L.D), dt, inputs=["u"], outputs=["u_return"])
    la = loop_analysis(open_loop, "u")

    def phase_gap(w: float) -> float:
        return np.angle(np.exp(1j * w) - a) - math.pi / m

    from scipy.optimize import brentq

    w180 = brentq(phase_gap, 1e-9, 0.5)  # rad per sample; arg(e^{jw} - a) rises monotonically from 0
    gm = 1.0 / (K * abs((1 - a) / (np.exp(1j * w180) - a)) ** m)
    assert la.gm == pytest.approx(gm, rel=1e-9)  # refined on the exact response, not on samples
    assert la.w_gm == pytest.approx(w180 / dt, rel=1e-9)


def _sampled_blocks(plant, ctrl, op) -> tuple:
    """The pieces of the sampled interconnection at ``op``, written out by hand.

    ``(Gd, K, Ad, Bd, Cd, C_s, Ac, Bc, Cc, Dc)``: the plant's ZOH ``Gd`` at the law's period and
    its matrices, the rows ``C_s`` of ``Cd`` the law's sensors read, the law ``K`` linearised at
    the sensor values of ``op`` and its matrices with the ``i_tgt`` rows ``Cc``, ``Dc`` (2-D).
    """
    cm = ctrl.model
    m = ceps_model("torque")
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(plant))).ravel())
    m0 = np.array([float(y[SENSOR_SOURCES[n][0]]) for n in cm.input_names])
    K = linearize_discrete(cm, op.xc_vec(cm), m0, ctrl.pc)
    Gd = zoh(linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(plant), name="plant"), cm.Ts)
    Ad, Bd, Cd = (np.asarray(M) for M in (Gd.A, Gd.B, Gd.C))
    outs = list(Gd.output_labels)
    C_s = np.vstack([Cd[outs.index(SENSOR_SOURCES[n][0])] for n in cm.input_names])
    ki = list(K.output_labels).index("i_tgt")
    Ac, Bc, Cc, Dc = np.asarray(K.A), np.asarray(K.B), np.asarray(K.C)[[ki]], np.asarray(K.D)[[ki]]
    return Gd, K, Ad, Bd, Cd, C_s, Ac, Bc, Cc, Dc


def _deadband(law) -> float:
    """The torque up to which the map gives no assist at 0 km/h [N m] (its table's zero run)."""
    b = law.params.boost
    zero = [t for t, a in zip(b.T_tb, b.T_assist[0], strict=True) if a == 0.0]
    return float(max(zero))


def test_presliding_point_loads_the_bristles_and_keeps_the_rest_linearisation(plant, ctrl):
    """``presliding``: every bristle at the given share of ``mu_ba / sigma0`` with the sign of its
    contact's slip when the wheel turns the way the torque pushes, every slip and rate zero; share 0
    is ``at_rest``. The bristle rows of the linearisation (``dp'/dx``) are the same at rest and
    presliding (``p' = v - sigma0 |v|_s p / g(v)`` at ``v = 0``: the smooth ``|v|`` and ``g`` have
    zero slope there, so the deflection enters no derivative), while the loads differ: the rack
    force balances what the friction does not hold. The point is quasi-static: the deflected
    bristles relax at their rate at rest, ``-sigma0 |0|_s / g(0)`` per unit deflection."""
    m = ceps_model("torque")
    T = 0.5 * _deadband(ctrl)
    rest = operating_points.at_rest(plant, T_drv=T)
    pre = operating_points.presliding(plant, T, 0.5)
    assert operating_points.presliding(plant, T, 0.0).u == rest.u
    slide = operating_points.kinematic_guess(
        m, plant, 1.0, 0.0, {"T_drv": T, "F_ld": 0.0, "v_veh": 0.0, "i_tgt": 0.0}
    )
    for c in m.mechanism.contacts:
        f = c.params(plant)
        assert pre.x[c.state] == pytest.approx(0.5 * f.mu_ba / f.sigma0 * np.sign(slide[c.state]), rel=1e-12)
        assert pre.regime[c.state] == "rest"
    assert abs(pre.u["F_ld"] - rest.u["F_ld"]) > 1.0
    A_rest = plant_matrices(m, rest.x_vec(m), rest.u_vec(m), m.pvec(plant))[0]
    A_pre = plant_matrices(m, pre.x_vec(m), pre.u_vec(m), m.pvec(plant))[0]
    rows = [m.index("state", c.state) for c in m.mechanism.contacts]
    np.testing.assert_allclose(A_pre[rows], A_rest[rows], rtol=1e-12, atol=0.0)
    # quasi-static: the deflected bristles relax through the smooth |v| (width v_eps) at their
    # linear rate dp'/dp, the same at rest
    for c in m.mechanism.contacts:
        i = m.index("state", c.state)
        assert pre.xdot[c.state] == pytest.approx(A_rest[i, i] * pre.x[c.state], rel=1e-9, abs=1e-15)
    with pytest.raises(OperatingPointError, match="share"):
        operating_points.presliding(plant, T, 1.0)


def test_loop_broken_at_the_current_command_is_the_hand_block_loop(plant, ctrl, points):
    """Broken at ``i_tgt`` the loop transfer is ``L(z) = -K(z) C_s (zI - Ad)^-1 B_i``: every sensor
    path of the law through the sampled plant back to its command, the law ``K(z) = Cc (zI - Ac)^-1 Bc
    + Dc`` (sensor vector -> current command), written here from the matrices by hand; equal to the
    interconnection's at three frequencies to 1e-8. Broken at the torque sensor, the other sensor
    paths stay closed and the margins differ."""
    from plant.linear import loop_margins

    op = points["sliding_cl"]
    cm = ctrl.model
    Gd, K, Ad, Bd, _, C_s, Ac, Bc, Cc, Dc = _sampled_blocks(plant, ctrl, op)
    B_i = Bd[:, list(Gd.input_labels).index("i_tgt")]
    Cc, Dc = Cc[0], Dc[0]  # the law's one command row as vectors: K(z) a row of sensor gains
    sensors = {n: SENSOR_SOURCES[n][0] for n in cm.input_names}
    Gm = zoh(drop_conserved(plant_linear(plant, op, "torque")), cm.Ts)
    opened = sampled_loop(Gm, K, sensors, open_at="i_tgt")
    L = loop_analysis(opened, "i_tgt").L
    for f in (0.5, 5.0, 50.0):
        z = np.exp(2j * np.pi * f * cm.Ts)
        P_z = C_s @ np.linalg.solve(z * np.eye(Ad.shape[0]) - Ad, B_i)
        K_z = Cc @ np.linalg.solve(z * np.eye(Ac.shape[0]) - Ac, Bc) + Dc
        assert complex(L(z)) == pytest.approx(-complex(K_z @ P_z), rel=1e-8)
    mg = loop_margins(plant, cm, ctrl.pc, op, f_drift=0.2)
    assert set(mg) == {"T_tb_s", "i_tgt"}
    assert mg["i_tgt"].pm_deg != pytest.approx(mg["T_tb_s"].pm_deg, rel=1e-3)


def test_disk_margin_against_its_closed_form_and_python_control():
    """``L(z) = k / (z - a)`` (a = 0.5, k = 0.3): ``|S - 1/2| = |z - a - k| / (2 |z - a + k|)`` is
    largest at ``z = -1`` (both points real), ``(1 + a + k) / (2 (1 + a - k))`` = 0.75, so
    ``alpha = 4/3``, the gain reading ``20 log10((1 + alpha/2)/(1 - alpha/2))`` = 20 log10 5 and
    the phase reading ``2 atan(alpha/2)``. :func:`control.disk_margins` on the same grid agrees."""
    from ceps_ctrl.linearize import disk_margin, frequency_grid

    a, k, dt = 0.5, 0.3, 1e-3
    L = ct.ss([[a]], [[1.0]], [[k]], [[0.0]], dt)
    alpha, gm_db, pm_deg = disk_margin(L)
    assert alpha == pytest.approx(4.0 / 3.0, rel=1e-9)
    assert gm_db == pytest.approx(20 * math.log10(5.0), rel=1e-9)
    assert pm_deg == pytest.approx(math.degrees(2 * math.atan(2.0 / 3.0)), rel=1e-9)
    ref = ct.disk_margins(L, frequency_grid(L, 400), skew=0.0)
    assert alpha == pytest.approx(float(ref[0]), rel=1e-9)
    assert gm_db == pytest.approx(float(ref[1]), rel=1e-9)
    assert pm_deg == pytest.approx(float(ref[2]), rel=1e-9)


def test_margins_at_rest_presliding_and_sliding_tell_the_regimes_apart(plant, ctrl):
    """The map inside its deadband at rest and presliding: the torque loop carries no gain (the
    boost is flat at 0, ``|L| = 0``: no crossover, disk ``alpha = 2``, the largest there is), while
    the loop through the current command still holds the motor-speed damping; sliding at 3 rad/s
    and 3 N m the torque loop has its designed margins. At every point the disk readings are
    inside the classical ones (a disk covers simultaneous gain and phase changes, so it allows no
    more of either alone)."""
    from plant.linear import loop_margins

    loop = operating_points.controller_loop(ctrl.model, ctrl.pc, 200, ctrl.xc0())
    T = 0.5 * _deadband(ctrl)
    points = {
        "rest": operating_points.at_rest(plant, T_drv=T, controller=loop),
        "presliding": operating_points.presliding(plant, T, 0.5, controller=loop),
        "sliding": operating_points.sliding(plant, 3.0, T_drv=3.0, controller=loop),
    }
    law, pc, xc0 = ctrl.model, ctrl.pc, ctrl.xc0()
    out = {k: loop_margins(plant, law, pc, op, f_drift=0.2, xc0=xc0) for k, op in points.items()}
    for k in ("rest", "presliding"):
        tq, cur = out[k]["T_tb_s"], out[k]["i_tgt"]
        assert tq.pm_deg == math.inf and tq.disk_alpha == pytest.approx(2.0, rel=1e-6)
        assert cur.stable and math.isfinite(cur.gm_db) and cur.disk_alpha < 2.0
    assert out["sliding"]["T_tb_s"].pm_deg < 90.0
    for by_break in out.values():
        for b in by_break.values():
            assert b.stable
            assert b.disk_gm_db <= b.gm_db + 1e-9 and b.disk_pm_deg <= b.pm_deg + 1e-9
