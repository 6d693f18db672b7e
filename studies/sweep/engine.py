"""Running sweep points: in this process, in local worker processes, or on a Dask cluster.

Every point is evaluated by :func:`evaluate_point` wherever it runs; it catches the
evaluator's exceptions and warnings, so a failing point becomes a record with its
error and the sweep goes on. Only this (the parent) process writes the sweep's files
(:class:`studies.sweep.store.SweepStore`), one record as each point finishes.

Compiled models: an evaluator may define ``prepare()``, called once in the parent
before any point and once in every worker process before its first point. The
compiled libraries are cached on disk (:mod:`ceps_ctrl.codegen`), so ``prepare`` in
the parent builds them once per machine and the workers only load them. On a Dask
cluster ``prepare`` runs first on one worker of each other host (it builds that machine's
cache), then on all the others at once.

Local workers are forked from this process on Linux, after ``prepare``: they start with
the compiled models loaded (tqdm's monitor thread is switched off so that no lock is held
across the fork). Elsewhere they are spawned (a fresh interpreter that imports the
evaluator's module, so a script must start the sweep under ``if __name__ == "__main__":``).
At most ``workers`` points are in flight. A worker that dies (a crash
in compiled code) breaks the pool: a point that was running alone is recorded as failed;
when several were in flight, a new pool runs each of them by itself, so only the one
that kills its worker fails.
"""

from __future__ import annotations

import os
import re
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any

from ceps_ctrl.errors import CepsError
from ceps_ctrl.progress import bar as progress_bar
from ceps_ctrl.signals import default_in_worker
from studies.sweep.store import SweepStore, clean_result

Evaluate = Callable[[dict[str, Any]], Mapping[str, Any]]

ERROR_CHARS = 2000  # characters of an error kept in a record
DASK_INSTALL = "pip install 'ceps-ctrl[sweep]' (or: pip install 'dask[distributed]')"


def fingerprint(evaluate: Any) -> str:
    """What identifies an evaluator for resume: its ``fingerprint()`` or its repr / qualified name."""
    fp = getattr(evaluate, "fingerprint", None)
    if callable(fp):
        return str(fp())
    if hasattr(evaluate, "__qualname__"):
        return f"{getattr(evaluate, '__module__', '')}.{evaluate.__qualname__}"
    return repr(evaluate)


