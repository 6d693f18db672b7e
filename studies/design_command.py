"""``ceps-ctrl design LAW``: design one assist law for a parameter set; write its TOML and report.

``design LAW [--params FILE] [--options FILE] [--tuning FILE] --out DIR`` writes ``DIR/LAW.toml``
(the law's parameter set, loadable by :func:`controllers.registry.load`), ``DIR/LAW-design.json``
(the whole report: gains with their sources, the tried tunings, margins per design point, the
hunting check) and ``DIR/LAW-design.md`` (the same for reading). ``--options`` is the design bench
(``controllers/params/design.toml``), ``--tuning`` the law's own tuning file (its shipped
``controllers/params/LAW.toml``; refused for a law that has none). A design whose linearised loop
is unstable, or misses the required margins, at a design point is said on stderr and the command
exits with status 1 (the files are still written, so the report can be read).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import check_output_dir, json_text, write_files


def add_command(sub: argparse._SubParsersAction) -> None:
    from controllers import registry

    ds = sub.add_parser("design", help="design one assist law for a parameter set; write its TOML and report")
    ds.add_argument("law", help=f"the law: {', '.join(registry.names())}")
    ds.add_argument("--out", required=True, help="output folder")
    ds.add_argument("--params", help="plant parameter file (default: shipped)")
    ds.add_argument("--options", help="design bench file (default: shipped controllers/params/design.toml)")
    ds.add_argument(
        "--tuning", help="the law's own tuning file (default: shipped controllers/params/LAW.toml)"
    )
    ds.set_defaults(func=cmd_design)


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


# headers of the tried-tunings tables (the report's keys are SI: residuals in rad)
_HEADS = {
    "value": "candidate",
    "pm_min_deg": "worst phase margin [deg]",
    "gm_min_db": "worst gain margin [dB]",
    "hands_off_residual": "hands-off median swing [deg]",
    "hands_off_ratio": "kept per window",
    "hold_residual": "hold median swing [deg]",
    "hold_ratio": "kept per window",
    "sustained": "hunts",
}


def _cell(key: str, v: Any) -> str:
    if key.endswith("_residual") and isinstance(v, float):
        return f"{math.degrees(v):.3f}"
    return _fmt(v)


def design_markdown(name: str, report: dict[str, Any], params_source: str) -> str:
    """The design report as Markdown: gains with sources, margins per point, tried tunings."""
    m = report["margins"]
    req = m["required"]
    lines = [
        f"# Design of law `{name}`",
        "",
        f"Parameter set: `{params_source}`. Verdict: "
        + ("**margins met**" if m["pass"] else "**margins NOT met**")
        + ("" if m["all_stable"] else ", **linearised loop UNSTABLE at a design point**")
        + f" (required: phase margin >= {req['pm_deg']:.0f} deg, gain margin >= {req['gm_db']:.0f} dB).",
        "",
        "## Gains and where they came from",
        "",
        "| gain | value | unit | source |",
        "|---|---|---|---|",
    ]
    for g, d in report.get("gains", {}).items():
        lines.append(f"| {g} | {d['value']:.6g} | {d['unit']} | {d['source']} |")
    lines += [
        "",
        "## Linearised loop at the design points (steady sliding, law in the loop)",
        "",
        "| column rate [rad/s] | vehicle speed [km/h] | torsion-bar torque [N m] | stable "
        "| phase margin [deg] | gain margin [dB] |",
        "|---|---|---|---|---|---|",
    ]
    for r in m["points"]:
        lines.append(
            f"| {r['rate']:g} | {r['v_veh'] * 3.6:g} | {r['T_tb']:g} | {'yes' if r['stable'] else 'NO'} "
            f"| {r['pm_deg']:.1f} | {r['gm_db']:.1f} |"
        )
    h = m.get("hunting")
    if h and h.get("sustained") is not None:
        lines += [
            "",
            "## Hunting check on the design model",
            "",
            f"Median swing after the release {math.degrees(h['hands_off_residual']):.3f} deg "
            f"(kept {h['hands_off_ratio']:.2f} per window), in the hold "
            f"{math.degrees(h['hold_residual']):.3f} deg (kept {h['hold_ratio']:.2f}): "
            + ("**sustained oscillation**" if h["sustained"] else "no sustained oscillation")
            + ".",
        ]
    for key, title in (
        ("smoothing_tried", f"Smoothing candidates tried: {report.get('smoothing', 'value')}"),
        ("tunings_tried", "Tunings tried"),
    ):
        rows = report.get(key)
        if not rows:
            continue
        cols = list(rows[0])
        heads = [_HEADS.get(c, c) for c in cols]
        lines += ["", f"## {title}", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_cell(c, r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def cmd_design(args: argparse.Namespace) -> int:
    from ceps_ctrl import params as param_sets
    from controllers import design as bench_design
    from controllers import registry
    from studies.cli import _plant_params

    spec = registry.get(args.law)
    if args.tuning and spec.tuning is None:
        raise CepsError(
            f"--tuning: law {args.law} takes no tuning file; its design reads the design bench only "
            "(--options)"
        )
    p, src = _plant_params(args.params)
    opts = bench_design.load_options(args.options)
    tuning = registry.load_tuning(args.law, args.tuning)
    out = Path(args.out)
    check_output_dir(out, "--out")
    t0 = time.perf_counter()
    print(f"designing {args.law} for {src} ...", file=sys.stderr, flush=True)
    d = registry.design(args.law, p, opts, tuning)
    report = {
        **d.report,
        "parameter_set": src,
        "options": str(args.options or bench_design.default_options_path()),
    }
    if spec.tuning is not None:
        report["tuning"] = str(args.tuning or spec.tuning.default_path())
    files = {
        out / f"{args.law}.toml": param_sets.dump_toml(
            d.params, f"law {args.law}, designed by ceps-ctrl design for {src} (report: {args.law}-design.md)"
        ),
        out / f"{args.law}-design.json": json_text(report),
        out / f"{args.law}-design.md": design_markdown(args.law, d.report, src),
    }
    written = write_files(files)
    m = d.report["margins"]
    print(
        f"designed {args.law} in {time.perf_counter() - t0:.0f} s: phase margin {m['pm_min_deg']:.1f} deg, "
        f"gain margin {m['gm_min_db']:.1f} dB at the worst design point"
    )
    for f in written:
        print(f"wrote {f}")
    if not m["all_stable"]:
        print(
            f"error: law {args.law}: the linearised loop is unstable at a design point (see the report)",
            file=sys.stderr,
        )
        return 1
    if not m["pass"]:
        print(f"error: law {args.law}: the required margins are not met (see the report)", file=sys.stderr)
        return 1
    return 0
