"""Disturbance observer (DOB): the column's lumped disturbance from its nominal inverse model, and
its friction part fed back.

**The observer.** The column below the torsion bar, rigid, is the design model's column
(:func:`plant.lumped_column.column_inertia`: worm wheel, motor, worm, Cardan pair, pinion and rack
reflected to the column from the components) with the viscous part of its lumped friction
(:func:`plant.lumped_column.fit`, ``b``) as its damping::

    J_c w' + B_c w = T_tb + n_w k_t i_m - d                                              [N m]

``d`` is everything else the column meets: the friction of the column path and the rack load.
Per ECU sample ``k`` (period ``T_s``), with the column angle ``theta_c = theta_m_s / n_w`` and the
central differences (the second difference is the acceleration at sample ``k - 1``, so the torques
are taken there too)::

    w_k    = (theta_c[k] - theta_c[k-1]) / T_s                             column speed [rad/s]
    u_k    = T_tb_s[k-1] + n_w k_t i_m_s[k-1] - J_c (w_k - w_k-1) / T_s - B_c (w_k + w_k-1) / 2
    d_hat  = Q(z) u                   the lumped disturbance [N m]
    w_Q    = Q(z) (w_k + w_k-1) / 2   the column speed through the same filter (same delay) [rad/s]

``Q`` is ``n`` equal first-order stages ``y_k = a y_k-1 + (1 - a) x_k``: DC gain 1 exactly (a
constant disturbance is estimated without error), the pole ``a`` chosen so that the cascade's
discrete response is ``1/sqrt(2)`` at the declared bandwidth ``f_Q`` (:func:`stage_pole`); its
delay at low frequency is ``D = n a T_s / (1 - a)`` (:func:`group_delay`).

**Friction apart from load.** Fed back whole, ``d_hat`` cancels the rack load with the friction:
the driver would feel neither the road nor the assist's characteristic. The friction is therefore
taken from the disturbance where it alone changes, and only its *size* is measured: where the
column **reverses**, its load is at an extreme and changes only to second order, while the
friction jumps from one sign to the other. A window opens while ``|w_Q| < w_g`` (the column stuck)
or within ``h`` (:func:`half_window`) of a sign change of ``w_Q``, coming (predicted from its
slope) or past; at its opening ``d_start = d_hat`` and ``G_start = G`` are kept, with the friction
model's magnitude at the filtered speed (:func:`plant.lumped_column.steady_torque`: the Stribeck
curve, the worm's lossy-gear part ``L`` carrying the map's boost ``T_boost`` and the viscous part)::

    G = g(|w_Q|) + L(T_boost, w_Q, sign w_Q) + b |w_Q|                                   [N m]

When the window closes on a reversal, the jump ``|d_hat - d_start| = rho (G + G_start)`` gives the
plant's friction as a multiple ``rho`` of the model's, averaged over reversals and bounded::

    rho <- (1 - gamma) rho + gamma min(|d_hat - d_start| / (G + G_start), rho_max)        [1]

and the law compensates the model's static curve at that size, from the map's filtered column
speed ``w = omega_m / n_w`` (not delayed by Q), the sign smoothed::

    s    = tanh(w / w_0)
    T_f  = rho (s (g(w) + L(T_a, w, s)) + b w)                                            [N m]
    T_fc = kappa T_f,    added to the production compensators' column command
                         (:func:`controllers.production.production_terms`)

with ``T_a`` the torque the worm transmits, the compensation's own share included
(:func:`plant.lumped_column.transmitted_torque`, limited to the map's ``T_max``).

So a plant whose friction differs from the design model's is compensated at its own friction;
only the shape comes from the model. ``w_g`` is the smallest speed that a motor-angle count or the
sensor noise does not reach through ``Q`` (:func:`speed_resolution`). In the first ``T_arm``
(:func:`arm_time`, the filter settling after the ECU starts) no window opens and ``rho = 1``.

**Limits.** The load's change over the window (second order in the window's length at a reversal;
at a large amplitude and a stiff rack it is still a share of the jump) is booked as friction, so
the measured size is biased where the load is large against the friction. Friction whose shape
differs from the model's is compensated at the size of its jumps, not its own shape. A reversal
quicker than the window is resolved only in part. A torque-sensor error is, for the observer, a
disturbance like any other; it is caught by the monitor below.

**Monitor and fallback** (:mod:`controllers.degrade`). The statistic is the twist check of the
torque sensor against the motor angle and the steering-angle sensor across the torsion bar of the
components (``k_tb``, ``c_tb``)::

    nu = T_tb_s - k_tb (theta_sw_s - theta_c) - c_tb (w_sw - w)                         [N m]
    r  = (nu / (nu_0 + k_tol |T_tb_s|))^2                                                [1]

with ``nu_0`` the sensors' noise through it (``n_sigma`` standard deviations, at least
``nu_floor``, :func:`twist_noise`) and ``k_tol`` the tolerance of the stiffness and the sensor's
gain. The fallback blends to the map (its boost and damping alone) once the low-passed statistic
exceeds ``r_max``. The command is held to the power stage's current-rate limit ``di_max``
(:func:`controllers.standard_map.slewed`), ``|i_tgt[k] - i_tgt[k-1]| <= di_max T_s``, so that a
reading that steps at a fault (a torque offset stepping the boost, a lost motor angle stepping the
speed terms) does not step the current beyond what the power stage follows.

**Design** (:func:`design`): the production compensators (:func:`controllers.production.design`);
the nominal column and the lumped friction from the design model; the Q filter's order from the
tuning file and its bandwidth the largest of the tuning's candidates that keeps the estimate's
noise at rest (times ``kappa``) within ``noise_max`` (:func:`noise_at_rest`: a reversal's jump
must stand out of it), meets the margins of :func:`controllers.design.all_margins` (rest,
presliding and sliding, broken at the torque sensor and at the current command: every point
stable with ``gm_min_db``, ``pm_min`` plus the bench's ``pm_reserve`` at rest and presliding,
``pm_min`` in sliding) and does not hunt on the design model (:func:`controllers.design.hunting`);
then ``kappa`` is lowered while the margins fail (:func:`controllers.design.lower_until_safe`).
The Q filter reaches the command only through ``rho``, held between reversals, so the linearised
margins hardly change with ``f_Q``: with the shipped candidates the noise bound decides it.

**References.** The disturbance observer with a Q filter on the nominal inverse model: K. Ohnishi,
M. Shibata, T. Murakami, "Motion control for advanced mechatronics", IEEE/ASME Trans.
Mechatronics 1(1), 1996; T. Umeno, Y. Hori, "Robust speed control of DC servomotors using modern
two degrees-of-freedom controller design", IEEE Trans. Industrial Electronics 38(5), 1991. The
lumped friction and its static curve: :mod:`plant.lumped_column`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from ceps_ctrl import ops
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import array_param, array_shape, int_param, param
from ceps_ctrl.smooth import sat
from controllers import active_damping, degrade, friction_ff, production, standard_map
from controllers import design as bench_design
from controllers.base import SENSOR_CHANNELS, AssistLaw, LawSpec, Tuning
from controllers.production import Compensators, production_terms
from plant import lumped_column
from plant.lumped_column import ColumnFriction

SENSORS = ("T_tb_s", "i_m_s", "theta_m_s", "theta_sw_s", "v_veh_s")
INPUTS = tuple(s for s in SENSOR_CHANNELS if s.name in SENSORS)


# ------------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class NominalColumn:
    """The column's nominal inverse model (module docstring), at the column."""

    J_c: float = param(
        "kg*m^2", "column inertia (the design model's rigid column)", gt=0, typical=(0.01, 1.0)
    )
    B_c: float = param(
        "N*m*s/rad", "column viscous damping (the lumped friction's b)", ge=0, typical=(0.0, 1.0)
    )


