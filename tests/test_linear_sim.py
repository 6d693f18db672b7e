"""Linear models against nonlinear simulation: Bode in sliding, margins verdict in closed loop."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from controllers import standard_map
from controllers.standard_map import load_params as load_map
from plant import operating_points
from plant.ceps import ceps_model, load_params
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, plant_linear
from studies.linear.margins import without_lead
from studies.runner import simulate

BIAS_RATE = 3.0  # rad/s: rack 20 mm/s, every contact beyond its Stribeck speed
C_LD = 2e4  # N s/m rack damper: a steady slide with a well-damped rigid-body mode
FREQS = (2.0, 5.0, 12.0)  # Hz
AMP = 0.2  # N m of driver torque: small against the bias (slip stays one-signed)


def _fourier(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    """Complex amplitude of ``y`` at ``f`` [Hz] by least squares on sin, cos, offset and trend."""
    w = 2 * math.pi * f
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t])
    a, b, *_ = np.linalg.lstsq(X, y, rcond=None)[0]
    return complex(a, b)  # y ~ a sin + b cos = Im((a + j b) e^{j w t}) -> phasor a + j b


def test_small_signal_response_matches_bode_in_sliding():
    p = param_sets.replace(load_params(), **{"rack_port.c_ld": C_LD})
    m = ceps_model("torque")
    op = operating_points.sliding(p, BIAS_RATE, T_drv=2.0)
    G = plant_linear(p, op, "torque")
    x = ca.SX.sym("x", m.nx)
    tt, A, w = ca.SX.sym("t"), ca.SX.sym("A"), ca.SX.sym("w")
    u0 = op.u_vec(m)
    du = np.zeros(m.nu)
    du[m.index("input", "T_drv")] = 1.0
    u = ca.DM(u0) + A * ca.sin(w * tt) * ca.DM(du)
    ode = ca.vertcat(m.f(x, u, m.pvec(p)), 1.0)
    Ac, Bc = np.asarray(G.A), np.asarray(G.B)[:, m.index("input", "T_drv")]
    for f in FREQS:
        # start on the linear periodic solution Im(X e^{jwt}), X = (jw - A)^-1 B AMP, so only the
        # nonlinear part of the response has a transient
        Xp = np.linalg.solve(2j * math.pi * f * np.eye(m.nx) - Ac, Bc * AMP)
        n_per, n_settle, n_meas = 64, 0.1, 3
        t_meas = n_settle + np.arange(n_meas * n_per) / (n_per * f)
        F = ca.integrator(
            "F",
            "cvodes",
            {"x": ca.vertcat(x, tt), "p": ca.vertcat(A, w), "ode": ode},
            0.0,
            list(t_meas),
            {"reltol": 1e-9, "abstol": 1e-12, "max_num_steps": 200000},
        )
        X = np.array(F(x0=np.append(op.x_vec(m) + Xp.imag, 0.0), p=[AMP, 2 * math.pi * f])["xf"])
        y = X[m.index("state", "omega_sw")] - BIAS_RATE
        assert np.all(np.abs(X[m.index("state", "v_r")]) > 5e-3)  # still sliding throughout
        nl = _fourier(t_meas, y, f) / AMP
        lin = complex(G["omega_sw", "T_drv"](2j * math.pi * f))
        assert abs(nl) == pytest.approx(abs(lin), rel=0.05)
        assert abs(math.degrees(np.angle(nl / lin))) < 5.0


@pytest.fixture(scope="module")
def sliding_case():
    p = param_sets.replace(load_params(), **{"rack_port.c_ld": C_LD})
    spec = OperatingPointSpec(
        regime="sliding",
        driver_port="torque",
        T_drv=2.0,
        theta_ref=0.0,
        rate=BIAS_RATE,
        F_ld=0.0,
        v_veh=0.0,
        k_ld=0.0,
        controller="law",
        n_settle=200,
    )
    return p, spec


@pytest.mark.parametrize("variant", ["default", "no_lead"])
def test_margins_verdict_agrees_with_nonlinear_simulation(sliding_case, variant):
    """A loop the linear analysis calls unstable oscillates in simulation; the stable one settles.

    The unstable variant removes the phase lead and lowers the motor-speed damping
    to 0.5 N m s/rad (with the shipped damping the lead-free loop is stable at this point).
    """
    p, spec = sliding_case
    if variant == "default":
        ctrl = standard_map.law()
    else:
        ctrl = standard_map.law(param_sets.replace(without_lead(load_map()), **{"damping.K_d": 0.5}))
    op = operating_point(p, spec, ctrl)
    lp = assist_loop(p, ctrl, op, "torque", f_drift=0.2).loop
    T_drv, F_ld = op.u["T_drv"], op.u["F_ld"]
    x0 = dict(op.x)
    x0["omega_sw"] += 0.2  # a kick off the steady slide
    ts = simulate(
        p,
        ctrl,
        0.6,
        lambda t: {"T_drv": np.full_like(t, T_drv), "F_ld": np.full_like(t, F_ld), "v_veh": np.zeros_like(t)},
        options=SimOptions(rtol=1e-4, max_steps=100),
        x0=x0,
    )
    Ttb = ts.signals["T_tb"]
    n = len(Ttb)
    early, late = Ttb[n // 6 : n // 3], Ttb[-n // 6 :]
    swing_late = float(np.ptp(late))
    if lp.stable:
        assert variant == "default"
        assert swing_late < 0.02 * abs(T_drv)  # settled on the slide
    else:
        assert variant == "no_lead"
        assert swing_late > 0.1 * abs(T_drv) and swing_late >= 0.5 * float(np.ptp(early))
