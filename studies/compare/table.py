"""The comparison's table: one row per law from the grouped results, and declared columns with units.

:func:`summarise` gives each row its quantities in SI (module docstring of
:mod:`studies.compare.compare`); :data:`COLUMNS` declares the full table's columns (key, header,
display unit and scale, format); the counter and estimate columns come from the laws' specs
(:func:`spec_columns`), so a law kind added later brings its own. :data:`SCORECARD` is the
short table an engineer reads first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.design import Design
from studies.compare import bench, score
from studies.compare.compare import REFERENCE, Results, friction_width, result_at, torque_width
from studies.compare.scenario import FAULT_KINDS, CompareScenario


@dataclass(frozen=True)
class Column:
    """A column: ``key`` in the row dicts (SI values), ``header``, display ``unit`` and ``scale`` from
    SI, ``fmt`` of a display value; ``si_unit`` the unit of the CSV (the SI one)."""

    key: str
    header: str
    unit: str
    scale: float
    fmt: str
    si_unit: str


DEG = 180.0 / math.pi
_SI = {"%": "1", "deg": "rad", "N*m/kN": "N*m/N", "": "1", "us": "s", "deg/s": "rad/s", "N*m/deg": "N*m/rad"}


def _c(key: str, header: str, unit: str, scale: float, fmt: str, si_unit: str | None = None) -> Column:
    return Column(key, header, unit, scale, fmt, si_unit if si_unit is not None else _SI.get(unit, unit))


SCORECARD = (
    _c("removed_median", "friction removed, grid median", "%", 100.0, "{:.0f}"),
    _c("removed_worst", "removed, worst point", "%", 100.0, "{:.0f}"),
    _c("loop_distance_median", "distance to the frictionless loop", "deg", DEG, "{:.2f}"),
    _c("characteristic_deviation", "characteristic deviation", "%", 100.0, "{:.1f}"),
    _c("hands_off_damping_min", "hands-off damping, worst speed", "", 1.0, "{:.2f}"),
    _c("mc_removed_p05", "Monte Carlo removed, 5th percentile", "%", 100.0, "{:.0f}"),
    _c("unstable_or_cycling", "unstable or cycling plants", "", 1.0, "{}"),
    _c(
        "pm_min",
        "worst phase margin (rest, presliding, sliding; torque sensor and current command)",
        "deg",
        1.0,
        "{:.1f}",
        "deg",
    ),
)

COLUMNS = (
    *SCORECARD[:3],
    _c("loop_distance_worst", "distance, worst point", "deg", DEG, "{:.2f}"),
    _c("unsettled", "unsettled loops (not scored)", "", 1.0, "{:.0f}"),
    _c("changes_assist", "changes the assist, not only the friction", "", 1.0, "{}"),
    SCORECARD[3],
    _c(
        "on_centre_gradient", "on-centre gradient of the characteristic", "N*m/deg", math.pi / 180.0, "{:.3f}"
    ),
    _c("characteristic_width", "characteristic width at 0 deg", "N*m", 1.0, "{:.3f}"),
    # the first comparison's single point: 3 N m, 1 Hz (and its old measure, of the width at 0 deg)
    _c("mean_width", "mean torque width (old point)", "N*m", 1.0, "{:.3f}"),
    _c("mean_width_map", "the map's mean torque width (old point)", "N*m", 1.0, "{:.3f}"),
    _c("mean_width_ref", "the frictionless map's mean torque width (old point)", "N*m", 1.0, "{:.3f}"),
    _c("T_width", "torque width at 0 deg (old point)", "N*m", 1.0, "{:.3f}"),
    _c("T_width_friction", "friction-caused part (old point)", "N*m", 1.0, "{:.3f}"),
    _c("removed_old", "removed of the widths' magnitudes (old measure, old point)", "%", 100.0, "{:.0f}"),
    _c("removed_at_old_point", "removed (old point)", "%", 100.0, "{:.0f}"),
    _c("angle_width", "angle width at 0 N m (old point)", "deg", DEG, "{:.2f}"),
    _c("closure", "loop closure (old point)", "", 1.0, "{:.3f}"),
    _c("feel_gain", "inverse-input gain", "N*m/kN", 1e3, "{:.2f}"),
    _c("ho_overshoot", "bench hands-off overshoot", "%", 100.0, "{:.1f}"),
    _c("ho_settling", "bench hands-off settling", "s", 1.0, "{:.2f}"),
    _c("ho_residual", "bench hands-off residual oscillation", "deg", DEG, "{:.3f}"),
    _c("ho_offset", "bench hands-off final offset", "deg", DEG, "{:.2f}"),
    SCORECARD[4],
    _c("hands_off_overshoot_max", "vehicle hands-off overshoot, worst speed", "%", 100.0, "{:.1f}"),
    _c("deadband", "torque range at centre (ramp)", "N*m", 1.0, "{:.2f}"),
    _c("hold_residual", "hold residual oscillation", "deg", DEG, "{:.3f}"),
    _c("arm_hold_residual", "hold with the arms, residual oscillation", "deg", DEG, "{:.3f}"),
    _c("limit_cycle", "limit cycle", "", 1.0, "{}"),
    _c("chatter", "chatter (torque, current or angle)", "", 1.0, "{}"),
    _c("t_conv", "observer convergence from a wrong initial state", "s", 1.0, "{:.3f}"),
    _c("i_rms", "RMS current (old point)", "A", 1.0, "{:.1f}"),
    _c("energy", "battery energy per period (old point)", "J", 1.0, "{:.1f}"),
    _c("solve_median", "step time median", "us", 1e6, "{:.1f}"),
    _c("solve_p99", "step time p99", "us", 1e6, "{:.1f}"),
    _c("solve_max", "step time max", "us", 1e6, "{:.1f}"),
    # weave (studies.vehicle.weave, SI): ISO 13674-1's names with what each width is taken on
    _c("weave_torque_at_0g", "weave torque at 0 g (half the loop width)", "N*m", 1.0, "{:.2f}"),
    _c("weave_torque_deadband", "weave torque deadband (torque width at 0 deg)", "N*m", 1.0, "{:.2f}"),
    _c("weave_torque_hysteresis", "weave torque hysteresis (angle width at 0 N m)", "deg", DEG, "{:.1f}"),
    _c("arm_weave_torque_deadband", "weave with the arms: torque width at 0 deg", "N*m", 1.0, "{:.2f}"),
    _c("mc_removed_median", "Monte Carlo removed, median", "%", 100.0, "{:.0f}"),
    SCORECARD[5],
    _c("mc_loop_distance_median", "Monte Carlo loop distance, median", "deg", DEG, "{:.2f}"),
    _c("mc_unstable", "Monte Carlo plants unstable", "", 1.0, "{:.0f}"),
    _c("mc_limit_cycles", "Monte Carlo plants with a limit cycle", "", 1.0, "{:.0f}"),
    _c("mc_chatter", "Monte Carlo plants with chatter", "", 1.0, "{:.0f}"),
    _c("mc_envelope", "Monte Carlo plants leaving the envelope", "", 1.0, "{:.0f}"),
    _c("mc_fallback", "Monte Carlo plants where the law fell back", "", 1.0, "{:.0f}"),
    SCORECARD[6],
    SCORECARD[7],
    _c("gm_min", "worst gain margin", "dB", 1.0, "{:.1f}", "dB"),
    _c("disk_alpha_min", "worst symmetric disk margin", "", 1.0, "{:.2f}"),
    _c(
        "pm_min_sliding",
        "worst phase margin in sliding, at the torque sensor (the design's verdict)",
        "deg",
        1.0,
        "{:.1f}",
        "deg",
    ),
    _c("stable_runs", "all runs finite, in the envelope", "", 1.0, "{}"),
    _c("faults_detected", "sensor faults detected (of those injected)", "", 1.0, "{:.0f}"),
    _c("fault_rate_ok", "no current step beyond the rate limit in any fault", "", 1.0, "{}"),
    *(
        col
        for kind in FAULT_KINDS
        for col in (
            _c(f"fault_{kind}_detected", f"{kind.replace('_', ' ')}: detected", "", 1.0, "{:.0f}"),
            _c(f"fault_{kind}_t_detect", f"{kind.replace('_', ' ')}: time to detect", "s", 1.0, "{:.3f}"),
            _c(
                f"fault_{kind}_di_step", f"{kind.replace('_', ' ')}: largest current step", "A", 1.0, "{:.1f}"
            ),
            _c(f"fault_{kind}_dT_tb", f"{kind.replace('_', ' ')}: torque transient", "N*m", 1.0, "{:.2f}"),
            _c(f"fault_{kind}_stable", f"{kind.replace('_', ' ')}: stable", "", 1.0, "{}"),
        )
    ),
)


def spec_columns(des: dict[str, Design]) -> tuple[Column, ...]:
    """Columns of the compared laws' declared counters (summed over all tests) and estimates (RMS error
    in the old point's Lissajous run, share of the true signal's range)."""
    out: dict[str, Column] = {}
    for d in des.values():
        for c in d.law.spec.counters:
            out.setdefault(
                f"count_{c.name}", _c(f"count_{c.name}", f"{c.meaning} (all tests)", "", 1.0, "{:.0f}")
            )
        for e in d.law.spec.estimates:
            key = f"{e.name}_error"
            out.setdefault(
                key, _c(key, f"{e.meaning} estimate RMS error, of its range", "%", 100.0, "{:.1f}")
            )
    return tuple(out.values())


def grid_columns(sc: CompareScenario) -> tuple[Column, ...]:
    """One column of the share removed per grid point."""
    return tuple(
        _c(grid_key(A, f), f"removed at {A:g} N m, {f:g} Hz", "%", 100.0, "{:.0f}")
        for A, f in sc.lissajous.points()
    )


def vehicle_columns(sc: CompareScenario) -> tuple[Column, ...]:
    """The vehicle releases' columns per speed and kind."""
    out = []
    for v in sc.vehicle.speeds:
        for kind in ("turn", "pulse"):
            k = vehicle_key(float(v), kind)
            what = f"{kind} release {v * 3.6:.0f} km/h"
            out += [
                _c(f"{k}_overshoot", f"{what}: overshoot", "%", 100.0, "{:.1f}"),
                _c(f"{k}_damping", f"{what}: damping", "", 1.0, "{:.2f}"),
                _c(f"{k}_yaw_rate_overshoot", f"{what}: yaw-rate overshoot", "%", 100.0, "{:.1f}"),
                _c(f"{k}_settling", f"{what}: settling", "s", 1.0, "{:.2f}"),
                _c(f"{k}_offset", f"{what}: angle held by friction", "deg", DEG, "{:.2f}"),
            ]
    return tuple(out)


