"""Production compensators on top of the standard map: damping, inertia and torque-derivative terms.

Per ECU sample (period ``T_s``), besides the map's lead, boost and motor-speed damping
(:func:`controllers.standard_map.map_terms`)::

    alpha_raw = (omega_m[k] - omega_m[k-1]) / T_s                  motor acceleration [rad/s^2]
    alpha_f   = alpha_f + l_a (alpha_raw - alpha_f)                 low-pass at f_acc
    T_ic      = J_ic alpha_f / n_w                                  inertia compensation [N m]
    dT_raw    = (T_tb_s[k] - T_tb_s[k-1]) / T_s                     torque-sensor rate [N m/s]
    dT_f      = dT_f + l_t (dT_raw - dT_f)                          low-pass at f_td
    T_td      = K_td dT_f                                           torque-derivative compensation [N m]
    T_ad      = -c_ho (K_ad(v) omega_m + K_ret(v) theta_m) / n_w       active damping and return [N m]
    T_column  = T_boost + T_damp + T_ic + T_td + T_ad (+ the friction term of a law built on this)

``c_ho`` [1] is the hands-off confidence of :func:`controllers.active_damping.step`.

``J_ic`` [kg m^2] is the inertia compensated at the column (motor plus worm, reflected,
``(J_m + J_wg) n_w^2``, times a fraction), ``K_td`` [s] the torque-derivative gain. A gain of
0 switches a compensator off; the active damping and return (:mod:`controllers.active_damping`)
are off in this law and sized by each friction-compensating law's design for the friction it
removes. Design rules: :func:`design`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from ceps_ctrl import params as param_sets
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import param
from controllers import active_damping, standard_map
from controllers import design as bench_design
from controllers.base import AssistLaw, LawSpec
from plant import lumped_column

STATES = (
    standard_map.STATES
    + (
        Signal("alpha_f", "rad/s^2", "filtered motor acceleration"),
        Signal("dT_f", "N*m/s", "filtered torque-sensor rate"),
    )
    + active_damping.STATES
)
OUTPUTS = (
    standard_map.OUTPUTS
    + (
        Signal("T_ic", "N*m", "inertia compensation at the column"),
        Signal("T_td", "N*m", "torque-derivative compensation at the column"),
    )
    + active_damping.OUTPUTS
)


@dataclass(frozen=True)
class InertiaCompensation:
    J_ic: float = param("kg*m^2", "inertia compensated, at the column (0 = off)", ge=0, typical=(0.0, 0.3))
    f_acc: float = param("Hz", "motor-acceleration filter cut-off", gt=0, typical=(5.0, 200.0))


@dataclass(frozen=True)
class TorqueDerivative:
    K_td: float = param("s", "torque-derivative gain (0 = off)", ge=0, typical=(0.0, 0.05))
    f_td: float = param("Hz", "torque-rate filter cut-off", gt=0, typical=(5.0, 200.0))


@dataclass(frozen=True)
class Compensators:
    inertia: InertiaCompensation
    derivative: TorqueDerivative
    damping: active_damping.ActiveDamping


@dataclass(frozen=True)
class ProductionParams:
    map: standard_map.StandardMapParams
    compensators: Compensators

    def validate(self) -> list[str]:
        nyq = 0.5 * self.map.sample_rate
        c = self.compensators
        bad = [
            (n, f)
            for n, f in (("inertia.f_acc", c.inertia.f_acc), ("derivative.f_td", c.derivative.f_td))
            if f >= nyq
        ]
        return [f"compensators.{n}: {f:g} Hz must lie below the Nyquist frequency {nyq:g} Hz" for n, f in bad]


@dataclass(frozen=True)
class ProductionTerms:
    """The map's terms plus the compensators' (units: :class:`ProductionParams`, module docstring)."""

    map: standard_map.MapTerms
    T_ic: Any
    T_td: Any
    damping: dict[str, Any]  # the active damping's outputs (controllers.active_damping.OUTPUTS)
    nxt: dict[str, Any]

    @property
    def T_column(self) -> Any:
        """``T_boost + T_damp + T_ic + T_td + T_ad`` [N m]."""
        return self.map.T_boost + self.map.T_damp + self.T_ic + self.T_td + self.damping["T_ad"]


def production_terms(
    xc: Vars, m: Vars, mp: standard_map.StandardMapParams, c: Compensators
) -> ProductionTerms:
    """One ECU step of the map and the compensators (module docstring)."""
    t = standard_map.map_terms(xc, m, mp)
    Ts = 1.0 / mp.sample_rate
    alpha_raw = (t.omega_m - xc.omega_f) / Ts
    alpha_f = xc.alpha_f + standard_map.first_order_gain(c.inertia.f_acc, Ts) * (alpha_raw - xc.alpha_f)
    dT_raw = (m.T_tb_s - xc.T_prev) / Ts
    dT_f = xc.dT_f + standard_map.first_order_gain(c.derivative.f_td, Ts) * (dT_raw - xc.dT_f)
    nxt_ad, out_ad, _ = active_damping.step(
        xc, m.T_tb_s, dT_raw, m.theta_m_s / mp.n_w, t.omega_m / mp.n_w, m.v_veh_s, c.damping, Ts
    )
    nxt = {**t.nxt, "alpha_f": alpha_f, "dT_f": dT_f, **nxt_ad}
    return ProductionTerms(t, c.inertia.J_ic * alpha_f / mp.n_w, c.derivative.K_td * dT_f, out_ad, nxt)


def with_damping(params: Any, ad: active_damping.ActiveDamping) -> Any:
    """A compensating law's parameter set (one with ``compensators``) with the active damping ``ad``."""
    import dataclasses

    return dataclasses.replace(params, compensators=dataclasses.replace(params.compensators, damping=ad))


