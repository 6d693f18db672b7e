"""Design procedures: each law's gains derived from the plant parameter set and its design model.

``design(name, plant, options) -> Design(law, params, report)`` for every law of
:data:`LAWS`. Nothing is tuned by hand for the default set: the numbers come from

* the **column friction**, measured on the two-inertia design model
  (:func:`plant.ceps.design_model`, the plant's own components with the stiff couplings
  rigid) in steady sliding with the wheel driven by the rig
  (:func:`plant.operating_points.sliding`): the friction the column path opposes at a
  column speed ``w`` and assist torque ``T_a`` is ``T_f = T_sw + T_a - F_ld G``. The
  Stribeck curve is fitted (:func:`fit_stribeck`) to the unassisted speeds (or, when the
  column does not slide steadily unassisted at every speed, as a worm near back-drive
  locking does not, at the smallest sampled assist at which it does), the load slope
  ``k_L`` beyond ``T_a0`` to the loaded points (:func:`column_friction`);
* the **presliding spring** of the lumped element, ``sigma0 = sum_c sigma0_c N_c (dv_c/dw)^2``
  over the design model's contacts at rest (normal loads and slip levers from its exact
  linearisation), its damping for a damping ratio ``zeta`` against the column inertia,
  ``sigma1 = 2 zeta sqrt(sigma0 J_c)``, and the decay speed that keeps it passive,
  ``sigma1 w_d / sqrt(2 e) <= 4 T_c`` (:func:`presliding`);
* the **production compensators**: the inertia compensated is a fraction of the motor and
  worm inertia reflected, ``J_ic = f_J (J_m + J_wg) n_w^2``; the torque-derivative gain is
  the candidate with the best worst-case phase margin at the design points;
* the **sensor noise**, which sets the smoothing speed of the static law's sign: the
  column-speed noise of the motor-angle difference ``sqrt(2) sigma_theta / (T_s n_w)``
  through the map's speed filter;
* the **margins** of the linearised loop at the design points (sliding at low and at
  bias speed, along the boost curve, at the design vehicle speeds;
  :func:`plant.linear.assist_loop`). A law whose margins fail is reported so; its
  friction fraction ``kappa`` is then lowered step by step until they hold (the "safer
  tuning"), and the report says which was taken.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ceps_ctrl import oscillation
from ceps_ctrl import params as P
from ceps_ctrl.errors import CepsError
from ceps_ctrl.linearize import linearize
from ceps_ctrl.operating_point import OperatingPointError
from ceps_ctrl.params import array_param, choice, int_param, param
from controllers import friction_ff as FF
from controllers import lugre_observer as LO
from controllers import production as PR
from controllers import standard_map as SM
from controllers.base import AssistLaw
from plant import operating_points as OP
from plant.ceps import design_model
from plant.linear import assist_loop
from plant.parameters import CepsParams
from plant.sensors import require


@dataclass(frozen=True)
class DesignPoints:
    """Where the linearised loop's margins are checked (steady sliding, law in the loop)."""

    T_tb: tuple = array_param("N*m", "torsion-bar torques along the boost curve", gt=0)
    v_veh: tuple = array_param("m/s", "vehicle speeds", ge=0)
    rates: tuple = array_param("rad/s", "steering-wheel rates of the sliding points", gt=0)
    pm_min: float = param("rad", "required phase margin", gt=0, typical=(0.1, 1.2))
    gm_min_db: float = param("1", "required gain margin [dB]", gt=0, typical=(1.0, 20.0))
    f_drift: float = param(
        "Hz", "closed-loop modes slower than this are angle drift, not judged", ge=0, typical=(0.0, 2.0)
    )
    n_settle: int = int_param("ECU samples the law is unrolled over to settle", ge=1, le=100000)


@dataclass(frozen=True)
class FrictionFit:
    """How the column friction is sampled on the design model."""

    rates: tuple = array_param("rad/s", "column speeds of the Stribeck curve (log-spaced)", gt=0)
    assist: tuple = array_param("N*m", "assist torques of the load dependence", ge=0)
    load_rate: float = param("rad/s", "column speed of the load points", gt=0, typical=(0.1, 10.0))


@dataclass(frozen=True)
class ProductionDesign:
    inertia_fractions: tuple = array_param(
        "1", "fractions of (J_m + J_wg) n_w^2 tried; the largest that meets the margins wins", ge=0
    )
    f_acc: float = param("Hz", "motor-acceleration filter cut-off", gt=0, typical=(5.0, 200.0))
    K_td: tuple = array_param("s", "torque-derivative gains tried (the best worst-case margin wins)", ge=0)
    f_td: float = param("Hz", "torque-rate filter cut-off", gt=0, typical=(5.0, 200.0))
    pm_reserve: float = param(
        "rad", "phase margin kept above pm_min for the friction term of a law", ge=0, typical=(0.0, 0.3)
    )


