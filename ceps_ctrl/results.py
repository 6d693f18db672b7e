"""Named time series and their files: CSV data plus JSON metadata, written atomically.

File output never leaves half a result: a file is written to a temporary file
in its folder and renamed over the target (``os.replace``, atomic on POSIX); a
group of files (:func:`write_files`) is staged completely before the first
rename, so a full disk or a failed write leaves the old files (or none) and no
temporaries. Written files get the user's umask (``0o666 & ~umask``), like any
file a program creates, not the private mode of ``tempfile``.

Ownership: a command replaces only what it wrote. :func:`write_files` records every
file it writes in the hidden manifest :data:`OWNERSHIP` of the file's folder (name,
size, modification time and SHA-256), staged and renamed with the files themselves. A
file of the same name that the manifest does not list, or that changed since it was
written, is the user's: the write is refused before anything is staged, naming every
such file. :func:`check_output_dir` with ``files=`` makes the same check before a
command does any work (a caller that knows the names it will write should pass them).

Temporaries carry the process id (``.NAME.<pid>@<host>.*``): one left by a process
that was killed (SIGKILL, a power cut) is removed by the next write of ``NAME`` in
that folder (:func:`remove_stale`), and never one of a process that still runs.
"""

from __future__ import annotations

import ctypes
import errno
import hashlib
import io
import json
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from ceps_ctrl.errors import CepsError, SignalError

# rows formatted per block when a CSV file is written: bounds the text held in memory
CSV_BLOCK_ROWS = 20_000

#: What a file is written from: text, bytes, or a function that writes to a binary file.
Content = str | bytes | Callable[[IO[bytes]], None]


@dataclass
class TimeSeries:
    """Signals sampled on a common time grid ``t`` [s]; every signal has a unit."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    meta: dict[str, Any] = field(default_factory=dict)
    final_state: dict[str, float] = field(default_factory=dict)
    states: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise SignalError(name, "signal", list(self.signals)) from None

    def names(self) -> list[str]:
        return list(self.signals)

    def contents(self, stem: str, columns: list[str] | None = None) -> dict[str, Content]:
        """The files ``stem.csv`` (header ``name [unit]``) and ``stem.json`` (metadata), unwritten."""
        cols = columns or self.names()
        for c in cols:
            self[c]  # an unknown name fails here, before anything is written
        header = ",".join(["t [s]"] + [f"{c} [{self.units[c]}]" for c in cols])
        series = [self.t] + [self[c] for c in cols]

        def csv(fh: IO[bytes]) -> None:
            fh.write((header + "\n").encode())
            for k0 in range(0, len(self.t), CSV_BLOCK_ROWS):
                block = np.column_stack([s[k0 : k0 + CSV_BLOCK_ROWS] for s in series])
                buf = io.StringIO()
                np.savetxt(buf, block, fmt="%.10g", delimiter=",")
                fh.write(buf.getvalue().encode())

        meta = dict(self.meta)
        meta["columns"] = {c: self.units[c] for c in cols}
        return {f"{stem}.csv": csv, f"{stem}.json": json_text(meta)}

    def write(self, folder: str | Path, stem: str, columns: list[str] | None = None) -> tuple[Path, Path]:
        """Write ``stem.csv`` and ``stem.json`` into ``folder`` together (:func:`write_files`)."""
        folder = Path(folder)
        files = {folder / name: c for name, c in self.contents(stem, columns).items()}
        csv, js = write_files(files)
        return csv, js


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def umask() -> int:
    """The process's file-mode creation mask (from /proc where it can be read without changing it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Mode of a new regular file: ``0o666 & ~umask``."""
    return 0o666 & ~umask()


def dir_mode() -> int:
    """Mode of a new folder: ``0o777 & ~umask``."""
    return 0o777 & ~umask()


def _oserror(path: Path, exc: OSError) -> CepsError:
    return CepsError(f"cannot write {path}: {exc.strerror or exc}")


def _make_dirs(folder: Path) -> list[Path]:
    """Create ``folder`` and missing parents; return the folders created (outermost first)."""
    missing = []
    p = folder
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    missing.reverse()
    made = []
    try:
        for d in missing:
            try:
                d.mkdir()
            except FileExistsError:
                if not d.is_dir():
                    raise
                continue
            made.append(d)
    except OSError as exc:
        _remove_dirs(made)
        raise _oserror(folder, exc) from None
    return made


def _remove_dirs(made: list[Path]) -> None:
    for d in reversed(made):
        try:
            d.rmdir()
        except OSError:
            break


