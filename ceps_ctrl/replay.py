"""A discrete model's step replayed in compiled C over recorded inputs, each call timed.

``xc[k+1], y[k] = F(xc[k], m[k], pc)`` for ``k = 0 .. n-1`` runs in a C loop
(``replay_driver.c``, compiled with the generated code of ``F`` like the closed loop's
driver), so the times are those of the compiled step alone, without Python per call.
The clock is the monotonic clock of the C library; the per-call statistics are the
median, the 99th percentile and the maximum [s].
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ceps_ctrl.codegen import compiled_with_driver
from ceps_ctrl.errors import CepsError

_DRIVER = Path(__file__).with_name("replay_driver.c")
_LIBS: dict[ca.Function, ctypes.CDLL] = {}


@dataclass(frozen=True)
class Replay:
    """Outputs ``y`` (one row per sample) and per-call times ``times`` [s] of a replay."""

    y: np.ndarray
    times: np.ndarray
    xc_end: np.ndarray

    def stats(self) -> dict[str, float]:
        """``median``, ``p99`` and ``max`` of the per-call time [s]."""
        t = self.times
        return {"median": float(np.median(t)), "p99": float(np.percentile(t, 99)), "max": float(np.max(t))}


def _lib(F: ca.Function) -> ctypes.CDLL:
    # keyed on the Function: a repeated replay of the same step neither re-serialises nor re-hashes it
    if F not in _LIBS:
        so = compiled_with_driver({"RP_F": F}, _DRIVER, f"rp_{F.name()}", verbose=False)
        lib = ctypes.CDLL(str(so))
        dbl = ctypes.POINTER(ctypes.c_double)
        lib.rp_run.restype = ctypes.c_int
        lib.rp_run.argtypes = [ctypes.c_int] * 4 + [dbl] * 5
        _LIBS[F] = lib
    return _LIBS[F]


def replay(F: ca.Function, xc0: np.ndarray, M: np.ndarray, pc: np.ndarray) -> Replay:
    """Run ``F`` (inputs ``xc, m, pc``; outputs ``xc_next, y``) over the rows of ``M`` in compiled C.

    Raises:
        CepsError: a call reported an error, or no work memory.
    """
    M = np.ascontiguousarray(M, dtype=float)
    n, nm = M.shape
    xc = np.array(xc0, dtype=float)
    pc = np.ascontiguousarray(pc, dtype=float)
    ny = F.size1_out(1)
    Y = np.zeros((n, ny))
    times = np.zeros(n)
    ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    status = _lib(F).rp_run(n, xc.size, nm, ny, ptr(pc), ptr(xc), ptr(M), ptr(Y), ptr(times))
    if status:
        raise CepsError(f"replay of {F.name()}: the compiled step failed (status {status})")
    return Replay(Y, times, xc)