@dataclass(frozen=True)
class StaticDesign:
    kappa: float = param("1", "fraction of the fitted friction compensated", ge=0, le=1.5, typical=(0.0, 1.0))
    omega_0_min: float = param(
        "rad/s", "smallest column speed of the smoothed sign", gt=0, typical=(1e-4, 0.5)
    )
    noise_factor: float = param(
        "1", "the sign's speed in units of the column-speed noise", gt=0, typical=(1.0, 20.0)
    )


@dataclass(frozen=True)
class LuGreDesign:
    kappa: float = param(
        "1", "fraction of the observed friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
    zeta: float = param(
        "1", "damping ratio of the presliding spring on the column inertia", ge=0, typical=(0.1, 2.0)
    )
    load_eps: float = param("N*m", "smoothing width of the load term's clip", gt=0, typical=(1e-3, 1.0))


@dataclass(frozen=True)
class EKFDesign:
    kappa: float = param(
        "1", "fraction of the estimated friction compensated", ge=0, le=1.5, typical=(0.0, 1.0)
    )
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


@dataclass(frozen=True)
class HuntingCheck:
    """A simulated check on the design model for self-sustained oscillation (hunting, stick-slip).

    The driver torque rises (half-cosine over ``t_rise``) to ``T_hold``, is released at
    ``t_release`` (hands off until ``t_hold``), then rises to ``T_small`` (inside the map's
    deadband) and is held to ``duration``; the rack is on the spring ``k_ld``. The wheel
    angle's median swing over the last ``window`` of the hands-off phase and of the hold
    is compared with the window before (:func:`ceps_ctrl.oscillation.sustained`): an
    oscillation larger than ``lc_angle`` that keeps more than ``decay`` of its size is
    sustained.
    """

    model: str = choice("design model of the check", ("two_inertia", "three_inertia"))
    k_ld: float = param("N/m", "rack spring of the check", gt=0, typical=(1e4, 1e8))
    T_hold: float = param("N*m", "driver torque before the release", gt=0, typical=(0.5, 10.0))
    t_rise: float = param("s", "rise time of the torque", gt=0, typical=(0.05, 5.0))
    t_release: float = param("s", "release time", gt=0, typical=(0.1, 10.0))
    t_hold: float = param("s", "end of the hands-off phase, start of the hold", gt=0, typical=(0.5, 20.0))
    T_small: float = param("N*m", "driver torque of the hold", typical=(-2.0, 2.0))
    duration: float = param("s", "end of the check", gt=0, typical=(1.0, 30.0))
    window: float = param("s", "length of the compared windows", gt=0, typical=(0.1, 5.0))
    lc_angle: float = param(
        "rad", "smallest sustained median swing (ceps_ctrl.oscillation)", gt=0, typical=(1e-5, 0.05)
    )
    decay: float = param(
        "1", "kept share of the oscillation above which it is sustained", gt=0, lt=1, typical=(0.3, 0.99)
    )

    def validate(self) -> list[str]:
        ok = self.t_rise < self.t_release < self.t_hold < self.duration
        ok = ok and 2 * self.window <= min(self.t_hold - self.t_release, self.duration - self.t_hold)
        return [] if ok else ["t_rise < t_release < t_hold < duration, with two windows in each phase"]


@dataclass(frozen=True)
class Smoothing:
    """Candidates of the friction term's smoothing, tried from the smallest until no hunting; the
    law takes ``factor`` times the first that passes (the design model's hunting boundary lies
    below the full plant's, whose intermediate shaft and meshes are compliant)."""

    omega_0: tuple = array_param("rad/s", "static law: column speeds of the smoothed sign", gt=0)
    theta_pre: tuple = array_param("rad", "LuGre law: presliding angles g/sigma0 of the observer", gt=0)
    factor: float = param(
        "1", "robustness factor on the first candidate without hunting", ge=1, typical=(1.0, 5.0)
    )


@dataclass(frozen=True)
class SaferTuning:
    factor: float = param(
        "1", "kappa is multiplied by this while the margins fail", gt=0, lt=1, typical=(0.5, 0.95)
    )
    steps: int = int_param("how often at most", ge=0, le=50)


@dataclass(frozen=True)
class DesignOptions:
    points: DesignPoints
    friction_fit: FrictionFit
    production: ProductionDesign
    static: StaticDesign
    lugre: LuGreDesign
    ekf: EKFDesign
    safer: SaferTuning
    hunting: HuntingCheck
    smoothing: Smoothing


def default_options_path() -> Path:
    return Path(str(resources.files("controllers") / "params" / "design.toml"))


def load_options(path: str | Path | None = None) -> DesignOptions:
    return P.load_toml(DesignOptions, path or default_options_path())


# ----------------------------------------------------------------------------------- friction
@dataclass(frozen=True)
class FrictionData:
    """The design model's column friction: speeds [rad/s], torques [N m], assist [N m]."""

    omega: np.ndarray
    T_f: np.ndarray
    T_a: np.ndarray
    T_f_load: np.ndarray
    T_a_curve: float  # assist of the Stribeck samples [N m] (0 unless the column sticks unassisted)
    dropped: tuple[float, ...]  # rates [rad/s] without a steady unassisted slide


def _sliding_friction(p: CepsParams, w: float, T_a: float) -> float:
    """``T_f = T_sw + T_a - F_ld G`` [N m] of the rigid-column design model sliding at column speed ``w``.

    The motor transmits ``T_a`` (current target ``T_a / (n_w k_t)``) against a rack load
    ``F_ld = T_a / G``, so the driver pushes only the friction.
    """
    m = design_model("two_inertia", "angle", "lag")
    r = m.mechanism.ratios(p)
    G, n = r["r"], r["m"]
    F_ld = T_a / G
    op = OP.sliding(p, w, "angle", model=m, F_ld=F_ld, i_tgt=T_a / (n * p.motor.k_t))
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    return float(y["T_sw"]) + n * float(y["T_m"]) - F_ld * G


def fit_stribeck(w: np.ndarray, T: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares ``T = T_c + (T_s - T_c) exp(-(w/w_s)^2) + b w`` on ``w > 0`` [N m]:
    returns ``(T_c, T_s, w_s, b)`` (relative residuals, positive parameters)."""
    w, T = np.asarray(w, float), np.asarray(T, float)
    T_c0 = float(np.min(T))
    x0 = np.log(
        [
            T_c0,
            max(float(T[np.argmin(w)]) - T_c0, 1e-3 * T_c0),
            float(np.sqrt(w.min() * w.max())),
            1e-3 * T_c0 / float(w.max()),
        ]
    )

    def model(x: np.ndarray) -> np.ndarray:
        T_c, dT, ws, b = np.exp(x)
        return T_c + dT * np.exp(-((w / ws) ** 2)) + b * w

    sol = least_squares(lambda x: model(x) / T - 1.0, x0, method="lm")
    T_c, dT, ws, b = np.exp(sol.x)
    return float(T_c), float(T_c + dT), float(ws), float(b)


def column_friction(p: CepsParams, fit: FrictionFit) -> tuple[FF.ColumnFriction, FrictionData]:
    """The lumped column friction of the design model (module docstring)."""
    w = np.asarray(fit.rates, float)
    T_f, T_a_curve, dropped = _stribeck_samples(p, w, np.asarray(fit.assist, float))
    T_c, T_s, w_s, b = fit_stribeck(w, T_f)
    T_a = np.asarray(fit.assist, float)
    T_load = np.array([_sliding_friction(p, fit.load_rate, float(a)) for a in T_a])
    base = T_c + (T_s - T_c) * math.exp(-((fit.load_rate / w_s) ** 2)) + b * fit.load_rate
    # the load part rises from where one worm flank takes the whole torque: a hinge fit
    extra = T_load - base

    def hinge(x: np.ndarray) -> np.ndarray:
        return x[0] * np.maximum(T_a - x[1], 0.0) - extra

    sol = least_squares(hinge, [0.1, float(np.median(T_a))], bounds=([0.0, 0.0], [np.inf, float(T_a.max())]))
    k_L, T_a0 = (float(v) for v in sol.x)
    cf = FF.ColumnFriction(T_c=T_c, T_s=max(T_s, T_c), omega_s=w_s, b=b, k_L=k_L, T_a0=T_a0)
    return cf, FrictionData(w, T_f, T_a, T_load, T_a_curve, dropped)


def _stribeck_samples(
    p: CepsParams, rates: np.ndarray, assist: np.ndarray
) -> tuple[np.ndarray, float, tuple[float, ...]]:
    """Sliding friction at every rate, unassisted where the column slides steadily at every rate,
    else at the smallest sampled assist [N m] at which it does.

    A worm near back-drive self-locking (its bearings loaded by the mesh force they resist)
    has no steady slow slide when the wheel drives the motor; with the motor carrying the
    worm's own friction it has. Returns the torques [N m], that assist and the rates [rad/s]
    without a steady unassisted slide.
    """
    dropped: list[float] = []
    for T_a in sorted(set(assist.tolist()) | {0.0}):
        T, failed = [], []
        for wi in rates:
            try:
                T.append(_sliding_friction(p, float(wi), float(T_a)))
            except OperatingPointError:
                failed.append(float(wi))
        if T_a == 0.0:
            dropped = failed
        if not failed:
            return np.array(T), float(T_a), tuple(dropped)
    raise CepsError(
        f"column friction fit: no steady slide at {', '.join(f'{x:g}' for x in failed)} rad/s at any "
        "friction_fit.assist; the design model sticks there"
    )


def presliding(p: CepsParams, friction: FF.ColumnFriction, zeta: float) -> LO.Presliding:
    """Presliding spring, damping and decay speed of the lumped element (module docstring)."""
    m = design_model("two_inertia", "torque", "lag")
    op = OP.at_rest(p, model=m)
    lin = linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(p))
    C, outs, st = np.asarray(lin.C), list(lin.output_labels), list(lin.state_labels)
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    k = 0.0
    for c in m.mechanism.contacts:
        lever = C[outs.index(f"v_s_{c.key}"), st.index("omega_ww")]  # slip per column speed [m/rad]
        k += c.params(p).sigma0 * float(y[f"N_{c.key}"]) * lever**2
    J_c = float(m.mechanism.reflected_inertia("ww", p))
    sigma1 = 2.0 * zeta * math.sqrt(k * J_c)
    # passive: max_w sigma1 exp(-(w/w_d)^2) w = sigma1 w_d / sqrt(2 e) <= 4 T_c, with margin 2
    w_d = min(friction.omega_s, 2.0 * friction.T_c * math.sqrt(2.0 * math.e) / max(sigma1, 1e-300))
    return LO.Presliding(sigma0=k, sigma1=sigma1, omega_d=w_d)


# ------------------------------------------------------------------------------------- margins
@dataclass
class Design:
    """A designed law: the law, its parameter set and the report (gains, sources, margins)."""

    law: AssistLaw
    params: Any
    report: dict[str, Any] = field(default_factory=dict)


def margins(p: CepsParams, law: AssistLaw, pts: DesignPoints) -> list[dict[str, Any]]:
    """Margins of the linearised loop at every design point (sliding, law in the loop)."""
    rows = []
    loop = OP.controller_loop(law.model, law.pc, pts.n_settle, law.xc0())
    for rate in pts.rates:
        for v in pts.v_veh:
            for T in pts.T_tb:
                op = OP.sliding(p, float(rate), "torque", T_drv=float(T), v_veh=float(v), controller=loop)
                lp = assist_loop(
                    p,
                    law.model,
                    law.pc,
                    op,
                    "torque",
                    n_settle=pts.n_settle,
                    f_drift=pts.f_drift,
                    name=law.name,
                    xc0=law.xc0(),
                ).loop
                rows.append(
                    {
                        "rate": float(rate),
                        "v_veh": float(v),
                        "T_tb": float(T),
                        "pm_deg": lp.pm,
                        "gm_db": lp.gm_db,
                        "stable": bool(lp.stable),
                    }
                )
    return rows


def verdict(rows: list[dict[str, Any]], pts: DesignPoints) -> bool:
    """Every point stable with ``pm >= pm_min`` and ``gm >= gm_min_db``."""
    return all(
        r["stable"] and r["pm_deg"] >= math.degrees(pts.pm_min) and r["gm_db"] >= pts.gm_min_db for r in rows
    )


def _summary(rows: list[dict[str, Any]], pts: DesignPoints) -> dict[str, Any]:
    return {
        "points": rows,
        "pm_min_deg": min(r["pm_deg"] for r in rows),
        "gm_min_db": min(r["gm_db"] for r in rows),
        "all_stable": all(r["stable"] for r in rows),
        "pass": verdict(rows, pts),
        "required": {"pm_deg": math.degrees(pts.pm_min), "gm_db": pts.gm_min_db},
    }


def _gain(value: float, unit: str, source: str) -> dict[str, Any]:
    return {"value": float(value), "unit": unit, "source": source}


# -------------------------------------------------------------------------------------- laws
def design_map(p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None) -> Design:
    """The standard map as shipped (the baseline), with its margins at the design points."""
    law = SM.law(base)
    return Design(
        law,
        law.params,
        {"law": "map", "gains": {}, "margins": _summary(margins(p, law, opts.points), opts.points)},
    )


def production_compensators(
    p: CepsParams, d: ProductionDesign, fraction: float, K_td: float
) -> PR.Compensators:
    """The compensators for an inertia ``fraction`` [1] and a torque-derivative gain ``K_td`` [s]."""
    J_ic = fraction * (p.motor.J_m + p.worm.J_wg) * p.worm.n_w**2
    return PR.Compensators(
        inertia=PR.InertiaCompensation(J_ic=J_ic, f_acc=d.f_acc),
        derivative=PR.TorqueDerivative(K_td=K_td, f_td=d.f_td),
    )


@lru_cache(maxsize=16)
def _production(p: CepsParams, opts: DesignOptions, mp: SM.StandardMapParams) -> tuple:
    d = opts.production
    tried = []
    chosen = None
    target = P.replace(opts.points, pm_min=opts.points.pm_min + d.pm_reserve)
    for frac in sorted(d.inertia_fractions, reverse=True):
        best = None
        for K in d.K_td:
            law = PR.law(PR.ProductionParams(mp, production_compensators(p, d, float(frac), float(K))))
            s = _summary(margins(p, law, opts.points), opts.points)
            ok = verdict(s["points"], target)
            tried.append(
                {
                    "inertia_fraction": float(frac),
                    "K_td": float(K),
                    "pm_min_deg": s["pm_min_deg"],
                    "gm_min_db": s["gm_min_db"],
                    "pass_with_reserve": ok,
                }
            )
            if ok and (best is None or s["pm_min_deg"] > best[2]["pm_min_deg"]):
                best = (float(frac), law, s)
        if best is not None:
            chosen = best
            break
    if chosen is None:  # nothing meets the margins: no compensators, say so
        law = PR.law(PR.ProductionParams(mp, production_compensators(p, d, 0.0, 0.0)))
        chosen = (0.0, law, _summary(margins(p, law, opts.points), opts.points))
    return chosen, tuple(tried)


def design_production(p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None) -> Design:
    """Map plus production compensators (module docstring): the largest inertia fraction that meets
    the margins at the design points with ``pm_reserve`` to spare (room for a friction term), with the
    torque-derivative gain that maximises the worst phase margin."""
    mp = base or SM.load_params()
    (frac, law, s), tried = _production(p, opts, mp)
    c = law.params.compensators
    gains = {
        "J_ic": _gain(
            c.inertia.J_ic,
            "kg*m^2",
            f"{frac:g} x (J_m + J_wg) n_w^2, the largest fraction tried that meets the margins",
        ),
        "K_td": _gain(c.derivative.K_td, "s", "the candidate with the best worst-case phase margin"),
        "K_d": _gain(mp.damping.K_d, "N*m*s/rad", "the map's motor-speed damping"),
    }
    report = {"law": "comp", "gains": gains, "tunings_tried": list(tried), "margins": s}
    return Design(law, law.params, report)


def speed_noise(p: CepsParams, mp: SM.StandardMapParams) -> float:
    """Column-speed noise of the map's filtered motor-angle difference [rad/s] (1 sigma).

    White angle noise ``sigma`` (noise plus quantisation ``q^2 / 12``) differenced over
    ``T_s`` and low-passed with ``l = 1 - exp(-2 pi f_lp T_s)`` has the variance
    ``2 sigma^2 / T_s^2 * l / (2 - l)`` (first-order filter of white noise), at the column
    divided by ``n_w``.
    """
    s = p.sensors.theta_m
    sigma2 = s.noise_std**2 + s.quant**2 / 12.0
    Ts = 1.0 / mp.sample_rate
    lam = SM.first_order_gain(mp.damping.f_lp, Ts)
    return math.sqrt(2.0 * sigma2 / Ts**2 * lam / (2.0 - lam)) / mp.n_w


def _safer(
    p: CepsParams, opts: DesignOptions, make: Callable[[float], AssistLaw], kappa: float
) -> tuple[AssistLaw, dict[str, Any], list[dict[str, Any]]]:
    """The law at ``kappa``, or at ``kappa factor^k`` for the first ``k`` at which its margins hold and
    it does not hunt on the design model (:func:`hunting`); the last tried when none does."""
    tried = []
    k = kappa
    for step in range(opts.safer.steps + 1):
        law = make(k)
        s = _summary(margins(p, law, opts.points), opts.points)
        h = hunting(p, law, opts.hunting) if s["pass"] else {"sustained": None}
        tried.append(
            {
                "kappa": k,
                "pm_min_deg": s["pm_min_deg"],
                "gm_min_db": s["gm_min_db"],
                "all_stable": s["all_stable"],
                "pass": s["pass"],
                "hunting": h["sustained"],
            }
        )
        if s["pass"] and not h["sustained"]:
            s["hunting"] = h
            return law, s, tried
        if step < opts.safer.steps:
            k *= opts.safer.factor
    s["hunting"] = h
    return law, s, tried


def design_static(p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None) -> Design:
    """Static Coulomb/Stribeck/load feedforward (module docstring): the sign's smoothing speed is
    the smallest candidate (not below the column-speed noise) that does not hunt on the design
    model, then ``kappa`` is lowered while the margins fail."""
    prod = design_production(p, opts, base)
    mp, comp = prod.params.map, prod.params.compensators
    friction, data = column_friction(p, opts.friction_fit)
    d = opts.static
    w_noise = max(d.omega_0_min, d.noise_factor * speed_noise(p, mp))

    def make_w0(w0: float) -> AssistLaw:
        return FF.law(FF.StaticFFParams(mp, comp, friction, FF.StaticCompensation(kappa=d.kappa, omega_0=w0)))

    cands = tuple(sorted({w_noise, *(w for w in opts.smoothing.omega_0 if w > w_noise)}))
    _, w0, smooth_tried = _smoothest_needed(p, opts, make_w0, cands)

    def make(kappa: float) -> AssistLaw:
        return FF.law(FF.StaticFFParams(mp, comp, friction, FF.StaticCompensation(kappa=kappa, omega_0=w0)))

    law, s, tried = _safer(p, opts, make, d.kappa)
    gains = {
        **prod.report["gains"],
        **_friction_gains(friction),
        "kappa": _gain(
            law.params.compensation.kappa,
            "1",
            "design option" + ("" if tried[-1]["kappa"] == d.kappa else ", lowered for margins and hunting"),
        ),
        "omega_0": _gain(
            w0,
            "rad/s",
            f"{opts.smoothing.factor:g} x the smallest candidate without hunting on "
            f"the {opts.hunting.model} design model, from max(omega_0_min, {d.noise_factor:g} x "
            "column-speed noise) up",
        ),
    }
    report = {
        "law": "static",
        "gains": gains,
        "friction_data": _data(data),
        "smoothing_tried": smooth_tried,
        "tunings_tried": tried,
        "margins": s,
    }
    return Design(law, law.params, report)


def observer_presliding(
    friction: FF.ColumnFriction, theta_pre: float, J_c: float, zeta: float
) -> LO.Presliding:
    """The observer's presliding element for a presliding angle ``theta_pre = T_s / sigma0`` [rad]:
    ``sigma1 = 2 zeta sqrt(sigma0 J_c)``, ``w_d`` at the passivity bound (see :func:`presliding`)."""
    sigma0 = friction.T_s / theta_pre
    sigma1 = 2.0 * zeta * math.sqrt(sigma0 * J_c)
    w_d = min(friction.omega_s, 2.0 * friction.T_c * math.sqrt(2.0 * math.e) / max(sigma1, 1e-300))
    return LO.Presliding(sigma0=sigma0, sigma1=sigma1, omega_d=w_d)


def design_lugre(p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None) -> Design:
    """LuGre observer compensation (module docstring). The observer's presliding angle starts at the
    plant's (``T_s`` over the contacts' presliding springs at the column) and grows through the
    candidates until the law does not hunt on the design model; then ``kappa`` is lowered while the
    margins fail."""
    prod = design_production(p, opts, base)
    mp, comp = prod.params.map, prod.params.compensators
    friction, data = column_friction(p, opts.friction_fit)
    d = opts.lugre
    plant_pre = presliding(p, friction, d.zeta)
    J_c = float(design_model("two_inertia").mechanism.reflected_inertia("ww", p))
    th_plant = friction.T_s / plant_pre.sigma0

    def make_th(th: float) -> AssistLaw:
        pre = plant_pre if th == th_plant else observer_presliding(friction, th, J_c, d.zeta)
        return LO.law(
            LO.LuGreParams(mp, comp, friction, pre, LO.LuGreCompensation(kappa=d.kappa, load_eps=d.load_eps))
        )

    cands = tuple(sorted({th_plant, *(t for t in opts.smoothing.theta_pre if t > th_plant)}))
    law, th, smooth_tried = _smoothest_needed(p, opts, make_th, cands)
    pre = law.params.presliding

    def make(kappa: float) -> AssistLaw:
        return LO.law(
            LO.LuGreParams(mp, comp, friction, pre, LO.LuGreCompensation(kappa=kappa, load_eps=d.load_eps))
        )

    law, s, tried = _safer(p, opts, make, d.kappa)
    src = (
        "the contacts' presliding springs at the column"
        if th == th_plant
        else f"T_s / theta_pre, theta_pre = {th:g} rad: {opts.smoothing.factor:g} x the smallest candidate "
        f"without hunting on the {opts.hunting.model} design model"
    )
    gains = {
        **prod.report["gains"],
        **_friction_gains(friction),
        "sigma0": _gain(pre.sigma0, "N*m/rad", src),
        "sigma1": _gain(pre.sigma1, "N*m*s/rad", f"2 zeta sqrt(sigma0 J_c), zeta = {d.zeta:g}"),
        "omega_d": _gain(pre.omega_d, "rad/s", "min(omega_s, passivity bound / 2)"),
        "kappa": _gain(
            law.params.compensation.kappa,
            "1",
            "design option" + ("" if tried[-1]["kappa"] == d.kappa else ", lowered for margins and hunting"),
        ),
    }
    report = {
        "law": "lugre",
        "gains": gains,
        "friction_data": _data(data),
        "smoothing_tried": smooth_tried,
        "tunings_tried": tried,
        "margins": s,
    }
    return Design(law, law.params, report)


def ekf_noise(p: CepsParams, mp: SM.StandardMapParams, d: EKFDesign) -> Any:
    """The EKF's noise (``controllers.ekf_law.EKFNoise``) from the sensors and the design options.

    Measurement variances: the sensor's noise plus its quantisation ``q^2/12``, at least
    the floor squared. Per-sample process errors ``s`` become intensities ``s^2 / T_s`` with
    ``s`` the speed change a torque error makes in a sample, ``torque_error T_s / J_c``; the
    current change ``current_rate_error T_s``; the rack-force change ``rack_force_rate T_s``;
    the bristle change ``v_eps T_s``.
    """
    from controllers import ekf_law as EL

    Ts = 1.0 / mp.sample_rate
    J_c = float(design_model("two_inertia").mechanism.reflected_inertia("ww", p))

    def var(s: Any, floor: float) -> float:
        return max(s.noise_std**2 + s.quant**2 / 12.0, floor**2)

    def q(step: float) -> float:
        return step**2 / Ts

    return EL.EKFNoise(
        r_theta_m=var(p.sensors.theta_m, d.theta_floor), r_i_m=var(p.sensors.i_m, d.current_floor),
        q_theta=0.0, q_omega=q(d.torque_error * Ts / J_c), q_i=q(d.current_rate_error * Ts),
        q_bristle=q(p.numerics.v_eps * Ts), q_F=q(d.rack_force_rate * Ts),
        P0_theta=d.theta0**2, P0_omega=d.omega0**2, P0_F=d.F0**2,
    )  # fmt: skip


def design_ekf(p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None) -> Design:
    """EKF friction compensation on the design model (:mod:`controllers.ekf_law`)."""
    from controllers import ekf_law as EL

    prod = design_production(p, opts, base)
    mp, comp = prod.params.map, prod.params.compensators
    d = opts.ekf
    model = P.replace(p, **{"rack_port.k_ld": 0.0, "rack_port.c_ld": 0.0})
    nz = ekf_noise(p, mp, d)

    def make(kappa: float) -> AssistLaw:
        return EL.law(EL.EKFParams(mp, comp, model, nz, EL.EKFCompensation(kappa=kappa)))

    law, s, tried = _safer(p, opts, make, d.kappa)
    gains = {
        **prod.report["gains"],
        "r_theta_m": _gain(nz.r_theta_m, "rad^2", "sensor noise + quantisation, at least the floor"),
        "r_i_m": _gain(nz.r_i_m, "A^2", "sensor noise + quantisation, at least the floor"),
        "q_omega": _gain(nz.q_omega, "rad^2/s^3", "(torque_error T_s / J_c)^2 / T_s"),
        "q_F": _gain(nz.q_F, "N^2/s", "(rack_force_rate T_s)^2 / T_s"),
        "kappa": _gain(
            law.params.compensation.kappa,
            "1",
            "design option" + ("" if tried[-1]["kappa"] == d.kappa else ", lowered for margins and hunting"),
        ),
    }
    return Design(law, law.params, {"law": "ekf", "gains": gains, "tunings_tried": tried, "margins": s})


def hunting(p: CepsParams, law: AssistLaw, chk: HuntingCheck) -> dict[str, Any]:
    """Run the :class:`HuntingCheck` on its design model with ``law`` in the loop.

    Returns the median swing [rad] of the last window of each phase, its ratio
    to the window before [1], and ``sustained`` (module docstring of :class:`HuntingCheck`).
    """
    from plant.ceps import state_scales
    from plant.sensors import channels

    m = design_model(chk.model, "torque", "lag")
    pp = P.replace(p, **{"rack_port.k_ld": chk.k_ld})
    cl = _check_loop(m, law, channels(pp))
    rise = lambda t, T: T * 0.5 * (1 - np.cos(np.pi * np.clip(t / chk.t_rise, 0.0, 1.0)))  # noqa: E731

    def T_drv(t: np.ndarray) -> np.ndarray:
        return np.where(
            t < chk.t_release,
            rise(t, chk.T_hold),
            np.where(t < chk.t_hold, 0.0, rise(t - chk.t_hold, chk.T_small)),
        )

    ts = cl.run(
        chk.duration,
        lambda t: {"T_drv": T_drv(t), "F_ld": 0 * t, "v_veh": 0 * t},
        m.pvec(pp),
        law.pc,
        xc0=law.xc0(),
        x_scale=m.vector("state", state_scales(pp, m)),
        label=f"hunting check {law.name}",
    )
    t, th, om = ts.t, ts["theta_sw"], ts["omega_sw"]
    out: dict[str, Any] = {}
    sustained = False
    for phase, end in (("hands_off", chk.t_hold), ("hold", chk.duration)):
        o = oscillation.sustained(t, th, om, end, chk.window, chk.lc_angle, chk.decay)
        out[f"{phase}_residual"], out[f"{phase}_ratio"] = o.amplitude, o.ratio
        sustained = sustained or o.sustained
    out["sustained"] = bool(sustained)
    return out


_CHECK_LOOPS: dict[tuple, Any] = {}


def _check_loop(m: Any, law: AssistLaw, chans: list) -> Any:
    from ceps_ctrl.closed_loop import ClosedLoop, SimOptions

    key = (m.name, law.model.structure_hash(), tuple(chans))
    if key not in _CHECK_LOOPS:
        _CHECK_LOOPS[key] = ClosedLoop(m, law.model, chans, SimOptions(rtol=1e-4))
    return _CHECK_LOOPS[key]


def _smoothest_needed(
    p: CepsParams, opts: DesignOptions, make: Callable[[float], AssistLaw], candidates: tuple
) -> tuple[AssistLaw, float, list[dict[str, Any]]]:
    """The law at ``factor`` times the first candidate (smallest smoothing) whose margins hold at
    the design points and that does not hunt on the design model (the largest candidate when
    none passes; the report says so)."""
    tried = []
    for c in sorted(candidates):
        law = make(float(c))
        s = _summary(margins(p, law, opts.points), opts.points)
        h = hunting(p, law, opts.hunting) if s["pass"] else {"sustained": None}
        tried.append(
            {
                "value": float(c),
                "margins_pass": s["pass"],
                "pm_min_deg": s["pm_min_deg"],
                "gm_min_db": s["gm_min_db"],
                **h,
            }
        )
        if s["pass"] and not h["sustained"]:
            break
    value = float(c) * opts.smoothing.factor
    return make(value), value, tried


def safer_tuning(
    name: str, d: Design, holds: Callable[[AssistLaw], bool], opts: DesignOptions
) -> tuple[AssistLaw | None, list[dict[str, Any]]]:
    """A safer tuning of a designed law for a check it fails (e.g. the comparison's robustness
    cases): ``kappa`` times ``safer.factor`` per step, at most ``safer.steps`` steps, until
    ``holds(law)``. Returns the first law that holds (None when none does, or the law has no
    ``compensation.kappa``) and the tried ``kappa`` values with their verdicts."""
    from controllers import laws

    comp = getattr(d.params, "compensation", None)
    if comp is None or not hasattr(comp, "kappa"):
        return None, []
    make = laws.LAWS[name][1]
    k, tried = comp.kappa, []
    for _ in range(opts.safer.steps):
        k *= opts.safer.factor
        law = make(P.replace(d.params, **{"compensation.kappa": k}))
        ok = bool(holds(law))
        tried.append({"kappa": k, "holds": ok})
        if ok:
            return law, tried
    return None, tried


def _friction_gains(f: FF.ColumnFriction) -> dict[str, Any]:
    src = "fit to the design model's sliding friction (plant.ceps.design_model)"
    return {
        "T_c": _gain(f.T_c, "N*m", src),
        "T_s": _gain(f.T_s, "N*m", src),
        "omega_s": _gain(f.omega_s, "rad/s", src),
        "b": _gain(f.b, "N*m*s/rad", src),
        "k_L": _gain(f.k_L, "1", src + ", loaded points"),
        "T_a0": _gain(f.T_a0, "N*m", src + ", loaded points"),
    }


def _data(d: FrictionData) -> dict[str, Any]:
    return {
        "omega": d.omega.tolist(),
        "T_f": d.T_f.tolist(),
        "T_a": d.T_a.tolist(),
        "T_f_load": d.T_f_load.tolist(),
        "T_a_curve": d.T_a_curve,
        "unassisted_stuck_rates": list(d.dropped),
    }


def design_nmpc(
    p: CepsParams, opts: DesignOptions, base: SM.StandardMapParams | None = None, tuning: Any = None
) -> Design:
    """The NMPC (:func:`controllers.nmpc.design`; ``tuning`` by default from
    ``controllers/params/nmpc.toml``)."""
    from controllers import nmpc as NM

    return NM.design(p, opts, base, tuning)


LAWS: dict[str, Callable[..., Design]] = {
    "map": design_map,
    "comp": design_production,
    "static": design_static,
    "lugre": design_lugre,
    "ekf": design_ekf,
    "nmpc": design_nmpc,
}


def _law_inputs(name: str) -> tuple[str, ...]:
    """The sensor channels law ``name`` reads (checked before its design runs)."""
    if name in ("ekf", "nmpc"):
        from controllers import ekf_law as EL

        return tuple(s.name for s in EL.INPUTS)
    return tuple(s.name for s in SM.INPUTS)


def design(
    name: str,
    p: CepsParams,
    opts: DesignOptions | None = None,
    base: SM.StandardMapParams | None = None,
    tuning: Any = None,
) -> Design:
    """Design law ``name`` for plant ``p`` (module docstring); an unknown name lists the known ones.
    ``tuning``: the NMPC's (``controllers.nmpc.NMPCTuning``; the shipped ``nmpc.toml`` when None)."""
    if name not in LAWS:
        raise CepsError(f"unknown law {name!r}; known laws: {', '.join(LAWS)}")
    if tuning is not None and name != "nmpc":
        raise CepsError(f"design {name}: a tuning is the nmpc law's; {name} takes DesignOptions only")
    require(p, name, _law_inputs(name))
    extra = {"tuning": tuning} if tuning is not None else {}
    d = LAWS[name](p, opts or load_options(), base, **extra)
    require(p, name, d.law.model.input_names)
    return d