def _where() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def evaluate_point(evaluate: Evaluate, pid: str, index: int, point: dict[str, Any]) -> dict[str, Any]:
    """Evaluate one point; the record of :mod:`studies.sweep.store` (never raises for the point's errors)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = clean_result(evaluate(dict(point)), point)
            status, error = "ok", ""
        except Exception as exc:  # a failing point is recorded, the sweep goes on
            result, status = {}, "failed"
            error = f"{type(exc).__name__}: {exc}"
            if not isinstance(exc, CepsError):
                tb = traceback.extract_tb(exc.__traceback__)
                if tb:
                    error += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
    texts = list(dict.fromkeys(str(w.message) for w in caught))
    return {
        "id": pid, "index": index, "point": point, "status": status, "error": error[:ERROR_CHARS],
        "result": result, "warnings": texts, "wall_s": time.perf_counter() - t0, "worker": _where(),
    }  # fmt: skip


def _failed(pid: str, index: int, point: dict[str, Any], error: str) -> dict[str, Any]:
    return {"id": pid, "index": index, "point": point, "status": "failed", "error": error[:ERROR_CHARS],
            "result": {}, "warnings": [], "wall_s": 0.0, "worker": ""}  # fmt: skip


def _prepare(evaluate: Any) -> None:
    prep = getattr(evaluate, "prepare", None)
    if callable(prep):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401  (studies draw figures: import it before the first point)

        prep()


def _worker_init(evaluate: Any) -> None:
    default_in_worker()
    _prepare(evaluate)


def start_method() -> str:
    """``"fork"`` on Linux (workers inherit the loaded models), else ``"spawn"``."""
    import multiprocessing

    return (
        "fork"
        if sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
        else "spawn"
    )


class _Progress:
    """The bar: points done (ok + failed) of all, with failed and remaining in its postfix."""

    def __init__(self, store: SweepStore, label: str, show: bool) -> None:
        n = len(store.ids)
        self.ok = sum(1 for r in store.records.values() if r["status"] == "ok")
        self.failed = sum(1 for r in store.records.values() if r["status"] == "failed")
        self.total = n
        self.bar = progress_bar(n, label, "point", show, initial=self.ok + self.failed)
        self._post()

    def _post(self) -> None:
        left = self.total - self.ok - self.failed
        self.bar.set_postfix_str(f"ok {self.ok}, failed {self.failed}, left {left}", refresh=False)

    def retry(self, n: int) -> None:
        """``n`` failed points are tried again."""
        self.failed -= n
        self.bar.n -= n
        self._post()

    def done(self, rec: dict[str, Any]) -> None:
        if rec["status"] == "ok":
            self.ok += 1
        else:
            self.failed += 1
        self._post()
        self.bar.update()

    def close(self) -> None:
        self.bar.close()


def run_points(
    store: SweepStore,
    todo: list[tuple[str, int, dict]],
    evaluate: Evaluate,
    workers: int,
    client: Any,
    progress: _Progress,
) -> None:
    """Evaluate ``todo`` and append each record to ``store`` as it finishes (``client``: a Dask client)."""
    if client is not None:
        _run_dask(store, todo, evaluate, client, progress)
    elif workers == 1:
        for pid, k, pt in todo:
            rec = evaluate_point(evaluate, pid, k, pt)
            store.append(rec)
            progress.done(rec)
    else:
        _run_pool(store, todo, evaluate, workers, progress)


def _run_pool(store: SweepStore, todo: list, evaluate: Evaluate, workers: int, progress: _Progress) -> None:
    """Local worker processes, at most ``workers`` points in flight (module docstring: crashes)."""
    queue = list(todo)
    alone: list = []  # points that were in flight when a worker died: each now runs by itself
    ctx = get_context(start_method())
    if ctx.get_start_method() == "fork":
        from tqdm import tqdm

        tqdm.monitor_interval = 0  # its thread could hold tqdm's lock at the fork
        if tqdm.monitor is not None:
            tqdm.monitor.exit()
            tqdm.monitor = None

    def record(rec: dict[str, Any]) -> None:
        store.append(rec)
        progress.done(rec)

    while queue or alone:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                 initargs=(evaluate,))  # fmt: skip
        running: dict[Future, tuple[str, int, dict]] = {}
        broken = False
        try:
            while (queue or alone or running) and not broken:
                try:
                    if alone:
                        if not running:
                            fut = ex.submit(evaluate_point, evaluate, *alone[0])
                            running[fut] = alone.pop(0)
                    else:
                        while queue and len(running) < workers:
                            fut = ex.submit(evaluate_point, evaluate, *queue[0])
                            running[fut] = queue.pop(0)
                except BrokenProcessPool:  # broke since the last wait: the item stays queued
                    broken = True
                    break
                done, _ = wait(list(running), return_when=FIRST_COMPLETED)
                for fut in done:
                    if isinstance(fut.exception(), BrokenProcessPool):
                        broken = True
                        continue
                    record(fut.result())
                    running.pop(fut)
            if broken:
                suspects = []
                for fut, item in running.items():
                    if fut.done() and fut.exception() is None:
                        record(fut.result())
                    else:
                        suspects.append(item)
                if len(suspects) == 1:
                    record(_failed(*suspects[0], "the worker process died while evaluating this point"))
                else:
                    alone = suspects + alone
        except BaseException:  # an interrupt: the points in flight are lost, the recorded ones stay
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=not broken, cancel_futures=True)


DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")  # the transports of dask.distributed
DASK_PROBE = 5.0  # [s] time a TCP connection to the scheduler may take before it is called unreachable
DASK_TIMEOUT = "20s"  # the client's own connection timeout, once the scheduler answered the probe
_HOST_PORT = re.compile(r"^(?:\[(?P<v6>[^\]]+)\]|(?P<host>[^:/\[\]]+)):(?P<port>[^:/]*)$")


def parse_dask_address(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a scheduler address ``[SCHEME://]HOST:PORT`` (scheme ``tcp`` if none).

    Raises:
        CepsError: one line naming the address: not of that form, an unknown transport, or a
            port that is not an integer in 1..65535.
    """
    form = "expected 'local' or [tcp://]HOST:PORT, e.g. tcp://scheduler:8786"
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in DASK_SCHEMES:
        raise CepsError(f"--dask {address!r}: unknown transport {scheme!r} (one of "
                        f"{', '.join(DASK_SCHEMES)}); {form}")  # fmt: skip
    m = _HOST_PORT.match(rest.strip())
    if not m:
        raise CepsError(f"--dask {address!r}: not a scheduler address; {form}")
    host = m.group("v6") or m.group("host")
    if not m.group("port").isdigit():
        raise CepsError(f"--dask {address!r}: the port {m.group('port')!r} is not a number; {form}")
    port = int(m.group("port"))
    if not 1 <= port <= 65535:
        raise CepsError(f"--dask {address!r}: port {port} is out of range (1..65535)")
    return scheme, host, port