@dataclass(frozen=True)
class QFilter:
    """The Q filter: ``order`` equal first-order stages, -3 dB at ``f_Q``."""

    order: int = int_param("number of first-order stages", ge=1, le=6)
    f_Q: float = param("Hz", "bandwidth (-3 dB) of the cascade", gt=0, typical=(1.0, 200.0))


@dataclass(frozen=True)
class Separation:
    """How the friction part is taken from the disturbance (module docstring)."""

    kappa: float = param("1", "share of the friction part compensated", ge=0, le=1.5, typical=(0.0, 1.0))
    omega_g: float = param("rad/s", "column speed below which the column is taken as stuck", gt=0,
                           typical=(1e-4, 0.1))  # fmt: skip
    omega_0: float = param(
        "rad/s", "column speed of the smoothed sign tanh(w / w_0)", gt=0, typical=(1e-3, 1.0)
    )
    rho_max: float = param("1", "largest friction as a multiple of the model's", gt=0, typical=(1.0, 5.0))
    load_eps: float = param("N*m", "smoothing width of the load term's clip", gt=0, typical=(1e-3, 1.0))
    gamma: float = param("1", "weight of a reversal's measured friction size against the last", gt=0, le=1)


@dataclass(frozen=True)
class TwistCheck:
    """The torque sensor checked against the steering-angle sensor across the torsion bar."""

    k_tb: float = param("N*m/rad", "torsion-bar stiffness", gt=0, typical=(10.0, 1e4))
    c_tb: float = param("N*m*s/rad", "torsion-bar damping", ge=0, typical=(0.0, 5.0))
    nu_0: float = param("N*m", "residual allowed at zero torque (sensor noise)", gt=0, typical=(1e-3, 5.0))
    k_tol: float = param("1", "residual allowed per N m of torque (stiffness and gain tolerance)", ge=0,
                         lt=1)  # fmt: skip


