"""Generate C for CasADi Functions, compile with gcc, and cache the shared objects.

The cache key is a hash of the Function's serialised expression graph (its
structure, not its parameter values, which are inputs), so the same model
compiles once across tests, studies and sweeps. The cache folder is
``$CEPS_CTRL_CACHE`` or ``~/.cache/ceps-ctrl``.

Integrity: a cached library is named ``<stem>.<sha256>.so``, the SHA-256 of its
own bytes. Before a library is loaded (``ctypes.CDLL``, ``casadi.external``)
its bytes are hashed and compared with the name: a truncated or corrupted file
(which the dynamic loader would turn into a bus error or a segfault) is reported
on stderr, removed and rebuilt. The checksum travels in the file name rather
than in a second file so that the library and its checksum are published by one
atomic rename: concurrent builders can each publish a complete, self-checking
file and never pair one builder's library with another's checksum.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import umask

ENV = "CEPS_CTRL_CACHE"

# No -march=native: the cache may be shared by machines with different CPUs.
# -Bsymbolic binds calls inside a library to its own definitions, so two loaded
# libraries that both export e.g. ``cl_discrete`` cannot cross-call.
# -fno-semantic-interposition lets gcc inline CasADi's exported helpers (casadi_sq,
# casadi_fmin, ...) under -fPIC: the same results, about 20 % less time per Rosenbrock step.
COMPILER_FLAGS = ("-O2", "-fno-semantic-interposition", "-fPIC", "-shared", "-Wl,-Bsymbolic")

_DIGEST = re.compile(r"[0-9a-f]{64}")
# changes of the generated source made here (tolerate_qp_failures) enter the cache key
_REVISION = "qp-failures-tolerated"
_READ_BLOCK = 1 << 20  # bytes hashed per read


def _where(path: Path) -> str:
    """The cache folder and where its location comes from, for messages."""
    if os.environ.get(ENV):
        return f"{path} (from {ENV})"
    return f"{path} (the default; set {ENV} to use another folder)"


def cache_dir() -> Path:
    """The folder that holds compiled functions (created when missing).

    Raises:
        CepsError: the location is a file, or it cannot be created.
    """
    root = os.environ.get(ENV) or str(Path.home() / ".cache" / "ceps-ctrl")
    path = Path(root)
    if path.exists() and not path.is_dir():
        raise CepsError(f"the compiled-library cache {_where(path)} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CepsError(f"cannot create the compiled-library cache {_where(path)}: {exc.strerror}") from None
    return path


def _require_writable(folder: Path) -> None:
    """Refuse a cache folder that takes no new files, before anything is compiled."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CepsError(
            f"cannot write the compiled-library cache {_where(folder)}: {exc.strerror}; "
            f"set {ENV} to a writable folder"
        ) from None


def _key(functions: list[ca.Function], extra: str = "") -> str:
    """Hash of the Functions' structure, extra source text and the compiler settings."""
    h = hashlib.sha256()
    for fn in functions:
        h.update(fn.name().encode())
        h.update(fn.serialize().encode())
    h.update(extra.encode())
    h.update(" ".join(COMPILER_FLAGS).encode())
    h.update(ca.__version__.encode())
    h.update(_REVISION.encode())
    return h.hexdigest()[:20]


