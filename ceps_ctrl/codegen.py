"""Generate C for CasADi Functions, compile with gcc, and cache the shared objects.

The cache key is a hash of the Function's serialised expression graph (its
structure, not its parameter values, which are inputs), so the same model
compiles once across tests, studies and sweeps. The cache folder is
``$CEPS_CTRL_CACHE`` or ``~/.cache/ceps-ctrl``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

from ceps_ctrl.errors import CepsError

COMPILER_FLAGS = ("-O2", "-fPIC", "-shared", "-march=native")


def cache_dir() -> Path:
    """The folder that holds compiled functions."""
    root = os.environ.get("CEPS_CTRL_CACHE") or str(Path.home() / ".cache" / "ceps-ctrl")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def function_key(fn: ca.Function) -> str:
    """Hash of a Function's structure and the compiler settings."""
    h = hashlib.sha256()
    h.update(fn.serialize().encode())
    h.update(" ".join(COMPILER_FLAGS).encode())
    h.update(ca.__version__.encode())
    return h.hexdigest()[:20]


def compiled(fn: ca.Function, verbose: bool = True) -> ca.Function:
    """Return ``fn`` compiled to a shared object (from the cache when present)."""
    name = fn.name()
    key = function_key(fn)
    so = cache_dir() / f"{name}_{key}.so"
    if not so.exists():
        compiler = shutil.which("gcc") or shutil.which("cc")
        if compiler is None:
            raise CepsError("no C compiler (gcc or cc) on PATH: needed to compile the simulation")
        with tempfile.TemporaryDirectory() as tmp:
            c_file = f"{name}.c"
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                fn.generate(c_file, {"with_header": False})
            finally:
                os.chdir(cwd)
            if verbose:
                print(f"compiling {name} (once; cached in {cache_dir()}) ...", file=sys.stderr, flush=True)
            out = Path(tmp) / so.name
            proc = subprocess.run(
                [compiler, *COMPILER_FLAGS, str(Path(tmp) / c_file), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
            )
            if proc.returncode != 0:
                raise CepsError(f"compiling {name} failed:\n{proc.stderr[-2000:]}")
            # atomic publish: concurrent builders race harmlessly
            tmp_target = so.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(out, tmp_target)
            os.replace(tmp_target, so)
    return ca.external(name, str(so))
