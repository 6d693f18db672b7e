"""LuGre friction compensation with the corrected bristle observer of Canudas de Wit, Olsson, Astrom and
Lischinsky (IEEE TAC 40(3), 1995): law ``lugre``.

The column path's friction is the lumped LuGre element at the column in torque form
(:mod:`plant.lumped_column`, the worm a lossy gear at the torque ``T_a`` the motor transmits,
:func:`controllers.lugre_ff.observed_friction`). Its bristle state is observed as in the
paper's friction observer, the model's bristle dynamics plus a correction driven by an error
signal::

    z_hat' = w - sigma0 |w| z_hat / g(w) + k_z e
    T_f    = sigma0 z_hat + sigma1(w) z_hat' + b w + L(T_a, w, zeta) zeta,   zeta = sigma0 z_hat / g(w)

**The error signal** is the column's torque balance on the design model's rigid column (inertia
``J_c``, :func:`plant.lumped_column.column_inertia`): what the torsion bar and the motor put on the
column less its inertia torque and the observed friction, less a low-passed estimate ``T_L`` of the
rest (the rack load, which the measurements cannot tell from friction at standstill)::

    T_a   = n_w k_t i_m_s                                    motor torque at the column (measured current)
    a     = alpha_f / n_w                                    column acceleration from the motor angle
                                                             (the production compensators' filtered one)
    T_r   = F(s) (T_tb_s + T_a - T_f)                        the same low-pass F (f_acc) as the acceleration's
    e     = T_r - J_c a - T_L
    T_L'  = omega_L e                                        load estimate (first order, bandwidth omega_L)

so ``e = F(s) s / (s + omega_L) (T_f,true - T_f)`` plus noise and the load's change faster than
``omega_L``. Per ECU sample (``T_s``) the model's bristle step is exact
(:func:`plant.lumped_column.bristle_step`), the correction ``k_z T_s e`` is added, and the estimate is
kept in the bristle's reach ``|z_hat| <= g(w) / sigma0`` (a projection on a set that holds the true
state: it never moves the estimate away from it).

**Passivity condition** (the paper's Lemma and its friction-compensation theorem). The observer
error ``z~ = z - z_hat`` obeys ``z~' = -sigma0 |w| / g(w) z~ - k_z e``: the map from ``-k_z e`` to
``z~`` is passive with the storage ``z~^2 / 2`` (the bristle dissipates ``sigma0 |w| z~^2 / g``).
The error signal is the friction error ``sigma0 z~ + sigma1 z~'`` through a linear system, so the
error loop is a passive block in feedback with

    H(s) = (sigma1 s + sigma0) F(s) s / (s + omega_L),    F(s) = a / (s + a),  a = 2 pi f_acc

and the paper's condition is that ``H`` be positive real (Re H(jw) >= 0 for every w): then ``z~``
converges for any ``k_z > 0``. Here

    Re H(jw) |(jw + a)(jw + omega_L)|^2 / (a w^2) = sigma1 w^2 + sigma0 (a + omega_L) - sigma1 a omega_L

so ``H`` is positive real if and only if ``sigma0 (a + omega_L) >= sigma1 a omega_L``: the load
estimate may be no faster than ``omega_L,max = sigma0 a / (sigma1 a - sigma0)`` (any when ``sigma1 a
<= sigma0``). The design checks it and reports ``c = sigma0 (a + omega_L) / (sigma1 a omega_L)``
(``>= 1`` passes).

**Monitor and fallback** (:mod:`controllers.degrade`). The statistic is the observer's residuals,
each over the bound the design gives it::

    r = (e / e_max)^2 + (e_tw / e_tw,max)^2,    e_tw = T_tb_s - k_tb (theta_sw_s - theta_m_s / n_w)

the torque balance's ``e`` and the torque sensor against the torsion bar's twist, which the
steering-angle and motor-angle sensors measure (``k_tb`` the parameter set's). The second is there
because the first cannot see a torque sensor that sticks: its error enters the balance as the rack
load does, and the load estimate takes it; with the assist frozen the column hardly moves and the
balance's residual falls rather than rises. ``e_max`` is the tuning's factor times the largest
windowed RMS of ``e`` (the monitor's own low-pass of ``e^2``) on the design model with the law in
the loop, in the hunting check (hold, release, small torque) and in a sine steer at the torque
where the boost reaches its limit, at the tuning's ``f_steer``: the residual when nothing is wrong
(mostly the load estimate's lag, which grows with the load's rate). ``e_tw,max`` is the tuning's
factor times the twist's uncertainty, ``k_tb`` times the steering-angle sensor's step plus the
column's wind-up between the motor and the wheel at the assist limit (the worm's loaded flank and
the motor coupling of the parameter set, :func:`windup`). On a trip the command blends to the
standard map's within the current-rate limit.

**Design** (:func:`design`): the friction fit and the presliding angle of the open-loop law
(:mod:`controllers.lugre_ff`), the angle also kept from hunting on the design model with every
friction lowered by the tuning's ``friction_low`` (the correction acts in stick and presliding; a
friction level below the fit's in sliding it leaves to the presliding angle and ``kappa``);
``omega_L`` the tuning's share of ``omega_L,max``; ``k_z`` so that in stick the correction relaxes
the bristle error at the tuning's rate ``f_z``, ``k_z sigma0 = 2 pi f_z`` (``e`` is ``sigma0 z~``
there); the monitor's bounds as above; then ``kappa`` lowered while the margins fail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import ops
from ceps_ctrl import params as param_sets
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import int_param, param
from controllers import active_damping, degrade, lugre_ff, production, standard_map
from controllers import design as bench_design
from controllers.base import SENSOR_CHANNELS, AssistLaw, Convergence, LawSpec, Tuning
from controllers.lugre_ff import LuGreCompensation, LuGreTuning
from controllers.production import Compensators, production_terms
from plant import lumped_column
from plant.lumped_column import ColumnFriction, Presliding

INPUTS = tuple(
    s for s in SENSOR_CHANNELS if s.name in ("T_tb_s", "i_m_s", "theta_m_s", "theta_sw_s", "v_veh_s")
)
STATES = (
    production.STATES
    + (
        Signal("z", "rad", "observed lumped bristle state at the column"),
        Signal("T_r", "N*m", "low-passed torque balance of torsion bar, motor and observed friction"),
        Signal("T_L", "N*m", "low-passed estimate of the rest of the balance (the rack load)"),
        Signal("T_f_prev", "N*m", "the last sample's observed friction"),
    )
    + degrade.STATES
    + standard_map.SLEW
)
OUTPUTS = (
    lugre_ff.OUTPUTS
    + (
        Signal("e_obs", "N*m", "the observer's error signal (torque-balance residual)"),
        Signal("e_twist", "N*m", "the torque sensor against the torsion bar's twist"),
        Signal("T_L_hat", "N*m", "the load estimate of the residual"),
        Signal("i_law", "A", "the law's own current target before the fallback blend"),
    )
    + degrade.OUTPUTS
)


@dataclass(frozen=True)
class Correction:
    """The observer's error signal and correction (module docstring)."""

    J_c: float = param("kg*m^2", "column inertia of the design model", gt=0, typical=(1e-3, 1.0))
    k_z: float = param("rad/(N*m*s)", "correction gain", ge=0, typical=(0.0, 1.0))
    omega_L: float = param("rad/s", "bandwidth of the load estimate", gt=0, typical=(0.1, 1e3))
    e_max: float = param("N*m", "bound of the torque balance's residual in the monitor's statistic", gt=0)
    k_tb: float = param("N*m/rad", "torsion-bar stiffness of the twist residual", gt=0, typical=(50.0, 500.0))
    e_tw_max: float = param("N*m", "bound of the twist residual in the monitor's statistic", gt=0)


