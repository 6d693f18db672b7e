"""The ``ceps-ctrl`` command line.

Every user error (bad file, unknown key, wrong unit, unknown study, unwritable
folder) is one message on stderr and exit status 2; never a traceback. Inputs
and the output folder are checked before any simulation starts. ``simulate``
writes ``timeseries.csv``, ``.json`` and ``.png`` into ``--out`` together (all
replaced or, on a failure such as a full disk, none) and leaves any other file
there alone.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError, ParameterError
from ceps_ctrl.results import check_output_dir, write_files
from ceps_ctrl.signals import EXIT_TERMINATED, Terminated, terminate_as_interrupt


def _plant_params(path: str | None):
    """Load a plant set; its warnings (e.g. passivity) become ``warning:`` lines on stderr."""
    from plant.ceps import default_params_path, load_params

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = load_params(path)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return p, str(path or default_params_path())


def cmd_params(args: argparse.Namespace) -> int:
    from plant.ceps import default_params_path

    path = args.file or str(default_params_path())
    p, _ = _plant_params(path)
    if args.action == "check":
        print(f"{path}: ok ({len(param_sets.leaves(p))} values)")
        return 0
    tree = param_sets.describe(p)
    if args.json:
        print(json.dumps(tree, indent=2))
    else:
        for name, spec, v in param_sets.leaves(p):
            unit = "" if spec.kind in ("choice", "int") else f" {spec.unit}"
            print(f"{name} = {v}{unit}    # {spec.doc}")
    return 0


SIMULATE_FILES = ("timeseries.csv", "timeseries.json", "timeseries.png")  # what simulate writes in --out


def cmd_simulate(args: argparse.Namespace) -> int:
    import io

    import matplotlib

    matplotlib.use("Agg")
    from controllers import standard_map
    from studies import scenario as sim_scenario
    from studies.plots import time_plot
    from studies.runner import simulate
    from studies.study import versions

    sc = sim_scenario.load(args.scenario)
    p, p_src = _plant_params(args.params)
    p = param_sets.replace(p, **{"rack_port.k_ld": sc.rack.k_ld, "rack_port.c_ld": sc.rack.c_ld})
    law = standard_map.law(standard_map.load_params(args.controller))
    sim_scenario.check_inputs(sc, 1.0 / law.model.Ts, str(args.scenario))
    out = Path(args.out)
    check_output_dir(out, "--out", files=SIMULATE_FILES)
    t0 = time.perf_counter()
    ts = simulate(
        p,
        law,
        sc.duration,
        sim_scenario.profiles(sc),
        sc.driver_port,
        sim_scenario.sim_options(sc, progress=True),
    )
    wall = time.perf_counter() - t0
    ts.meta.update(
        {
            "scenario": param_sets.describe(sc),
            "scenario_file": str(args.scenario),
            "parameter_set": {"source": p_src, "values": param_sets.describe(p)},
            "wall_time_s": wall,
            "versions": versions(),
        }
    )
    fig = time_plot(ts, ["T_sw", "T_tb", "theta_sw", "i_m", "x_r"], title=Path(args.scenario).stem)
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=120, bbox_inches="tight")
    files = {out / name: content for name, content in ts.contents("timeseries").items()}
    files[out / "timeseries.png"] = png.getvalue()
    # the three files are replaced together or not at all (a full disk leaves the old ones)
    csv, js, fig_path = write_files(files)
    print(f"simulated {sc.duration:g} s in {wall:.2f} s wall time")
    print(f"wrote {csv}, {js}, {fig_path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ceps-ctrl", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    pp = sub.add_parser("params", help="check or show a plant parameter set")
    pp.add_argument("action", choices=("check", "show"))
    pp.add_argument("file", nargs="?", help="TOML file (default: the shipped set)")
    pp.add_argument("--json", action="store_true", help="show: the resolved tree in SI as JSON")
    pp.set_defaults(func=cmd_params)

    ps = sub.add_parser("simulate", help="run a closed-loop scenario")
    ps.add_argument("scenario", help="scenario TOML file")
    ps.add_argument("--out", required=True, help="output folder")
    ps.add_argument("--params", help="plant parameter file (default: shipped)")
    ps.add_argument("--controller", help="standard-map parameter file (default: shipped)")
    ps.set_defaults(func=cmd_simulate)

    from studies import commands

    commands.add_commands(sub)
    from studies.identify import command as identify_command

    identify_command.add_command(sub)
    from studies.sweep import command as sweep_command

    sweep_command.add_command(sub)
    from studies import export

    export.add_command(sub)
    from studies import file_kinds

    file_kinds.register()
    return ap


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """Every warning a command raises is one ``warning:`` line on stderr (no source location)."""
    print(f"warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    out = getattr(args, "out", None)
    if isinstance(out, str) and not out.strip():
        # Path("") is the working directory: an empty --out is a mistake, not a request for "."
        print(f"error: --out {out!r}: an empty path; name a folder ('.' for the working directory)",
              file=sys.stderr)  # fmt: skip
        return 2
    with warnings.catch_warnings(), terminate_as_interrupt():
        warnings.showwarning = _show_warning
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args) or 0)
    except ParameterError as exc:
        for line in str(exc).splitlines():
            print(f"error: {line}", file=sys.stderr)
        return 2
    except CepsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        print("terminated (SIGTERM); the results finished so far are kept", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
