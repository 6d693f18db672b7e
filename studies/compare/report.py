"""Figures, tables and notes of the comparison (:mod:`studies.compare.compare`).

``compare.md`` opens with the scorecard (:data:`studies.compare.table.SCORECARD`, eight columns)
and one sentence saying which law is best on this evidence and what holds it back
(:func:`verdict`); the full table is in ``compare.csv`` (SI units in the headers) and
``compare_table.json``; ``summary.json`` carries per law the scorecard's keys with a ``units``
table beside them (fractions as 0..1, counts as integers).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from studies.study import StudyResult

# summary.json: per law, key -> (row key, unit); fractions 0..1, counts integers
SUMMARY = {
    "removed_median": ("removed_median", "1"),
    "removed_worst": ("removed_worst", "1"),
    "removed_worst_point": ("removed_worst_point", "[N*m, Hz]"),
    "characteristic_deviation": ("characteristic_deviation", "1"),
    "changes_assist": ("changes_assist", "bool"),
    "loop_distance_deg": ("loop_distance_median", "deg"),
    "mc_removed_median": ("mc_removed_median", "1"),
    "mc_removed_p05": ("mc_removed_p05", "1"),
    "mc_unstable": ("mc_unstable", "count"),
    "mc_limit_cycles": ("mc_limit_cycles", "count"),
    "mc_chatter": ("mc_chatter", "count"),
    "mc_envelope": ("mc_envelope", "count"),
    "mc_fallback": ("mc_fallback", "count"),
    "hands_off_damping_min": ("hands_off_damping_min", "1"),
    "hands_off_overshoot_max": ("hands_off_overshoot_max", "1"),
    "limit_cycle": ("limit_cycle", "bool"),
    "chatter": ("chatter", "bool"),
    "faults_detected": ("faults_detected", "count"),
    "fault_rate_ok": ("fault_rate_ok", "bool"),
    "pm_min_deg": ("pm_min", "deg"),
    "gm_min_db": ("gm_min", "dB"),
}
COUNTS = {k for k, (_, u) in SUMMARY.items() if u == "count"}


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    return str(o)


def _faults_md(rows: list[dict[str, Any]], sc: Any) -> list[str]:
    """The faults table of compare.md: per law and fault, detected (and when), the largest current
    step against the rate limit, the torque transient, stable."""
    from controllers import standard_map
    from studies.compare.scenario import FAULT_KINDS

    laws = [r for r in rows if "fault_rate_ok" in r]
    if not laws:
        return []
    fs = sc.faults
    limit = standard_map.load_params().di_max / standard_map.load_params().sample_rate
    md = [
        "",
        f"Sensor faults from {fs.fault_time:g} s of a {fs.amplitude:g} N m, {fs.frequency:g} Hz sine steer "
        f"(torque sensor stuck; offset {fs.torque_offset:g} N m; motor angle lost; current gain "
        f"x{fs.current_gain:g}): detected after [ms] (- without a monitor, no if it stayed on the law), "
        f"the largest current step per ECU sample [A] (limit {limit:g} A), the largest torsion-bar torque "
        "difference to the run without the fault [N m], unstable runs marked:",
        "",
        "| law | " + " | ".join(k.replace("_", " ") for k in FAULT_KINDS) + " | rate limit kept |",
        "|---|" + "---|" * (len(FAULT_KINDS) + 1),
    ]
    for r in laws:
        cells = []
        for k in FAULT_KINDS:
            pre = f"fault_{k}_"
            if not r.get(pre + "stable", False):
                cells.append("**unstable**")
                continue
            det = r.get(pre + "detected", math.nan)
            when = "-" if not math.isfinite(det) else (
                f"{1e3 * r[pre + 't_detect']:.0f} ms" if det == 1.0 else "no"
            )  # fmt: skip
            cells.append(
                f"{when}; {r.get(pre + 'di_step', math.nan):.1f} A; {r.get(pre + 'dT_tb', math.nan):.2f} N m"
            )
        md.append(
            f"| {r['law']} | " + " | ".join(cells) + f" | {'yes' if r['fault_rate_ok'] else '**no**'} |"
        )
    return md


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """``summary.json``: per law the :data:`SUMMARY` keys (degrees converted; NaN as null) and the units."""
    from studies.compare.compare import REFERENCE

    laws = {}
    for r in rows:
        if r["law"] == REFERENCE:
            continue
        d = {}
        for key, (src, _unit) in SUMMARY.items():
            v = r.get(src)
            if v is None:
                continue
            if isinstance(v, (bool, np.bool_)):
                d[key] = bool(v)
            elif isinstance(v, (list, tuple)):
                d[key] = list(v)
            else:
                v = float(v)
                if key == "loop_distance_deg":
                    v = math.degrees(v)
                d[key] = int(v) if key in COUNTS else (v if math.isfinite(v) else None)
        d["kind"] = r.get("kind")
        laws[r["law"]] = d
    return {"laws": laws, "units": {k: u for k, (_, u) in SUMMARY.items()}}


TROUBLED_SHARE = 0.1  # the share of Monte Carlo plants a sound law may misbehave on [1]


def _sound(r: dict[str, Any], with_mc: bool) -> bool:
    """No nominal cycle, chatter or failed run, and few troubled plants (:func:`verdict`)."""
    if r.get("limit_cycle") or r.get("chatter") or not r.get("stable_runs", True):
        return False
    if not with_mc:
        return True
    bad, plants = r.get("mc_bad_plants", 0), r.get("mc_plants", 0)
    return plants == 0 or bad <= TROUBLED_SHARE * plants


def verdict(rows: list[dict[str, Any]], mc: Any) -> str:
    """One sentence: which law is best on this evidence and what holds it back.

    The best is the law (not the map, not one that changes the assist) with the highest Monte Carlo
    5th percentile of the share removed when the Monte Carlo ran, else the highest grid median,
    among the sound laws when there are any: a sound law holds no limit cycle and no chatter in
    the nominal runs, every nominal run stays stable in the envelope, and at most
    :data:`TROUBLED_SHARE` of the Monte Carlo plants make it unstable, cycle or chatter (a law that
    removes more on paper but misbehaves on most plants is not the one to put on a car). What holds
    it back is its weakest measure against the map or the frictionless reference.
    """
    from studies.compare.compare import REFERENCE

    by = {r["law"]: r for r in rows}
    cands = [r for r in rows if r["law"] not in ("map", REFERENCE) and not r.get("changes_assist")]
    key = "mc_removed_p05" if mc is not None else "removed_median"
    cands = [r for r in cands if math.isfinite(float(r.get(key, math.nan)))]
    if not cands:
        return "No law compensates friction at equal assist on this evidence; the map stays."
    sound = [r for r in cands if _sound(r, mc is not None)]
    best = max(sound or cands, key=lambda r: float(r[key]))
    n = best["law"]
    what = (
        f"{100 * best['removed_median']:.0f} % of the map's friction removed at the grid median "
        f"(worst {100 * best['removed_worst']:.0f} %"
        + (
            f" at {best['removed_worst_point'][0]:g} N m, {best['removed_worst_point'][1]:g} Hz)"
            if best.get("removed_worst_point")
            else ")"
        )
    )
    if mc is not None:
        what += (
            f", {100 * best['mc_removed_p05']:.0f} % on the worst 5 % of {best.get('mc_plants', '?')} plants"
        )
    held = []
    bad = str(best.get("unstable_or_cycling", "no"))
    if mc is not None and not bad.startswith("0 "):
        held.append(f"it is unstable, cycles or chatters on {bad} plants")
    if not best.get("stable_runs", True):
        held.append("a nominal run failed or left the envelope")
    if best.get("limit_cycle"):
        held.append("it holds a limit cycle in a nominal hands-off return or hold")
    if best.get("chatter"):
        held.append(f"it chatters ({best.get('chatter_where', '')})")
    mp = by.get("map", {})
    if best.get("hands_off_damping_min", 1.0) < mp.get("hands_off_damping_min", 0.0) - 1e-9:
        held.append(
            f"its hands-off return is less damped than the map's (worst {best['hands_off_damping_min']:.2f} "
            f"against {mp['hands_off_damping_min']:.2f})"
        )
    if best.get("margins_pass") is False:
        held.append(
            f"it misses the required margins (worst phase margin {best.get('pm_min', math.nan):.1f} deg)"
        )
    if best.get("unsettled"):
        held.append(f"{best['unsettled']:.0f} of its grid loops did not settle")
    if not held:
        worst = best.get("removed_worst", math.nan)
        held.append(
            f"its worst grid point removes only {100 * worst:.0f} %"
            if worst < 0.6
            else "nothing on this evidence beyond the residual friction"
        )
    assists = [r["law"] for r in rows if r.get("changes_assist")]
    tail = (
        f" ({', '.join(assists)} change the assist, not only the friction, and are not ranked.)"
        if assists
        else ""
    )
    return f"On this evidence **{n}** is best: {what}; what holds it back: {'; '.join(held)}.{tail}"


def tables(
    res: StudyResult,
    rows: list[dict[str, Any]],
    robust: list[dict[str, Any]] | None,
    safer: list[dict[str, Any]] | None,
    des: dict[str, Any],
    sc: Any,
    mc: Any,
) -> None:
    """``compare.md`` (scorecard, verdict, the robustness and safer-tuning tables), ``compare.csv`` and
    ``compare_table.json`` (the full table), ``summary.json``."""
    from studies.compare import table

    full = [c for c in table.columns(des, sc) if any(c.key in r for r in rows)]
    lines = ["law," + ",".join(f"{c.key} [{c.si_unit}]" for c in full)]
    for r in rows:
        vals = []
        for c in full:
            v = r.get(c.key)
            if v is None:
                vals.append("")
            elif isinstance(v, (bool, np.bool_)):
                vals.append(str(int(v)))
            elif isinstance(v, str):
                vals.append(f'"{v}"')
            else:
                vals.append(f"{float(v):.10g}")
        lines.append(r["law"] + "," + ",".join(vals))
    res.texts["compare.csv"] = "\n".join(lines) + "\n"
    card = table.SCORECARD
    L = sc.lissajous
    md = [
        "# Assist laws compared",
        "",
        verdict(rows, mc),
        "",
        "| law | " + " | ".join(f"{c.header} [{c.unit}]" if c.unit else c.header for c in card) + " |",
        "|---|" + "---|" * len(card),
    ]
    for r in rows:
        name = r["law"] + (" (changes the assist, not only the friction)" if r.get("changes_assist") else "")
        md.append(f"| {name} | " + " | ".join(table.display(r, c) for c in card) + " |")
    amps = ", ".join(f"{a:g}" for a in L.amplitudes)
    freqs = ", ".join(f"{f:g}" for f in L.frequencies)
    md += [
        "",
        f"Friction removed: `1 - |H_law - H_ref| / (H_map - H_ref)` of the mean torque width (loop area over "
        "angle span), "
        f"signed (over-compensation counts against a law), on the grid {amps} N m x {freqs} Hz (rack "
        f"spring {L.load.k_ld / 1e6:g} MN/m); unsettled loops are not scored. Characteristic deviation: RMS "
        "difference of the quasi-static characteristic's mean branch from the frictionless map's, of its "
        f"range; above {100 * sc.characteristic.deviation_max:.0f} % a law changes the assist. Hands-off "
        "damping: the vehicle's free-control return at "
        + ", ".join(f"{v * 3.6:.0f}" for v in sc.vehicle.speeds)
        + " km/h, worst of turn and pulse. "
        + ("Monte Carlo: see below. " if mc is not None else "Monte Carlo: not run (`--monte-carlo N`). ")
        + "The full table is compare.csv (SI) and compare_table.json; summary.json holds these keys.",
    ]
    counted = table.spec_columns(des)
    counters = [c for c in counted if c.key.startswith("count_") and any(c.key in r for r in rows)]
    if counters:
        md += [
            "",
            "What the laws count (their specs' counters, summed over every nominal run):",
            "",
            "| law | " + " | ".join(c.header for c in counters) + " |",
            "|---|" + "---|" * len(counters),
        ]
        md += [
            f"| {r['law']} | " + " | ".join(table.display(r, c) for c in counters) + " |"
            for r in rows
            if any(c.key in r for c in counters)
        ]
    md += _faults_md(rows, sc)
    if mc is not None:
        o = mc.options
        md += [
            "",
            f"Monte Carlo: {len(mc.rows)} plants (seed {o.seed}, tolerances {o.tolerances or 'shipped'}), "
            f"{mc.failed} failed to run.",
        ]
    if robust:
        md += [
            "",
            "Robustness (each law designed for the nominal set; the old measure's point):",
            "",
            "| case | law | stable | limit cycle | mean torque width [N m] | removed [%] "
            "| benefit retained [%] |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in robust:
            md.append(
                f"| {r['case']} | {r['law']} | {'yes' if r['stable'] else 'NO'} | "
                f"{'YES' if r['limit_cycle'] else 'no'} | {_num(r['width'], 1, '{:.3f}')} | "
                f"{_num(r['removed'], 100, '{:.0f}')} | {_num(r['retained'], 100, '{:.0f}')} |"
            )
    if safer:
        md += [
            "",
            "Safer tunings offered by the design procedure (kappa lowered until each failed case holds):",
            "",
            "| law | failed cases | kappa designed | kappa safer | holds | removed, nominal plant [%] |",
            "|---|---|---|---|---|---|",
        ]
        for r in safer:
            md.append(
                f"| {r['law']} | {', '.join(r['failed'])} | {_num(r['kappa'], 1, '{:.3g}')} | "
                f"{_num(r.get('kappa_safer'), 1, '{:.3g}')} | {'yes' if r['holds'] else 'NO'} | "
                f"{_num(r['removed_nominal'], 100, '{:.0f}')} |"
            )
    res.texts["compare.md"] = "\n".join(md) + "\n"
    res.texts["compare_table.json"] = json.dumps(
        {
            "rows": rows,
            "robustness": robust,
            "safer_tunings": [{k: v for k, v in r.items() if k != "law_params"} for r in safer or []],
        },
        indent=2,
        default=_jsonable,
    )
    res.texts["summary.json"] = json.dumps(summary(rows), indent=2, default=_jsonable)


def _num(v: Any, scale: float, fmt: str) -> str:
    return "-" if v is None or not math.isfinite(float(v)) else fmt.format(float(v) * scale)


def _colors(rows: list[str]) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    cyc = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    out, k = {}, 0
    for r in rows:
        if r == "frictionless":
            out[r] = "k"
        else:
            out[r] = cyc[k % len(cyc)]
            k += 1
    return out


def figures(res: StudyResult, g: dict, sc: Any, rows: list[str], table_rows: list[dict[str, Any]]) -> None:
    """Overlay figures per test; the frictionless reference is the dashed black curve."""
    import matplotlib.pyplot as plt

    from studies.compare.compare import REFERENCE, result_at
    from studies.compare.table import grid_key

    col = _colors(rows)

    def style(row: str) -> dict[str, Any]:
        return {
            "color": col[row],
            "ls": "--" if row == REFERENCE else "-",
            "lw": 1.6 if row == "map" else 1.1,
        }

    L = sc.lissajous
    # Lissajous at the old amplitude, one panel per frequency
    fs = list(L.frequencies)
    fig, axs = plt.subplots(1, len(fs), figsize=(5.2 * len(fs), 4.4), squeeze=False)
    for ax, f in zip(axs[0], fs, strict=True):
        for row in rows:
            r = result_at(g, row, "lissajous", (L.old_amplitude, float(f)))
            if r is not None:
                ax.plot(np.degrees(r.series["theta"]), r.series["T"], label=row, **style(row))
        ax.set_title(f"{L.old_amplitude:g} N m, {f:g} Hz")
        ax.set_xlabel("steering-wheel angle [deg]")
        ax.set_ylabel("steering-wheel torque [N m]")
        ax.grid(True, alpha=0.3)
    axs[0][0].legend(fontsize=7)
    fig.suptitle(
        f"Lissajous (paper Fig. 12) per assist law, rack spring {L.load.k_ld / 1e6:g} MN/m; "
        "dashed: the map on the frictionless plant"
    )
    fig.tight_layout()
    res.figures["lissajous"] = fig

    # the share removed over the grid
    laws = [r for r in table_rows if r["law"] != REFERENCE]
    amps, freqs = list(L.amplitudes), list(L.frequencies)
    fig, axs = plt.subplots(1, len(laws), figsize=(2.6 * len(laws) + 1, 3.4), squeeze=False)
    for ax, r in zip(axs[0], laws, strict=True):
        unset = {tuple(p) for p in r.get("unsettled_points", [])}
        # an unsettled loop is not scored: grey, not the colour of a share it was never given
        M = np.array(
            [[np.nan if (a, f) in unset else r.get(grid_key(a, f), np.nan) for f in freqs] for a in amps],
            float,
        )
        cmap = plt.get_cmap("RdYlGn").copy()
        cmap.set_bad("0.85")
        im = ax.imshow(100 * M, vmin=-100, vmax=100, cmap=cmap, origin="lower", aspect="auto")
        for i, a in enumerate(amps):
            for j, f in enumerate(freqs):
                txt = (
                    "unsettled"
                    if (a, f) in unset
                    else ("-" if not np.isfinite(M[i, j]) else f"{100 * M[i, j]:.0f}")
                )
                ax.text(j, i, txt, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(freqs)), [f"{f:g}" for f in freqs])
        ax.set_yticks(range(len(amps)), [f"{a:g}" for a in amps])
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(r["law"] + (" (changes assist)" if r.get("changes_assist") else ""), fontsize=9)
    axs[0][0].set_ylabel("driver-torque amplitude [N m]")
    fig.colorbar(im, ax=axs[0].tolist(), label="friction removed [%] (100: frictionless, 0: map)")
    fig.suptitle(
        "Share of the map's friction-caused torque width removed over the Lissajous grid (signed widths; "
        "grey: not scored, the loop did not settle)"
    )
    res.figures["removed_grid"] = fig

    # the steering characteristic
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.4))
    ref = result_at(g, REFERENCE, "characteristic")
    for row in rows:
        r = result_at(g, row, "characteristic")
        if r is None:
            continue
        th = np.degrees(r.series["theta"])
        a1.plot(th, r.series["T_mean"], label=row, **style(row))
        if ref is not None:
            a2.plot(th, r.series["T_mean"] - ref.series["T_mean"], label=row, **style(row))
    a1.set_xlabel("steering-wheel angle [deg]")
    a1.set_ylabel("mean branch of the hands' torque [N m]")
    a1.set_title("Quasi-static steering characteristic (slow ramp both ways)")
    a2.set_xlabel("steering-wheel angle [deg]")
    a2.set_ylabel("mean branch minus the frictionless map's [N m]")
    a2.set_title("Deviation from the frictionless map's characteristic")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    a1.legend(fontsize=7)
    fig.tight_layout()
    res.figures["characteristic"] = fig

    _inverse_figure(res, g, sc, rows, style)
    _bench_figure(res, g, sc, rows, style)
    _vehicle_figure(res, g, sc, rows, style, table_rows)
    _arm_figure(res, g, sc, rows, style)
    if any(key[1] == "weave" for key in g):
        _weave_figure(res, g, rows, style)


def _inverse_figure(res: StudyResult, g: dict, sc: Any, rows: list[str], style: Any) -> None:
    import matplotlib.pyplot as plt

    from studies.compare.compare import result_at
    from studies.compare.scenario import inverse_scenario
    from studies.standard import inverse_input

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for row in rows:
        pts = [(float(f), result_at(g, row, "inverse", (float(f),))) for f in sc.inverse.frequencies]
        pts = [(f, r) for f, r in pts if r is not None]
        if pts:
            f = np.array([p_[0] for p_ in pts])
            a1.semilogx(
                f,
                1e3 * np.array([p_[1].metrics["mag"] for p_ in pts]),
                marker="o",
                ms=3,
                label=row,
                **style(row),
            )
            a2.semilogx(f, [p_[1].metrics["phase"] for p_ in pts], marker="o", ms=3, label=row, **style(row))
    first = result_at(g, "map", "inverse", (float(sc.inverse.frequencies[0]),))
    if first is not None:
        est = inverse_input.static_estimate(
            g[("map", "inverse")][0][0].plant,
            inverse_scenario(sc, float(sc.inverse.frequencies[0])),
            first.metrics["T_tb_mean"],
        )
        a1.axhline(
            1e3 * est["G0"], color="0.4", ls=":", lw=1, label="static estimate (map): eta_b r / (1 + K_a)"
        )
    a1.axvline(sc.inverse.f_feel, color="0.6", lw=0.8)
    a1.set_ylabel("|steering-wheel torque / rack force| [N m/kN]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("rack-force frequency [Hz]")
    a1.set_title("Inverse input (paper Fig. 13), wheel held: road feel per assist law")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=7)
    res.figures["inverse_input"] = fig


def _bench_figure(res: StudyResult, g: dict, sc: Any, rows: list[str], style: Any) -> None:
    import matplotlib.pyplot as plt

    from studies.compare.compare import result_at

    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 9))
    for row in rows:
        r = result_at(g, row, "hands_off")
        if r is not None:
            a1.plot(r.series["t"], np.degrees(r.series["theta"]), label=row, **style(row))
        r = result_at(g, row, "ramp_hold")
        if r is not None:
            s_ = r.series
            a2.plot(np.degrees(s_["theta_ramp"]), s_["T_ramp"], label=row, **style(row))
            a3.plot(s_["t_hold"], np.degrees(s_["theta_hold"]), label=row, **style(row))
    L = sc.lissajous
    a1.set_xlabel("time after release [s]")
    a1.set_ylabel("steering-wheel angle [deg]")
    a1.set_title(
        f"Bench hands-off return from {sc.hands_off.T_hold:g} N m (rack spring {L.load.k_ld / 1e6:g} MN/m)"
    )
    a2.set_xlabel("steering-wheel angle [deg]")
    a2.set_ylabel("driver torque [N m]")
    a2.set_title("Slow ramp through centre: torque vs angle")
    a3.set_xlabel("time in the hold [s]")
    a3.set_ylabel("steering-wheel angle [deg]")
    a3.set_title(f"Hold at {sc.ramp_hold.T_small:g} N m (inside the map's deadband): stick-slip or rest")
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    a1.legend(fontsize=7)
    fig.tight_layout()
    res.figures["hands_off_hold"] = fig


def _vehicle_figure(
    res: StudyResult, g: dict, sc: Any, rows: list[str], style: Any, table_rows: list[dict[str, Any]]
) -> None:
    import matplotlib.pyplot as plt

    from studies.compare.compare import result_at
    from studies.compare.table import vehicle_key

    speeds = [float(v) for v in sc.vehicle.speeds]
    fig, axs = plt.subplots(3, len(speeds), figsize=(3.8 * len(speeds), 9), squeeze=False)
    for j, v in enumerate(speeds):
        for i, kind in enumerate(("turn", "pulse")):
            ax = axs[i][j]
            for row in rows:
                r = result_at(g, row, "vehicle", (v, kind))
                if r is not None:
                    ax.plot(r.series["t"], np.degrees(r.series["theta"]), label=row, **style(row))
            ax.axhline(0, color="0.5", lw=0.6)
            ax.set_title(
                f"{v * 3.6:.0f} km/h, release from a {'0.2 g turn' if kind == 'turn' else 'torque pulse'}",
                fontsize=9,
            )
            ax.set_xlabel("time after release [s]")
            ax.set_ylabel("steering-wheel angle [deg]")
            ax.grid(True, alpha=0.3)
    axs[0][0].legend(fontsize=7)
    gs = axs[2][0].get_gridspec()
    for a in axs[2]:
        a.remove()
    ax = fig.add_subplot(gs[2, :])
    for r in table_rows:
        d = [min(r.get(f"{vehicle_key(v, k)}_damping", np.nan) for k in ("turn", "pulse")) for v in speeds]
        ax.plot(np.array(speeds) * 3.6, d, marker="o", label=r["law"], **style(r["law"]))
    ax.set_xlabel("vehicle speed [km/h]")
    ax.set_ylabel("damping ratio of the return [1]")
    ax.set_title("Hands-off return: the worse of turn and pulse per speed (1: no overshoot)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    fig.suptitle("Hands-off release on the single-track vehicle (free control)")
    fig.tight_layout()
    res.figures["vehicle_release"] = fig


def _arm_figure(res: StudyResult, g: dict, sc: Any, rows: list[str], style: Any) -> None:
    import matplotlib.pyplot as plt

    from studies.compare.compare import result_at

    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    for row in rows:
        r = result_at(g, row, "arm_hold")
        if r is not None:
            s_ = r.series
            a1.plot(s_["t"], np.degrees(s_["theta"]), label=row, **style(row))
            a2.plot(s_["t"], s_["T_tb"], label=row, **style(row))
            a3.plot(s_["t"], s_["i_m"], label=row, **style(row))
    a = sc.arm
    a1.set_title(
        f"Hold with the driver's arms on the wheel (J {a.J_arm:g} kg m^2, k {a.k_arm:g} N m/rad, "
        f"c {a.c_arm:g} N m s/rad): hunting as a driver feels it",
        fontsize=9,
    )
    a1.set_ylabel("steering-wheel angle [deg]")
    a2.set_ylabel("torsion-bar torque [N m]")
    a3.set_ylabel("motor current [A]")
    a3.set_xlabel("time [s]")
    for ax in (a1, a2, a3):
        ax.grid(True, alpha=0.3)
    a1.legend(fontsize=7)
    fig.tight_layout()
    res.figures["arm_hold"] = fig


def _weave_figure(res: StudyResult, g: dict, rows: list[str], style: Any) -> None:
    import matplotlib.pyplot as plt

    from studies.compare.compare import result_at

    fig, axs = plt.subplots(2, 2, figsize=(12, 9), sharey="row")
    for k, (test, what) in enumerate(
        (("weave", "wheel on the angle rig"), ("arm_weave", "driver's arms on the wheel"))
    ):
        ax, aw = axs[k]
        for row in rows:
            r = result_at(g, row, test)
            if r is not None:
                w = r.series
                ax.plot(w["a_y"] / 9.80665, w["T"], label=row, **style(row))
                aw.plot(np.degrees(w["theta"]), w["T"], label=row, **style(row))
        ax.set_xlabel("lateral acceleration [g]")
        ax.set_ylabel("steering-wheel torque [N m]")
        ax.set_title(f"{what}: torque vs lateral acceleration (torque at 0 g)", fontsize=9)
        aw.set_xlabel("steering-wheel angle [deg]")
        aw.set_title(f"{what}: torque vs angle (deadband: torque width at 0 deg)", fontsize=9)
        for a in (ax, aw):
            a.grid(True, alpha=0.3)
            a.axvline(0.0, color="0.6", lw=0.8)
    axs[0][0].legend(fontsize=7)
    fig.suptitle("On-centre weave (ISO 13674-1, 100 km/h, 0.2 Hz, 0.2 g) per assist law")
    fig.tight_layout()
    res.figures["weave"] = fig


def monte_carlo_figure(res: StudyResult, mc: Any, sc: Any) -> None:
    """The laws' distributions over the plants: share removed and loop distance (each plant's mean over
    the frequencies), the 5th percentile marked, and the counts of bad plants."""
    import matplotlib.pyplot as plt

    laws = list(mc.laws)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.8))
    summ = mc.summary()
    for i, n in enumerate(laws):
        rem = mc.plant_scores(n, "removed")
        dist = np.degrees(mc.plant_scores(n, "loop_distance"))
        for ax, v, p5 in ((a1, 100 * rem, 100 * summ[n]["mc_removed_p05"]), (a2, dist, None)):
            v = v[np.isfinite(v)]
            if v.size:
                ax.boxplot([v], positions=[i], widths=0.6, showfliers=True)
                ax.plot(
                    np.full(v.size, i) + 0.15 * (np.random.default_rng(i).random(v.size) - 0.5),
                    v,
                    ".",
                    color=f"C{i}",
                    ms=3,
                    alpha=0.6,
                )
            if p5 is not None and math.isfinite(p5):
                ax.plot(i, p5, "v", color="r", ms=7)
        bad = [
            summ[n][k] for k in ("mc_unstable", "mc_limit_cycles", "mc_chatter", "mc_envelope", "mc_fallback")
        ]
        for k, b in enumerate(bad):
            a3.bar(
                i + (k - 2) * 0.15,
                b,
                0.15,
                color=f"C{k}",
                label=None if i else ["unstable", "limit cycle", "chatter", "left envelope", "fell back"][k],
            )
    for ax in (a1, a2, a3):
        ax.set_xticks(range(len(laws)), laws)
        ax.grid(True, axis="y", alpha=0.3)
    a1.axhline(100, color="k", lw=0.8, ls="--")
    a1.axhline(0, color="0.5", lw=0.8)
    a1.set_ylabel("friction removed [%] (plant's mean over the frequencies)")
    a1.set_title("Share removed over the plants (red: 5th percentile)")
    a2.set_ylabel("distance to the frictionless loop [deg]")
    a2.set_title("Loop distance over the plants")
    a3.set_ylabel("plants [1]")
    a3.set_title(f"Plants of {len(mc.rows)} where the law failed a check")
    a3.legend(fontsize=7)
    fig.suptitle(
        f"Monte Carlo: each law designed once on the nominal set, on {len(mc.rows)} drawn plants "
        f"(seed {mc.options.seed})"
    )
    fig.tight_layout()
    res.figures["monte_carlo"] = fig


def robust_figure(res: StudyResult, robust: list[dict[str, Any]], sc: Any) -> None:
    """Benefit retained per perturbed case; unstable or limit-cycling laws marked, not drawn as values."""
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in robust))
    laws = [n for n in dict.fromkeys(r["law"] for r in robust) if n != "map"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.8 / max(1, len(laws))
    for j, n in enumerate(laws):
        for i, c in enumerate(cases):
            r = next(x for x in robust if x["case"] == c and x["law"] == n)
            x = i + (j - (len(laws) - 1) / 2) * width
            v = r["retained"]
            if not r["stable"]:
                ax.text(x, 0.05, "unstable", rotation=90, ha="center", va="bottom", color="r", fontsize=8)
            elif r["limit_cycle"]:
                ax.text(x, 0.05, "limit cycle", rotation=90, ha="center", va="bottom", color="r", fontsize=8)
            elif math.isfinite(v):
                ax.bar(x, 100 * v, width, color=f"C{j}")
        ax.bar(0, 0, 0, color=f"C{j}", label=n)  # every law in the legend, drawn or marked
    ax.axhline(100, color="k", lw=0.8, label="nominal benefit")
    ax.set_xticks(range(len(cases)))
    ax.set_xticklabels(cases)
    ax.set_ylabel("friction benefit retained [% of nominal]")
    ax.set_title("Robustness: laws designed for the nominal set, on perturbed plants")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    res.figures["robustness"] = fig


def notes(
    rows: list[dict[str, Any]],
    robust: list[dict[str, Any]] | None,
    sc: Any,
    safer: list[dict[str, Any]] | None,
    mc: Any,
) -> list[str]:
    L = sc.lissajous
    out = [
        f"grid {', '.join(f'{a:g}' for a in L.amplitudes)} N m "
        f"x {', '.join(f'{f:g}' for f in L.frequencies)} Hz; "
        f"old measure at {L.old_amplitude:g} N m, {L.old_frequency:g} Hz; frictionless: the map on the plant "
        f"with every friction force x {sc.frictionless_scale:g}."
    ]
    for r in rows:
        if r.get("changes_assist"):
            out.append(
                f"{r['law']}: changes the assist, not only the friction (characteristic deviation "
                f"{100 * r['characteristic_deviation']:.0f} %)"
            )
        if r.get("limit_cycle"):
            out.append(f"{r['law']}: LIMIT CYCLE in a hands-off return or a hold")
        if r.get("chatter"):
            out.append(f"{r['law']}: CHATTER ({r['chatter_where']})")
        if r.get("unsettled"):
            pts = "; ".join(f"{a:g} N m {f:g} Hz" for a, f in r.get("unsettled_points", []))
            out.append(f"{r['law']}: unsettled loops, not scored: {pts}")
        if not r.get("stable_runs", True):
            out.append(f"{r['law']}: a run failed or left the physical envelope")
        if r.get("margins_pass") is False:
            out.append(f"{r['law']}: the linearised loop misses the required margins at a design point")
    for r in robust or []:
        if not r["stable"] or r["limit_cycle"]:
            out.append(
                f"robustness {r['case']}: {r['law']} {'unstable' if not r['stable'] else 'limit cycle'}"
            )
    for r in safer or []:
        if r["holds"]:
            out.append(
                f"{r['law']}: safer tuning kappa {r['kappa_safer']:.3g} (designed {r['kappa']:.3g}) holds "
                f"in {', '.join(r['failed'])}; it removes {100 * r['removed_nominal']:.0f} % on the "
                f"nominal plant ({r['law']}-safer.toml)"
            )
        else:
            out.append(f"{r['law']}: no safer tuning found that holds in {', '.join(r['failed'])}")
    if mc is not None and mc.failed:
        out.append(
            f"Monte Carlo: {mc.failed} plants failed to run (see the sweep folder {mc.options.folder})"
        )
    return out