class _Hashing:
    """A binary file that also feeds every byte written to a SHA-256."""

    def __init__(self, fh: IO[bytes]) -> None:
        self.fh, self.sha, self.size = fh, hashlib.sha256(), 0

    def write(self, b: bytes) -> int:
        self.sha.update(b)
        self.size += len(b)
        return self.fh.write(b)

    def flush(self) -> None:
        self.fh.flush()


def _host_tag() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host"


def temp_prefix(name: str) -> str:
    """Prefix of this process's temporaries for ``name``: ``.NAME.<pid>@<host>.`` (:func:`remove_stale`)."""
    return f".{name}.{os.getpid()}@{_host_tag()}."


def _stage(path: Path, content: Content) -> tuple[str, dict[str, Any]]:
    """Write ``content`` to a temporary beside ``path`` (synced, final mode).

    Returns its name and its manifest entry (size [bytes], mtime [ns], SHA-256).
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=temp_prefix(path.name), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            out = _Hashing(fh)
            if callable(content):
                content(out)  # type: ignore[arg-type]
            else:
                out.write(content.encode() if isinstance(content, str) else content)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        st = os.stat(tmp)
    except BaseException:
        _unlink(tmp)
        raise
    return tmp, {"size": out.size, "mtime_ns": st.st_mtime_ns, "sha256": out.sha.hexdigest()}


def _unlink(name: str) -> None:
    try:
        os.unlink(name)
    except OSError:
        pass


def write_files(
    files: Mapping[str | Path, Content],
    *,
    claim: bool = True,
    owned: Callable[[Path], bool] | None = None,
) -> list[Path]:
    """Write several files so that either all are replaced or none is.

    Every file is staged (written and synced) as a temporary beside its target
    first; only then are they renamed into place. A failure while staging (full
    disk, no permission) removes the temporaries and any folder this call
    created, and raises :class:`CepsError` naming the file and the reason.
    Returns the paths in the order given.

    With ``claim`` (the default) the files are this program's (module docstring):
    an existing target that is not (not in its folder's :data:`OWNERSHIP` manifest,
    or changed since) is refused before anything is staged, and the manifest, staged
    with the files and renamed first, lists them afterwards. ``owned(path)`` may
    accept an existing file as this program's on other evidence (an older run that
    kept no manifest). ``claim=False`` writes without either: for files inside a
    folder that keeps its own record (a study's ``metrics.json``, a sweep's manifest).

    Raises:
        CepsError: a target is the user's (all of them named), or a write failed.
    """
    paths = [Path(p) for p in files]
    folders = list(dict.fromkeys(p.parent for p in paths))
    manifests: dict[Path, dict[str, list[dict[str, Any]]]] = {}
    if claim:
        for folder in folders:
            names = [p.name for p in paths if p.parent == folder]
            manifests[folder] = _owned_entries(folder)
            refuse_foreign(folder, names, owned, manifests[folder])
    for folder in folders:
        remove_stale(folder, [p.name for p in paths if p.parent == folder] + [OWNERSHIP])
    made: list[Path] = []
    staged: list[tuple[str, Path]] = []
    try:
        for folder in folders:
            made += _make_dirs(folder)
        entries: dict[Path, dict[str, Any]] = {}
        for path, content in zip(paths, files.values(), strict=True):
            try:
                tmp, entries[path] = _stage(path, content)
            except OSError as exc:
                raise _oserror(path, exc) from None
            staged.append((tmp, path))
        if claim:
            # the manifests go first: a crash between the renames leaves each file, old or new, listed
            for folder in reversed(folders):
                table = _next_manifest(folder, manifests[folder], {p.name: e for p, e in entries.items()
                                                                   if p.parent == folder})  # fmt: skip
                try:
                    tmp, _ = _stage(folder / OWNERSHIP, json_text(table))
                except OSError as exc:
                    raise _oserror(folder / OWNERSHIP, exc) from None
                staged.insert(0, (tmp, folder / OWNERSHIP))
        for tmp, path in staged:
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise _oserror(path, exc) from None
    except BaseException:
        for tmp, _ in staged:
            _unlink(tmp)
        _remove_dirs(made)  # only empty ones go: rmdir refuses the rest
        raise
    return paths


# ----------------------------------------------------------------------------- ownership
#: The hidden manifest of the files this program wrote in a folder (module docstring).
OWNERSHIP = ".ceps-ctrl-files.json"
OWNERSHIP_FORMAT = 1
LIST_AT_MOST = 10  # files named in a refusal at most


def _owned_entries(folder: Path) -> dict[str, list[dict[str, Any]]]:
    """The manifest of ``folder``: name -> the entries (size, mtime_ns, sha256) a file may match.

    Raises:
        CepsError: a file of the manifest's name that is not a manifest of this program.
    """
    path = folder / OWNERSHIP
    if not path.exists() and not path.is_symlink():
        return {}
    try:
        data = json.loads(path.read_text())
        if data.get("format") != OWNERSHIP_FORMAT or not isinstance(data.get("files"), dict):
            raise ValueError("not this program's manifest")
        return {n: [e for e in es if isinstance(e, dict)] for n, es in data["files"].items()
                if isinstance(n, str) and isinstance(es, list)}  # fmt: skip
    except (OSError, ValueError, AttributeError):
        raise CepsError(
            f"{path} is not the list of files this program wrote there (ceps-ctrl keeps one under that "
            "name); move it away or choose another output folder"
        ) from None


def _sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), read in blocks by :func:`hashlib.file_digest`."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _matching(path: Path, entries: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The entry that the file at ``path`` still is (same size and time, or same content), or None."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    same_size = [e for e in entries if e.get("size") == st.st_size]
    for e in same_size:
        if e.get("mtime_ns") == st.st_mtime_ns:
            return e
    if same_size:
        try:
            digest = _sha256(path)
        except OSError:
            return None
        for e in same_size:
            if e.get("sha256") == digest:
                return e
    return None


def foreign_files(
    folder: str | Path,
    names: Iterable[str],
    owned: Callable[[Path], bool] | None = None,
    manifest: dict[str, list[dict[str, Any]]] | None = None,
) -> list[tuple[str, str]]:
    """``(name, why)`` of each of ``names`` that exists in ``folder`` and is not this program's.

    ``why`` is "not written by ceps-ctrl" or "changed since ceps-ctrl wrote it"; a folder or
    link in the way counts too. ``owned(path)`` may accept a file that the manifest does not
    list on other evidence (one written before this program kept manifests).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    table = _owned_entries(folder) if manifest is None else manifest
    out = []
    for name in dict.fromkeys(names):
        path = folder / name
        if not path.exists() and not path.is_symlink():
            continue
        if path.is_symlink() or not path.is_file():
            out.append((name, "a folder or link, not a file ceps-ctrl wrote"))
        elif name in table:
            if _matching(path, table[name]) is None:
                out.append((name, "changed since ceps-ctrl wrote it"))
        elif owned is None or not owned(path):  # other evidence only for files the manifest never saw
            out.append((name, "not written by ceps-ctrl"))
    return out


