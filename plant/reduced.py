"""Reduced design models (2 and 3 inertias) derived from the full parameter set.

Mapping (everything reflected to the column / steering-wheel angle, rigid Cardan
pair with ratio 1, rack gain ``r_eff = r_p cos(helix_p) / cos(helix_r)`` [m/rad] -- the rack
travel per pinion radian of the crossed-helical mesh, ``r_p s_a / s_b`` of
:mod:`plant.components.mesh` -- and worm ratio ``n_w = r_ww / (r_wg tan(gamma))``):

    J_sw                                   steering wheel [kg m^2]
    J_c  = J_ww + (J_m + J_wg) n_w^2       worm wheel + column + motor and worm reflected
    J_r  = J_u1 + J_u2 + J_p + m_r r_eff^2 Cardan yokes, pinion and rack reflected
    k_s  = 1 / (1/k_col + 1/k_int + 1/k_ps)  series stiffness column -> pinion [N m/rad]
    c_s  = series damping by the same rule (zero if any damper is zero)

2-inertia (``J_c + J_r`` rigid): states ``theta_sw, omega_sw, theta_c, omega_c``.
3-inertia: adds ``theta_r, omega_r`` behind ``k_s, c_s``.

    J_sw theta_sw'' = T_drv - T_tb,   T_tb = k_tb (theta_sw - theta_c) + c_tb (omega_sw - omega_c)
    J_c  theta_c''  = T_tb + n_w T_m - T_s - (2-inertia: T_f + r_eff F_ld)
    J_r  theta_r''  = T_s - T_f - r_eff F_ld,  T_s = k_s (theta_c - theta_r) + c_s (omega_c - omega_r)

Friction is lumped into one linearised LuGre element at the rack side,
``T_f = k_f theta + c_f omega`` [N m]: at rest ``k_f = sigma0 N``, ``c_f = (sigma1 + sigma2) N``
reflected (presliding); sliding ``k_f = 0``, ``c_f = N d mu_ss/dv`` reflected. Inputs
``T_drv`` [N m], ``T_m`` [N m at the motor shaft], ``F_ld`` [N]; outputs ``theta_sw``
[rad], ``x_r`` [m], ``T_tb`` [N m]. Meshes are rigid and lossless here.

What the mapping leaves out (measured by the ``reduced-models`` study against the full
linearisation): the current loop (``T_m = k_t i_tgt`` exactly; the full plant lags by
``1/(1 + s/omega_c)``, 19 % complex error at 30 Hz), the load-dependent mesh friction
``mu dN`` (an efficiency on the transmitted torque in sliding; with the preloaded worm
mesh in two-flank contact it vanishes for small torques) and the presliding springs of
every contact but the yoke (at rest they hold the mechanism: the reduced models are
for the sliding regime). The wheel held by the rig (inverse input) is
:func:`held_wheel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from plant.parameters import CepsParams


@dataclass(frozen=True)
class LumpedFriction:
    """A linearised friction element at the rack side, reflected to the column angle."""

    k_f: float  # [N m/rad]
    c_f: float  # [N m s/rad]


def rack_gain(p: CepsParams) -> float:
    """Rack travel per pinion radian ``r_p cos(helix_p) / cos(helix_r)`` [m/rad]."""
    return p.rack_pinion.G


def reflected(p: CepsParams) -> dict[str, float]:
    """The reflected inertias, series stiffness/damping and rack gain (module docstring)."""
    w, rp, ish = p.worm, p.rack_pinion, p.intermediate_shaft
    r_eff = rack_gain(p)
    ks = [p.column_shaft.k, ish.k, p.pinion_shaft.k]
    cs = [p.column_shaft.c, ish.c, p.pinion_shaft.c]
    return {
        "J_sw": p.steering_wheel.J_sw,
        "J_c": w.J_ww + (p.motor.J_m + w.J_wg) * w.n_w**2,
        "J_r": ish.J_u1 + ish.J_u2 + rp.J_p + rp.m_r * r_eff**2,
        "k_s": 1.0 / sum(1.0 / k for k in ks),
        "c_s": 0.0 if min(cs) == 0 else 1.0 / sum(1.0 / c for c in cs),
        "r_eff": r_eff,
        "n_w": w.n_w,
    }


def yoke_friction(p: CepsParams, regime: str, v_r: float = 0.0, N: float | None = None) -> LumpedFriction:
    """The rack-guide LuGre element linearised in ``regime`` ("rest" or "sliding" at ``v_r`` [m/s])."""
    f = p.yoke.friction
    N = p.yoke.preload if N is None else N
    r2 = rack_gain(p) ** 2
    if regime == "rest":
        return LumpedFriction(f.sigma0 * N * r2, (f.sigma1 + f.sigma2) * N * r2)
    gp = (f.mu_ba - f.mu_c) * math.exp(-((v_r / f.v_sb) ** 2)) * (-2 * v_r / f.v_sb**2)
    return LumpedFriction(0.0, (gp * math.copysign(1.0, v_r) + f.sigma2) * N * r2)


def two_inertia(p: CepsParams, fr: LumpedFriction) -> ct.StateSpace:
    """2-inertia model (module docstring) as a named continuous StateSpace."""
    q = reflected(p)
    k, c = p.torsion_bar.k_tb, p.torsion_bar.c_tb
    J1, J2 = q["J_sw"], q["J_c"] + q["J_r"]
    A = np.array(
        [
            [0, 1, 0, 0],
            [-k / J1, -c / J1, k / J1, c / J1],
            [0, 0, 0, 1],
            [k / J2, c / J2, -(k + fr.k_f) / J2, -(c + fr.c_f) / J2],
        ]
    )
    B = np.array([[0, 0, 0], [1 / J1, 0, 0], [0, 0, 0], [0, q["n_w"] / J2, -q["r_eff"] / J2]])
    C = np.array([[1, 0, 0, 0], [0, 0, q["r_eff"], 0], [k, c, -k, -c]])
    return ct.ss(
        A,
        B,
        C,
        np.zeros((3, 3)),
        states=["theta_sw", "omega_sw", "theta_c", "omega_c"],
        inputs=["T_drv", "T_m", "F_ld"],
        outputs=["theta_sw", "x_r", "T_tb"],
        name="two_inertia",
    )


def three_inertia(p: CepsParams, fr: LumpedFriction) -> ct.StateSpace:
    """3-inertia model (module docstring) as a named continuous StateSpace."""
    q = reflected(p)
    k, c, ks, cs = p.torsion_bar.k_tb, p.torsion_bar.c_tb, q["k_s"], q["c_s"]
    J1, J2, J3 = q["J_sw"], q["J_c"], q["J_r"]
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1] = [-k / J1, -c / J1, k / J1, c / J1, 0, 0]
    A[3] = [k / J2, c / J2, -(k + ks) / J2, -(c + cs) / J2, ks / J2, cs / J2]
    A[5] = [0, 0, ks / J3, cs / J3, -(ks + fr.k_f) / J3, -(cs + fr.c_f) / J3]
    B = np.zeros((6, 3))
    B[1, 0], B[3, 1], B[5, 2] = 1 / J1, q["n_w"] / J2, -q["r_eff"] / J3
    C = np.zeros((3, 6))
    C[0, 0], C[1, 4] = 1.0, q["r_eff"]
    C[2, :4] = [k, c, -k, -c]
    return ct.ss(
        A,
        B,
        C,
        np.zeros((3, 3)),
        states=["theta_sw", "omega_sw", "theta_c", "omega_c", "theta_r", "omega_r"],
        inputs=["T_drv", "T_m", "F_ld"],
        outputs=["theta_sw", "x_r", "T_tb"],
        name="three_inertia",
    )


def bode_error(full: ct.StateSpace, reduced: ct.StateSpace, out: str, inp: str, f: np.ndarray) -> float:
    """Largest complex relative error ``max |H_red / H_full - 1|`` over ``f`` [Hz] (phase counts too)."""
    s = 2j * np.pi * np.asarray(f)
    Hf = np.array([complex(full[out, inp](x)) for x in s])
    Hr = np.array([complex(reduced[out, inp](x)) for x in s])
    return float(np.max(np.abs(Hr / Hf - 1.0)))


def held_wheel(red: ct.StateSpace, k_rig: float, c_rig: float) -> ct.StateSpace:
    """The reduced model with the wheel held by the rig (inverse input).

    ``T_drv = T_sw = -k_rig theta_sw - c_rig omega_sw`` [N m] (rig at ``theta_ref = 0``;
    ``k_rig`` [N m/rad], ``c_rig`` [N m s/rad]); inputs ``T_m``, ``F_ld``; outputs as
    ``red`` plus ``T_sw``.
    """
    A, B, C, D = (np.asarray(M, float) for M in (red.A, red.B, red.C, red.D))
    st = list(red.state_labels)
    kr = np.zeros(len(st))
    kr[st.index("theta_sw")], kr[st.index("omega_sw")] = -k_rig, -c_rig
    b0 = B[:, 0]
    Acl = A + np.outer(b0, kr)
    Ccl = np.vstack([C + np.outer(D[:, 0], kr), kr])
    return ct.ss(
        Acl,
        B[:, 1:],
        Ccl,
        np.vstack([D[:, 1:], np.zeros((1, B.shape[1] - 1))]),
        states=st,
        inputs=list(red.input_labels)[1:],
        outputs=list(red.output_labels) + ["T_sw"],
        name=f"{red.name}_held",
    )
