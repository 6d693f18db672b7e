"""The memory a sweep's plan and results need, estimated before any point runs, and the refusal.

A sweep holds, for every point, its values (the checked copy), its id, its entry in the
manifest ``sweep.json`` (as objects and as the JSON text written once), its place in the
list of points to evaluate, and, once evaluated, its record (values, results, status,
warnings, host) and its row of the table. :func:`plan_bytes` estimates that per point from
a point of the sweep (its keys) and the number of results each point returns, by building
those objects for one point and measuring them (:func:`deep_size`), so the estimate
follows the real layout of the store rather than a table of constants. A sweep whose
estimate exceeds :data:`MEMORY_SHARE` of the memory available now is refused before
anything is written, with the numbers (:func:`check_budget`).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Mapping
from typing import Any

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import available_memory, format_bytes

#: Share of the available memory a sweep's plan and results may take; the rest is for the
#: evaluations themselves (a closed-loop simulation, the compiled models) and the other
#: programs on the machine.
MEMORY_SHARE = 0.5
#: Results per point assumed when the evaluator does not say (no ``names()``).
RESULTS_ASSUMED = 16
#: Factor over the measured objects: the allocator's overhead and the transient copies
#: (the table's rows and text while results.csv is rewritten); checked against tracemalloc
#: in tests/test_sweep_bounds.py.
OVERHEAD = 1.25


def deep_size(obj: Any, keys: bool = True) -> int:
    """Bytes of ``obj`` and everything it holds (dicts, lists, tuples, strings, numbers) [bytes].

    ``keys=False`` leaves out the dicts' keys: the points and records of a sweep share their
    key strings (one object per name), so a point's own memory is its dicts and values.
    """
    seen: set[int] = set()

    def size(o: Any) -> int:
        if id(o) in seen:
            return 0
        seen.add(id(o))
        n = sys.getsizeof(o)
        if isinstance(o, Mapping):
            n += sum((size(k) if keys else 0) + size(v) for k, v in o.items())
        elif isinstance(o, (list, tuple, set, frozenset)):
            n += sum(size(e) for e in o)
        return n

    return size(obj)


def plan_bytes(keys: Iterable[str], n_results: int) -> int:
    """Estimated memory per point of a sweep whose points have ``keys`` and return ``n_results`` [bytes]."""
    point = {k: math.pi * (1 + i) for i, k in enumerate(keys)}  # floats of full precision
    pid = "00000-0123abcd"
    entry = {"id": pid, "index": 10**6, "point": dict(point)}
    text = json.dumps(entry, indent=2)  # the manifest is written with indent=2
    result = {f"result_{j:03d}": math.e * (1 + j) for j in range(n_results)}
    record = {"id": pid, "index": 10**6, "point": dict(point), "status": "ok", "error": "", "result": result,
              "warnings": [], "wall_s": math.pi, "worker": "a-host-name:123456"}  # fmt: skip
    row = {"point_id": pid, "status": "ok", **point, **result, "error": "", "warnings": "", "wall_s": 1.5}
    todo = (pid, 10**6, point)
    objects = sum(deep_size(o, keys=False) for o in (point, pid, entry, record, row, todo))
    objects += sys.getsizeof(text) + 2 * 8  # the manifest's text; two list slots (points, ids)
    return int(OVERHEAD * objects)


def results_of(evaluate: Any) -> int:
    """The number of results ``evaluate`` returns per point: its ``names()``, else :data:`RESULTS_ASSUMED`."""
    names = getattr(evaluate, "names", None)
    if callable(names):
        try:
            return max(1, len(list(names())))
        except Exception:  # an evaluator's own method: its failure is not the sweep's
            return RESULTS_ASSUMED
    return RESULTS_ASSUMED


def check_budget(label: str, n_points: int, keys: Iterable[str], n_results: int) -> int:
    """Refuse a sweep whose plan and results would not fit in memory; return the estimate [bytes].

    Raises:
        CepsError: ``n_points`` times :func:`plan_bytes` exceeds :data:`MEMORY_SHARE` of
            :func:`ceps_ctrl.results.available_memory`; the message gives the points, the
            estimate, the memory available and how many points would fit.
    """
    per = plan_bytes(keys, n_results)
    need = n_points * per
    free = available_memory()
    if free is None:
        return need
    allowed = MEMORY_SHARE * free
    if need > allowed:
        fit = int(allowed // per)
        raise CepsError(
            f"sweep {label}: {n_points:,} points would need about {format_bytes(need)} of memory for the "
            f"plan and the results ({format_bytes(per)} per point), more than {MEMORY_SHARE:.0%} of the "
            f"{format_bytes(free)} available; at most {fit:,} points fit: use fewer points or levels, or "
            "split the sweep"
        )
    return need
