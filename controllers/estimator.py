"""The column estimator: one EKF block that the estimator-based laws compose.

The estimator is an :class:`ceps_ctrl.ekf.ExtendedKalman` on the column estimation model
(:func:`plant.ceps.estimation_model`: the plant's own components below the torsion bar,
stiff couplings rigid, current loop as its lag, every LuGre contact with its bristle
state), driven by the measured torsion-bar torque and by the law's own current target,
with the rack force ``F_ld`` augmented as a random-walk state. It measures the motor
angle and the motor current. A law's ECU step uses it in two halves::

    est = correct(xc, m, model, noise)          xa, P corrected with y = [theta_m_s, i_m_s]
          est.T_f = T_tb + r_m k_t i_m - r_r F_r - J_c omega_ww'(xa)    friction at the column [N m]
          est.nis = nu' S^-1 nu                 the normalised innovation squared [1]
    ... the law decides its current i_tgt from est ...
    nxt = predict(est, m, i_tgt, model, noise)  xa, P predicted over T_s with i_tgt applied

``r_m``, ``r_r`` are the motor's and the rack's ratios to the column and ``J_c`` the rigid
column's inertia (the design model's mechanism), so ``T_f`` is exactly the sum of the
model's friction forces on the column (its own torque balance). The estimator's plant
parameters are the design set with the rack port's spring and damper removed
(:func:`model_params`): the rack force is what it estimates.

The **innovation** of the correction (:func:`innovation`) is what the measurement says the
prediction missed: ``nu = y - h_y(xa, u)`` with the predicted estimate, its covariance ``S = H P H'
+ diag(r)`` (``H = dh_y/dxa``) and the normalised innovation squared ``nis = nu' S^-1 nu``, which
is chi-square distributed with ``len(MEASURED)`` degrees of freedom while the filter is consistent
with the plant; a law's monitor (:mod:`controllers.degrade`) watches it.

The noise is designed from the sensors (:func:`design_noise`, :class:`EstimatorDesign`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca

from ceps_ctrl import params as param_sets
from ceps_ctrl.ekf import ExtendedKalman, full
from ceps_ctrl.model import Signal, Vars
from ceps_ctrl.params import param
from ceps_ctrl.sparse_lu import factor
from controllers import degrade
from controllers.standard_map import StandardMapParams
from plant.ceps import estimation_model
from plant.lumped_column import column_inertia
from plant.parameters import CepsParams

MEASURED = ("theta_m", "i_m")
AUGMENTED = ("F_ld",)
SENSORS = ("T_tb_s", "i_m_s", "theta_m_s", "theta_sw_s", "v_veh_s")


@dataclass(frozen=True)
class EKFNoise:
    """Noise variances of the EKF (per measurement [unit^2]; intensities [unit^2/s])."""

    r_theta_m: float = param("rad^2", "motor-angle measurement variance", gt=0, typical=(1e-14, 1e-2))
    r_i_m: float = param("A^2", "current measurement variance", gt=0, typical=(1e-8, 10.0))
    q_theta: float = param("rad^2/s", "column-angle process intensity", ge=0, typical=(0.0, 1e-2))
    q_omega: float = param(
        "rad^2/s^3", "column-speed process intensity (torque model error)", ge=0, typical=(0.0, 1e6)
    )
    q_i: float = param("A^2/s", "current process intensity", ge=0, typical=(0.0, 1e6))
    q_bristle: float = param("m^2/s", "bristle-state process intensity", ge=0, typical=(0.0, 1e-6))
    q_F: float = param("N^2/s", "rack-force random-walk intensity", gt=0, typical=(1.0, 1e10))
    P0_theta: float = param("rad^2", "initial column-angle variance", gt=0, typical=(1e-8, 1e4))
    P0_omega: float = param("rad^2/s^2", "initial column-speed variance", gt=0, typical=(1e-8, 1e4))
    P0_F: float = param("N^2", "initial rack-force variance", gt=0, typical=(1.0, 1e8))


@dataclass(frozen=True)
class EstimatorDesign:
    """What the estimator's noise is designed from (:func:`design_noise`)."""

    theta_floor: float = param(
        "rad", "motor-angle noise floor (1 sigma) when the sensor is ideal", gt=0, typical=(1e-7, 1e-2)
    )
    current_floor: float = param(
        "A", "current noise floor (1 sigma) when the sensor is ideal", gt=0, typical=(1e-4, 3.0)
    )
    torque_error: float = param(
        "N*m", "torque-balance model error per sample (1 sigma)", gt=0, typical=(1e-3, 5.0)
    )
    current_rate_error: float = param(
        "A/s", "current-lag model error rate (1 sigma)", ge=0, typical=(0.0, 1e5)
    )
    rack_force_rate: float = param(
        "N/s", "rack-force rate the estimate must follow (1 sigma)", gt=0, typical=(10.0, 1e6)
    )
    theta0: float = param("rad", "initial column-angle uncertainty (1 sigma)", gt=0, typical=(1e-4, 100.0))
    omega0: float = param("rad/s", "initial column-speed uncertainty (1 sigma)", gt=0, typical=(1e-4, 100.0))
    F0: float = param("N", "initial rack-force uncertainty (1 sigma)", gt=0, typical=(1.0, 1e4))


