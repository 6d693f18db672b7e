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
# how libraries are put together here (the QP status wrappers linked in) enters the cache key
_REVISION = "qp-status-wrappers"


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
    """SHA-256 of a file's bytes (hex), read in blocks by :func:`hashlib.file_digest`."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _verified(folder: Path, stem: str) -> Path | None:
    """A cached library for ``stem`` whose bytes match the checksum in its name, else None.

    A file that fails the check is reported on stderr and removed (removing a file
    another process has loaded is safe: its mapping stays valid).

    Raises:
        CepsError: a folder stands where a cached library belongs (the build could not
            replace it); it is named, for the user to remove.
    """
    for cand in sorted(folder.glob(f"{stem}.*.so")):
        digest = cand.name[len(stem) + 1 : -len(".so")]
        if not _DIGEST.fullmatch(digest):
            continue
        if cand.is_dir():
            raise CepsError(f"compiled-library cache: {cand} is a folder where a library belongs; remove it")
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
# headers in the casadi wheel's include folder and link the static library the wheel ships beside
# them. qrqp's generated C is self-contained.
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


STATUS_SOURCE = Path(__file__).with_name("qp_status.c")
# wrapper name -> the QP Function it calls; a library whose code calls a wrapper gets both
_WITH_STATUS: dict[str, ca.Function] = {}


def with_status(qp: ca.Function, verbose: bool = True) -> ca.Function:
    """``qp`` (a CasADi conic) with its return code as one more output, ``status`` (0: solved).

    CasADi's generated code makes a failing call (an infeasible QP, an exhausted iteration
    budget) an error of every function that encloses it, whose outputs are then not written;
    in Python the conic with ``error_on_fail = False`` returns what the solver left. The
    wrapper (``qp_status.c``, compiled with the conic's generated code) calls the solver and
    returns its outputs and return code as data, the same in Python (:func:`casadi.external`
    of the compiled wrapper) and in every library compiled here whose code calls it
    (:func:`compiled_with_driver`, :func:`compiled`): the caller decides what a failed solve
    means (:class:`ceps_ctrl.rti.RTI` falls back).
    """
    key = _key([qp], STATUS_SOURCE.read_text())
    # named by the QP's own structure: two QPs of one name (the NMPC at two horizons) built in one
    # process must not share a wrapper, or a library compiled later calls the other one's solver
    name = f"{qp.name()}_status_{key[:12]}"
    so = _build(f"{name}_{key}", [qp], [], [], verbose, {name: qp})
    _WITH_STATUS[name] = qp
    return ca.external(name, str(so))


def status_wrappers(functions: list[ca.Function]) -> dict[str, ca.Function]:
    """The :func:`with_status` wrappers the code of ``functions`` calls (name -> QP Function)."""
    out = {}
    for fn in functions:
        for called in fn.find_functions():
            if called.is_a("External") and called.name() in _WITH_STATUS:
                out[called.name()] = _WITH_STATUS[called.name()]
    return out


def _build(
    stem: str,
    functions: list[ca.Function],
    extra_sources: list[Path],
    defines: list[str],
    verbose: bool,
    wrappers: dict[str, ca.Function] | None = None,
) -> Path:
    """The verified cached library ``stem``, built from ``functions`` and ``extra_sources`` if needed.

    ``wrappers`` (name -> QP Function, default: those the functions call) are compiled in:
    each QP as a top-level function, each wrapper from ``qp_status.c``.
    """
    folder = cache_dir()
    hit = _verified(folder, stem)
    if hit is not None:
        return hit
    wrappers = status_wrappers(functions) if wrappers is None else wrappers
    _require_writable(folder)
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise CepsError("no C compiler (gcc or cc) on PATH: needed to compile the simulation")
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{stem}_gen.c", {"with_header": False})
        for fn in functions:
            gen.add(fn)
        wrapper_sources = []
        for name, qp in sorted(wrappers.items()):
            if all(fn.name() != qp.name() for fn in functions):
                gen.add(qp)
            # one translation unit per wrapper, naming its QP and itself (qp_status.c's macros)
            unit = Path(tmp) / f"{name}.c"
            unit.write_text(f"#define QP {qp.name()}\n#define TOL {name}\n#include \"{STATUS_SOURCE}\"\n")
            wrapper_sources.append(unit)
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
        text = gen_c.read_text()
        sources = [str(gen_c), *map(str, extra_sources), *map(str, wrapper_sources)]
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