def sha256_of(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(_READ_BLOCK):
            h.update(block)
    return h.hexdigest()


def _verified(folder: Path, stem: str) -> Path | None:
    """A cached library for ``stem`` whose bytes match the checksum in its name, else None.

    A file that fails the check is reported on stderr and removed (removing a file
    another process has loaded is safe: its mapping stays valid).
    """
    for cand in sorted(folder.glob(f"{stem}.*.so")):
        digest = cand.name[len(stem) + 1 : -len(".so")]
        if not _DIGEST.fullmatch(digest):
            continue
        try:
            ok = sha256_of(cand) == digest
        except OSError:
            ok = False
        if ok:
            return cand
        print(f"warning: cached library {cand} failed its checksum; rebuilding", file=sys.stderr, flush=True)
        try:
            cand.unlink()
        except OSError:
            pass
    return None


# QP solvers whose CasADi-generated C includes the solver's own header; they compile against the
# headers in the casadi wheel's include folder and link its static library (NOTES.md, "NMPC in
# generated C"). qrqp's generated C is self-contained.
SOLVER_LIBRARIES = {"daqp/api.h": "libdaqpstat.a", "osqp/osqp.h": "libosqpstatic.a"}


def solver_libraries(source: str) -> list[str]:
    """Compiler arguments for the QP solvers ``source`` (generated C) includes: the casadi wheel's
    include folder and each solver's static library (none for self-contained code).

    Raises:
        CepsError: a needed static library is not in the casadi installation.
    """
    root = Path(ca.__file__).parent
    args: list[str] = []
    for header, lib in SOLVER_LIBRARIES.items():
        if f"#include <{header}>" in source:
            path = root / lib
            if not path.exists():
                raise CepsError(f"the generated code needs {lib}; the casadi installation at {root} lacks it")
            args.append(str(path))
    return [f"-I{root / 'include'}", *args] if args else []


# A conic (QP solver) Function's generated C: its signature comment, then its definition.
_QP_FUNCTION = re.compile(
    r"/\* [^\n:]*:\(h(?:\[[^\n]*?\])?,g[^\n]*->\(x[^\n]*lam_x[^\n]*\*/\nstatic int (casadi_f\d+)\("
)


def tolerate_qp_failures(source: str) -> str:
    """``source`` with every call of a QP solver's function made non-fatal.

    CasADi's generated code returns an error from every function enclosing a QP call whose solver
    reports failure (infeasible, iteration budget), leaving the enclosing function's outputs
    unwritten; a compiled closed loop would then run on stale values. Functions that check their
    QP solution themselves (:class:`ceps_ctrl.rti.RTI`: finite, feasible, stationary, else a
    fallback) need the failed solve as data: the solver's outputs are used and the check decides.
    """
    for name in set(_QP_FUNCTION.findall(source)):
        pat = re.compile(
            rf"(flag = {name}\([^;]*\);\n\s*{name}_release\(mid\);\n\s*)if \(flag\) return 1;"
        )
        source = pat.sub(r"\1(void)flag; /* QP failure: the caller checks the solution */", source)
        # a solver without memory (qrqp) is called in the condition itself
        call = rf"if \(({name}\([^;]*\))\) return 1;"
        source = re.sub(call, r"(void)\1; /* QP failure: checked */", source)
    return source


def _build(
    stem: str, functions: list[ca.Function], extra_sources: list[Path], defines: list[str], verbose: bool
) -> Path:
    """The verified cached library ``stem``, built from ``functions`` and ``extra_sources`` if needed."""
    folder = cache_dir()
    hit = _verified(folder, stem)
    if hit is not None:
        return hit
    _require_writable(folder)
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise CepsError("no C compiler (gcc or cc) on PATH: needed to compile the simulation")
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{stem}_gen.c", {"with_header": False})
        for fn in functions:
            gen.add(fn)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen.generate()
        finally:
            os.chdir(cwd)
        if verbose:
            print(f"compiling {stem} (once; cached in {folder}) ...", file=sys.stderr, flush=True)
        out = Path(tmp) / f"{stem}.so"
        gen_c = Path(tmp) / f"{stem}_gen.c"
        text = tolerate_qp_failures(gen_c.read_text())
        gen_c.write_text(text)
        sources = [str(gen_c), *map(str, extra_sources)]
        libs = solver_libraries(text)
        proc = subprocess.run(
            [compiler, *COMPILER_FLAGS, *defines, *sources, *libs, "-o", str(out), "-lm"],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise CepsError(f"compiling {stem} failed:\n{proc.stderr[-2000:]}")
        return _publish(out, folder, stem)


def _publish(built: Path, folder: Path, stem: str) -> Path:
    """Copy ``built`` into the cache as ``stem.<sha256>.so`` by one atomic rename."""
    so = folder / f"{stem}.{sha256_of(built)}.so"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{stem}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as dst, open(built, "rb") as src:
            shutil.copyfileobj(src, dst)
            dst.flush()
            os.fsync(dst.fileno())
        os.chmod(tmp, 0o777 & ~umask())
        os.replace(tmp, so)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise CepsError(f"cannot write the compiled-library cache {_where(folder)}: {exc.strerror}") from None
    return so


def compiled_path(fn: ca.Function, verbose: bool = True) -> Path:
    """The verified shared object of ``fn`` in the cache (compiled when absent or corrupt)."""
    return _build(f"{fn.name()}_{_key([fn])}", [fn], [], [], verbose)


def compiled(fn: ca.Function, verbose: bool = True) -> ca.Function:
    """``fn`` compiled to a shared object (from the cache when present), as a CasADi Function."""
    return ca.external(fn.name(), str(compiled_path(fn, verbose)))


def compiled_with_driver(
    functions: dict[str, ca.Function], driver: Path, name: str, verbose: bool = True
) -> Path:
    """Compile CasADi Functions together with a hand-written C driver into one shared object.

    Args:
        functions: macro name -> Function; the driver refers to each as ``MACRO`` and
            to its work-size query as ``MACRO_WORK``.
        driver: path of the driver's C source.
        name: stem of the shared object.
    Returns:
        The path of the (cached, checksum-verified) shared object; load it with ``ctypes.CDLL``.
    """
    macros = sorted(functions)
    fns = [functions[m] for m in macros]
    src = Path(driver).read_text()
    stem = f"{name}_{_key(fns, src + '|'.join(macros))}"
    defines = []
    for macro in macros:
        fname = functions[macro].name()
        defines += [f"-D{macro}={fname}", f"-D{macro}_WORK={fname}_work"]
    return _build(stem, fns, [Path(driver)], defines, verbose)