@dataclass(frozen=True)
class ObserverParams:
    map: standard_map.StandardMapParams
    compensators: Compensators
    friction: ColumnFriction
    presliding: Presliding
    compensation: LuGreCompensation
    correction: Correction
    fallback: degrade.Fallback


@dataclass(frozen=True)
class CorrectionTuning:
    """How the design chooses the correction (module docstring)."""

    f_z: float = param("Hz", "rate at which the correction relaxes the bristle error in stick", gt=0,
                       typical=(0.1, 100.0))  # fmt: skip
    load_share: float = param(
        "1", "the load estimate's bandwidth as a share of the largest the passivity condition allows",
        gt=0, le=1,
    )  # fmt: skip
    omega_L_max: float = param(
        "rad/s", "the load estimate's bandwidth at most (where the passivity condition allows any)", gt=0
    )
    e_factor: float = param(
        "1", "each residual's bound over the largest it has when nothing is wrong", gt=1,
        typical=(1.2, 10.0),
    )  # fmt: skip
    f_steer: float = param("Hz", "frequency of the sine steer the balance's bound is measured in", gt=0,
                           typical=(0.1, 10.0))  # fmt: skip
    steer_periods: int = int_param("periods of that sine steer", ge=1)


@dataclass(frozen=True)
class ObserverTuning(LuGreTuning):
    """The corrected LuGre law's design tuning (``controllers/params/lugre.toml``): the open-loop law's
    fields, the correction's and the fallback's."""

    friction_low: float = param(
        "1",
        "the design model with every friction this much lower must not hunt either (the observer may not "
        "over-compensate a column whose friction is below the fit's)",
        gt=0, le=1, typical=(0.3, 1.0),
    )  # fmt: skip
    correction: CorrectionTuning
    fallback: degrade.Fallback