def term_outputs(t: ProductionTerms) -> dict[str, Any]:
    """The compensators' outputs (:data:`OUTPUTS` beyond the map's) of one step [N m]."""
    return {"T_ic": t.T_ic, "T_td": t.T_td, **t.damping}


def update(xc: Vars, m: Vars, p: ProductionParams) -> tuple[dict, dict]:
    """One ECU step (module docstring)."""
    t = production_terms(xc, m, p.map, p.compensators)
    out, sent = standard_map.slewed({**standard_map.command(t.T_column, p.map), **term_outputs(t)}, xc, p.map)
    return {**t.nxt, **sent}, out


def production(params: ProductionParams) -> DiscreteModel:
    """The map with production compensators as a DiscreteModel."""
    return standard_map.map_law_model(
        "production", STATES + standard_map.SLEW, OUTPUTS, ProductionParams, update, params.map, params
    )


def compensators(p: Any, d: bench_design.ProductionDesign, fraction: float, K_td: float) -> Compensators:
    """The compensators for an inertia ``fraction`` [1] and a torque-derivative gain ``K_td`` [s]:
    ``J_ic = fraction (J_m + J_wg) n_w^2`` [kg m^2]."""
    J_ic = fraction * (p.motor.J_m + p.worm.J_wg) * p.worm.n_w**2
    return Compensators(
        inertia=InertiaCompensation(J_ic=J_ic, f_acc=d.f_acc),
        derivative=TorqueDerivative(K_td=K_td, f_td=d.f_td),
        damping=active_damping.off(p),
    )


def compensating_base(
    p: Any, bench: bench_design.DesignOptions, base: standard_map.StandardMapParams | None = None
) -> tuple[bench_design.Design, Any, Any]:
    """What every friction-compensating law's design starts from: the production compensators'
    design (:func:`design`) and the lumped column friction fitted to the design model on the
    bench's ``friction_fit`` (:func:`plant.lumped_column.fit`), with the fit's data."""
    ff = bench.friction_fit
    friction, data = lumped_column.fit(p, ff.rates, ff.assist, ff.load_rate)
    return design(p, bench, None, base), friction, data


@lru_cache(maxsize=16)
def _chosen(p: Any, bench: bench_design.DesignOptions, mp: standard_map.StandardMapParams) -> tuple:
    d = bench.production
    tried = []
    chosen = None
    target = param_sets.replace(bench.points, pm_min=bench.points.pm_min + d.pm_reserve)
    for frac in sorted(d.inertia_fractions, reverse=True):
        best = None
        for K in d.K_td:
            the_law = SPEC.law(ProductionParams(mp, compensators(p, d, float(frac), float(K))))
            s = bench_design.checked(p, the_law, bench.points)
            ok = bench_design.verdict(s["points"], target)
            tried.append(
                {"inertia_fraction": float(frac), "K_td": float(K), "pm_min_deg": s["pm_min_deg"],
                 "gm_min_db": s["gm_min_db"], "pass_with_reserve": ok}
            )  # fmt: skip
            if ok and (best is None or s["pm_min_deg"] > best[2]["pm_min_deg"]):
                best = (float(frac), the_law, s)
        if best is not None:
            chosen = best
            break
    if chosen is None:  # nothing meets the margins: no compensators, say so
        the_law = SPEC.law(ProductionParams(mp, compensators(p, d, 0.0, 0.0)))
        chosen = (0.0, the_law, bench_design.checked(p, the_law, bench.points))
    return chosen, tuple(tried)


def design(
    p: Any,
    bench: bench_design.DesignOptions,
    tuning: None = None,
    base: standard_map.StandardMapParams | None = None,
) -> bench_design.Design:
    """Map plus production compensators: the largest inertia fraction that meets the margins at the
    design points with ``pm_reserve`` to spare (room for a friction term), with the torque-derivative
    gain that maximises the worst phase margin. The base of every friction-compensating law."""
    mp = base or standard_map.load_params()
    (frac, the_law, s), tried = _chosen(p, bench, mp)
    c = the_law.params.compensators
    gains = {
        "J_ic": bench_design.gain(
            c.inertia.J_ic,
            "kg*m^2",
            f"{frac:g} x (J_m + J_wg) n_w^2, the largest fraction tried that meets the margins",
        ),
        "K_td": bench_design.gain(
            c.derivative.K_td, "s", "the candidate with the best worst-case phase margin"
        ),
        "K_d": bench_design.gain(mp.damping.K_d, "N*m*s/rad", "the map's motor-speed damping"),
    }
    own = "the design bench's [production] candidates, chosen by margins at its design points"
    report = {"law": "comp", "gains": gains, "tunings_tried": list(tried), "margins": s,
              "tuned_on": bench_design.tuned_on(own)}  # fmt: skip
    return bench_design.Design(the_law, the_law.params, report)


SPEC = LawSpec(
    name="comp",
    title="map plus production compensators: inertia and torque-derivative compensation",
    param_cls=ProductionParams,
    build=production,
    design=design,
    sensors=tuple(s.name for s in standard_map.INPUTS),
)


def law(params: ProductionParams) -> AssistLaw:
    return SPEC.law(params)