def columns(des: dict[str, Design], sc: CompareScenario) -> tuple[Column, ...]:
    """The full table's columns: :data:`COLUMNS`, the specs', the grid's and the vehicle's."""
    i = [c.key for c in COLUMNS].index("solve_max") + 1
    return COLUMNS[:i] + spec_columns(des) + COLUMNS[i:] + grid_columns(sc) + vehicle_columns(sc)


def grid_key(A: float, f: float) -> str:
    return f"removed_{A:g}Nm_{f:g}Hz".replace(".", "_")


def vehicle_key(speed: float, kind: str) -> str:
    return f"v{speed * 3.6:.0f}kmh_{kind}"


def _lissajous_grid(g: Results, row: str, sc: CompareScenario) -> dict[str, Any]:
    """The grid's shares removed and loop distances of ``row``, their summaries, the old point's measures."""
    L = sc.lissajous
    out: dict[str, Any] = {}
    removed, distance, unsettled = {}, {}, set()
    for pt in L.points():
        r, ref, mp = (result_at(g, n, "lissajous", pt) for n in (row, REFERENCE, "map"))
        if r is None or ref is None or mp is None:
            continue
        if r.metrics.get("unsettled") or ref.metrics.get("unsettled") or mp.metrics.get("unsettled"):
            unsettled.add(pt)
        removed[pt] = score.removed(friction_width(r), friction_width(mp), friction_width(ref))
        s, rs = r.series, ref.series
        distance[pt] = score.loop_distance(s["phase"], s["theta"], rs["phase"], rs["theta"])
        out[grid_key(*pt)] = removed[pt]
    rs_ = score.grid_summary(removed, unsettled)
    ds = score.grid_summary(distance, unsettled, worst_is_low=False)
    out.update(
        {
            "removed_median": rs_.median,
            "removed_worst": rs_.worst,
            "removed_worst_point": list(rs_.worst_point) if rs_.worst_point else None,
            "loop_distance_median": ds.median,
            "loop_distance_worst": ds.worst,
            "unsettled": float(len(unsettled)),
            "unsettled_points": sorted([list(p) for p in unsettled]),
        }
    )
    old = (L.old_amplitude, L.old_frequency)
    r, ref, mp = (result_at(g, n, "lissajous", old) for n in (row, REFERENCE, "map"))
    if r is not None and ref is not None and mp is not None:
        H = torque_width(r)
        W = friction_width(r)
        out.update(
            {
                "mean_width": W,
                "mean_width_map": friction_width(mp),
                "mean_width_ref": friction_width(ref),
                "T_width": H,
                "T_width_change": H - torque_width(mp),
                "T_width_friction": H - torque_width(ref),
                "removed_old": score.removed_of_magnitudes(H, torque_width(mp), torque_width(ref)),
                "removed_at_old_point": removed.get(old, float("nan")),
                "angle_width": r.metrics["angle_width_at_zero_torque"],
                "closure": r.metrics["loop_closure"],
            }
        )
    if r is not None:
        keep = ("i_rms", "energy", "solve_median", "solve_p99", "solve_max")
        out.update({k: r.metrics[k] for k in keep if k in r.metrics})
        out.update({k: v for k, v in r.metrics.items() if k.endswith("_error")})
    return out


