"""EKF friction compensation: the column's friction and the rack force estimated on the design model.

The estimate is the column estimator's (:mod:`controllers.estimator`: an EKF on the plant's
own components below the torsion bar, every bristle state and the rack force as states,
corrected with the motor angle and current). Per ECU sample::

    est = correct(xc, sensors)                                 T_f, F_r at the corrected estimate
    T_column = T_boost + T_damp + T_ic + T_td + kappa T_f       (production compensators)
    xc' = predict(est, i_tgt)

The estimated rack force ``F_r`` [N] is an output (road feel, NMPC).

**Design** (:func:`design`): the production compensators; the estimator's noise from the
sensors (:func:`controllers.estimator.design_noise`); ``kappa`` lowered while the margins fail.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

from ceps_ctrl import params as P
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import param
from controllers import active_damping, estimator, friction_ff, production
from controllers import design as bench_design
from controllers import standard_map as SM
from controllers.base import SENSOR_CHANNELS, AssistLaw, Estimate, LawSpec, Tuning
from controllers.estimator import EKFNoise, EstimatorDesign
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
    map: SM.StandardMapParams
    compensators: Compensators
    model: CepsParams
    noise: EKFNoise
    compensation: EKFCompensation


@dataclass(frozen=True)
class EKFTuning:
    """The EKF law's design tuning (``controllers/params/ekf.toml``)."""

    kappa: float = param(
        "1", "fraction of the estimated friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
    estimator: EstimatorDesign


INPUTS = tuple(s for s in SENSOR_CHANNELS if s.name in estimator.SENSORS)
OUTPUTS = friction_ff.OUTPUTS + (
    Signal("T_f_hat", "N*m", "estimated column friction"),
    Signal("F_r_hat", "N", "estimated rack force"),
    Signal("omega_c_hat", "rad/s", "estimated column speed"),
    Signal("theta_c_hat", "rad", "estimated column angle"),
)


def update(xc: Vars, m: Vars, p: EKFParams, Ts: float) -> tuple[dict, dict]:
    """One ECU step (module docstring); ``Ts`` [s] is structural (the estimator is built for it)."""
    t = production_terms(xc, m, p.map, p.compensators)
    est = estimator.correct(xc, m, p.model, p.noise, Ts)
    T_fc = p.compensation.kappa * est.T_f
    cmd, sent = SM.slewed(SM.command(t.T_column + T_fc, p.map), xc, p.map)
    nxt = {**t.nxt, **sent, **estimator.predict(est, m, cmd["i_tgt"], p.noise)}
    out = {
        **cmd, **production.term_outputs(t), "T_fc": T_fc, "T_f_hat": est.T_f, "F_r_hat": est.F_r,
        "omega_c_hat": est.omega_c, "theta_c_hat": est.theta_c,
    }  # fmt: skip
    return nxt, out


def ekf_law(params: EKFParams) -> DiscreteModel:
    """The EKF law as a DiscreteModel (states: the map's, the compensators', the estimator's)."""
    Ts = 1.0 / params.map.sample_rate
    return DiscreteModel(
        name="ekf_law",
        states=production.STATES + SM.SLEW + estimator.states(Ts),
        inputs=INPUTS,
        outputs=OUTPUTS,
        param_cls=EKFParams,
        update=partial(update, Ts=Ts),
        Ts=Ts,
        structure={"table": repr(P.array_shape(params.map.boost.T_assist)), "Ts": repr(Ts)},
        concrete=params,
        frozen=tuple(estimator.covariance_names(Ts)),
    )


def initial_state(params: EKFParams) -> dict[str, float]:
    """The estimator's initial state (:func:`controllers.estimator.initial`)."""
    return estimator.initial(1.0 / params.map.sample_rate, params.noise)


def design(
    p: Any, bench: bench_design.DesignOptions, tuning: EKFTuning, base: SM.StandardMapParams | None = None
) -> bench_design.Design:
    """EKF friction compensation on the design model (module docstring)."""
    prod = production.design(p, bench, None, base)
    mp, comp = prod.params.map, prod.params.compensators
    model = estimator.model_params(p)
    nz = estimator.design_noise(p, mp, tuning.estimator)

    def make(kappa: float) -> AssistLaw:
        return SPEC.law(EKFParams(mp, comp, model, nz, EKFCompensation(kappa=kappa)))

    the_law, s, tried = bench_design.lower_until_safe(p, bench, make, tuning.kappa)
    gains = {
        **prod.report["gains"],
        **estimator.noise_gains(nz),
        "kappa": bench_design.gain(
            the_law.params.compensation.kappa, "1", bench_design.kappa_source(tuning.kappa, tried)
        ),
    }
    own = "controllers/params/ekf.toml (kappa; the estimator's noise from the sensors and model errors)"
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
    estimates=(Estimate("F_r_hat", "F_load", "N", "rack force"),),
    compensation="compensation.kappa",
)


def law(params: EKFParams) -> AssistLaw:
    return SPEC.law(params)