@dataclass(frozen=True)
class DOBParams:
    map: standard_map.StandardMapParams
    compensators: Compensators
    nominal: NominalColumn
    q: QFilter
    friction: ColumnFriction
    separation: Separation
    twist: TwistCheck
    fallback: degrade.Fallback


@dataclass(frozen=True)
class DOBTuning:
    """The disturbance observer's design tuning (``controllers/params/dob.toml``)."""

    order: int = int_param("order of the Q filter (equal first-order stages)", ge=1, le=6)
    f_Q_candidates: tuple = array_param("Hz", "Q-filter bandwidths tried, the largest that passes wins", gt=0)
    noise_max: float = param(
        "N*m",
        "largest noise (1 sigma) the compensation may add at rest, at the column",
        gt=0,
        typical=(1e-3, 1.0),
    )
    kappa: float = param("1", "share of the friction part compensated (lowered while margins fail)", ge=0,
                         le=1.5)  # fmt: skip
    noise_factor: float = param("1", "the stuck speed w_g in standard deviations of w_Q's noise", gt=0)
    rho_max: float = param("1", "largest friction as a multiple of the model's", gt=0, typical=(1.0, 5.0))
    load_eps: float = param("N*m", "smoothing width of the load term's clip", gt=0, typical=(1e-3, 1.0))
    omega_0: float = param(
        "rad/s", "column speed of the smoothed sign tanh(w / w_0)", gt=0, typical=(1e-3, 1.0)
    )
    gamma: float = param("1", "weight of a reversal's measured friction size against the last", gt=0, le=1)
    n_sigma: float = param("1", "the twist check's allowance in standard deviations of its noise", gt=0)
    nu_floor: float = param("N*m", "the twist check's allowance at zero torque at least", gt=0)
    k_tol: float = param("1", "the twist check's allowance per N m of torque", ge=0, lt=1)
    fallback: degrade.Fallback


# ------------------------------------------------------------------------------------ the filter
def stage_pole(f_Q: Any, order: int, Ts: float) -> Any:
    """The pole ``a`` [1] of each of ``order`` equal stages ``(1 - a) / (1 - a z^-1)`` whose cascade is
    ``1/sqrt(2)`` at ``f_Q`` [Hz]: with ``c = 2^(-1/n)``, ``x = cos(2 pi f_Q T_s)``,
    ``|1 - a|^2 = c |e^{jwT} - a|^2`` gives ``(1 - c) a^2 - 2 (1 - c x) a + (1 - c) = 0`` and ``a``
    its root inside the unit circle."""
    c = 2.0 ** (-1.0 / order)
    b = 1.0 - c * ops.cos(2.0 * math.pi * f_Q * Ts)
    return (b - ops.sqrt(b * b - (1.0 - c) ** 2)) / (1.0 - c)