def _not_scored(d: dict[str, Any], sc: CompareScenario) -> None:
    """A law that changes the assist scores no friction removed: its loops differ from the map's by the
    assist it changed, not only by friction (more assist divides the friction the driver feels by the
    larger boost), so the share removed is not a friction measure for it. Its grid shares become 0,
    the unequal-assist values stay as ``raw_<key>``."""
    for key in [grid_key(A, f) for A, f in sc.lissajous.points()] + [
        "removed_median",
        "removed_worst",
        "removed_at_old_point",
    ]:
        if key in d:
            d[f"raw_{key}"] = d[key]
            d[key] = 0.0


def _characteristic(g: Results, row: str, sc: CompareScenario) -> dict[str, Any]:
    r, ref = result_at(g, row, "characteristic"), result_at(g, REFERENCE, "characteristic")
    if r is None or ref is None:
        return {}
    dev = bench.characteristic_deviation(r, ref)
    return {
        "characteristic_deviation": dev,
        "changes_assist": bool(dev > sc.characteristic.deviation_max),
        "on_centre_gradient": r.metrics["on_centre_gradient"],
        "characteristic_width": r.metrics["characteristic_width_at_zero_angle"],
    }


def _vehicle(g: Results, row: str, sc: CompareScenario) -> dict[str, Any]:
    out: dict[str, Any] = {}
    damping, overshoot, cycles = [], [], []
    for v in sc.vehicle.speeds:
        for kind in ("turn", "pulse"):
            r = result_at(g, row, "vehicle", (float(v), kind))
            if r is None:
                continue
            k = vehicle_key(float(v), kind)
            m = r.metrics
            for q in ("overshoot", "damping", "yaw_rate_overshoot", "settling", "offset", "residual"):
                out[f"{k}_{q}"] = m[q]
            damping.append(m["damping"])
            overshoot.append(m["overshoot"])
            cycles.append(bool(m["limit_cycle"]))
    if damping:
        out.update(
            {
                "hands_off_damping_min": float(min(damping)),
                "hands_off_overshoot_max": float(max(overshoot)),
                "vehicle_limit_cycle": any(cycles),
            }
        )
    return out