def bristle_bounds(p: CepsParams) -> dict[str, tuple[Any, Any]]:
    """Each bristle state's physical range ``+-mu_ba / sigma0`` [m] (the presliding limit)."""
    out = {}
    for c in estimation_model("lag").mechanism.contacts:
        f = c.params(p)
        out[c.state] = (-f.mu_ba / f.sigma0, f.mu_ba / f.sigma0)
    return out


@cache
def ekf(Ts: float) -> ExtendedKalman:
    """The EKF of the module docstring at sample period ``Ts`` [s] (built once per period)."""
    return ExtendedKalman(estimation_model("lag"), MEASURED, AUGMENTED, Ts, bristle_bounds)


def mean_names(Ts: float) -> list[str]:
    """The law-state names of the estimate's mean, ``xh_<state>``."""
    return [f"xh_{n}" for n in ekf(Ts).state_names]


def covariance_names(Ts: float) -> list[str]:
    """The law-state names of the covariance's upper triangle, ``P_<a>__<b>`` (frozen in linearisations)."""
    return ekf(Ts).p_names()


def states(Ts: float) -> tuple[Signal, ...]:
    """The law states the block adds: the estimate's mean (with its units), then the covariance."""
    ek = ekf(Ts)
    units = {s.name: s.unit for s in ek.states}
    out = tuple(Signal(f"xh_{n}", units[n], f"EKF estimate of {n}") for n in ek.state_names)
    return out + tuple(
        Signal(n, "1", "EKF covariance entry (product of the two states' units)") for n in ek.p_names()
    )


def initial(Ts: float, nz: EKFNoise) -> dict[str, float]:
    """The estimate starts at rest at zero angle with the initial variances of :class:`EKFNoise`."""
    var = {"theta_ww": nz.P0_theta, "omega_ww": nz.P0_omega, "F_ld": nz.P0_F}
    return {f"P_{n}__{n}": var[n] for n in ekf(Ts).state_names if n in var}


def noise_vectors(ek: ExtendedKalman, nz: EKFNoise) -> tuple[list[Any], list[Any]]:
    """``(r, q)`` of the EKF in its measurement and state order."""
    per_state = {"theta_ww": nz.q_theta, "omega_ww": nz.q_omega, "i_m": nz.q_i, "F_ld": nz.q_F}
    return [nz.r_theta_m, nz.r_i_m], [per_state.get(n, nz.q_bristle) for n in ek.state_names]


def model_params(p: CepsParams) -> CepsParams:
    """The estimator's plant parameters: ``p`` without the rack port's spring and damper."""
    return param_sets.replace(p, **{"rack_port.k_ld": 0.0, "rack_port.c_ld": 0.0})