def group_delay(f_Q: float, order: int, Ts: float) -> float:
    """The cascade's delay at low frequency ``D = n a T_s / (1 - a)`` [s]."""
    a = stage_pole(f_Q, order, Ts)
    return order * a * Ts / (1.0 - a)


def half_window(a: Any, order: int, Ts: float) -> Any:
    """The reversal window's half width ``h = n tau + 2 sqrt(n) tau`` [s], ``tau = a T_s / (1 - a)``: the
    mean and two standard deviations of the cascade's impulse response (a gamma distribution of shape
    ``n``), so that a step of the disturbance at the reversal is 95 % inside the window."""
    tau = a * Ts / (1.0 - a)
    return (order + 2.0 * math.sqrt(order)) * tau


def arm_time(a: Any, order: int, Ts: float) -> Any:
    """The time the filter settles after the ECU starts, ``5 h`` [s] (:func:`half_window`)."""
    return 5.0 * half_window(a, order, Ts)


def response(f: np.ndarray, f_Q: float, order: int, Ts: float) -> np.ndarray:
    """The Q filter's frequency response at ``f`` [Hz] (complex, [1])."""
    a = stage_pole(f_Q, order, Ts)
    z_inv = np.exp(-2j * np.pi * np.asarray(f, float) * Ts)
    return ((1.0 - a) / (1.0 - a * z_inv)) ** order


def _impulse(f_Q: float, order: int, Ts: float, fir: np.ndarray) -> np.ndarray:
    """The impulse response of ``fir`` (coefficients on the newest sample first) followed by Q."""
    from scipy.signal import lfilter

    a = stage_pole(f_Q, order, Ts)
    n = int(np.ceil(40.0 * order / max(1.0 - a, 1e-12))) + len(fir)
    h = np.zeros(n)
    h[: len(fir)] = fir
    for _ in range(order):
        h = lfilter([1.0 - a], [1.0, -a], h)
    return h


def _sigma(s: Any) -> float:
    """A sensor's noise with its quantisation (``noise^2 + q^2 / 12``), 1 sigma [its unit]."""
    return math.sqrt(s.noise_std**2 + s.quant**2 / 12.0)


def noise_at_rest(p: Any, mp: standard_map.StandardMapParams, nom: NominalColumn, q: QFilter) -> float:
    """Noise (1 sigma) of ``d_hat`` [N m] from the sensors' noise and quantisation, white: the torque and
    current through Q, the motor angle through the inverse model's differences and Q (module docstring)."""
    Ts = 1.0 / mp.sample_rate
    to_speed = 1.0 / (mp.n_w * Ts)  # motor angle difference -> column speed [1/s]
    fir = -(nom.J_c * to_speed / Ts) * np.array([1.0, -2.0, 1.0]) - 0.5 * nom.B_c * to_speed * np.array(
        [1.0, 0.0, -1.0]
    )
    h_q = _impulse(q.f_Q, q.order, Ts, np.array([1.0]))
    h_th = _impulse(q.f_Q, q.order, Ts, fir)
    s = p.sensors
    torque = _sigma(s.T_tb) ** 2 + (mp.n_w * mp.k_t * _sigma(s.i_m)) ** 2
    return math.sqrt(torque * float(np.sum(h_q**2)) + _sigma(s.theta_m) ** 2 * float(np.sum(h_th**2)))


def speed_resolution(p: Any, mp: standard_map.StandardMapParams, q: QFilter, factor: float) -> float:
    """The stuck speed ``w_g`` [rad/s]: ``factor`` standard deviations of ``w_Q``'s noise, and at least the
    peak of ``w_Q`` after one count of the motor angle (so that neither closes the window at rest)."""
    Ts = 1.0 / mp.sample_rate
    h = _impulse(q.f_Q, q.order, Ts, np.array([1.0, 0.0, -1.0]) / (2.0 * mp.n_w * Ts))
    s = p.sensors.theta_m
    count = s.quant * float(np.max(np.abs(np.cumsum(h))))
    return max(factor * _sigma(s) * math.sqrt(float(np.sum(h**2))), count, 1e-12)