def _holds(g: Results, row: str, sc: CompareScenario) -> dict[str, Any]:
    out: dict[str, Any] = {}
    ho = result_at(g, row, "hands_off")
    if ho is not None:
        m = ho.metrics
        out.update(
            {
                "ho_overshoot": m["overshoot"],
                "ho_settling": m["settling"],
                "ho_residual": m["residual"],
                "ho_offset": m["offset"],
                "ho_limit_cycle": bool(m["limit_cycle"]),
            }
        )
    rh = result_at(g, row, "ramp_hold")
    if rh is not None:
        m = rh.metrics
        out.update(
            {
                "deadband": m["torque_range_in_centre_window"],
                "hold_residual": m["residual"],
                "hold_reversals": m["reversals"],
                "hold_limit_cycle": bool(m["limit_cycle"]),
            }
        )
    ah = result_at(g, row, "arm_hold")
    if ah is not None:
        out.update(
            {
                "arm_hold_residual": ah.metrics["residual"],
                "arm_hold_limit_cycle": bool(ah.metrics["limit_cycle"]),
            }
        )
    where = []
    for test in ("hands_off", "ramp_hold", "arm_hold"):
        r, ref = result_at(g, row, test), result_at(g, REFERENCE, test)
        if r is not None and ref is not None and row != REFERENCE:
            hit, on = bench.chatter_of(r, ref, sc.chatter, sc.limit_cycle.decay)
            if hit:
                where.append(f"{test}: {on}")
    out["chatter"] = bool(where)
    out["chatter_where"] = "; ".join(where)
    return out


