"""Static friction feedforward: Coulomb, Stribeck, viscous friction and the worm's power-flow-dependent loss.

The law compensates a fraction of the lumped column friction's static curve
(:mod:`plant.lumped_column`: fitted to the design model, the worm a lossy gear) from the column speed
``w = omega_m / n_w`` (the map's filtered motor speed), the sign smoothed as ``tanh(w / w_0)``
so that speed noise at standstill does not make it chatter::

    s    = tanh(w / w_0)
    T_fc = kappa (s (g(w) + L(T_a, w, s)) + b w)
    T_column + T_fc,   T_column = T_boost + T_damp + T_ic + T_td         (production compensators)

with ``L`` the worm's lossy-gear load part (:func:`plant.lumped_column.gear_loss`): the loss of the
torque ``T_a`` the worm transmits, with the forward coefficient while the motor drives the column
(``T_a w > 0``) and the backward one while the column back-drives the motor, the power flow's sign
and the clip smooth of width ``w_0 T_c``. ``T_a`` is the motor's whole torque, the compensation's
own included (:func:`plant.lumped_column.transmitted_torque`, ``T_a = T_column + kappa (s g + b w) +
kappa s L(T_a)``, limited to the map's ``T_max``).

**Design** (:func:`design`): the friction fit on the design model; the sign's smoothing speed
``w_0`` is the smallest candidate (not below ``noise_factor`` times the column-speed noise of the
motor-angle difference, :func:`speed_noise`) whose margins hold and that does not hunt on the
design model, times the tuning's factor; then ``kappa`` is lowered while the margins fail
(:func:`controllers.design.lower_until_safe`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ceps_ctrl import ops
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import array_param, param
from ceps_ctrl.smooth import sat
from controllers import active_damping, production, standard_map
from controllers import design as bench_design
from controllers.base import AssistLaw, LawSpec, Tuning
from controllers.production import Compensators, production_terms
from plant import lumped_column
from plant.lumped_column import ColumnFriction

OUTPUTS = production.OUTPUTS + (Signal("T_fc", "N*m", "friction compensation at the column"),)


@dataclass(frozen=True)
class StaticCompensation:
    kappa: float = param("1", "fraction of the friction compensated", ge=0, le=1.5, typical=(0.0, 1.0))
    omega_0: float = param(
        "rad/s", "column speed of the smoothed sign tanh(w / w_0)", gt=0, typical=(1e-3, 1.0)
    )


@dataclass(frozen=True)
class StaticFFParams:
    map: standard_map.StandardMapParams
    compensators: Compensators
    friction: ColumnFriction
    compensation: StaticCompensation


@dataclass(frozen=True)
class StaticTuning:
    """The static law's design tuning (``controllers/params/static.toml``)."""

    kappa: float = param("1", "fraction of the fitted friction compensated", ge=0, le=1.5, typical=(0.0, 1.0))
    omega_0_min: float = param(
        "rad/s", "smallest column speed of the smoothed sign", gt=0, typical=(1e-4, 0.5)
    )
    noise_factor: float = param(
        "1", "the sign's speed in units of the column-speed noise", gt=0, typical=(1.0, 20.0)
    )
    omega_0_candidates: tuple = array_param(
        "rad/s", "sign smoothing speeds tried from the smallest until the law does not hunt", gt=0
    )
    smoothing_factor: float = param(
        "1",
        "robustness factor on the first candidate without hunting (the design model's hunting "
        "boundary lies below the full plant's)",
        ge=1,
        typical=(1.0, 5.0),
    )


def update(xc: Vars, m: Vars, p: StaticFFParams) -> tuple[dict, dict]:
    """One ECU step (module docstring)."""
    t = production_terms(xc, m, p.map, p.compensators)
    f, c = p.friction, p.compensation
    w = t.map.omega_m / p.map.n_w
    s, eps = ops.tanh(w / c.omega_0), c.omega_0 * f.T_c
    T_rest = t.T_column + c.kappa * (s * lumped_column.stribeck(w, f) + f.b * w)
    T_a = sat(lumped_column.transmitted_torque(T_rest, s, w, c.kappa, f.gear, eps), -p.map.T_max, p.map.T_max)
    T_fc = c.kappa * lumped_column.steady_torque(w, T_a, f, eps, s)
    out = {**standard_map.command(t.T_column + T_fc, p.map), **production.term_outputs(t), "T_fc": T_fc}
    out, sent = standard_map.slewed(out, xc, p.map)
    return {**t.nxt, **sent}, out


