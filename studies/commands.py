"""Sub-commands for studies: ``study NAME|all``, ``demo`` and ``linearize``.

Kept apart from :mod:`studies.cli` so study commands can grow without touching
the core commands; ``linearize`` lives in :mod:`studies.linear.command`.

Order of a command: every input is checked first (study names, ``--set``
values, ``--jobs``, the parameter file), then the output (``--out`` must be a
folder that takes files; a study's own folder must hold nothing it did not
write; an ``index.md`` there must be one this program wrote), and only then does
any study run.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import check_output_dir, refuse_foreign
from studies import design_command
from studies.compare import command as compare_command
from studies.linear import command as linear_command


def add_commands(sub: argparse._SubParsersAction) -> None:
    st = sub.add_parser("study", help="run a study (or 'all') and write figures, data, metrics")
    st.add_argument("name", help="study name, or 'all' (every study but compare and sensitivity)")
    st.add_argument("--out", required=True, help="output folder")
    st.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario value"
    )
    st.add_argument("--params", help="plant parameter file (default: shipped)")
    st.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="parallel processes for independent cases (at most the number of cases and of CPUs)",
    )
    st.set_defaults(func=cmd_study)

    dm = sub.add_parser("demo", help="a short comparison: the map, the LuGre observer law and no friction")
    dm.add_argument("--out", default="out/demo", help="output folder")
    dm.set_defaults(func=cmd_demo)

    linear_command.add_command(sub)
    design_command.add_command(sub)
    compare_command.add_command(sub)


def check_jobs(jobs: int) -> None:
    """Refuse a process count below 1."""
    if jobs < 1:
        raise CepsError(f"--jobs {jobs}: the number of parallel processes must be at least 1")


def _check_index(out: Path) -> None:
    """Refuse to overwrite an ``index.md`` in ``out`` that this program did not write."""
    from studies.index import is_index_page

    refuse_foreign(out, ["index.md"], owned=is_index_page, what="--out")


@dataclass(frozen=True)
class StudyRun:
    """A study written by :func:`run_studies`: its folder and its run time [s] (run and write)."""

    folder: Path
    seconds: float


def run_studies(
    names: list[str], out: Path, overrides: dict, params: str | None, jobs: int, index: bool = False,
    options: dict | None = None,
) -> list[StudyRun]:
    """Check inputs and output, then run the studies ``names`` and write each into ``out/NAME``.

    Progress on stderr: ``[k/N]`` before and after each study, with its time and the time
    elapsed since the first started.
    """
    import matplotlib

    matplotlib.use("Agg")
    from plant.ceps import default_params_path, load_params
    from studies.study import StudyContext, check_result_folder, registry, write_result

    check_jobs(jobs)
    reg = registry()
    for n in names:
        if n not in reg:
            raise CepsError(f"unknown study {n!r}; available: {', '.join(reg)} (or 'all')")
    if overrides and len(names) > 1:
        raise CepsError("--set applies to one study; run the studies one at a time to override values")
    scenarios = {n: reg[n].scenario(overrides) for n in names}
    plant = load_params(params)
    src = str(params or default_params_path())
    check_output_dir(out, "--out")
    for n in names:
        check_result_folder(out, n)
    if index:
        _check_index(out)
    written = []
    start = time.perf_counter()
    total = len(names)
    for k, n in enumerate(names, 1):
        study = reg[n]
        sc = scenarios[n]
        t0 = time.perf_counter()
        print(f"[{k}/{total}] {n}: {study.title} ... (elapsed {t0 - start:.0f} s)", file=sys.stderr,
              flush=True)
        res = study.run(StudyContext(plant=plant, scenario=sc, jobs=jobs, options=options))
        folder = write_result(study, StudyContext(plant=plant, scenario=sc), res, out, src)
        t1 = time.perf_counter()
        print(f"[{k}/{total}] {n} done in {t1 - t0:.1f} s (elapsed {t1 - start:.0f} s) -> {folder}",
              file=sys.stderr, flush=True)
        written.append(StudyRun(folder, t1 - t0))
    return written


def cmd_study(args: argparse.Namespace) -> int:
    from studies.study import parse_overrides, registry

    out = Path(args.out)
    every = args.name == "all"
    names = [n for n, st in registry().items() if st.in_all] if every else [args.name]
    t0 = time.perf_counter()
    written = run_studies(names, out, parse_overrides(args.set), args.params, args.jobs, index=every)
    if every:
        from studies.index import write_index

        page = write_index(out, written, seconds=time.perf_counter() - t0)
        print(f"index: {page}")
    for w in written:
        print(f"wrote {w.folder}")
    if every:
        print(f"{len(written)} studies in {time.perf_counter() - t0:.0f} s")
    return 0


# The short comparison of the demo: the map, the law the full comparison names best (the LuGre
# observer: README, "Assist laws and their comparison"), and the frictionless reference, at one
# Lissajous point, the feel frequency and one vehicle speed, without the weave.
DEMO_COMPARE = {
    "laws": ["lugre"],
    "weave": "no",
    "lissajous.amplitudes": [3.0],
    "lissajous.frequencies": [1.0],
    "inverse.frequencies": [10.0],
    "vehicle.speeds": [100 / 3.6],
}


def cmd_demo(args: argparse.Namespace) -> int:
    from studies.index import write_index

    out = Path(args.out)
    t0 = time.perf_counter()
    written = run_studies(["compare"], out, dict(DEMO_COMPARE), None, 2, index=True)
    page = write_index(out, written, seconds=time.perf_counter() - t0)
    table = written[0].folder / "compare.md"
    print(
        f"demo finished in {time.perf_counter() - t0:.0f} s: map, NMPC compensation, frictionless reference"
    )
    print(f"table: {table}")
    print(f"figures and data: {written[0].folder}/ (index: {page})")
    return 0