def residual(xc: Vars, m: Vars, t: production.ProductionTerms, p: ObserverParams) -> tuple[Any, Any]:
    """``(T_r[k+1], e)`` [N m]: the low-passed torque balance and the error signal (module docstring)."""
    mp, c = p.map, p.correction
    Ts = 1.0 / mp.sample_rate
    l_r = standard_map.first_order_gain(p.compensators.inertia.f_acc, Ts)
    T_a = mp.n_w * mp.k_t * m.i_m_s
    T_r = xc.T_r + l_r * (m.T_tb_s + T_a - xc.T_f_prev - xc.T_r)
    a = t.nxt["alpha_f"] / mp.n_w
    return T_r, T_r - c.J_c * a - xc.T_L


def update(xc: Vars, m: Vars, p: ObserverParams) -> tuple[dict, dict]:
    """One ECU step (module docstring)."""
    t = production_terms(xc, m, p.map, p.compensators)
    mp, c, f, pre, comp = p.map, p.correction, p.friction, p.presliding, p.compensation
    Ts = 1.0 / mp.sample_rate
    w = t.map.omega_m / mp.n_w
    T_r, e = residual(xc, m, t, p)
    T_L = xc.T_L + (1.0 - ops.exp(-c.omega_L * Ts)) * e
    z_max = lumped_column.stribeck(w, f) / pre.sigma0
    z_model = lumped_column.bristle_step(xc.z, w, Ts, f, pre)
    z_next = ops.fmin(ops.fmax(z_model + c.k_z * Ts * e, -z_max), z_max)
    T_f = lugre_ff.observed_friction(z_next, (z_next - xc.z) / Ts, w, t.T_column, f, pre, comp, mp)
    T_fc = comp.kappa * T_f
    cmd = standard_map.command(t.T_column + T_fc, mp)
    i_map = standard_map.command(t.map.T_boost + t.map.T_damp, mp)["i_tgt"]
    e_tw = m.T_tb_s - c.k_tb * (m.theta_sw_s - m.theta_m_s / mp.n_w)
    r = (e / c.e_max) ** 2 + (e_tw / c.e_tw_max) ** 2
    d_next, d_out, i_tgt = degrade.step(xc, r, 0.0, cmd["i_tgt"], i_map, p.fallback, mp.di_max, Ts)
    out = {
        "i_tgt": i_tgt, "T_assist": cmd["T_assist"], **production.term_outputs(t), "T_fc": T_fc,
        "T_f_hat": T_f, "e_obs": e, "e_twist": e_tw, "T_L_hat": T_L, "i_law": cmd["i_tgt"], **d_out,
    }  # fmt: skip
    out, sent = standard_map.slewed(out, xc, mp)
    return {**t.nxt, "z": z_next, "T_r": T_r, "T_L": T_L, "T_f_prev": T_f, **d_next, **sent}, out