def design_noise(p: CepsParams, mp: StandardMapParams, d: EstimatorDesign) -> EKFNoise:
    """The EKF's noise from the sensors and the design options.

    Measurement variances: the sensor's noise plus its quantisation ``q^2/12``, at least
    the floor squared. Per-sample process errors ``s`` become intensities ``s^2 / T_s`` with
    ``s`` the speed change a torque error makes in a sample, ``torque_error T_s / J_c``; the
    current change ``current_rate_error T_s``; the rack-force change ``rack_force_rate T_s``;
    the bristle change ``v_eps T_s``.
    """
    Ts = 1.0 / mp.sample_rate
    J_c = column_inertia(p)

    def var(s: Any, floor: float) -> float:
        return max(s.noise_std**2 + s.quant**2 / 12.0, floor**2)

    def q(step: float) -> float:
        return step**2 / Ts

    return EKFNoise(
        r_theta_m=var(p.sensors.theta_m, d.theta_floor), r_i_m=var(p.sensors.i_m, d.current_floor),
        q_theta=0.0, q_omega=q(d.torque_error * Ts / J_c), q_i=q(d.current_rate_error * Ts),
        q_bristle=q(p.numerics.v_eps * Ts), q_F=q(d.rack_force_rate * Ts),
        P0_theta=d.theta0**2, P0_omega=d.omega0**2, P0_F=d.F0**2,
    )  # fmt: skip


def noise_gains(nz: EKFNoise) -> dict[str, Any]:
    """Report entries of the designed noise (value, unit, source)."""
    from controllers.design import gain

    return {
        "r_theta_m": gain(nz.r_theta_m, "rad^2", "sensor noise + quantisation, at least the floor"),
        "r_i_m": gain(nz.r_i_m, "A^2", "sensor noise + quantisation, at least the floor"),
        "q_omega": gain(nz.q_omega, "rad^2/s^3", "(torque_error T_s / J_c)^2 / T_s"),
        "q_F": gain(nz.q_F, "N^2/s", "(rack_force_rate T_s)^2 / T_s"),
    }


@dataclass(frozen=True)
class MonitorModel:
    """What the innovation monitor allows the estimate besides its own covariance (module docstring
    of :func:`monitor_statistic`)."""

    theta_m_error: float = param("rad", "motor-angle prediction error the model may make (1 sigma)", gt=0)
    i_m_error: float = param("A", "current prediction error the model may make (1 sigma)", gt=0)
    twist_floor: float = param("rad", "the twist check's noise (1 sigma): steering-angle sensor", gt=0)
    twist_error: float = param("rad", "the twist check's model error (1 sigma): column compliance", gt=0)
    twist_gain_error: float = param(
        "1", "the twist check's relative error: torsion-bar stiffness and torque-sensor gain", ge=0, lt=1
    )


MONITORED = MEASURED + ("twist",)  # the monitor's statistic: the estimator's measurements and the twist check


@dataclass(frozen=True)
class MonitorDesign:
    """What a law's innovation monitor and fallback are designed from (:func:`fallback`,
    :func:`monitor_model`)."""

    quantile: float = param(
        "1", "probability of the chi-square quantile the low-passed statistic trips at", gt=0.5, lt=1,
    )
    f_monitor: float = param("Hz", "cut-off of the monitor's low-pass", gt=0, typical=(0.1, 100.0))
    T_blend: float = param("s", "time of a full blend from the law to the map", gt=0, typical=(1e-3, 2.0))
    i_eps: float = param(
        "A", "current difference below which the blend runs at its declared time", gt=0, typical=(1e-3, 1.0)
    )
    theta_m_error: float = param("rad", "motor-angle prediction error the model may make (1 sigma)", gt=0)
    i_m_error: float = param("A", "current prediction error the model may make (1 sigma)", gt=0)
    twist_error: float = param("rad", "the twist check's model error (1 sigma)", gt=0)
    twist_gain_error: float = param("1", "the twist check's relative error", ge=0, lt=1)


def fallback(d: MonitorDesign) -> degrade.Fallback:
    """The monitor's bound and the blend (:class:`controllers.degrade.Fallback`): ``r_max`` the
    ``quantile`` of the chi-square distribution with ``len(MONITORED)`` degrees of freedom, the
    distribution of one sample's statistic while the estimate is consistent with the plant. The
    low-passed statistic of a consistent estimate has the same mean and a smaller spread, so it
    crosses that quantile less often than one sample does."""
    from scipy.stats import chi2

    r_max = float(chi2.ppf(d.quantile, len(MONITORED)))
    return degrade.Fallback(r_max=r_max, f_monitor=d.f_monitor, T_blend=d.T_blend, i_eps=d.i_eps)