def _weaves(g: Results, row: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for test, prefix in (("weave", "weave_"), ("arm_weave", "arm_weave_")):
        r = result_at(g, row, test)
        if r is not None:
            out.update(
                {
                    prefix + k: r.metrics[k]
                    for k in ("torque_hysteresis", "torque_deadband", "torque_at_0g")
                    if k in r.metrics
                }
            )
    return out


def _faults(g: Results, row: str, sc: CompareScenario) -> dict[str, Any]:
    """Per fault kind: detected, time to detect [s], largest current step [A] and whether it was
    within the rate limit, the largest torsion-bar torque difference to the run without the fault
    [N m] and stable; over the kinds ``faults_detected`` (how many), ``fault_rate_ok``."""
    ref = result_at(g, row, "faults", (None,))
    if ref is None:
        return {}
    out: dict[str, Any] = {}
    detected, rate_ok = 0, True
    runs = {c.point[0]: r for c, r in g.get((row, "faults"), [])}
    for kind in FAULT_KINDS:
        r = runs.get(kind)
        if r is None:
            continue
        pre = f"fault_{kind}_"
        out[pre + "stable"] = bool(r.ok and r.envelope_inside)
        if not r.ok:
            rate_ok = False
            continue
        m = r.metrics
        out[pre + "detected"] = m["detected"]
        out[pre + "t_detect"] = m["t_detect"]
        out[pre + "di_step"] = m["di_step"]
        rate_ok = rate_ok and bool(m["rate_ok"])
        detected += int(m["detected"] == 1.0)
        if ref.ok:
            t = r.series["t"]
            after = t >= sc.faults.fault_time
            T_ref = np.interp(t[after], ref.series["t"], ref.series["T_tb"])
            out[pre + "dT_tb"] = float(np.max(np.abs(r.series["T_tb"][after] - T_ref)))
    out["faults_detected"] = float(detected)
    out["fault_rate_ok"] = rate_ok
    return out


def summarise(g: Results, des: dict[str, Design], sc: CompareScenario) -> list[dict[str, Any]]:
    """One row per law (the reference last) with the table's quantities, SI."""
    out = []
    for row in [*des, REFERENCE]:
        d: dict[str, Any] = {"law": row, "kind": des[row].law.kind if row in des else "map"}
        d.update(_lissajous_grid(g, row, sc))
        d.update(_characteristic(g, row, sc))
        if d.get("changes_assist"):
            _not_scored(d, sc)
        d.update(_vehicle(g, row, sc))
        d.update(_holds(g, row, sc))
        d.update(_weaves(g, row))
        d.update(_faults(g, row, sc))
        # the faults are judged apart (_faults): their runs carry the injected failures
        runs = [r for key, lst in g.items() if key[0] == row and key[1] != "faults" for _, r in lst]
        if row in des:
            for c in des[row].law.spec.counters:
                d[f"count_{c.name}"] = float(sum(r.counters.get(c.name, 0.0) for r in runs if r.ok))
        obs = result_at(g, row, "observer")
        if obs is not None:
            d["t_conv"] = obs.metrics["t_conv"]
        feel = result_at(g, row, "inverse", (sc.inverse.f_feel,))
        if feel is not None:
            d["feel_gain"] = feel.metrics["mag"]
        d["stable_runs"] = all(r.ok and r.envelope_inside for r in runs)
        cycles = ("ho_limit_cycle", "hold_limit_cycle", "arm_hold_limit_cycle", "vehicle_limit_cycle")
        d["limit_cycle"] = any(bool(d.get(k, False)) for k in cycles)
        d["unstable_or_cycling"] = (
            "yes" if (not d["stable_runs"] or d["limit_cycle"] or d["chatter"]) else "no"
        )
        if row in des:
            m = des[row].report["margins"]
            w = m.get("all_worst", {})
            d.update(
                {
                    "pm_min": w.get("pm_min_deg", m["pm_min_deg"]),
                    "gm_min": w.get("gm_min_db", m["gm_min_db"]),
                    "disk_alpha_min": w.get("disk_alpha_min", float("nan")),
                    "pm_min_sliding": m["pm_min_deg"],
                    "margins_pass": m["pass"],
                }
            )
        out.append(d)
    return out


def add_monte_carlo(rows: list[dict[str, Any]], mc: Any) -> None:
    """The Monte Carlo's per-law summary into the rows
    (:meth:`studies.compare.monte_carlo.MonteCarloResult.summary`)."""
    summ = mc.summary()
    for d in rows:
        s = summ.get(d["law"])
        if s is None:
            continue
        d.update(s)
        if d.get("changes_assist"):  # no friction score for a law that changes the assist (_not_scored)
            for k in ("mc_removed_median", "mc_removed_p05"):
                d[f"raw_{k}"], d[k] = d[k], 0.0
        d["unstable_or_cycling"] = f"{s['mc_bad_plants']} of {s['mc_plants']}"


def display(row: dict[str, Any], c: Column) -> str:
    """A row's value in a column's display unit ("-" when missing or not finite)."""
    v = row.get(c.key)
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    v = float(v) * c.scale
    return "-" if not math.isfinite(v) else c.fmt.format(v)
