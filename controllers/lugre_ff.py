"""LuGre model-based friction feedforward: the bristle state integrated open loop (law ``lugre-ff``).

The column path's friction is the lumped LuGre element at the column in torque form
(:mod:`plant.lumped_column`, the worm a lossy gear), its bristle state ``z`` [rad] integrated from
the column speed estimated from the motor angle, ``w = omega_m / n_w``; nothing measured corrects
it (the corrected observer is the law ``lugre``, :mod:`controllers.lugre_observer`). Per ECU
sample, with ``w`` held over ``T_s`` the bristle update is exact
(:func:`plant.lumped_column.bristle_step`, unconditionally stable)::

    z[k+1] = z_ss + (z[k] - z_ss) exp(-sigma0 |w| T_s / g(w)),   z_ss = g(w) sign(w) / sigma0
    z'     = (z[k+1] - z[k]) / T_s
    zeta   = sigma0 z[k+1] / g(w)
    T_f    = sigma0 z[k+1] + sigma1(w) z' + b w + L(T_a, w, zeta) zeta

with ``L`` the worm's loss at the torque ``T_a`` the motor transmits (the compensation's own share
in it, :func:`observed_friction`) for the power flow the bristle's deflection says, so that in
steady sliding ``T_f`` is exactly the static curve of :mod:`controllers.friction_ff`. The law adds
``T_fc = kappa T_f`` to the column command of the production compensators. In steady sliding ``z``
converges to its steady value with the time constant ``g / (sigma0 |w|)`` from any initial state.

**Design** (:func:`design`): the friction fit on the design model; the observer's presliding
angle starts at the plant's (``T_s`` over the contacts' presliding springs at the column) and
grows through the tuning's candidates until the law does not hunt on the design model; then
``kappa`` is lowered while the margins fail.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import array_param, param
from ceps_ctrl.smooth import sat
from controllers import active_damping, friction_ff, production, standard_map
from controllers import design as bench_design
from controllers.base import AssistLaw, Convergence, LawSpec, Tuning
from controllers.production import Compensators, production_terms
from plant import lumped_column
from plant.friction import scale_friction
from plant.lumped_column import ColumnFriction, Presliding

STATES = (
    production.STATES
    + (Signal("z", "rad", "observed lumped bristle state at the column"),)
    + standard_map.SLEW
)
OUTPUTS = friction_ff.OUTPUTS + (Signal("T_f_hat", "N*m", "observed column friction"),)


@dataclass(frozen=True)
class LuGreCompensation:
    kappa: float = param(
        "1", "fraction of the observed friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
    load_eps: float = param("N*m", "smoothing width of the load term's clip", gt=0, typical=(1e-3, 1.0))


@dataclass(frozen=True)
class LuGreParams:
    map: standard_map.StandardMapParams
    compensators: Compensators
    friction: ColumnFriction
    presliding: Presliding
    compensation: LuGreCompensation


@dataclass(frozen=True)
class LuGreTuning:
    """The open-loop LuGre law's design tuning (``controllers/params/lugre-ff.toml``)."""

    kappa: float = param(
        "1", "fraction of the observed friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
    zeta: float = param(
        "1", "damping ratio of the presliding spring on the column inertia", ge=0, typical=(0.1, 2.0)
    )
    load_eps: float = param("N*m", "smoothing width of the load term's clip", gt=0, typical=(1e-3, 1.0))
    theta_pre_candidates: tuple = array_param(
        "rad", "presliding angles T_s / sigma0 tried from the plant's up until the law does not hunt", gt=0
    )
    smoothing_factor: float = param(
        "1",
        "robustness factor on the first candidate without hunting (the design model's hunting "
        "boundary lies below the full plant's)",
        ge=1,
        typical=(1.0, 5.0),
    )


def update(xc: Vars, m: Vars, p: LuGreParams) -> tuple[dict, dict]:
    """One ECU step (module docstring)."""
    t = production_terms(xc, m, p.map, p.compensators)
    Ts = 1.0 / p.map.sample_rate
    f, pre, c = p.friction, p.presliding, p.compensation
    w = t.map.omega_m / p.map.n_w
    z_next = lumped_column.bristle_step(xc.z, w, Ts, f, pre)
    T_f = observed_friction(z_next, (z_next - xc.z) / Ts, w, t.T_column, f, pre, c, p.map)
    T_fc = c.kappa * T_f
    out = {
        **standard_map.command(t.T_column + T_fc, p.map),
        **production.term_outputs(t),
        "T_fc": T_fc,
        "T_f_hat": T_f,
    }
    out, sent = standard_map.slewed(out, xc, p.map)
    return {**t.nxt, "z": z_next, **sent}, out


def observed_friction(
    z: Any,
    z_rate: Any,
    w: Any,
    T_column: Any,
    f: ColumnFriction,
    pre: Presliding,
    c: LuGreCompensation,
    mp: standard_map.StandardMapParams,
) -> Any:
    """``T_f`` [N m] of the bristle state ``z`` [rad] moving at ``z_rate`` [rad/s] at the column speed
    ``w`` [rad/s] (module docstring), the worm's load part at the torque the motor transmits with the
    compensation's own share in it (:func:`plant.lumped_column.transmitted_torque` on ``T_column + kappa
    (sigma0 z + sigma1 z' + b w)``, limited to ``T_max``)."""
    T_b = lumped_column.bristle_torque(z, z_rate, w, f, pre)
    zeta = lumped_column.deflection(z, w, f, pre)
    T_a = lumped_column.transmitted_torque(T_column + c.kappa * T_b, zeta, w, c.kappa, f.gear, c.load_eps)
    return lumped_column.torque(z, z_rate, w, sat(T_a, -mp.T_max, mp.T_max), f, pre, c.load_eps)


def lugre_ff(params: LuGreParams) -> DiscreteModel:
    return standard_map.map_law_model("lugre_ff", STATES, OUTPUTS, LuGreParams, update, params.map, params)


def presliding_search(
    p: Any,
    bench: bench_design.DesignOptions,
    d: LuGreTuning,
    friction: ColumnFriction,
    make: Callable[[Presliding], AssistLaw],
    friction_low: float | None = None,
) -> tuple[Presliding, float, float, list[dict[str, Any]]]:
    """The observer's presliding element (module docstring): from the plant's presliding angle (``T_s``
    over the contacts' springs at the column) up through the tuning's candidates, the first whose
    law ``make(pre)`` holds its margins and does not hunt on the design model
    (:func:`controllers.design.smoothest_needed`), times the tuning's factor. With ``friction_low``
    [1] it must not hunt either on the design model whose every friction is that much lower
    (:func:`plant.friction.scale_friction`). Returns the element, its angle and the plant's [rad],
    and the candidates tried."""
    plant_pre = lumped_column.presliding(p, friction, d.zeta)
    J_c = lumped_column.column_inertia(p)
    th_plant = friction.T_s / plant_pre.sigma0

    def make_th(th: float) -> AssistLaw:
        pre = plant_pre if th == th_plant else lumped_column.presliding_at_angle(friction, th, J_c, d.zeta)
        return make(pre)

    cands = tuple(sorted({th_plant, *(t for t in d.theta_pre_candidates if t > th_plant)}))
    if friction_low is None:
        found, th, smooth_tried = bench_design.smoothest_needed(p, bench, make_th, cands, d.smoothing_factor)
        return found.params.presliding, th, th_plant, smooth_tried
    low = scale_friction(p, friction_low)
    tried = []
    c = cands[-1]
    for c in cands:
        law = make_th(float(c))
        s = bench_design.checked(p, law, bench.points)
        h = bench_design.hunting(p, law, bench.hunting) if s["pass"] else {"sustained": None}
        h_low = bench_design.hunting(low, law, bench.hunting) if s["pass"] and not h["sustained"] else {}
        tried.append(
            {"value": float(c), "margins_pass": s["pass"], "pm_min_deg": s["pm_min_deg"],
             "gm_min_db": s["gm_min_db"], **h, "sustained_at_friction_low": h_low.get("sustained")}
        )  # fmt: skip
        if s["pass"] and not h["sustained"] and not h_low["sustained"]:
            break
    th = float(c) * d.smoothing_factor
    return make_th(th).params.presliding, th, th_plant, tried


def presliding_gains(
    pre: Presliding,
    th: float,
    th_plant: float,
    d: LuGreTuning,
    bench: bench_design.DesignOptions,
    friction_low: float | None = None,
) -> dict[str, Any]:
    """Report entries of :func:`presliding_search`'s element."""
    low = "" if friction_low is None else f" (nor with its friction x {friction_low:g})"
    src = (
        "the contacts' presliding springs at the column"
        if th == th_plant
        else f"T_s / theta_pre, theta_pre = {th:g} rad: {d.smoothing_factor:g} x the smallest candidate "
        f"without hunting on the {bench.hunting.model} design model{low}"
    )
    return {
        "sigma0": bench_design.gain(pre.sigma0, "N*m/rad", src),
        "sigma1": bench_design.gain(pre.sigma1, "N*m*s/rad", f"2 zeta sqrt(sigma0 J_c), zeta = {d.zeta:g}"),
        "omega_d": bench_design.gain(pre.omega_d, "rad/s", "min(omega_s, passivity bound / 2)"),
    }


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: LuGreTuning,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """Open-loop LuGre compensation (module docstring)."""
    prod, friction, data = production.compensating_base(p, bench, base)
    mp, comp = prod.params.map, prod.params.compensators
    d = tuning

    def make(kappa: float, pre: Presliding) -> AssistLaw:
        return SPEC.law(
            LuGreParams(mp, comp, friction, pre, LuGreCompensation(kappa=kappa, load_eps=d.load_eps))
        )

    pre, th, th_plant, smooth_tried = presliding_search(p, bench, d, friction, lambda pr: make(d.kappa, pr))
    the_law, s, tried = bench_design.lower_until_safe(p, bench, lambda k: make(k, pre), d.kappa)
    gains = {
        **prod.report["gains"],
        **bench_design.friction_gains(friction),
        **presliding_gains(pre, th, th_plant, d, bench),
        "kappa": bench_design.gain(
            the_law.params.compensation.kappa, "1", bench_design.kappa_source(d.kappa, tried)
        ),
    }
    report = {
        "law": "lugre-ff", "gains": gains, "friction_data": bench_design.friction_data(data),
        "tuned_on": bench_design.tuned_on(
            "controllers/params/lugre-ff.toml (kappa, presliding damping, smoothing)"
        ),
        "smoothing": "presliding angle theta_pre [rad]", "smoothing_tried": smooth_tried,
        "tunings_tried": tried, "margins": s,
    }  # fmt: skip
    kappa = the_law.params.compensation.kappa
    undamped = bench_design.Design(the_law, the_law.params, report)
    return active_damping.damped(p, bench, undamped, kappa * friction.T_c)


def wrong_bristle(params: Any) -> dict[str, float]:
    """The bristle deflected to its presliding limit against the first motion, ``z0 = -T_s / sigma0``."""
    return {"z": -params.friction.T_s / params.presliding.sigma0}


def friction_tolerance(params: Any) -> float:
    """The scale the friction estimates are compared on: the Coulomb torque ``T_c`` [N m]."""
    return params.friction.T_c


SPEC = LawSpec(
    name="lugre-ff",
    title="LuGre bristle state integrated open loop on the estimated column speed, friction feedforward",
    param_cls=LuGreParams,
    build=lugre_ff,
    design=design,
    sensors=tuple(s.name for s in standard_map.INPUTS),
    tuning=Tuning(LuGreTuning, bench_design.tuning_path("lugre-ff")),
    convergence=Convergence(wrong_bristle, "T_f_hat", friction_tolerance),
    compensation="compensation.kappa",
)


def law(params: LuGreParams) -> AssistLaw:
    return SPEC.law(params)
