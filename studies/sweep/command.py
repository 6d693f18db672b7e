"""``ceps-ctrl sweep SPEC.toml``: run a sweep spec (:mod:`studies.sweep.spec`) and record every point.

Results go to the spec's ``output.folder`` or ``--out`` (:mod:`studies.sweep.store`);
rerunning the same command resumes an interrupted sweep. ``--dask ADDRESS`` sends
the points to a running Dask scheduler, ``--dask local`` starts a ``LocalCluster``
of ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ceps_ctrl.errors import CepsError

SHOWN_FAILURES = 5  # failed points listed on stderr at most


def add_command(sub: argparse._SubParsersAction) -> None:
    cmd = sub.add_parser("sweep", help="run a parameter sweep (resumes when rerun; local processes or Dask)")
    cmd.add_argument("spec", help="sweep spec TOML (parameters, design, studies, output)")
    cmd.add_argument("--out", help="output folder (default: the spec's output.folder)")
    cmd.add_argument("--workers", type=int, help="worker processes (default: the spec's run.workers)")
    cmd.add_argument(
        "--dask", metavar="ADDRESS", help="Dask scheduler address, or 'local' for a LocalCluster"
    )
    cmd.add_argument(
        "--retry-failed", action="store_true", help="evaluate again the points recorded as failed"
    )
    cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmd.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from studies.sweep import run_sweep
    from studies.sweep.engine import dask_client, parse_dask_address
    from studies.sweep.evaluators import StudyEvaluator, file_digest
    from studies.sweep.spec import load_spec

    if args.dask is not None and args.dask != "local":
        parse_dask_address(args.dask)  # a malformed address is said before anything else
    spec = load_spec(args.spec)
    folder = args.out or spec.folder
    if not folder:
        raise CepsError(f"{args.spec}: no output folder: set output.folder in the spec or give --out")
    workers = spec.workers if args.workers is None else args.workers
    if workers < 1:
        raise CepsError(f"--workers {workers}: the number of worker processes must be at least 1")
    if args.dask is not None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            dask_client(args.dask, workers)  # raises the message that says how to install it
    from studies.cli import _plant_params

    _plant_params(spec.params)  # refused here if invalid; its warnings once (the workers load it silently)
    digest = file_digest(spec.params)
    ev = StudyEvaluator(spec.studies, spec.scenario_keys, spec.fixed, spec.metrics, spec.params, digest)
    res = run_sweep(spec.points(), ev, Path(folder), workers, args.dask, spec.label,
                    progress=not args.no_progress, retry_failed=args.retry_failed)  # fmt: skip
    print(f"{spec.label}: {len(res.ok)} points ok, {len(res.failed)} failed, of {len(res.rows)}")
    for r in res.failed[:SHOWN_FAILURES]:
        print(f"  failed {r['point_id']}: {r['error']}", file=sys.stderr)
    print(f"wrote {res.table}, {res.log}")
    if res.rows and not res.ok:
        # nothing was learnt: a script or a scheduler must not take this for a finished sweep
        print(f"error: sweep {spec.label}: every one of its {len(res.rows)} points failed (first: "
              f"{res.failed[0]['error']})", file=sys.stderr)  # fmt: skip
        return 1
    return 0
