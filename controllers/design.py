"""The design bench shared by every law's design procedure: margins, hunting check, safer tunings.

A law's design procedure (its spec's ``design``, in the law's own module) derives its gains
from the plant parameter set, its design models (:mod:`plant.ceps`, :mod:`plant.lumped_column`)
and two option sets: this **design bench** (``controllers/params/design.toml``,
:class:`DesignOptions`: where margins are checked, how the column friction is sampled, the
production compensators' candidates, the hunting check, the safer-tuning steps) and the law's own
tuning file (``controllers/params/<law>.toml``). Nothing is tuned by hand for the default set,
and no procedure reads a comparison scenario.

Shared pieces:

* the **margins** of the linearised loop at the design points (steady sliding at the bench's
  rates, along the boost curve, at the design vehicle speeds; :func:`plant.linear.assist_loop`);
* the **hunting check** (:class:`HuntingCheck`): a simulated hold, release and small torque on a
  design model, looking for a self-sustained oscillation;
* the **smoothing search** (:func:`smoothest_needed`): the first candidate of a friction term's
  smoothing whose margins hold and that does not hunt;
* the **safer tuning** (:func:`lower_until_safe`, :func:`safer_tuning`): the compensated share
  ``kappa`` lowered step by step until the margins hold and nothing hunts (or a check of the
  caller's holds).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import oscillation
from ceps_ctrl import params as param_sets
from ceps_ctrl.params import array_param, choice, int_param, param
from controllers.active_damping import ReturnCheck
from controllers.base import AssistLaw
from plant import operating_points
from plant.linear import assist_loop
from plant.lumped_column import ColumnFriction, FrictionData, loss_coefficients
from plant.parameters import CepsParams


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
    T_rest: float = param(
        "N*m",
        "driver torque of the points at rest and presliding (inside the map's deadband)",
        ge=0,
        typical=(0.0, 2.0),
    )
    presliding_share: float = param(
        "1", "bristle deflection of the presliding points, share of the breakaway", ge=0, lt=1
    )


@dataclass(frozen=True)
class FrictionFit:
    """How the column friction is sampled on the design model (:func:`plant.lumped_column.fit`)."""

    rates: tuple = array_param("rad/s", "column speeds of the Stribeck curve (log-spaced)", gt=0)
    assist: tuple = array_param("N*m", "assist torques of the load dependence", ge=0)
    load_rate: float = param("rad/s", "column speed of the load points", gt=0, typical=(0.1, 10.0))


@dataclass(frozen=True)
class ProductionDesign:
    """Candidates of the production compensators every map-based law carries."""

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
class HuntingCheck:
    """A simulated check on a design model for self-sustained oscillation (hunting, stick-slip).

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
class SaferTuning:
    factor: float = param(
        "1", "kappa is multiplied by this while the margins fail", gt=0, lt=1, typical=(0.5, 0.95)
    )
    steps: int = int_param("how often at most", ge=0, le=50)


@dataclass(frozen=True)
class DesignOptions:
    """The design bench (module docstring), ``controllers/params/design.toml``."""

    points: DesignPoints
    friction_fit: FrictionFit
    production: ProductionDesign
    safer: SaferTuning
    hunting: HuntingCheck
    damping: ReturnCheck


def default_options_path() -> Path:
    return Path(str(resources.files("controllers") / "params" / "design.toml"))


def load_options(path: str | Path | None = None) -> DesignOptions:
    """The design bench in ``path`` (the shipped ``design.toml`` when None)."""
    return param_sets.load_toml(DesignOptions, path or default_options_path())


def tuning_path(law: str) -> Callable[[], Path]:
    """The shipped tuning file of a law, ``controllers/params/<law>.toml`` (a function, for a spec)."""
    return _ShippedTuning(law)


@dataclass(frozen=True)
class _ShippedTuning:
    law: str

    def __call__(self) -> Path:
        return Path(str(resources.files("controllers") / "params" / f"{self.law}.toml"))


# ------------------------------------------------------------------------------------- margins
@dataclass
class Design:
    """A designed law: the law, its parameter set and the report (gains, sources, margins).

    ``linear_law``: the law whose linearisation the margins are taken of when it is not ``law``
    itself (the NMPC's unconstrained feedback)."""

    law: AssistLaw
    params: Any
    report: dict[str, Any] = field(default_factory=dict)
    linear_law: AssistLaw | None = None


