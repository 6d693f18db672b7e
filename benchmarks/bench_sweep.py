"""Speed-up of a sweep on 2 local workers and on a Dask LocalCluster of 2 workers.

The same 16-point sweep (Latin hypercube, seed 1, over the worm-mesh Coulomb coefficient
and the yoke preload) runs four times through :func:`studies.sweep.run_sweep`, each into
a fresh folder: in this process (1 worker), on 2 local worker processes, and twice on a Dask
``LocalCluster`` of 2 single-threaded worker processes. Every point runs the Lissajous and
inverse-input studies at their shipped scenarios (6 + 17 closed-loop runs). The compiled
closed loops are built once before the timing (once per machine: the disk cache). The
local run's time includes starting its workers (forked on Linux with the models loaded).
Dask runs twice on the running cluster, as sweeps sent to an existing cluster (``--dask
ADDRESS``): first on fresh workers, which load the models (spawned processes do not inherit
them), then the same sweep again into another folder on those warm workers, as every later
sweep on a cluster in use runs. The RESULT's Dask figure is the warm one, the counterpart of the
forked local workers; both are printed, and the cluster's start apart (its workers' profiler
off, as ``--dask local`` starts them). All runs must give the same numbers. Machine load from
other processes enters every ratio: the 2-worker goal (1.7) needs two free cores, and the load
average is printed.

    .venv/bin/python benchmarks/bench_sweep.py [--points 16]

The last line is ``RESULT sweep_speedup_2_workers=<x> dask_speedup_2_workers=<x>``
(``nan`` for Dask when dask.distributed is not installed).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

from studies.sweep import run_sweep
from studies.sweep.evaluators import StudyEvaluator


def points(n: int) -> list[dict[str, float]]:
    from scipy.stats import qmc

    U = qmc.LatinHypercube(d=2, seed=1).random(n)
    return [{"worm.mesh.friction.mu_c": 0.04 + 0.02 * u, "yoke.preload": 600.0 + 400.0 * v} for u, v in U]


def timed(label: str, pts: list[dict], ev: StudyEvaluator, folder: Path, **kw) -> tuple[float, list[dict]]:
    t0 = time.perf_counter()
    res = run_sweep(pts, ev, folder, label=label, progress=False, **kw)
    wall = time.perf_counter() - t0
    bad = res.failed
    if bad:
        raise SystemExit(f"{label}: {len(bad)} points failed, e.g. {bad[0]['error']}")
    return wall, res.rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16, help="points of the sweep (default 16)")
    args = ap.parse_args()
    pts = points(args.points)
    ev = StudyEvaluator(("lissajous", "inverse-input"))
    t0 = time.perf_counter()
    ev.prepare()
    ev(pts[0])  # untimed warm-up: compiles (once per machine) and loads in this process
    print(f"warm-up (build/load the compiled loops, one point): {time.perf_counter() - t0:.1f} s")
    try:
        import dask.distributed  # noqa: F401

        has_dask = True
    except ImportError:
        has_dask = False
    t_start = math.nan
    with tempfile.TemporaryDirectory() as tmp:
        t1, r1 = timed("1 worker", pts, ev, Path(tmp) / "w1", workers=1)
        t2, r2 = timed("2 workers", pts, ev, Path(tmp) / "w2", workers=2)
        td, td_cold, rd = math.nan, math.nan, r1
        if has_dask:
            import logging

            import dask
            from dask.distributed import LocalCluster

            t0 = time.perf_counter()
            with dask.config.set({"distributed.worker.profile.enabled": False}), \
                    LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                 silence_logs=logging.ERROR) as cluster:  # fmt: skip
                t_start = time.perf_counter() - t0
                addr = cluster.scheduler_address
                td_cold, _ = timed("dask 2 fresh", pts, ev, Path(tmp) / "dask0", dask=addr)
                td, rd = timed("dask 2", pts, ev, Path(tmp) / "dask", dask=addr)
    keys = [k for k in r1[0] if k.startswith(("lissajous.", "inverse-input."))]
    dev = max(
        abs(a[k] - b[k]) / max(abs(a[k]), 1e-300)
        for rows in (r2, rd)
        for a, b in zip(r1, rows, strict=True)
        for k in keys
    )
    per_point = sum(r["wall_s"] for r in r1) / len(r1)
    print(f"{len(pts)} points, {len(keys)} metrics each, {per_point:.2f} s per point in this process")
    print(f"  1 worker (this process)      {t1:7.1f} s")
    print(f"  2 local worker processes     {t2:7.1f} s   speed-up {t1 / t2:.2f}")
    if has_dask:
        print(
            f"  Dask LocalCluster, 2 workers {td_cold:7.1f} s   speed-up {t1 / td_cold:.2f} "
            f"(fresh workers, loading the models; the cluster's start, {t_start:.1f} s, apart)"
        )
        print(f"  the same, warm workers       {td:7.1f} s   speed-up {t1 / td:.2f}")
    else:
        print("  Dask LocalCluster: dask.distributed not installed (pip install 'ceps-ctrl[sweep]')")
    print(f"  largest relative difference of a metric between the runs: {dev:.1e}")
    # the machinery's share: how busy it kept the workers, and how much slower each point ran there
    for label, t, rows in (("2 local workers", t2, r2), ("Dask, 2 workers", td, rd if has_dask else None)):
        if rows is None:
            continue
        busy = sum(r["wall_s"] for r in rows) / (2 * t)
        slow = sum(r["wall_s"] for r in rows) / sum(r["wall_s"] for r in r1)
        print(
            f"  {label}: workers busy {100 * busy:.0f} % of the time, a point took {slow:.2f} x its time "
            f"in this process (other load on the CPUs); speed-up at that busy share and free CPUs "
            f"{2 * busy:.2f}"
        )
    print(f"  load average (1, 5, 15 min) after the runs: {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
          f" on {os.cpu_count()} CPUs")  # fmt: skip
    print(f"RESULT sweep_speedup_2_workers={t1 / t2:.2f} dask_speedup_2_workers={t1 / td:.2f}")


if __name__ == "__main__":
    main()