def twist_noise(p: Any, mp: standard_map.StandardMapParams) -> float:
    """Noise (1 sigma) of the twist check's residual ``nu`` [N m]: torque sensor, steering angle and
    motor angle through ``k_tb`` and, differenced, through ``c_tb`` (module docstring)."""
    s, tb = p.sensors, p.torsion_bar
    angle = _sigma(s.theta_sw) ** 2 + (_sigma(s.theta_m) / mp.n_w) ** 2
    return math.sqrt(_sigma(s.T_tb) ** 2 + (tb.k_tb**2 + 2.0 * (tb.c_tb * mp.sample_rate) ** 2) * angle)


# ------------------------------------------------------------------------------------ the law
def states(order: int) -> tuple[Signal, ...]:
    """The law's states: the production compensators', the observer's and the fallback's."""
    own = (
        Signal("w_prev", "rad/s", "column speed of the last sample"),
        Signal("p_prev", "N*m", "torsion-bar plus motor torque of the last sample"),
        Signal("theta_sw_prev", "rad", "steering angle of the last sample"),
        *(Signal(f"q_d{i + 1}", "N*m", f"Q filter stage {i + 1} of the disturbance") for i in range(order)),
        *(
            Signal(f"q_w{i + 1}", "rad/s", f"Q filter stage {i + 1} of the column speed")
            for i in range(order)
        ),
        Signal("rho", "1", "the plant's friction as a multiple of the model's, measured"),
        Signal("G_prev", "N*m", "the friction model's magnitude of the last sample"),
        Signal("t_on", "s", "time since the ECU started (up to T_arm)"),
        Signal("t_rev", "s", "time since the column last reversed (up to 2 h)"),
        Signal("in_window", "1", "1 while the window of a stick or reversal is open"),
        Signal("d_start", "N*m", "disturbance estimate when the window opened"),
        Signal("G_start", "N*m", "the friction model's magnitude when the window opened"),
        Signal("sign_start", "1", "direction of the column speed when the window opened"),
    )
    return production.STATES + own + degrade.STATES + standard_map.SLEW


OUTPUTS = (
    friction_ff.OUTPUTS
    + (
        Signal("d_hat", "N*m", "lumped disturbance at the column (friction and load)"),
        Signal("T_f_hat", "N*m", "friction part of the disturbance"),
        Signal("T_load_hat", "N*m", "load part of the disturbance"),
        Signal("omega_c_hat", "rad/s", "column speed through the Q filter"),
        Signal("rho_hat", "1", "the plant's friction as a multiple of the model's, measured"),
    )
    + degrade.OUTPUTS
)


def _cascade(x: Any, xc: Vars, prefix: str, a: Any, order: int, nxt: dict[str, Any]) -> Any:
    """``x`` through the Q filter's stages ``<prefix>1..n`` (their next values into ``nxt``)."""
    for i in range(order):
        name = f"{prefix}{i + 1}"
        x = a * xc[name] + (1.0 - a) * x
        nxt[name] = x
    return x


def disturbance(
    xc: Vars,
    m: Vars,
    mp: standard_map.StandardMapParams,
    nom: NominalColumn,
    a: Any,
    order: int,
    nxt: dict[str, Any],
) -> tuple[Any, Any, Any]:
    """The observer (module docstring): ``(d_hat, w_Q, w)`` [N m, rad/s, rad/s] of this sample, the filter
    stages and the last sample's speed and torque into ``nxt``."""
    Ts = 1.0 / mp.sample_rate
    w = (m.theta_m_s - xc.theta_m_prev) / (mp.n_w * Ts)
    u = xc.p_prev - nom.J_c * (w - xc.w_prev) / Ts - nom.B_c * 0.5 * (w + xc.w_prev)
    d_hat = _cascade(u, xc, "q_d", a, order, nxt)
    w_Q = _cascade(0.5 * (w + xc.w_prev), xc, "q_w", a, order, nxt)
    nxt.update({"w_prev": w, "p_prev": m.T_tb_s + mp.n_w * mp.k_t * m.i_m_s})
    return d_hat, w_Q, w