def static_ff(params: StaticFFParams) -> DiscreteModel:
    return standard_map.map_law_model(
        "static_ff",
        production.STATES + standard_map.SLEW,
        OUTPUTS,
        StaticFFParams,
        update,
        params.map,
        params,
    )


def speed_noise(p: Any, mp: standard_map.StandardMapParams) -> float:
    """Column-speed noise of the map's filtered motor-angle difference [rad/s] (1 sigma).

    White angle noise ``sigma`` (noise plus quantisation ``q^2 / 12``) differenced over
    ``T_s`` and low-passed with ``l = 1 - exp(-2 pi f_lp T_s)`` has the variance
    ``2 sigma^2 / T_s^2 * l / (2 - l)`` (first-order filter of white noise), at the column
    divided by ``n_w``.
    """
    s = p.sensors.theta_m
    sigma2 = s.noise_std**2 + s.quant**2 / 12.0
    Ts = 1.0 / mp.sample_rate
    lam = standard_map.first_order_gain(mp.damping.f_lp, Ts)
    return math.sqrt(2.0 * sigma2 / Ts**2 * lam / (2.0 - lam)) / mp.n_w


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: StaticTuning,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """Static Coulomb/Stribeck/load feedforward (module docstring)."""
    prod, friction, data = production.compensating_base(p, bench, base)
    mp, comp = prod.params.map, prod.params.compensators
    d = tuning
    w_noise = max(d.omega_0_min, d.noise_factor * speed_noise(p, mp))

    def make(kappa: float, w0: float) -> AssistLaw:
        return SPEC.law(StaticFFParams(mp, comp, friction, StaticCompensation(kappa=kappa, omega_0=w0)))

    cands = tuple(sorted({w_noise, *(w for w in d.omega_0_candidates if w > w_noise)}))
    _, w0, smooth_tried = bench_design.smoothest_needed(
        p, bench, lambda w: make(d.kappa, w), cands, d.smoothing_factor
    )
    the_law, s, tried = bench_design.lower_until_safe(p, bench, lambda k: make(k, w0), d.kappa)
    gains = {
        **prod.report["gains"],
        **bench_design.friction_gains(friction),
        "kappa": bench_design.gain(
            the_law.params.compensation.kappa, "1", bench_design.kappa_source(d.kappa, tried)
        ),
        "omega_0": bench_design.gain(
            w0, "rad/s",
            f"{d.smoothing_factor:g} x the smallest candidate without hunting on the "
            f"{bench.hunting.model} design model, from max(omega_0_min, {d.noise_factor:g} x column-speed "
            "noise) up",
        ),
    }  # fmt: skip
    report = {
        "law": "static", "gains": gains, "friction_data": bench_design.friction_data(data),
        "tuned_on": bench_design.tuned_on("controllers/params/static.toml (kappa, the sign's smoothing)"),
        "smoothing": "sign smoothing speed omega_0 [rad/s]", "smoothing_tried": smooth_tried,
        "tunings_tried": tried, "margins": s,
    }  # fmt: skip
    kappa = the_law.params.compensation.kappa
    undamped = bench_design.Design(the_law, the_law.params, report)
    return active_damping.damped(p, bench, undamped, kappa * friction.T_c)


SPEC = LawSpec(
    name="static",
    title="static Coulomb, Stribeck, viscous and power-flow-dependent worm friction feedforward",
    param_cls=StaticFFParams,
    build=static_ff,
    design=design,
    sensors=tuple(s.name for s in standard_map.INPUTS),
    tuning=Tuning(StaticTuning, bench_design.tuning_path("static")),
    compensation="compensation.kappa",
)


def law(params: StaticFFParams) -> AssistLaw:
    return SPEC.law(params)