def lugre_observer(params: ObserverParams) -> DiscreteModel:
    return DiscreteModel(
        name="lugre_observer",
        states=STATES,
        inputs=INPUTS,
        outputs=OUTPUTS,
        param_cls=ObserverParams,
        update=update,
        Ts=1.0 / params.map.sample_rate,
        structure={"table": repr(param_sets.array_shape(params.map.boost.T_assist))},
        concrete=params,
    )


def initial_state(params: ObserverParams) -> dict[str, float]:
    """The fallback's initial state (the law in command); every other state at zero."""
    return degrade.initial()


# ------------------------------------------------------------------------------------ design
def passivity(pre: Presliding, f_acc: float, omega_L: float) -> float:
    """The paper's condition on ``H(s) = (sigma1 s + sigma0) F(s) s / (s + omega_L)`` (module docstring)
    as the ratio ``c = sigma0 (a + omega_L) / (sigma1 a omega_L)`` [1], ``a = 2 pi f_acc``: ``H`` is
    positive real if and only if ``c >= 1`` (inf without presliding damping)."""
    a = 2.0 * math.pi * f_acc
    den = pre.sigma1 * a * omega_L
    return math.inf if den == 0 else pre.sigma0 * (a + omega_L) / den


def largest_load_bandwidth(pre: Presliding, f_acc: float) -> float:
    """``omega_L,max = sigma0 a / (sigma1 a - sigma0)`` [rad/s], inf when ``sigma1 a <= sigma0`` (module
    docstring)."""
    a = 2.0 * math.pi * f_acc
    excess = pre.sigma1 * a - pre.sigma0
    return math.inf if excess <= 0 else pre.sigma0 * a / excess


def positive_real_min(pre: Presliding, f_acc: float, omega_L: float, n: int = 2001) -> float:
    """``min_w Re H(jw) / |H(jw)|`` [1] on a log grid from 1e-3 to 1e3 times the corner frequencies:
    the condition checked on the transfer function itself (>= 0 when ``H`` is positive real)."""
    a = 2.0 * math.pi * f_acc
    corners = [a, omega_L, pre.sigma0 / max(pre.sigma1, 1e-300)]
    w = np.geomspace(1e-3 * min(corners), 1e3 * max(corners), n)
    s = 1j * w
    H = (pre.sigma1 * s + pre.sigma0) * a / (s + a) * s / (s + omega_L)
    return float(np.min(H.real / np.abs(H)))


def correction(
    pre: Presliding,
    J_c: float,
    f_acc: float,
    ct: CorrectionTuning,
    e_max: float,
    k_tb: float,
    e_tw_max: float,
) -> Correction:
    """The correction for the presliding element ``pre``, the column inertia ``J_c`` [kg m^2] and the
    residual's filter ``f_acc`` [Hz] (module docstring): ``k_z sigma0 = 2 pi f_z``, ``omega_L`` the
    tuning's share of the passivity condition's bound (at most ``omega_L_max``); the monitor's bounds
    ``e_max``, ``e_tw_max`` [N m] and the torsion bar's ``k_tb`` [N m/rad] given."""
    omega_L = min(ct.omega_L_max, ct.load_share * largest_load_bandwidth(pre, f_acc))
    return Correction(
        J_c=J_c, k_z=2.0 * math.pi * ct.f_z / pre.sigma0, omega_L=omega_L, e_max=e_max, k_tb=k_tb,
        e_tw_max=e_tw_max,
    )  # fmt: skip