def monitor_model(p: CepsParams, d: MonitorDesign) -> MonitorModel:
    """The monitor's allowances: the design's model errors, the twist check's noise the steering-angle
    sensor's (its noise and quantisation ``q^2 / 12``, at least a tenth of the allowed model error)."""
    s = p.sensors.theta_sw
    floor = max(math.sqrt(s.noise_std**2 + s.quant**2 / 12.0), 0.1 * d.twist_error)
    return MonitorModel(theta_m_error=d.theta_m_error, i_m_error=d.i_m_error, twist_floor=floor,
                        twist_error=d.twist_error, twist_gain_error=d.twist_gain_error)  # fmt: skip


def monitor_statistic(est: Estimate, m: Vars, mon: MonitorModel, k_tb: Any) -> Any:
    """The monitor's statistic [1] (chi-square with ``len(MONITORED)`` degrees of freedom while the
    estimate and the sensors agree with the plant)::

        r = nu' (S + diag(theta_m_error^2, i_m_error^2))^-1 nu + e^2 / s^2
        e = theta_sw_s - theta_ww - T_tb_s / k_tb                     twist check [rad]
        s^2 = twist_floor^2 + twist_error^2 + (twist_gain_error T_tb_s / k_tb)^2

    The first term is the estimator's normalised innovation squared with the model's own prediction
    error allowed beside its covariance (a friction model misses a breakaway by more than its
    covariance says); the second checks the torque sensor against the steering-angle sensor and the
    column estimate through the torsion bar (the estimator takes the torque as known, so its
    innovation does not see a stuck or offset torque sensor)."""
    a = est.S_u[0] + mon.theta_m_error**2
    b = est.S_u[1]
    c = est.S_u[2] + mon.i_m_error**2
    n0, n1 = est.nu[0], est.nu[1]
    nis = (c * n0 * n0 - 2.0 * b * n0 * n1 + a * n1 * n1) / (a * c - b * b)
    e = m.theta_sw_s - est.theta_c - m.T_tb_s / k_tb
    s2 = mon.twist_floor**2 + mon.twist_error**2 + (mon.twist_gain_error * m.T_tb_s / k_tb) ** 2
    return nis + e * e / s2


def monitor_gains(fb: degrade.Fallback, mon: MonitorModel, d: MonitorDesign) -> dict[str, Any]:
    """Report entries of the monitor's bound, its allowances and the blend."""
    from controllers.design import gain

    src = "tuning monitor."
    return {
        "r_max": gain(fb.r_max, "1", f"chi-square quantile {d.quantile:g} of {len(MONITORED)} degrees of "
                                      "freedom (motor angle, current, twist check)"),
        "f_monitor": gain(fb.f_monitor, "Hz", src + "f_monitor"),
        "T_blend": gain(fb.T_blend, "s", src + "T_blend"),
        "theta_m_error": gain(mon.theta_m_error, "rad", src + "theta_m_error"),
        "i_m_error": gain(mon.i_m_error, "A", src + "i_m_error"),
        "twist_floor": gain(mon.twist_floor, "rad", "steering-angle sensor noise + quantisation"),
        "twist_error": gain(mon.twist_error, "rad", src + "twist_error"),
    }  # fmt: skip


@dataclass(frozen=True)
class Estimate:
    """The corrected estimate of one ECU sample (SI units of the states; see the module docstring)."""

    xa: Any  # corrected mean, estimator state order
    Pu: Any  # corrected covariance, upper triangle
    T_f: Any  # column friction [N m]
    F_r: Any  # rack force [N]
    theta_c: Any  # column angle [rad]
    omega_c: Any  # column speed [rad/s]
    i_m: Any  # motor current [A]
    model_vector: Any  # the estimator's plant parameter vector
    Ts: float
    nu: Any = None  # innovation, measurement order [rad, A]
    S_u: Any = None  # its covariance's upper triangle [rad^2, rad A, A^2]
    nis: Any = None  # normalised innovation squared [1]


def _known(ek: ExtendedKalman, m: Vars, i_tgt: Any) -> Any:
    return ca.vertcat(
        *[m.T_tb_s if k == "T_tb" else (m.v_veh_s if k == "v_veh" else i_tgt) for k in ek.known]
    )