def margins(p: CepsParams, law: AssistLaw, pts: DesignPoints) -> list[dict[str, Any]]:
    """Margins of the linearised loop at every design point (sliding, law in the loop).

    A point whose closed-loop operating point is not found is reported unstable with its reason
    (not fatal: the other points still count).
    """
    from ceps_ctrl.operating_point import OperatingPointError

    rows = []
    loop = operating_points.controller_loop(law.model, law.pc, pts.n_settle, law.xc0())
    for rate in pts.rates:
        for v in pts.v_veh:
            for T in pts.T_tb:
                row: dict[str, Any] = {"rate": float(rate), "v_veh": float(v), "T_tb": float(T)}
                try:
                    op = operating_points.sliding(
                        p, float(rate), "torque", T_drv=float(T), v_veh=float(v), controller=loop
                    )
                    lp = assist_loop(
                        p, law.model, law.pc, op, "torque", n_settle=pts.n_settle, f_drift=pts.f_drift,
                        name=law.name, xc0=law.xc0(),
                    ).loop  # fmt: skip
                    row.update({"pm_deg": lp.pm, "gm_db": lp.gm_db, "stable": bool(lp.stable)})
                except OperatingPointError as exc:
                    row.update({"pm_deg": -math.inf, "gm_db": -math.inf, "stable": False, "error": str(exc)})
                rows.append(row)
    return rows


REGIMES = ("rest", "presliding", "sliding")


def all_margins(p: CepsParams, law: AssistLaw, pts: DesignPoints) -> list[dict[str, Any]]:
    """The margins the laws can fail: at every design speed, at rest and presliding on centre
    (driver torque ``T_rest``, inside the map's deadband; the contacts presliding springs,
    :func:`plant.operating_points.presliding`) and in steady sliding at each design rate and torque,
    with the loop broken at the torque sensor and at the current command, classical and disk margins
    (:func:`plant.linear.loop_margins`). A point whose operating point is not found is reported
    unstable with its reason. These are reported beside :func:`margins` (which alone decides the
    verdict and the safer tunings)."""
    from ceps_ctrl.operating_point import OperatingPointError
    from plant.linear import loop_margins

    loop = operating_points.controller_loop(law.model, law.pc, pts.n_settle, law.xc0())
    points = []
    for v in pts.v_veh:
        points.append(("rest", 0.0, float(v), pts.T_rest))
        points.append(("presliding", 0.0, float(v), pts.T_rest))
        points += [("sliding", float(r), float(v), float(T)) for r in pts.rates for T in pts.T_tb]
    rows = []
    for regime, rate, v, T in points:
        base = {"regime": regime, "rate": rate, "v_veh": v, "T_tb": T}
        try:
            if regime == "rest":
                op = operating_points.at_rest(p, T_drv=T, v_veh=v, controller=loop)
            elif regime == "presliding":
                op = operating_points.presliding(p, T, pts.presliding_share, v_veh=v, controller=loop)
            else:
                op = operating_points.sliding(p, rate, "torque", T_drv=T, v_veh=v, controller=loop)
            lm = loop_margins(p, law.model, law.pc, op, "torque", n_settle=pts.n_settle, f_drift=pts.f_drift,
                              name=law.name, xc0=law.xc0())  # fmt: skip
        except OperatingPointError as exc:
            rows.append({**base, "break": "-", "stable": False, "error": str(exc)})
            continue
        for at, m in lm.items():
            rows.append(
                {
                    **base,
                    "break": at,
                    "pm_deg": m.pm_deg,
                    "gm_db": m.gm_db,
                    "disk_alpha": m.disk_alpha,
                    "disk_gm_db": m.disk_gm_db,
                    "disk_pm_deg": m.disk_pm_deg,
                    "stable": bool(m.stable),
                }
            )
    return rows


