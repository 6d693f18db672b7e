"""An exported step (:mod:`ceps_ctrl.export_c`) compiled on this machine and run over recorded inputs.

The exported files are compiled as an ECU project would compile them, each with its flags
(:meth:`ceps_ctrl.export_c.CLaw.flags`: warnings are errors), together with a replay unit
that calls ``NAME_init`` once and ``NAME_step`` once per row of the inputs, converting
between ``double`` and the export's real type only at the boundary. The shared object is
loaded with :mod:`ctypes`; the replay returns the outputs (one row per sample).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from ceps_ctrl.errors import CepsError
from ceps_ctrl.export_c import CLaw, c_identifier

OPT = "-O2"


def replay_source(law: CLaw) -> str:
    """C of ``int NAME_replay(int n, const double* U, double* Y)``: ``n`` steps from ``NAME_init``,
    ``U`` (n x inputs) and ``Y`` (n x outputs) sample-major; returns the first failing step + 1, or 0."""
    n, real = law.name, law.real
    ins = "\n".join(
        f"    in.{c_identifier(s.name)} = ({real})U[(long)k * {len(law.inputs)} + {i}];"
        for i, s in enumerate(law.inputs)
    )
    outs = "\n".join(
        f"    Y[(long)k * {len(law.outputs)} + {i}] = (double)out.{c_identifier(s.name)};"
        for i, s in enumerate(law.outputs)
    )
    init = f"{n}_init(0);" if law.parameters == "struct" else f"{n}_init();"
    return f"""#include "{n}.h"

int {n}_replay(int n, const double* U, double* Y);

int {n}_replay(int n, const double* U, double* Y) {{
  int k;
  {n}_inputs in;
  {n}_outputs out;
  {init}
  for (k = 0; k < n; ++k) {{
{ins}
    if ({n}_step(&in, &out) != 0) return k + 1;
{outs}
  }}
  return 0;
}}
"""


def step_source(law: CLaw) -> str:
    """C of ``NAME_init_d()`` and ``int NAME_step_d(const double* u, double* y)``: one step with the
    inputs and outputs as double arrays in model order (for a loop driven sample by sample)."""
    n, real = law.name, law.real
    ins = "\n".join(f"  in.{c_identifier(s.name)} = ({real})u[{i}];" for i, s in enumerate(law.inputs))
    outs = "\n".join(f"  y[{i}] = (double)out.{c_identifier(s.name)};" for i, s in enumerate(law.outputs))
    init = f"{n}_init(0);" if law.parameters == "struct" else f"{n}_init();"
    return f"""#include "{n}.h"

void {n}_init_d(void);
int {n}_step_d(const double* u, double* y);

void {n}_init_d(void) {{
  {init}
}}