def correct(xc: Vars, m: Vars, model: CepsParams, nz: EKFNoise, Ts: float) -> Estimate:
    """The correction half of the ECU step (module docstring); ``Ts`` [s] structural."""
    ek = ekf(Ts)
    xa = ca.vertcat(*[xc[n] for n in mean_names(Ts)])
    Pu = ca.vertcat(*[xc[n] for n in covariance_names(Ts)])
    pv = ca.vertcat(*param_sets.flatten(model))
    r, _ = noise_vectors(ek, nz)
    u = _known(ek, m, 0.0)  # the measured outputs do not depend on the current target
    y = ca.vertcat(m.theta_m_s, m.i_m_s)
    xa_c, Pu_c = ek.correct(xa, Pu, u, y, pv, ca.vertcat(*r))
    nu, S_u, nis = innovation_fn(Ts)(xa, Pu, u, y, pv, ca.vertcat(*r))
    T_f, F_r = column_friction(ek, xa_c, u, model, pv)
    th, om, i = (xa_c[ek.index(n)] for n in ("theta_ww", "omega_ww", "i_m"))
    return Estimate(xa_c, Pu_c, T_f, F_r, th, om, i, pv, Ts, nu, S_u, nis)


@cache
def innovation_fn(Ts: float) -> ca.Function:
    """``(xa, Pu, u, y, p, r) -> (nu, S_u, nis)``: the innovation of the correction at the predicted
    estimate ``xa``, ``Pu`` (module docstring): ``nu = y - h_y(xa, u)`` [rad, A], the upper triangle
    of ``S = H P H' + diag(r)`` and ``nis = nu' S^-1 nu`` [1]."""
    ek = ekf(Ts)
    m, nx = ek.model, ek.model.nx
    xa, Pu = ca.SX.sym("xa", ek.n), ca.SX.sym("Pu", ek.n * (ek.n + 1) // 2)
    u, y = ca.SX.sym("u", len(ek.known)), ca.SX.sym("y", len(ek.measured))
    p, r = ca.SX.sym("p", len(m.param_names)), ca.SX.sym("r", len(ek.measured))
    yy = m.h(xa[:nx], ek.u_full(xa, u), p)
    hy = ca.vertcat(*[yy[m.index("output", k)] for k in ek.measured])
    H = ca.jacobian(hy, xa)
    S = ca.mtimes([H, full(Pu, ek.n), H.T]) + ca.diag(r)
    nu = y - hy
    nis = ca.dot(nu, factor(S).solve(nu))  # S is positive definite: LU without pivoting holds
    S_u = ca.vertcat(*[S[i, j] for i in range(S.size1()) for j in range(i, S.size1())])
    return ca.Function("estimator_innovation", [xa, Pu, u, y, p, r], [nu, S_u, nis],
                       ["xa", "Pu", "u", "y", "p", "r"], ["nu", "S_u", "nis"])  # fmt: skip


def predict(est: Estimate, m: Vars, i_tgt: Any, nz: EKFNoise) -> dict[str, Any]:
    """The prediction half of the ECU step with ``i_tgt`` [A] applied: the next law-state entries."""
    ek = ekf(est.Ts)
    _, q = noise_vectors(ek, nz)
    xa_p, Pu_p = ek.predict(est.xa, est.Pu, _known(ek, m, i_tgt), est.model_vector, ca.vertcat(*q))
    nxt = {n: xa_p[i] for i, n in enumerate(mean_names(est.Ts))}
    nxt.update({n: Pu_p[i] for i, n in enumerate(covariance_names(est.Ts))})
    return nxt


def column_friction(ek: ExtendedKalman, xa: Any, u: Any, pm: CepsParams, pv: Any) -> tuple[Any, Any]:
    """``(T_f [N m], F_r [N])`` at the estimated state (module docstring)."""
    m = ek.model
    nx = m.nx
    uf = ek.u_full(xa, u)
    acc = m.f(xa[:nx], uf, pv)[m.index("state", "omega_ww")]
    T_m = m.h(xa[:nx], uf, pv)[m.index("output", "T_m")]
    r = m.mechanism.ratios(pm)
    J = m.mechanism.reflected_inertia("ww", pm)
    F_r = xa[ek.index("F_ld")]
    T_tb = u[ek.known.index("T_tb")]
    return T_tb + r["m"] * T_m - r["r"] * F_r - J * acc, F_r