def update(xc: Vars, m: Vars, p: DOBParams, order: int) -> tuple[dict, dict]:
    """One ECU step (module docstring); ``order`` is structural (the filter's states)."""
    t = production_terms(xc, m, p.map, p.compensators)
    mp, f, s, tw = p.map, p.friction, p.separation, p.twist
    Ts = 1.0 / mp.sample_rate
    nxt: dict[str, Any] = {}
    a = stage_pole(p.q.f_Q, order, Ts)
    d_prev, w_Q_prev = xc[f"q_d{order}"], xc[f"q_w{order}"]
    d_hat, w_Q, w = disturbance(xc, m, mp, p.nominal, a, order, nxt)
    # the window: stuck, or within h of a reversal (coming or past); armed once the filter has settled
    h, T_arm = half_window(a, order, Ts), arm_time(a, order, Ts)
    t_rev = ops.if_else(w_Q * w_Q_prev < 0, 0.0, ops.fmin(xc.t_rev + Ts, 2.0 * h))
    coming = w_Q * (w_Q + h * (w_Q - w_Q_prev) / Ts) < 0
    armed = xc.t_on >= T_arm
    window = ops.if_else(armed * ((t_rev < h) + coming + (ops.fabs(w_Q) < s.omega_g)) > 0, 1.0, 0.0)
    opening = window * (1.0 - xc.in_window) > 0.5
    d_start = ops.if_else(opening, d_prev, xc.d_start)
    G_start = ops.if_else(opening, xc.G_prev, xc.G_start)
    sign_start = ops.if_else(opening, ops.sign(w_Q_prev), xc.sign_start)
    # the model's friction magnitude at the filtered speed, the worm carrying the map's boost
    dir_Q = ops.if_else(w_Q >= 0, 1.0, -1.0)
    G = ops.fabs(lumped_column.steady_torque(w_Q, t.map.T_boost, f, s.load_eps, dir_Q))
    closing = (1.0 - window) * xc.in_window > 0.5
    reversed_ = ops.sign(w_Q) * sign_start < 0
    rho_meas = ops.fmin(ops.fabs(d_hat - d_start) / (G + G_start), s.rho_max)
    rho = ops.if_else(closing * reversed_ > 0.5, (1.0 - s.gamma) * xc.rho + s.gamma * rho_meas, xc.rho)
    # the friction at the map's column speed (not delayed by Q), at the measured size; the worm
    # transmits the compensation's own torque too (plant.lumped_column.transmitted_torque)
    w_f = t.map.omega_m / mp.n_w
    sgn = ops.tanh(w_f / s.omega_0)
    share = s.kappa * rho
    T_rest = t.T_column + share * (sgn * lumped_column.stribeck(w_f, f) + f.b * w_f)
    T_a = sat(
        lumped_column.transmitted_torque(T_rest, sgn, w_f, share, f.gear, s.load_eps), -mp.T_max, mp.T_max
    )
    T_f = rho * lumped_column.steady_torque(w_f, T_a, f, s.load_eps, sgn)
    T_fc = s.kappa * T_f
    # the twist check of the torque sensor
    theta_c = m.theta_m_s / mp.n_w
    w_sw = (m.theta_sw_s - xc.theta_sw_prev) / Ts
    nu = m.T_tb_s - tw.k_tb * (m.theta_sw_s - theta_c) - tw.c_tb * (w_sw - w)
    r = (nu / (tw.nu_0 + tw.k_tol * ops.fabs(m.T_tb_s))) ** 2
    i_law = standard_map.command(t.T_column + T_fc, mp)["i_tgt"]
    i_map = standard_map.command(t.map.T_boost + t.map.T_damp, mp)["i_tgt"]
    fb_next, fb_out, i_tgt = degrade.step(xc, r, 0.0, i_law, i_map, p.fallback, mp.di_max, Ts)
    nxt.update(t.nxt)
    nxt.update({
        "theta_sw_prev": m.theta_sw_s, "rho": rho, "G_prev": G, "t_on": ops.fmin(xc.t_on + Ts, T_arm),
        "t_rev": t_rev, "in_window": window, "d_start": d_start, "G_start": G_start, "sign_start": sign_start,
        **fb_next,
    })  # fmt: skip
    out = {
        "i_tgt": i_tgt, "T_assist": i_tgt * mp.n_w * mp.k_t, **production.term_outputs(t), "T_fc": T_fc,
        "d_hat": d_hat, "T_f_hat": T_f, "T_load_hat": d_hat - T_f, "omega_c_hat": w_Q, "rho_hat": rho,
        **fb_out,
    }  # fmt: skip
    out, sent = standard_map.slewed(out, xc, mp)
    nxt.update(sent)
    return nxt, out


