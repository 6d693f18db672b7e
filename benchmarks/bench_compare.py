"""The comparison's Monte Carlo: the time per plant, and its speed-up on 2 Dask workers against 1.

Every default law of ``compare`` (studies/scenarios/compare.toml) is designed once on the nominal
set (with the comparison's nominal sensors), then plants drawn from the shipped tolerances run
the Monte Carlo's tests (:class:`studies.compare.monte_carlo.PlantEvaluator`: two Lissajous
points, the hands-off return on the bench and at speed, the hold, for every law beside the map
and the frictionless twin) through :func:`studies.sweep.run_sweep`, each sweep into a fresh folder:

* in this process (1 worker): the time per plant is the mean of the points' own wall times;
* on a Dask ``LocalCluster`` of 1 single-threaded worker process and on one of 2, each run
  twice on the running cluster: first on fresh workers, which load the compiled closed loops,
  then the same plants into another folder on the warm workers, as every later sweep on a
  cluster in use runs. The speed-up is the warm 1-worker cluster's time over the warm 2-worker
  cluster's (the same machinery on both sides; the fresh times are printed).

Every run must give the same numbers. Other load on the machine enters every ratio: the goal
(1.7) needs two free cores, and the load average is printed.

    .venv/bin/python benchmarks/bench_compare.py [--plants 4]

The last line is ``RESULT mc_plant_s=<s> mc_speedup_2_workers=<x>`` (goals: at most 18 s per
plant with the six default laws, a speed-up of at least 1.7).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from controllers.design import load_options
from plant.ceps import load_params
from studies.compare import compare as comparison
from studies.compare import tolerances
from studies.compare.monte_carlo import PlantEvaluator
from studies.compare.scenario import with_noise
from studies.sweep import run_sweep


def timed(label: str, n: int, ev: PlantEvaluator, folder: Path, **kw: Any) -> tuple[float, list[dict]]:
    t0 = time.perf_counter()
    res = run_sweep([{"plant": k} for k in range(n)], ev, folder, label=label, progress=False, **kw)
    wall = time.perf_counter() - t0
    if res.failed:
        raise SystemExit(f"{label}: {len(res.failed)} plants failed, e.g. {res.failed[0]['error']}")
    return wall, res.rows


def on_cluster(workers: int, n: int, ev: PlantEvaluator, tmp: Path) -> tuple[float, float, list[dict]]:
    """(fresh, warm) wall times [s] of the plants on a LocalCluster of ``workers``, and the warm rows."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set({"distributed.worker.profile.enabled": False}), LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster:  # fmt: skip
        addr = cluster.scheduler_address
        fresh, _ = timed(f"dask {workers} fresh", n, ev, tmp / f"d{workers}-fresh", dask=addr)
        warm, rows = timed(f"dask {workers}", n, ev, tmp / f"d{workers}", dask=addr)
    return fresh, warm, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=4, help="plants per sweep (default 4)")
    args = ap.parse_args()
    sc = comparison.STUDY.scenario({})
    p = with_noise(load_params(), sc.sensors)
    t0 = time.perf_counter()
    des = comparison.designs(p, tuple(sc.laws), load_options(), False)
    print(f"designed {', '.join(des)} in {time.perf_counter() - t0:.1f} s")
    laws = tuple((n, d.law) for n, d in des.items())
    ev = PlantEvaluator(p, laws, sc, tolerances.load(None, p), 1)
    t0 = time.perf_counter()
    ev({"plant": args.plants})  # untimed warm-up: compiles (once per machine) and loads here
    print(f"warm-up (build/load the compiled loops, one plant): {time.perf_counter() - t0:.1f} s")
    with tempfile.TemporaryDirectory() as tmp:
        t1, r1 = timed("1 worker", args.plants, ev, Path(tmp) / "w1", workers=1)
        c1_fresh, c1, rc1 = on_cluster(1, args.plants, ev, Path(tmp))
        c2_fresh, c2, rc2 = on_cluster(2, args.plants, ev, Path(tmp))
    keys = [k for k in r1[0] if "." in k and isinstance(r1[0][k], float) and not k.startswith("plant.")]
    dev = max(
        (abs(a[k] - b[k]) / max(abs(a[k]), 1e-300))
        for rows in (rc1, rc2)
        for a, b in zip(r1, rows, strict=True)
        for k in keys
        if math.isfinite(a[k]) and math.isfinite(b[k])
    )
    per_plant = sum(r["wall_s"] for r in r1) / len(r1)
    print(f"{args.plants} plants, {len(laws)} laws, {len(keys)} measures each")
    print(f"  this process, 1 worker          {t1:7.1f} s   {per_plant:.1f} s per plant")
    print(f"  Dask, 1 worker   fresh {c1_fresh:7.1f} s   warm {c1:7.1f} s")
    print(f"  Dask, 2 workers  fresh {c2_fresh:7.1f} s   warm {c2:7.1f} s   speed-up {c1 / c2:.2f}")
    print(f"  largest relative difference of a measure between the runs: {dev:.1e}")
    print(f"  load average (1, 5, 15 min) after the runs: {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
          f" on {os.cpu_count()} CPUs")  # fmt: skip
    print(f"RESULT mc_plant_s={per_plant:.2f} mc_speedup_2_workers={c1 / c2:.2f}")


if __name__ == "__main__":
    main()