def refuse_foreign(
    folder: str | Path,
    names: Iterable[str],
    owned: Callable[[Path], bool] | None = None,
    manifest: dict[str, list[dict[str, Any]]] | None = None,
    what: str = "",
) -> None:
    """Raise :class:`CepsError` naming every file of ``names`` in ``folder`` that is not this program's."""
    foreign = foreign_files(folder, names, owned, manifest)
    if not foreign:
        return
    shown = "; ".join(f"{n} ({why})" for n, why in foreign[:LIST_AT_MOST])
    if len(foreign) > LIST_AT_MOST:
        shown += f" and {len(foreign) - LIST_AT_MOST} more"
    head = f"{what} {folder}" if what else str(folder)
    raise CepsError(
        f"{head} holds files that this command would replace: {shown}; a command replaces only what it "
        "wrote: move them away or choose another folder"
    )


def _next_manifest(
    folder: Path, old: dict[str, list[dict[str, Any]]], written: dict[str, dict[str, Any]]
) -> dict[str, Any]:
    """The manifest after ``written`` (name -> entry): each written file with its new entry and the
    entry of the file it replaces (a crash between the renames leaves either), the others kept
    while they still exist."""
    files: dict[str, list[dict[str, Any]]] = {}
    for name, entries in old.items():
        if name in written or not (folder / name).is_file():
            continue
        files[name] = entries
    for name, entry in written.items():
        prev = _matching(folder / name, old.get(name, []))
        files[name] = [entry] + ([prev] if prev is not None else [])
    return {"format": OWNERSHIP_FORMAT, "program": "ceps-ctrl", "files": dict(sorted(files.items()))}


# ----------------------------------------------------------------------------- stale temporaries
_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)@(?P<host>[A-Za-z0-9-]+)\.")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    except OSError:
        return True
    return True