def dob(params: DOBParams) -> DiscreteModel:
    """The disturbance-observer law as a DiscreteModel (the Q filter's order is structural)."""
    order = params.q.order
    return DiscreteModel(
        name="dob",
        states=states(order),
        inputs=INPUTS,
        outputs=OUTPUTS,
        param_cls=DOBParams,
        update=partial(update, order=order),
        Ts=1.0 / params.map.sample_rate,
        structure={"table": repr(array_shape(params.map.boost.T_assist)), "order": str(order)},
        concrete=params,
    )


def initial_state(params: DOBParams) -> dict[str, float]:
    """The fallback's initial state and the model's magnitude at rest (``g(0) = T_s``)."""
    return {**degrade.initial(), "G_prev": params.friction.T_s, "rho": 1.0}


# ------------------------------------------------------------------------------------ design
def nominal_column(p: Any, friction: ColumnFriction) -> NominalColumn:
    """The nominal inverse model: the design model's column inertia, the lumped friction's viscous part."""
    return NominalColumn(J_c=lumped_column.column_inertia(p), B_c=friction.b)


def twist_check(p: Any, mp: standard_map.StandardMapParams, tuning: DOBTuning) -> TwistCheck:
    """The twist check: the components' torsion bar, the allowance from the sensors' noise."""
    nu_0 = max(tuning.nu_floor, tuning.n_sigma * twist_noise(p, mp))
    return TwistCheck(k_tb=p.torsion_bar.k_tb, c_tb=p.torsion_bar.c_tb, nu_0=nu_0, k_tol=tuning.k_tol)


