"""SIGTERM handled like Ctrl-C, so that a terminated command cleans up as an interrupted one does.

Python turns SIGINT into :class:`KeyboardInterrupt`, which unwinds the stack: every
``finally`` runs and a half-built result folder is removed. SIGTERM (``kill``, a job
scheduler's time limit, a container stop) kills the process at once by default and leaves
those temporaries behind. :func:`terminate_as_interrupt` makes SIGTERM raise
:class:`Terminated`, a ``KeyboardInterrupt``, for the duration of a command. Worker
processes forked from it take the default action again (:func:`default_in_worker`), so
that a pool's shutdown, which terminates its workers, does not print their tracebacks.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

EXIT_TERMINATED = 128 + signal.SIGTERM  # the shell's status of a process ended by SIGTERM


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM."""


def _raise(signum: int, frame: object) -> None:
    raise Terminated()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def default_in_worker() -> None:
    """Give SIGTERM its default action again (the initializer of a forked worker process)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
