"""Parameter sweeps that resume, in local processes or on a Dask cluster.

Python API (used by ``ceps-ctrl sweep``, the sensitivity study and the assist-law
comparison)::

    from studies.sweep import run_sweep
    res = run_sweep(points, evaluate, out, workers=2, dask=None, label="robustness")

See :func:`run_sweep`. The command line and the sweep spec are in
:mod:`studies.sweep.command` and :mod:`studies.sweep.spec`; the folder layout in
:mod:`studies.sweep.store`; execution in :mod:`studies.sweep.engine`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ceps_ctrl.errors import CepsError
from studies.sweep.budget import check_budget, results_of
from studies.sweep.engine import (
    _prepare,
    _Progress,
    check_workers,
    close_client,
    dask_client,
    fingerprint,
    note,
    run_points,
)
from studies.sweep.store import SweepResult, SweepStore, check_points

__all__ = ["SweepResult", "run_sweep"]


def run_sweep(
    points: Iterable[Mapping[str, Any]],
    evaluate: Callable[[dict[str, Any]], Mapping[str, Any]],
    out: str | Path,
    workers: int = 1,
    dask: str | None = None,
    label: str = "sweep",
    *,
    progress: bool = True,
    retry_failed: bool = False,
) -> SweepResult:
    """Evaluate ``evaluate(point)`` at every point, record each result in ``out``, resume when rerun.

    Args:
        points: one flat dict per point, ``name -> float | int | str | bool``
            (e.g. ``{"worm.mesh.friction.mu_c": 0.06, "law": "static"}``), as a list or
            any iterable with a known length (``len`` or an ``n_points`` attribute; a
            lazy design such as :meth:`studies.sweep.spec.SweepSpec.points`). Keys
            ``point_id``, ``status``, ``error``, ``warnings`` and ``wall_s`` are reserved.
            The points are counted and the memory their plan and results need estimated
            before any is built (:mod:`studies.sweep.budget`): a sweep that would not fit
            is refused with the numbers.
        evaluate: a picklable callable (a module-level function, or an instance of a
            module-level class) returning a flat dict ``name -> float | str`` for a
            point (its metrics, a solver status, ...). It runs in other processes or on
            other machines, so it must carry its settings (parameter values, not CasADi
            Functions: compiled models are cached on disk per machine). Optional
            methods: ``prepare()`` (build and load the compiled models; called once in
            this process and once per worker before any point) and ``fingerprint()``
            (a text identifying the evaluation for resume; default: the repr). An
            exception or a warning it raises is recorded with the point; a failed point
            does not stop the sweep.
        out: the sweep's folder (created): ``sweep.json``, ``results.jsonl``,
            ``results.csv`` (:mod:`studies.sweep.store`). If it holds the same sweep
            (label, fingerprint, points), the recorded points are skipped: an
            interrupted sweep resumes where it stopped.
        workers: processes evaluating points: 1 evaluates them in this process; more
            start local worker processes (capped at the points left and the CPUs), forked
            on Linux after ``prepare()`` (they start with the compiled models loaded) and
            spawned elsewhere (there a script must call this under
            ``if __name__ == "__main__":``); with ``dask="local"`` the number of
            ``LocalCluster`` workers.
        dask: None (local), ``"local"`` (start a ``dask.distributed.LocalCluster``), or
            the address of a running scheduler (``"tcp://host:8786"``). Needs the
            optional extra ``sweep`` (``pip install 'ceps-ctrl[sweep]'``).
        label: name of the sweep (progress bar, manifest; part of the resume check).
        progress: show a progress bar on stderr (points done, failed, left; elapsed and
            expected time).
        retry_failed: evaluate again the points recorded as failed.

    Returns:
        :class:`SweepResult`: a row per point (``point_id``, ``status`` ``"ok"`` or
        ``"failed"``, the point's values, the results, ``error``, ``warnings``,
        ``wall_s``), in point order.

    Raises:
        CepsError: bad points, too many points for the memory, a bad worker count, ``out``
            unusable or holding another sweep or files of the user's, ``dask`` not an
            address, given without dask installed or its scheduler unreachable, a write
            that fails while the sweep runs (a full disk: the points recorded stay, the
            same call resumes).
        KeyboardInterrupt: passed on after the points finished so far are recorded.
    """
    # counted and weighed before a point is built: a plan too large for the memory is refused here
    pts = check_points(points, lambda n, keys: check_budget(label, n, keys, results_of(evaluate)))
    workers = check_workers(workers)
    client = dask_client(dask, workers) if dask is not None else None  # refused before anything is written
    try:
        return _run(pts, evaluate, out, workers, client, label, progress, retry_failed)
    finally:
        if client is not None:
            close_client(client)


def _run(pts: list, evaluate: Any, out: str | Path, workers: int, client: Any, label: str, progress: bool,
         retry_failed: bool) -> SweepResult:  # fmt: skip
    store = SweepStore.open(out, label, fingerprint(evaluate), pts)
    todo = store.pending(retry_failed)
    if store.resumed:
        note(f"{label}: resuming in {store.folder}: {store.resumed} of {len(pts)} points recorded, "
             f"{len(todo)} to evaluate")  # fmt: skip
    if client is None and workers > 1 and todo:
        from studies.standard._rigsim import cpu_count

        used = max(1, min(workers, len(todo), cpu_count()))
        if used < workers:
            note(f"{label}: {workers} workers capped at {used} ({len(todo)} points left, {cpu_count()} CPUs)")
        workers = used
    bar = _Progress(store, label, progress)
    if retry_failed:
        bar.retry(sum(1 for i, _, _ in todo if i in store.records))
    try:
        if todo:
            _prepare(evaluate)
            run_points(store, todo, evaluate, workers, client, bar)
    finally:
        bar.close()
        if store.records:
            try:
                store.write_table()
            except CepsError as exc:
                note(f"{label}: {store.stopped(str(exc))} (results.csv is rebuilt from it then)")
    return store.result()