def remove_stale(folder: str | Path, names: Iterable[str]) -> list[Path]:
    """Remove temporaries of ``names`` in ``folder`` that a dead process of this host left.

    A temporary is ``.NAME.<pid>@<host>.*`` (:func:`temp_prefix`): a file or folder of this
    host whose process no longer runs. Returns what was removed.
    """
    folder = Path(folder)
    wanted = set(names)
    host = _host_tag()
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return []
    for p in entries:
        m = _TEMP.match(p.name)
        if not m or m.group("name").removesuffix(".old") not in wanted or m.group("host") != host:
            continue
        if int(m.group("pid")) == os.getpid() or _alive(int(m.group("pid"))):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            _unlink(str(p))
        if not p.exists():
            removed.append(p)
    return removed


def atomic_write(
    path: str | Path, text: Content, *, claim: bool = True, owned: Callable[[Path], bool] | None = None
) -> Path:
    """Write one file via a temporary file in the same folder and an atomic rename (:func:`write_files`)."""
    return write_files({Path(path): text}, claim=claim, owned=owned)[0]


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON text (numpy arrays and numbers as lists and numbers)."""
    return json.dumps(obj, indent=2, default=_json_default) + "\n"


def write_json(path: str | Path, obj: Any, *, claim: bool = True) -> Path:
    """Atomically write ``obj`` as indented JSON (:func:`write_files`)."""
    return atomic_write(path, json_text(obj), claim=claim)


def check_output_dir(
    path: str | Path,
    what: str = "output folder",
    files: Iterable[str] = (),
    owned: Callable[[Path], bool] | None = None,
) -> None:
    """Refuse an output folder that cannot be written, before any work is done.

    ``path`` may exist (it must be a folder that takes new files) or not (its
    nearest existing parent must be a folder that takes new files); nothing is
    left behind: the probe file is removed and no folder is created. An empty
    path (the working directory by accident) and a symbolic link that leads
    nowhere, at ``path`` or on the way to it, are refused. ``files``: the names
    the command will write there; any of them that exists and is not this
    program's (:func:`foreign_files`; ``owned`` as there) is refused, all named.

    Raises:
        CepsError: ``<what> <path>: cannot write there: <reason>`` (a file in the
            way, no permission, a read-only file system, a dangling link), or the
            files of the user that the command would replace.
    """
    if not str(path).strip():
        raise CepsError(f"{what} {str(path)!r}: an empty path; name a folder ('.' for the working directory)")
    path = Path(path)
    head = f"{what} {path}: cannot write there"
    probe_in = path
    while not probe_in.exists() and probe_in.parent != probe_in:
        if probe_in.is_symlink():
            raise CepsError(f"{head}: {probe_in} is a symbolic link to {os.readlink(probe_in)}, which does "
                            "not exist; remove the link or create its target")  # fmt: skip
        probe_in = probe_in.parent
    if not probe_in.is_dir():
        raise CepsError(f"{head}: {probe_in} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=probe_in, prefix=".ceps-ctrl-probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        where = "" if probe_in == path else f" (no new file in {probe_in})"
        raise CepsError(f"{head}{where}: {exc.strerror or exc}") from None
    names = list(files)
    if names and probe_in == path:
        refuse_foreign(path, names, owned, what=what)


def replace_dir(new: str | Path, final: str | Path) -> None:
    """Put the folder ``new`` at ``final``, atomically; a folder already at ``final`` is removed.

    ``final`` absent (or an empty folder): one ``rename``. ``final`` present: the
    two are exchanged in one step (Linux ``renameat2(RENAME_EXCHANGE)``), then the
    old one (now at ``new``) is removed, so a reader or a crash sees either the old
    or the new folder. Where the exchange is not supported, the old folder is first
    renamed aside (``.<name>.old.<pid>@<host>.*``): a crash between the two renames
    leaves the old result there and nothing at ``final``.
    """
    new, final = Path(new), Path(final)
    try:
        os.rename(new, final)
        return
    except OSError as exc:
        if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
            raise _oserror(final, exc) from None
    try:
        if _exchange(new, final):
            shutil.rmtree(new, ignore_errors=True)
            return
        aside = Path(tempfile.mkdtemp(prefix=temp_prefix(f"{final.name}.old"), dir=final.parent))
        os.rename(final, aside / final.name)
        try:
            os.rename(new, final)
        except OSError:
            os.rename(aside / final.name, final)  # put the old result back
            raise
        shutil.rmtree(aside, ignore_errors=True)
    except OSError as exc:
        raise _oserror(final, exc) from None


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (``renameat2``); False where the OS cannot."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def available_memory() -> int | None:
    """Memory the system can give a new allocation without swapping [bytes].

    ``MemAvailable`` of /proc/meminfo (Linux >= 3.14), else free physical pages
    times the page size (``os.sysconf``); None where neither is known.
    """
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text in binary units (e.g. ``3.2 GiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")