def _probe(address: str, host: str, port: int) -> None:
    """Fail fast when nothing answers at ``host:port`` (unknown host, refused, no answer in DASK_PROBE s)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise CepsError(f"--dask {address}: unknown host {host!r} ({exc.strerror})") from None
    last: OSError | None = None
    for family, kind, proto, _, where in infos:
        try:
            with socket.socket(family, kind, proto) as sock:
                sock.settimeout(DASK_PROBE)
                sock.connect(where)
                return
        except OSError as exc:
            last = exc
    why = f"no answer within {DASK_PROBE:g} s" if isinstance(last, TimeoutError) else (
        getattr(last, "strerror", None) or str(last))
    raise CepsError(f"--dask {address}: cannot reach the Dask scheduler at {host}:{port} ({why})")


def dask_client(address: str, workers: int) -> Any:
    """A ``dask.distributed.Client``: on a new ``LocalCluster`` of ``workers`` processes
    (``address == "local"``) or connected to the scheduler at ``address``.

    The address is parsed first (:func:`parse_dask_address`) and, for a TCP-like transport,
    probed with a plain connection (:data:`DASK_PROBE` seconds at most), so that a typo or a
    scheduler that is not running is said at once.

    Raises:
        CepsError: dask.distributed is not installed (says how to install it), the address
            is malformed, or the scheduler cannot be reached.
    """
    if address != "local":
        scheme, host, port = parse_dask_address(address)
    try:
        import logging

        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise CepsError(f"--dask needs dask.distributed, an optional extra: {DASK_INSTALL}") from None
    if address == "local":
        import dask

        # the workers' statistical profiler samples every thread's stack every few ms: pure
        # overhead for compute-bound points (their time is in the record)
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)  # fmt: skip
        client = Client(cluster)
        client._ceps_cluster = cluster
        return client
    if scheme in ("tcp", "tls", "ws", "wss"):
        _probe(address, host, port)
    try:
        return Client(address, timeout=DASK_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CepsError(f"--dask {address}: cannot reach the Dask scheduler ({exc})") from None


def _own_hosts() -> set[str]:
    """Names and addresses of this machine, as a Dask worker may report its host."""
    names = {"127.0.0.1", "localhost", "::1", socket.gethostname()}
    try:
        names |= set(socket.gethostbyname_ex(socket.gethostname())[2])
    except OSError:
        pass
    return names


def close_client(client: Any) -> None:
    """Close a client of :func:`dask_client` and the LocalCluster it started."""
    cluster = getattr(client, "_ceps_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def _run_dask(store: SweepStore, todo: list, evaluate: Evaluate, client: Any, progress: _Progress) -> None:
    from dask.distributed import as_completed

    info = client.scheduler_info().get("workers", {})
    by_host: dict[str, list[str]] = {}
    for addr, w in info.items():
        by_host.setdefault(str(w.get("host", addr)), []).append(addr)
    # this machine's cache is built already (prepare ran here): its workers only load; on every
    # other machine one worker builds the cache first, then the others load from it
    here = _own_hosts()
    first = [ws[0] for h, ws in by_host.items() if h not in here]
    rest = [a for h, ws in by_host.items() for a in (ws if h in here else ws[1:])]
    if first:
        client.run(_prepare, evaluate, workers=first)
    if rest:
        client.run(_prepare, evaluate, workers=rest)
    futs = {client.submit(evaluate_point, evaluate, *item, pure=False): item for item in todo}
    for fut in as_completed(futs):
        item = futs[fut]
        try:
            rec = fut.result()
        except Exception as exc:  # a killed worker, a lost connection: the point is recorded failed
            rec = _failed(*item, f"Dask: {type(exc).__name__}: {exc}")
        store.append(rec)
        progress.done(rec)


def check_workers(workers: Any) -> int:
    """Refuse a worker count that is not an integer >= 1."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CepsError(f"workers {workers!r}: the number of worker processes must be an integer >= 1")
    return workers


def note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr, flush=True)
