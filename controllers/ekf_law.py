"""EKF friction compensation: the column's friction and the rack force estimated on the design model.

The estimate is the column estimator's (:mod:`controllers.estimator`: an EKF on the plant's
own components below the torsion bar, every bristle state and the rack force as states,
corrected with the motor angle and current). Per ECU sample::

    est = correct(xc, sensors)                                 T_f, F_r at the corrected estimate
    T_column = T_boost + T_damp + T_ic + T_td + kappa T_f       (production compensators)
    i_tgt = degrade(i(T_column), i_map, r(est))                 blend to the map on a trip
    i_tgt = slewed(i_tgt)                                       the power stage's rate limit
    xc' = predict(est, i_tgt)

The estimated rack force ``F_r`` [N] is an output (road feel, NMPC).

**Safe degradation**: the estimator's innovation with the twist check
(:func:`controllers.estimator.monitor_statistic`) is the statistic of the innovation monitor of
:mod:`controllers.degrade`; once it has tripped the
command blends from the law's to the standard map's (``T_boost + T_damp`` alone) over
``T_blend``, and the command never changes faster than the map's ``di_max`` (the power stage's
current-rate limit; :func:`controllers.standard_map.slewed`).

**Design** (:func:`design`): the production compensators; the estimator's noise from the
sensors (:func:`controllers.estimator.design_noise`); ``kappa`` lowered while the margins fail;
the monitor's bound the chi-square quantile of the tuning's ``monitor.quantile``
(:func:`controllers.estimator.fallback`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

from ceps_ctrl import params as param_sets
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import param
from controllers import active_damping, degrade, estimator, friction_ff, production, standard_map
from controllers import design as bench_design
from controllers.base import SENSOR_CHANNELS, AssistLaw, Estimate, LawSpec, Tuning
from controllers.estimator import EKFNoise, EstimatorDesign, MonitorDesign, MonitorModel
from controllers.production import Compensators, production_terms
from plant import lumped_column
from plant.parameters import CepsParams


@dataclass(frozen=True)
class EKFCompensation:
    kappa: float = param(
        "1", "fraction of the estimated friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )


@dataclass(frozen=True)
class EKFParams:
    map: standard_map.StandardMapParams
    compensators: Compensators
    model: CepsParams
    noise: EKFNoise
    compensation: EKFCompensation
    fallback: degrade.Fallback
    monitor: MonitorModel


@dataclass(frozen=True)
class EKFTuning:
    """The EKF law's design tuning (``controllers/params/ekf.toml``)."""

    kappa: float = param(
        "1", "fraction of the estimated friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
    estimator: EstimatorDesign
    monitor: MonitorDesign


STATES = production.STATES + degrade.STATES + standard_map.SLEW
INPUTS = tuple(s for s in SENSOR_CHANNELS if s.name in estimator.SENSORS)
OUTPUTS = (
    friction_ff.OUTPUTS
    + (
        Signal("T_f_hat", "N*m", "estimated column friction"),
        Signal("F_r_hat", "N", "estimated rack force"),
        Signal("omega_c_hat", "rad/s", "estimated column speed"),
        Signal("theta_c_hat", "rad", "estimated column angle"),
        Signal("nis", "1", "normalised innovation squared of the estimator"),
        Signal("r_sample", "1", "the monitor's statistic of this sample"),
        Signal("i_law", "A", "the law's current before the blend to the map"),
        Signal("i_map", "A", "the standard map's current"),
    )
    + degrade.OUTPUTS
)


def update(xc: Vars, m: Vars, p: EKFParams, Ts: float) -> tuple[dict, dict]:
    """One ECU step (module docstring); ``Ts`` [s] is structural (the estimator is built for it)."""
    t = production_terms(xc, m, p.map, p.compensators)
    est = estimator.correct(xc, m, p.model, p.noise, Ts)
    T_fc = p.compensation.kappa * est.T_f
    i_law = standard_map.command(t.T_column + T_fc, p.map)["i_tgt"]
    i_map = standard_map.command(t.map.T_boost + t.map.T_damp, p.map)["i_tgt"]
    r = estimator.monitor_statistic(est, m, p.monitor, p.model.torsion_bar.k_tb)
    deg, deg_out, i_blend = degrade.step(xc, r, 0.0, i_law, i_map, p.fallback, p.map.di_max, Ts)
    cmd, sent = standard_map.slewed({"i_tgt": i_blend}, xc, p.map)
    i_tgt = cmd["i_tgt"]
    nxt = {**t.nxt, **deg, **sent, **estimator.predict(est, m, i_tgt, p.noise)}
    out = {
        "i_tgt": i_tgt, "T_assist": i_tgt * p.map.n_w * p.map.k_t, **production.term_outputs(t),
        "T_fc": T_fc, "T_f_hat": est.T_f, "F_r_hat": est.F_r, "omega_c_hat": est.omega_c,
        "theta_c_hat": est.theta_c, "nis": est.nis, "r_sample": r, "i_law": i_law, "i_map": i_map, **deg_out,
    }  # fmt: skip
    return nxt, out


def ekf_law(params: EKFParams) -> DiscreteModel:
    """The EKF law as a DiscreteModel (states: the map's, the compensators', the estimator's)."""
    Ts = 1.0 / params.map.sample_rate
    return DiscreteModel(
        name="ekf_law",
        states=STATES + estimator.states(Ts),
        inputs=INPUTS,
        outputs=OUTPUTS,
        param_cls=EKFParams,
        update=partial(update, Ts=Ts),
        Ts=Ts,
        structure={"table": repr(param_sets.array_shape(params.map.boost.T_assist)), "Ts": repr(Ts)},
        concrete=params,
        frozen=tuple(estimator.covariance_names(Ts)),
    )


def initial_state(params: EKFParams) -> dict[str, float]:
    """The estimator's initial state (:func:`controllers.estimator.initial`), the law in command."""
    return {**estimator.initial(1.0 / params.map.sample_rate, params.noise), **degrade.initial()}


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: EKFTuning,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """EKF friction compensation on the design model (module docstring)."""
    prod = production.design(p, bench, None, base)
    mp, comp = prod.params.map, prod.params.compensators
    model = estimator.model_params(p)
    nz = estimator.design_noise(p, mp, tuning.estimator)
    fb, mon = estimator.fallback(tuning.monitor), estimator.monitor_model(p, tuning.monitor)

    def make(kappa: float) -> AssistLaw:
        return SPEC.law(EKFParams(mp, comp, model, nz, EKFCompensation(kappa=kappa), fb, mon))

    the_law, s, tried = bench_design.lower_until_safe(p, bench, make, tuning.kappa)
    gains = {
        **prod.report["gains"],
        **estimator.noise_gains(nz),
        **estimator.monitor_gains(fb, mon, tuning.monitor),
        "kappa": bench_design.gain(
            the_law.params.compensation.kappa, "1", bench_design.kappa_source(tuning.kappa, tried)
        ),
    }
    own = (
        "controllers/params/ekf.toml (kappa; the estimator's noise from the sensors and model errors; "
        "the monitor's quantile and blend time)"
    )
    d = bench_design.Design(the_law, the_law.params, {"law": "ekf", "gains": gains, "tunings_tried": tried,
                                                          "tuned_on": bench_design.tuned_on(own),
                                                          "margins": s})  # fmt: skip
    # the column's Coulomb friction the estimate compensates, as the lumped element's fit books it
    ff = bench.friction_fit
    friction, _ = lumped_column.fit(p, ff.rates, ff.assist, ff.load_rate)
    return active_damping.damped(p, bench, d, the_law.params.compensation.kappa * friction.T_c)


SPEC = LawSpec(
    name="ekf",
    title="EKF on the column estimation model (every bristle and the rack force), friction feedforward",
    param_cls=EKFParams,
    build=ekf_law,
    design=design,
    sensors=estimator.SENSORS,
    tuning=Tuning(EKFTuning, bench_design.tuning_path("ekf")),
    initial=initial_state,
    counters=(degrade.COUNTER,),
    estimates=(Estimate("F_r_hat", "F_load", "N", "rack force"),),
    compensation="compensation.kappa",
)


def law(params: EKFParams) -> AssistLaw:
    return SPEC.law(params)