int {n}_step_d(const double* u, double* y) {{
  {n}_inputs in;
  {n}_outputs out;
{ins}
  if ({n}_step(&in, &out) != 0) return 1;
{outs}
  return 0;
}}
"""


class Stepper:
    """The compiled export stepped one sample at a time from Python: ``init()``, then ``step(u) -> y``."""

    def __init__(self, so: str | Path, law: CLaw) -> None:
        self.law = law
        lib = ctypes.CDLL(str(so))
        self._init = getattr(lib, f"{law.name}_init_d")
        self._step = getattr(lib, f"{law.name}_step_d")
        dbl = ctypes.POINTER(ctypes.c_double)
        self._step.argtypes = [dbl, dbl]
        self._step.restype = ctypes.c_int
        self._u = np.zeros(len(law.inputs))
        self._y = np.zeros(len(law.outputs))
        self._pu, self._py = self._u.ctypes.data_as(dbl), self._y.ctypes.data_as(dbl)
        self.failures = 0

    def init(self) -> None:
        self._init()
        self.failures = 0

    def step(self, u: np.ndarray) -> np.ndarray | None:
        """The outputs of one step on inputs ``u`` (model order); None for a step the generated code
        reports failed (counted in ``failures``; the law's state did not advance)."""
        self._u[:] = u
        if self._step(self._pu, self._py) != 0:
            self.failures += 1
            return None
        return self._y.copy()


def compiler() -> str:
    """The host C compiler (gcc, else cc).

    Raises:
        CepsError: none on PATH.
    """
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise CepsError("no C compiler (gcc or cc) on PATH: needed to compile an exported law")
    return cc


def solver_args(law: CLaw) -> list[str]:
    """Include folder and static libraries of the QP solver libraries the law's code includes
    (the casadi installation's)."""
    if not law.solver_headers:
        return []
    from ceps_ctrl.codegen import solver_libraries

    return solver_libraries(law.files[f"{law.name}_casadi.c"])


def build(law: CLaw, folder: str | Path, opt: str = OPT, extra: tuple[str, ...] = ()) -> Path:
    """Compile the exported files in ``folder`` (written there first) with their flags, the replay
    unit and the step-by-step unit into ``folder/NAME_host.so``; returns its path.

    Raises:
        CepsError: a file does not compile (the compiler's message).
    """
    folder = Path(folder)
    law.write(folder)
    (folder / f"{law.name}_replay.c").write_text(replay_source(law))
    (folder / f"{law.name}_stepd.c").write_text(step_source(law))
    cc = compiler()
    objs = []
    units = [*law.sources, f"{law.name}_replay.c", f"{law.name}_stepd.c"]
    inc = [a for a in solver_args(law) if a.startswith("-I")]
    for src in units:
        flags = law.flags(src) if src in law.sources else law.flags(f"{law.name}.c")
        obj = folder / (Path(src).stem + ".o")
        run([cc, *flags, opt, "-fPIC", *extra, *inc, "-c", str(folder / src), "-o", str(obj)], src)
        objs.append(str(obj))
    so = folder / f"{law.name}_host.so"
    libs = [a for a in solver_args(law) if not a.startswith("-I")]
    # bound to its own definitions, as the simulator's libraries are (ceps_ctrl.codegen): the law's
    # Function names also exist in other libraries a process may have loaded
    run([cc, "-shared", "-Wl,-Bsymbolic", *map(str, objs), *libs, "-o", str(so), "-lm"], so.name)
    return so


def run(cmd: list[str], what: str) -> str:
    """Run a build command; its stdout, or a CepsError with the tail of its messages."""
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CepsError(f"building {what} failed:\n{(proc.stderr or proc.stdout)[-3000:]}")
    return proc.stdout


def replay(so: str | Path, law: CLaw, U: np.ndarray, partial: bool = False) -> np.ndarray:
    """The outputs (n x outputs) of the compiled export over the input rows ``U`` (n x inputs);
    with ``partial``, the rows before the first step that reported an error (none raised).

    Raises:
        CepsError: a step reported an error (its index named), unless ``partial``.
    """
    U = np.ascontiguousarray(U, dtype=float)
    if U.ndim != 2 or U.shape[1] != len(law.inputs):
        raise CepsError(f"{law.name}: inputs must be n x {len(law.inputs)}, got {U.shape}")
    lib = ctypes.CDLL(str(so))
    fn = getattr(lib, f"{law.name}_replay")
    dbl = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [ctypes.c_int, dbl, dbl]
    fn.restype = ctypes.c_int
    Y = np.zeros((U.shape[0], len(law.outputs)))
    k = fn(U.shape[0], U.ctypes.data_as(dbl), Y.ctypes.data_as(dbl))
    if k and partial:
        return Y[: k - 1]
    if k:
        raise CepsError(f"{law.name}: step {k - 1} reported an error")
    return Y


def python_replay(F: ca.Function, xc0: np.ndarray, U: np.ndarray, pc: np.ndarray) -> np.ndarray:
    """The model's own Function ``F(xc, u, pc)`` over the input rows ``U`` (CasADi's evaluation):
    the reference the compiled export is matched against."""
    xc = np.asarray(xc0, dtype=float)
    rows = []
    for u in np.asarray(U, dtype=float):
        xn, y = F(xc, u, pc)
        xc = np.array(xn).ravel()
        rows.append(np.array(y).ravel())
    return np.array(rows)


def scratch() -> tempfile.TemporaryDirectory:
    """A temporary build folder (removed on cleanup)."""
    return tempfile.TemporaryDirectory(prefix="ceps-export-")