def margins_pass(rows: list[dict[str, Any]], pts: bench_design.DesignPoints, reserve: float) -> bool:
    """Every row of :func:`controllers.design.all_margins` stable with ``gm_min_db``; ``pm_min + reserve``
    at rest and presliding, ``pm_min`` in sliding (module docstring)."""

    def ok(r: dict[str, Any]) -> bool:
        pm = math.degrees(pts.pm_min + (0.0 if r["regime"] == "sliding" else reserve))
        return (
            bool(r.get("stable"))
            and r.get("pm_deg", -math.inf) >= pm
            and r.get("gm_db", -math.inf) >= pts.gm_min_db
        )

    return bool(rows) and all(ok(r) for r in rows)


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: DOBTuning,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """The disturbance observer (module docstring)."""
    prod, friction, data = production.compensating_base(p, bench, base)
    mp, comp = prod.params.map, prod.params.compensators
    nom = nominal_column(p, friction)
    tw = twist_check(p, mp, tuning)

    def make(f_Q: float, kappa: float) -> AssistLaw:
        q = QFilter(order=tuning.order, f_Q=f_Q)
        w_g = speed_resolution(p, mp, q, tuning.noise_factor)
        sep = Separation(
            kappa=kappa,
            omega_g=w_g,
            omega_0=tuning.omega_0,
            rho_max=tuning.rho_max,
            load_eps=tuning.load_eps,
            gamma=tuning.gamma,
        )
        return SPEC.law(DOBParams(mp, comp, nom, q, friction, sep, tw, tuning.fallback))

    tried, chosen = [], None
    for f_Q in sorted(tuning.f_Q_candidates, reverse=True):
        q = QFilter(order=tuning.order, f_Q=float(f_Q))
        noise = tuning.kappa * noise_at_rest(p, mp, nom, q)
        row: dict[str, Any] = {"f_Q": float(f_Q), "noise": noise, "noise_ok": noise <= tuning.noise_max}
        if row["noise_ok"]:
            the_law = make(float(f_Q), tuning.kappa)
            rows = bench_design.all_margins(p, the_law, bench.points)
            row.update(bench_design.worst_of(rows))
            row["margins_pass"] = margins_pass(rows, bench.points, bench.production.pm_reserve)
            if row["margins_pass"]:
                row["hunting"] = bench_design.hunting(p, the_law, bench.hunting)["sustained"]
        tried.append(row)
        if row.get("margins_pass") and not row.get("hunting"):
            chosen = float(f_Q)
            break
    if chosen is None:  # nothing passes: the smallest candidate, the report says so
        chosen = float(min(tuning.f_Q_candidates))
    the_law, s, kappa_tried = bench_design.lower_until_safe(p, bench, lambda k: make(chosen, k), tuning.kappa)
    prm = the_law.params
    q_src = (
        f"the largest candidate of controllers/params/dob.toml whose noise at rest is within "
        f"{tuning.noise_max:g} N m, that meets the margins at every design point and does not hunt"
    )
    gains = {
        **prod.report["gains"],
        **bench_design.friction_gains(friction),
        "J_c": bench_design.gain(nom.J_c, "kg*m^2", "the design model's rigid column (components reflected)"),
        "B_c": bench_design.gain(nom.B_c, "N*m*s/rad", "the lumped friction's viscous part b"),
        "f_Q": bench_design.gain(prm.q.f_Q, "Hz", q_src if any(r.get("margins_pass") for r in tried)
                                 else "no candidate passed: the smallest"),
        "order": bench_design.gain(prm.q.order, "1", "controllers/params/dob.toml"),
        "h": bench_design.gain(half_window(stage_pole(prm.q.f_Q, prm.q.order, 1.0 / mp.sample_rate),
                                           prm.q.order, 1.0 / mp.sample_rate), "s",
                               "the reversal window's half width: the Q filter's delay and two spreads"),
        "omega_g": bench_design.gain(prm.separation.omega_g, "rad/s", f"{tuning.noise_factor:g} sigma of "
                                     "w_Q's noise, at least one motor-angle count"),
        "kappa": bench_design.gain(prm.separation.kappa, "1",
                                   bench_design.kappa_source(tuning.kappa, kappa_tried)),
        "nu_0": bench_design.gain(tw.nu_0, "N*m", f"{tuning.n_sigma:g} sigma of the twist check's noise, "
                                  f"at least {tuning.nu_floor:g} N m"),
    }  # fmt: skip
    report = {
        "law": "dob", "gains": gains, "friction_data": bench_design.friction_data(data),
        "tuned_on": bench_design.tuned_on(
            "controllers/params/dob.toml (Q order and bandwidth candidates, noise bound, kappa, monitor)"
        ),
        "q_filter_tried": tried, "tunings_tried": kappa_tried, "margins": s,
    }  # fmt: skip
    # the friction it removes at the model's size (rho = 1), as the other laws size the damping
    undamped = bench_design.Design(the_law, prm, report)
    return active_damping.damped(p, bench, undamped, prm.separation.kappa * friction.T_c)


SPEC = LawSpec(
    name="dob",
    title="disturbance observer on the column's nominal inverse model, its friction part fed back",
    param_cls=DOBParams,
    build=dob,
    design=design,
    sensors=SENSORS,
    tuning=Tuning(DOBTuning, bench_design.tuning_path("dob")),
    initial=initial_state,
    counters=(degrade.COUNTER,),
    compensation="separation.kappa",
)


def law(params: DOBParams) -> AssistLaw:
    return SPEC.law(params)