def windup(p: Any, T: float) -> float:
    """The column's wind-up [rad] between the motor angle over ``n_w`` and the worm wheel when the worm
    transmits ``T`` [N m] at the column: one loaded flank of the worm mesh, ``k_c (r_ww cos gamma)^2``
    at the wheel, in series with the motor coupling, ``k n_w^2`` [N m/rad]."""
    w = p.worm
    k_mesh = w.mesh.k_c * (w.r_ww * math.cos(w.gamma)) ** 2
    return T / k_mesh + T / (p.motor_coupling.k * w.n_w**2)


def twist_bound(p: Any, mp: standard_map.StandardMapParams) -> float:
    """The twist residual's uncertainty [N m]: ``k_tb`` times the steering-angle sensor's step (its
    quantisation, or four noise sigmas when it has none) plus the wind-up at the assist limit
    ``T_max`` (:func:`windup`)."""
    s = p.sensors.theta_sw
    step = s.quant if s.quant > 0 else 4.0 * s.noise_std
    return p.torsion_bar.k_tb * (step + windup(p, mp.T_max))


def windowed_rms(e: np.ndarray, fb: degrade.Fallback, Ts: float) -> float:
    """The largest ``sqrt(r_f)`` [unit of ``e``] of the monitor's low-pass of ``e^2``
    (:func:`controllers.degrade.monitor`) over the samples ``e``."""
    r_f, trip, peak = 0.0, 0.0, 0.0
    for x in np.asarray(e, float):
        r_f, trip = degrade.monitor(r_f, trip, float(x) * float(x), fb, Ts)
        peak = max(peak, float(r_f))
    return math.sqrt(peak)


def assist_limit_torque(mp: standard_map.StandardMapParams) -> float:
    """The smallest torsion-bar torque [N m] at which the map's boost reaches ``T_max`` at standstill
    (a breakpoint of the boost table's first row)."""
    at_limit = [T for T, B in zip(mp.boost.T_tb, mp.boost.T_assist[0], strict=True) if B >= mp.T_max]
    return float(at_limit[0] if at_limit else mp.boost.T_tb[-1])