def worst_of(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The worst of :func:`all_margins`' rows: phase margin, gain margin, disk margin, all stable."""
    import math as math_mod
    ok = [r for r in rows if "pm_deg" in r]
    pick = lambda k: min((float(r[k]) for r in ok), default=math_mod.nan)  # noqa: E731
    return {"pm_min_deg": pick("pm_deg"), "gm_min_db": pick("gm_db"), "disk_alpha_min": pick("disk_alpha"),
            "all_stable": all(r.get("stable", False) for r in rows)}  # fmt: skip


def verdict(rows: list[dict[str, Any]], pts: DesignPoints) -> bool:
    """Every point stable with ``pm >= pm_min`` and ``gm >= gm_min_db``."""
    return all(
        r["stable"] and r["pm_deg"] >= math.degrees(pts.pm_min) and r["gm_db"] >= pts.gm_min_db for r in rows
    )


def summary(rows: list[dict[str, Any]], pts: DesignPoints) -> dict[str, Any]:
    """The margins' report: every point, the worst phase and gain margins, the verdict."""
    return {
        "points": rows,
        "pm_min_deg": min(r["pm_deg"] for r in rows),
        "gm_min_db": min(r["gm_db"] for r in rows),
        "all_stable": all(r["stable"] for r in rows),
        "pass": verdict(rows, pts),
        "required": {"pm_deg": math.degrees(pts.pm_min), "gm_db": pts.gm_min_db},
    }


def checked(p: CepsParams, law: AssistLaw, pts: DesignPoints) -> dict[str, Any]:
    """:func:`summary` of :func:`margins`."""
    return summary(margins(p, law, pts), pts)


def with_all_margins(p: CepsParams, law: AssistLaw, pts: DesignPoints, s: dict[str, Any]) -> dict[str, Any]:
    """The margins' summary ``s`` with :func:`all_margins` and their worst (``all``, ``all_worst``)."""
    rows = all_margins(p, law, pts)
    return {**s, "all": rows, "all_worst": worst_of(rows)}


def gain(value: float, unit: str, source: str) -> dict[str, Any]:
    """A report entry: a gain's value, its unit and where it came from."""
    return {"value": float(value), "unit": unit, "source": source}


def friction_gains(f: ColumnFriction) -> dict[str, Any]:
    """Report entries of the lumped column friction: the Stribeck curve fitted to the design model,
    the worm's lossy gear derived from its mesh (:mod:`plant.lumped_column`)."""
    src = "fit to the design model's sliding friction (plant.lumped_column.fit)"
    g = f.gear
    eff = "the worm mesh's efficiencies (plant.lumped_column.worm_efficiencies)"
    entries = {
        "T_c": gain(f.T_c, "N*m", src),
        "T_s": gain(f.T_s, "N*m", src),
        "omega_s": gain(f.omega_s, "rad/s", src),
        "b": gain(f.b, "N*m*s/rad", src),
    }
    for tag, mu in (("", g.mu_c), ("_rest", g.mu_ba)):
        c_f, c_b = loss_coefficients(mu, g)
        entries[f"c_f{tag}"] = gain(c_f, "1", f"1 - eta_f of {eff} at mu = {mu:g}")
        entries[f"c_b{tag}"] = gain(c_b, "1", f"1 / eta_b - 1 of {eff} at mu = {mu:g}")
    entries["T_pre"] = gain(g.mu_c * g.lever * g.N_pre, "N*m", "the mesh preload's loss mu_c K N_pre")
    return entries


def friction_data(d: FrictionData) -> dict[str, Any]:
    """The friction fit's samples for the report."""
    return d.report()


BENCH = (
    "the design bench (controllers/params/design.toml: margins at its design points, the column friction "
    "fitted on the two-inertia design model, the hunting check on the three-inertia design model); no "
    "comparison scenario"
)


def tuned_on(own: str) -> str:
    """What a law's design was tuned on, for its report: its own choices ``own`` and the design bench."""
    return f"{own}; {BENCH}"


def kappa_source(designed: float, tried: list[dict[str, Any]]) -> str:
    """Where a law's ``kappa`` came from: the tuning file, or lowered by :func:`lower_until_safe`."""
    return "tuning" + ("" if tried[-1]["kappa"] == designed else ", lowered for margins and hunting")


# ------------------------------------------------------------------------------------- hunting
def hunting(p: CepsParams, law: AssistLaw, chk: HuntingCheck) -> dict[str, Any]:
    """Run the :class:`HuntingCheck` on its design model with ``law`` in the loop.

    Returns the median swing [rad] of the last window of each phase, its ratio
    to the window before [1], and ``sustained`` (docstring of :class:`HuntingCheck`).
    """
    ts = hunting_run(p, law, chk)
    t, th, om = ts.t, ts["theta_sw"], ts["omega_sw"]
    out: dict[str, Any] = {}
    sustained = False
    for phase, end in (("hands_off", chk.t_hold), ("hold", chk.duration)):
        o = oscillation.sustained(t, th, om, end, chk.window, chk.lc_angle, chk.decay)
        out[f"{phase}_residual"], out[f"{phase}_ratio"] = o.amplitude, o.ratio
        sustained = sustained or o.sustained
    out["sustained"] = bool(sustained)
    return out


def hunting_run(p: CepsParams, law: AssistLaw, chk: HuntingCheck) -> Any:
    """The :class:`HuntingCheck`'s run on its design model with ``law`` in the loop: its time series
    (plant outputs and the law's, ``ctrl.<name>``)."""
    rise = lambda t, T: T * 0.5 * (1 - np.cos(np.pi * np.clip(t / chk.t_rise, 0.0, 1.0)))  # noqa: E731

    def T_drv(t: np.ndarray) -> np.ndarray:
        return np.where(
            t < chk.t_release,
            rise(t, chk.T_hold),
            np.where(t < chk.t_hold, 0.0, rise(t - chk.t_hold, chk.T_small)),
        )

    return design_model_run(p, law, chk, T_drv, chk.duration, f"hunting check {law.name}")


def design_model_run(
    p: CepsParams,
    law: AssistLaw,
    chk: HuntingCheck,
    T_drv: Callable[[np.ndarray], np.ndarray],
    duration: float,
    label: str,
) -> Any:
    """``law`` on the hunting check's design model and rack spring, driven by the driver torque
    ``T_drv(t)`` [N m] for ``duration`` [s]: its time series."""
    from ceps_ctrl.closed_loop import SimOptions, cached_loop
    from plant.ceps import design_model, state_scales
    from plant.sensors import channels

    m = design_model(chk.model, "torque", "lag")
    pp = param_sets.replace(p, **{"rack_port.k_ld": chk.k_ld})
    cl = cached_loop(m, law.model, channels(pp), SimOptions(rtol=1e-4))
    return cl.run(
        duration,
        lambda t: {"T_drv": T_drv(t), "F_ld": 0 * t, "v_veh": 0 * t},
        m.pvec(pp),
        law.pc,
        xc0=law.xc0(),
        x_scale=m.vector("state", state_scales(pp, m)),
        label=label,
    )


def smoothest_needed(
    p: CepsParams, opts: DesignOptions, make: Callable[[float], AssistLaw], candidates: tuple, factor: float
) -> tuple[AssistLaw, float, list[dict[str, Any]]]:
    """The law at ``factor`` times the first candidate (smallest smoothing) whose margins hold at
    the design points and that does not hunt on the design model (the largest candidate when
    none passes; the report says so)."""
    tried = []
    c = candidates[-1]
    for c in sorted(candidates):
        law = make(float(c))
        s = checked(p, law, opts.points)
        h = hunting(p, law, opts.hunting) if s["pass"] else {"sustained": None}
        tried.append(
            {"value": float(c), "margins_pass": s["pass"], "pm_min_deg": s["pm_min_deg"],
             "gm_min_db": s["gm_min_db"], **h}
        )  # fmt: skip
        if s["pass"] and not h["sustained"]:
            break
    value = float(c) * factor
    return make(value), value, tried


def lower_until_safe(
    p: CepsParams, opts: DesignOptions, make: Callable[[float], AssistLaw], kappa: float
) -> tuple[AssistLaw, dict[str, Any], list[dict[str, Any]]]:
    """The law at ``kappa``, or at ``kappa factor^k`` for the first ``k`` at which its margins hold and
    it does not hunt on the design model (:func:`hunting`); the last tried when none does.

    Returns the law, its margins' summary (with the hunting check under ``hunting``) and the
    tunings tried.
    """
    tried = []
    k = kappa
    law, s, h = None, None, {"sustained": None}
    for step in range(opts.safer.steps + 1):
        law = make(k)
        s = checked(p, law, opts.points)
        h = hunting(p, law, opts.hunting) if s["pass"] else {"sustained": None}
        tried.append(
            {"kappa": k, "pm_min_deg": s["pm_min_deg"], "gm_min_db": s["gm_min_db"],
             "all_stable": s["all_stable"], "pass": s["pass"], "hunting": h["sustained"]}
        )  # fmt: skip
        if s["pass"] and not h["sustained"]:
            break
        if step < opts.safer.steps:
            k *= opts.safer.factor
    assert law is not None and s is not None
    s["hunting"] = h
    return law, s, tried


def safer_tuning(
    d: Design, holds: Callable[[AssistLaw], bool], opts: DesignOptions
) -> tuple[AssistLaw | None, list[dict[str, Any]]]:
    """A safer tuning of a designed law for a check it fails (e.g. the comparison's robustness
    cases): its spec's compensated share ``kappa`` times ``safer.factor`` per step, at most
    ``safer.steps`` steps, until ``holds(law)``. Returns the first law that holds (None when none
    does, or the law compensates no friction) and the tried ``kappa`` values with their verdicts."""
    spec = d.law.spec
    k = spec.kappa(d.params)
    if k is None:
        return None, []
    tried = []
    for _ in range(opts.safer.steps):
        k *= opts.safer.factor
        law = spec.law(param_sets.replace(d.params, **{spec.compensation: k}), d.law.name)
        ok = bool(holds(law))
        tried.append({"kappa": k, "holds": ok})
        if ok:
            return law, tried
    return None, tried
