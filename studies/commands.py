"""Sub-commands for studies: ``study NAME|all``, ``demo`` and ``linearize``.

Kept apart from :mod:`studies.cli` so study commands can grow without touching
the core commands. ``linearize`` is provided by :mod:`studies.linear.command`
when that module exists.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from ceps_ctrl.errors import CepsError


def add_commands(sub: argparse._SubParsersAction) -> None:
    st = sub.add_parser("study", help="run a study (or 'all') and write figures, data, metrics")
    st.add_argument("name", help="study name, or 'all'")
    st.add_argument("--out", required=True, help="output folder")
    st.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario value"
    )
    st.add_argument("--params", help="plant parameter file (default: shipped)")
    st.add_argument("--jobs", type=int, default=1, help="parallel processes for independent cases")
    st.set_defaults(func=cmd_study)

    dm = sub.add_parser("demo", help="run a representative subset of studies (under a minute)")
    dm.add_argument("--out", default="out/demo", help="output folder")
    dm.set_defaults(func=cmd_demo)

    try:
        lin = importlib.import_module("studies.linear.command")
    except ModuleNotFoundError:
        return
    lin.add_command(sub)


def _overrides(items: list[str]) -> dict[str, object]:
    from studies.study import parse_value

    out: dict[str, object] = {}
    for item in items:
        if "=" not in item:
            raise CepsError(f"--set {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def run_studies(names: list[str], out: Path, overrides: dict, params: str | None, jobs: int) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    from plant.ceps import default_params_path, load_params
    from studies.study import StudyContext, registry, write_result

    reg = registry()
    for n in names:
        if n not in reg:
            raise CepsError(f"unknown study {n!r}; available: {', '.join(reg)} (or 'all')")
    if overrides and len(names) > 1:
        raise CepsError("--set applies to one study; run the studies one at a time to override values")
    plant = load_params(params)
    src = str(params or default_params_path())
    written = []
    for n in names:
        study = reg[n]
        sc = study.scenario(overrides)
        t0 = time.perf_counter()
        print(f"[{n}] {study.title} ...", file=sys.stderr, flush=True)
        res = study.run(StudyContext(plant=plant, scenario=sc, jobs=jobs))
        folder = write_result(study, StudyContext(plant=plant, scenario=sc), res, out, src)
        print(f"[{n}] done in {time.perf_counter() - t0:.1f} s -> {folder}", file=sys.stderr, flush=True)
        written.append(folder)
    return written


def cmd_study(args: argparse.Namespace) -> int:
    from studies.study import registry

    out = Path(args.out)
    names = list(registry()) if args.name == "all" else [args.name]
    written = run_studies(names, out, _overrides(args.set), args.params, args.jobs)
    if args.name == "all":
        from studies.index import write_index

        page = write_index(out, written)
        print(f"index: {page}")
    for w in written:
        print(f"wrote {w}")
    return 0


DEMO_STUDIES = ("motor-quadrants", "worm-efficiency", "lissajous")


def cmd_demo(args: argparse.Namespace) -> int:
    from studies.index import write_index
    from studies.study import registry

    reg = registry()
    names = [n for n in DEMO_STUDIES if n in reg] or list(reg)[:3]
    if not names:
        raise CepsError("no studies are installed")
    out = Path(args.out)
    t0 = time.perf_counter()
    written = run_studies(names, out, {}, None, 1)
    page = write_index(out, written)
    print(f"demo finished in {time.perf_counter() - t0:.0f} s; figures, data and metrics in {out}/")
    print(f"open {page} to see them")
    return 0