def residual_peak(
    p: Any, bench: bench_design.DesignOptions, law: AssistLaw, f_steer: float, periods: int
) -> float:
    """The largest windowed RMS of ``e`` [N m] (:func:`windowed_rms`) on the hunting check's design model
    (:func:`controllers.design.design_model_run`) with the law in the loop, over the hunting check's run
    and a sine steer at the torque where the boost reaches its limit (:func:`assist_limit_torque`) at
    ``f_steer`` [Hz] for ``periods`` periods: the residual when nothing is wrong, where the law
    holds, returns and steers as fast and as hard as it assists."""
    T_amp = assist_limit_torque(law.params.map)
    w = 2.0 * math.pi * f_steer
    runs = (
        bench_design.hunting_run(p, law, bench.hunting),
        bench_design.design_model_run(
            p,
            law,
            bench.hunting,
            lambda t: T_amp * np.sin(w * t),
            periods / f_steer,
            f"sine steer {law.name}",
        ),  # fmt: skip
    )
    fb, Ts = law.params.fallback, law.model.Ts
    return max(windowed_rms(np.asarray(ts["ctrl.e_obs"]), fb, Ts) for ts in runs)


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: ObserverTuning,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """The corrected LuGre observer compensation (module docstring)."""
    prod, friction, data = production.compensating_base(p, bench, base)
    mp, comp = prod.params.map, prod.params.compensators
    d, ct = tuning, tuning.correction
    J_c = lumped_column.column_inertia(p)
    f_acc = comp.inertia.f_acc

    k_tb = p.torsion_bar.k_tb
    e_tw_max = ct.e_factor * twist_bound(p, mp)

    def make(kappa: float, pre: Presliding, e_max: float, fb: degrade.Fallback) -> AssistLaw:
        c = LuGreCompensation(kappa=kappa, load_eps=d.load_eps)
        corr = correction(pre, J_c, f_acc, ct, e_max, k_tb, e_tw_max)
        return SPEC.law(ObserverParams(mp, comp, friction, pre, c, corr, fb))

    # before e_max is known the monitor sees (e / inf)^2 = 0 of the balance: its residual is measured
    pre, th, th_plant, smooth_tried = lugre_ff.presliding_search(
        p, bench, d, friction, lambda pr: make(d.kappa, pr, math.inf, d.fallback), d.friction_low
    )
    e_peak = residual_peak(p, bench, make(d.kappa, pre, math.inf, d.fallback), ct.f_steer, ct.steer_periods)
    e_max = ct.e_factor * e_peak
    the_law, s, tried = bench_design.lower_until_safe(
        p, bench, lambda k: make(k, pre, e_max, d.fallback), d.kappa
    )
    c = the_law.params.correction
    cond = passivity(pre, f_acc, c.omega_L)
    pr_min = positive_real_min(pre, f_acc, c.omega_L)
    gain = bench_design.gain
    gains = {
        **prod.report["gains"],
        **bench_design.friction_gains(friction),
        **lugre_ff.presliding_gains(pre, th, th_plant, d, bench, d.friction_low),
        "kappa": gain(the_law.params.compensation.kappa, "1", bench_design.kappa_source(d.kappa, tried)),
        "J_c": gain(J_c, "kg*m^2", "the two-inertia design model's column inertia"),
        "k_z": gain(c.k_z, "rad/(N*m*s)", f"k_z sigma0 = 2 pi f_z, f_z = {ct.f_z:g} Hz (lugre.toml)"),
        "omega_L": gain(
            c.omega_L, "rad/s",
            f"min(omega_L_max, {ct.load_share:g} x the passivity condition's bound "
            f"{largest_load_bandwidth(pre, f_acc):.4g} rad/s)",
        ),
        "e_max": gain(
            e_max, "N*m",
            f"{ct.e_factor:g} x the largest windowed RMS of e in the hunting check and a "
            f"{ct.f_steer:g} Hz sine steer at the assist limit on the design model ({e_peak:.4g} N m)",
        ),
        "e_tw_max": gain(
            e_tw_max, "N*m",
            f"{ct.e_factor:g} x k_tb (steering-angle step + wind-up at T_max) = {ct.e_factor:g} x "
            f"{twist_bound(p, mp):.4g} N m",
        ),
        "k_tb": gain(k_tb, "N*m/rad", "the parameter set's torsion bar"),
    }  # fmt: skip
    report = {
        "law": "lugre", "gains": gains, "friction_data": bench_design.friction_data(data),
        "passivity": {
            "condition": "sigma0 (a + omega_L) >= sigma1 a omega_L, a = 2 pi f_acc "
            "(H(s) = (sigma1 s + sigma0) a / (s + a) s / (s + omega_L) positive real)",
            "ratio": cond, "pass": bool(cond >= 1.0), "min_Re_H_over_abs_H": pr_min,
        },
        "tuned_on": bench_design.tuned_on(
            "controllers/params/lugre.toml (kappa, presliding damping, smoothing, correction rate, load "
            "share, residual factor, fallback)"
        ),
        "smoothing": "presliding angle theta_pre [rad]", "smoothing_tried": smooth_tried,
        "tunings_tried": tried, "margins": s,
    }  # fmt: skip
    kappa = the_law.params.compensation.kappa
    undamped = bench_design.Design(the_law, the_law.params, report)
    return active_damping.damped(p, bench, undamped, kappa * friction.T_c)


SPEC = LawSpec(
    name="lugre",
    title="LuGre bristle observer corrected by the torque-balance residual, friction feedforward, "
    "monitored with a blended fallback to the map",
    param_cls=ObserverParams,
    build=lugre_observer,
    design=design,
    sensors=tuple(s.name for s in INPUTS),
    tuning=Tuning(ObserverTuning, bench_design.tuning_path("lugre")),
    initial=initial_state,
    counters=(degrade.COUNTER,),
    convergence=Convergence(lugre_ff.wrong_bristle, "T_f_hat", lugre_ff.friction_tolerance),
    compensation="compensation.kappa",
)


def law(params: ObserverParams) -> AssistLaw:
    return SPEC.law(params)
