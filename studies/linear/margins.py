"""Margins of the assist loop along the boost curve, with and without the lead compensator.

At each torsion-bar torque ``T_tb`` of the scenario grid and each vehicle speed,
the operating point is solved with the standard map in the loop (the driver
torque equals ``T_tb`` at a steady point), the plant is linearised and
discretised at the ECU rate (ZOH) and the loop is opened at the torque sensor
(:func:`studies.linear.common.assist_loop`). Reported: gain margin (ratio and
dB), phase margin [deg] over all crossovers, stability margin ``min |1 + L|``,
closed-loop stability. Regimes: *rest* (friction presliding: the mechanism is
held by the bristle springs, the loop gain is small) and *sliding* at the bias
rate (friction is the Stribeck slope: the free mechanism, the critical case).
"No lead" sets the lead zero onto its pole (unity compensator).

Two wheels (``wheel``): *free* -- the driver holds the wheel by a torque (torque port), the
driver torque equals ``T_tb`` at the steady point; *held* -- the wheel is held by the angle
rig (angle port; the inverse-input test, a driver's firm grip) and the rack force ``F_ld`` is
solved so that the steady torsion-bar torque is ``T_tb`` (:func:`held_point`). The held
wheel closes another loop (the column rings against the rig-held wheel through the torsion
bar, not against the wheel's inertia), so its margins are checked too; with the law as
shipped (lead in), not for the no-lead variant. Sliding, the held wheel turns at
``-|rate|``: the rig yields to the rack force, which back-drives the column (the inverse
input's loading branch, where the closed loop is least damped).

Each point has a status (column ``status`` of the tables):

* ``0`` stable: its margins are numbers; a margin without a crossing (``|L| < 1``
  everywhere: no phase margin; no -180 deg crossing below ``|L| = 1``: no gain margin) is
  infinite, not a large number, and is drawn as "no crossing" at the axis edge;
* ``1`` unstable closed loop: its margins mean nothing and are not drawn as values, only
  as "unstable" at the bottom edge;
* ``2`` no operating point found: not analysed, drawn as such.

Verdict: the law passes when every analysed point of every regime is stable with
``pm >= pm_min`` and ``gm >= gm_min_db`` (an infinite margin meets any requirement);
points without an operating point are counted and named in the notes, not judged.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.operating_point import OperatingPointError
from ceps_ctrl.params import array_param, choice, param
from ceps_ctrl.progress import bar as progress_bar
from controllers import standard_map
from controllers.base import AssistLaw
from controllers.standard_map import StandardMapParams
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, plant_params
from studies.study import Metric, Study, StudyContext, StudyResult, Table

REGIMES = {"rest": ("rest",), "sliding": ("sliding",), "both": ("rest", "sliding")}
WHEELS = {"free": ("free",), "held": ("held",), "both": ("free", "held")}
STABLE, UNSTABLE, NO_POINT = 0, 1, 2
COLUMNS = {"v_veh": "m/s", "T_tb": "N*m", "status": "1", "gm": "1", "gm_db": "dB", "pm": "deg", "sm": "1",
           "f_pm": "Hz", "stable": "1"}
VARIANT_STYLE = {"lead": ("-", "o"), "no_lead": ("--", "s"), "held": (":", "D")}
VARIANT_NAMES = {"lead": "with lead", "no_lead": "no lead", "held": "with lead, wheel held"}
UNSTABLE_STYLE = {"marker": "x", "color": "k", "ms": 8, "mew": 2}  # black: no speed has that colour
HELD_TOLERANCE = 1e-3  # [N m] torsion-bar torque error of a held-wheel point's rack force
HELD_ITERATIONS = 12  # secant steps on the rack force at most
HELD_RETRIES = 4  # halvings of a secant step whose operating point did not settle
EDGE_SPREAD = 0.04  # [N m] horizontal spacing of edge markers of different speeds and variants
VARIANT_SLOT = {"lead": 0.0, "no_lead": 0.33, "held": 0.66}  # their offsets, in EDGE_SPREADs


@dataclass(frozen=True)
class MarginsScenario:
    T_tb: tuple = array_param("N*m", "torsion-bar torques along the boost curve", gt=0)
    v_veh: tuple = array_param("m/s", "vehicle speeds", ge=0)
    regimes: str = choice("friction regimes analysed", tuple(REGIMES))
    wheel: str = choice("the wheel free (torque port), held by the rig (angle port), or both", tuple(WHEELS))
    pm_min: float = param("rad", "required phase margin", gt=0)
    gm_min_db: float = param("1", "required gain margin [dB]", gt=0)
    f_drift: float = param("Hz", "closed-loop modes slower than this are not judged", ge=0)
    op: OperatingPointSpec


def without_lead(ctrl: StandardMapParams) -> StandardMapParams:
    """The map with the lead zero moved onto its pole (compensator = 1)."""
    return param_sets.replace(ctrl, **{"lead.f_z": ctrl.lead.f_p})


def held_point(p: Any, spec: OperatingPointSpec, law: AssistLaw, T_tb: float, v: float) -> Any:
    """The held-wheel operating point whose torsion-bar torque is ``T_tb`` [N m] at speed ``v`` [m/s].

    The rack force is solved by secant steps (the torque grows monotonically with it on a
    branch), at most :data:`HELD_ITERATIONS`, to :data:`HELD_TOLERANCE`; a force at which the
    operating point does not settle is moved halfway back to the last one that did (at most
    :data:`HELD_RETRIES` times a step).

    Raises:
        OperatingPointError: no point, or the torque not reached.
    """
    k_tb = p.torsion_bar.k_tb

    def torque(F: float) -> tuple[float, Any]:
        op = operating_point(p, spec, law, F_ld=F, v_veh=v)
        return k_tb * (op.x["theta_sw"] - op.x["theta_ww"]) - T_tb, op

    F0 = 0.0
    e0, op = torque(F0)
    F1 = T_tb / max(float(p.rack_pinion.G), 1e-300)
    for _ in range(HELD_ITERATIONS):
        for _ in range(HELD_RETRIES):
            try:
                e1, op1 = torque(F1)
                break
            except OperatingPointError:
                F1 = 0.5 * (F0 + F1)
        else:
            raise OperatingPointError(f"held wheel: no operating point near F_ld = {F1:.4g} N")
        if abs(e1) < HELD_TOLERANCE:
            return op1
        if e1 == e0:
            break
        F0, F1, e0 = F1, F1 - e1 * (F1 - F0) / (e1 - e0), e1
    raise OperatingPointError(f"held wheel: T_tb = {T_tb:g} N m not reached (error {e0:.3g} N m)")


def margins_grid(
    p, law: AssistLaw, sc: MarginsScenario, regime: str, show: bool = True, bar: Any = None,
    wheel: str = "free",
) -> dict[str, np.ndarray]:  # fmt: skip
    """Margins and status at every (v_veh, T_tb) point of the scenario in one regime (module docstring).

    ``bar``: a progress bar to advance per point (None: one of its own, if ``show``); ``wheel``:
    ``"free"`` (torque port) or ``"held"`` (angle port, rack force solved, :func:`held_point`).
    """
    port = "torque" if wheel == "free" else "angle"
    # held: the rig yields to the rack force, which back-drives the column (the inverse input's loading
    # branch, the critical one); free: the driver turns the wheel into the torque
    rate = -abs(sc.op.rate) if wheel == "held" else sc.op.rate
    spec = param_sets.replace(sc.op, regime=regime, driver_port=port, rate=rate)
    pp = plant_params(p, spec)
    rows: dict[str, list[float]] = {k: [] for k in COLUMNS}
    own = bar is None
    bar = progress_bar(len(sc.v_veh) * len(sc.T_tb), f"margins {regime}", "point", show) if own else bar
    for v in sc.v_veh:
        for T in sc.T_tb:
            try:
                op = (operating_point(p, spec, law, T_drv=T, v_veh=v) if wheel == "free"
                      else held_point(p, spec, law, T, v))  # fmt: skip
            except OperatingPointError:
                vals = {"status": NO_POINT, "gm": np.nan, "gm_db": np.nan, "pm": np.nan, "sm": np.nan,
                        "f_pm": np.nan, "stable": np.nan}
            else:
                al = assist_loop(pp, law, op, spec.driver_port, n_settle=spec.n_settle, f_drift=sc.f_drift)
                lp = al.loop
                vals = {"status": STABLE if lp.stable else UNSTABLE, "gm": lp.gm, "gm_db": lp.gm_db,
                        "pm": lp.pm, "sm": lp.sm, "f_pm": lp.w_pm / (2 * math.pi), "stable": float(lp.stable)}
            for k, val in {"v_veh": v, "T_tb": T, **vals}.items():
                rows[k].append(float(val))
            bar.update()
    if own:
        bar.close()
    return {k: np.array(v) for k, v in rows.items()}


def verdict(grid: dict[str, np.ndarray], sc: MarginsScenario) -> bool:
    """Every analysed point stable with the required margins (points without an operating point aside)."""
    done = grid["status"] != NO_POINT
    return bool(
        np.any(done)
        and np.all(grid["status"][done] == STABLE)
        and np.all(grid["pm"][done] >= math.degrees(sc.pm_min))
        and np.all(grid["gm_db"][done] >= sc.gm_min_db)
    )


def drawn_margin(grid: dict[str, np.ndarray], name: str) -> np.ndarray:
    """The margin ``name`` as drawn: its value at stable points with a crossing, NaN elsewhere."""
    y = np.asarray(grid[name], float).copy()
    y[(grid["status"] != STABLE) | ~np.isfinite(y)] = np.nan
    return y


def plot_margins(ax: np.ndarray, grids: dict[tuple[str, str], dict[str, np.ndarray]], sc: MarginsScenario,
                 regimes: tuple[str, ...]) -> None:
    """Phase (row 0) and gain margin (row 1) vs T_tb per regime (column): speeds by colour, variants by style.

    Stable points with a crossing are values; unstable points, margins without a crossing and
    points without an operating point are markers at the axis edges (their own legend entries).
    """
    from matplotlib.lines import Line2D

    speeds = list(sc.v_veh)
    for j, regime in enumerate(regimes):
        for (vname, reg), g in grids.items():
            if reg != regime:
                continue
            ls, mk = VARIANT_STYLE[vname]
            for i, v in enumerate(speeds):
                sel = np.isclose(g["v_veh"], v)
                T = g["T_tb"][sel]
                for row, name in ((0, "pm"), (1, "gm_db"), (2, "sm")):
                    a = ax[row, j]
                    a.plot(T, drawn_margin(g, name)[sel], ls=ls, marker=mk, ms=4, color=f"C{i}",
                           label=f"{VARIANT_NAMES[vname]}, {v * 3.6:g} km/h")
                    st, val = g["status"][sel], g[name][sel]
                    edge = a.get_xaxis_transform()  # x in data, y in axes fractions: the edges
                    for kind, mask, y, style in (
                        ("unstable", st == UNSTABLE, 0.03, UNSTABLE_STYLE),
                        ("no crossing", (st == STABLE) & np.isinf(val) & (name != "sm"), 0.97,
                         {"marker": "^", "color": f"C{i}", "ms": 7}),
                        ("no operating point", st == NO_POINT, 0.03,
                         {"marker": "s", "color": "0.5", "ms": 7, "mfc": "none"}),
                    ):
                        if np.any(mask):  # side by side, so that coinciding markers stay visible
                            slot = i - 0.5 * (len(speeds) - 1) + VARIANT_SLOT[vname]
                            dx = EDGE_SPREAD * slot
                            a.plot(T[mask] + dx, np.full(int(mask.sum()), y), ls="none", transform=edge,
                                   clip_on=False, label=f"{kind}: {VARIANT_NAMES[vname]}, {v * 3.6:g} km/h",
                                   **style)
        a_pm, a_gm, a_sm = ax[0, j], ax[1, j], ax[2, j]
        a_pm.axhline(math.degrees(sc.pm_min), color="k", lw=1.0)
        a_gm.axhline(sc.gm_min_db, color="k", lw=1.0)
        a_pm.text(0.99, math.degrees(sc.pm_min), f"required {math.degrees(sc.pm_min):.0f} deg", ha="right",
                  va="bottom", fontsize=7, transform=a_pm.get_yaxis_transform())
        a_gm.text(0.99, sc.gm_min_db, f"required {sc.gm_min_db:g} dB", ha="right", va="bottom", fontsize=7,
                  transform=a_gm.get_yaxis_transform())
        a_pm.set_title(f"friction {'presliding (rest)' if regime == 'rest' else 'sliding'}", fontsize=9)
        a_pm.set_ylabel("phase margin [deg]")
        a_gm.set_ylabel("gain margin [dB]")
        a_sm.set_ylabel("stability margin min|1 + L| [1]")
        a_sm.set_xlabel("torsion-bar torque at the operating point [N m]")
        for a, name, floor in ((a_pm, "pm", 2 * math.degrees(sc.pm_min)), (a_gm, "gm_db", 2 * sc.gm_min_db),
                               (a_sm, "sm", 1.0)):  # fmt: skip
            vals = [drawn_margin(g, name) for (_, reg), g in grids.items() if reg == regime]
            finite = np.concatenate(vals)[np.isfinite(np.concatenate(vals))]
            a.set_ylim(0.0, max(floor, 1.15 * float(finite.max())) if finite.size else floor)
            if not finite.size:
                why = ("|L| < 1 at every frequency: no phase crossover, the margin is infinite (triangles); "
                       "min|1 + L| below says how far the loop is from -1") if name == "pm" else (
                       "no point with a finite margin here (see the edge markers)")  # fmt: skip
                a.text(0.5, 0.55, textwrap.fill(why, 60), ha="center", va="center", fontsize=8, color="0.3",
                       transform=a.transAxes)  # fmt: skip
            a.grid(True, alpha=0.3)
            a.set_xlim(min(sc.T_tb) - 0.25, max(sc.T_tb) + 0.25)
    handles = [Line2D([], [], color=f"C{i}", label=f"{v * 3.6:g} km/h") for i, v in enumerate(speeds)]
    handles += [Line2D([], [], color="k", ls=VARIANT_STYLE[n][0], marker=VARIANT_STYLE[n][1], label=t)
                for n, t in VARIANT_NAMES.items() if any(k[0] == n for k in grids)]
    handles += [
        Line2D([], [], ls="none", label="closed loop unstable (no margin)", **UNSTABLE_STYLE),
        Line2D([], [], ls="none", marker="^", color="k", label="no crossing (margin infinite)"),
        Line2D([], [], ls="none", marker="s", mfc="none", color="0.5", label="no operating point"),
    ]
    ax[0, -1].legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.0))


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: MarginsScenario = ctx.scenario
    base = ctx.law
    variants = [("lead", base)]
    if base.name == "map":  # the map's lead is what the no-lead variant takes away
        variants.append(("no_lead", standard_map.law(without_lead(base.params))))
    regimes = REGIMES[sc.regimes]
    wheels = WHEELS[sc.wheel]
    runs = [(vname, ctrl, "free") for vname, ctrl in variants] if "free" in wheels else []
    runs += [("held", base, "held")] if "held" in wheels else []
    res = StudyResult()
    grids: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    total = len(runs) * len(regimes) * len(sc.v_veh) * len(sc.T_tb)
    with progress_bar(total, "margins", "point", ctx.progress) as bar:
        for vname, ctrl, wheel in runs:
            for regime in regimes:
                bar.set_description(f"margins {vname} {regime}")
                grids[(vname, regime)] = margins_grid(ctx.plant, ctrl, sc, regime, ctx.progress, bar, wheel)
    for vname, _, _ in runs:
        ok_all = True
        for regime in regimes:
            g = grids[(vname, regime)]
            key = f"{vname}_{regime}"
            res.tables[key] = Table(g, COLUMNS)
            ok = verdict(g, sc)
            ok_all &= ok
            st = g["status"]
            stable = st == STABLE
            pm = g["pm"][stable]
            gm = g["gm_db"][stable]
            res.metrics[f"{key}_pm_min"] = Metric(float(np.min(pm)) if pm.size else float("nan"), "deg",
                                                  f"worst phase margin over the stable points, {key}")
            res.metrics[f"{key}_gm_min"] = Metric(float(np.min(gm)) if gm.size else float("nan"), "dB",
                                                  f"worst gain margin over the stable points, {key}")
            sm = g["sm"][stable]
            res.metrics[f"{key}_sm_min"] = Metric(float(np.min(sm)) if sm.size else float("nan"), "1",
                                                  f"worst min|1+L| over the stable points, {key}")
            res.metrics[f"{key}_unstable_points"] = Metric(
                float(np.sum(st == UNSTABLE)), "1", f"points with an unstable closed loop, {key}")
            res.metrics[f"{key}_no_point"] = Metric(
                float(np.sum(st == NO_POINT)), "1", f"points without an operating point (not analysed), {key}"
            )
            res.metrics[f"{key}_all_stable"] = Metric(float(np.all(st == STABLE)), "1", "1 = all stable")
            res.metrics[f"{key}_pass"] = Metric(float(ok), "1", "1 = every analysed point meets both margins")
            for k in np.flatnonzero(st == NO_POINT):
                res.notes.append(f"{key}: no operating point at T_tb = {g['T_tb'][k]:g} N m, "
                                 f"v = {g['v_veh'][k] * 3.6:g} km/h (not analysed)")
        res.notes.append(
            f"{vname}: {'meets' if ok_all else 'does NOT meet'} pm >= {math.degrees(sc.pm_min):.0f} deg and "
            f"gm >= {sc.gm_min_db:g} dB at every analysed point"
        )
    fig, ax = plt.subplots(3, len(regimes), figsize=(5.5 * len(regimes) + 2.5, 9.5), sharex=True,
                           squeeze=False)  # fmt: skip
    plot_margins(ax, grids, sc, regimes)
    held = " and with the wheel held by the rig (dotted)" if "held" in wheels else ""
    fig.suptitle(
        "Assist-loop stability margins along the boost curve (no paper figure: design check of the paper's "
        f"Fig. 3 loop)\nassist law '{base.name}', loop opened at the torque sensor, ZOH at the ECU rate; "
        f"every vehicle speed of the scenario; the wheel free{held}",
        fontsize=10,
    )
    fig.tight_layout()
    res.figures["margins"] = fig
    return res


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("*_pass", "*_pm_min", "*_gm_min", "*_unstable_points", "*_no_point")

METRIC_KEYS = ("pm_min", "gm_min", "sm_min", "unstable_points", "no_point", "all_stable", "pass")


def metric_names(sc: MarginsScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc`` (the no-lead variant: only with the map in the loop)."""
    wheels = WHEELS[sc.wheel]
    names = (["lead", "no_lead"] if "free" in wheels else []) + (["held"] if "held" in wheels else [])
    return [f"{v}_{r}_{k}" if v != "no_lead" else f"no_lead_{r}_{k}*"
            for v in names for r in REGIMES[sc.regimes] for k in METRIC_KEYS]


STUDY = Study(
    "margins", "Assist-loop stability margins along the boost curve", MarginsScenario, "margins.toml", run,
    metric_names=metric_names,
)
