"""Reading an input file the user names: only a regular file, and only up to a size bound.

A path on the command line may name anything: ``/dev/zero`` (endless), ``/dev/stdin``,
a FIFO without a writer (``open`` blocks until one comes), a folder, or a file far
larger than any input of its kind. :func:`check_regular` refuses each of them from the
file's ``stat`` alone (which neither blocks nor reads), and :func:`read_bounded` reads
at most the bound, so a file that grows while it is read cannot exhaust the memory.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import format_bytes

# what a path that is not a regular file is, by the file-type bits of its stat
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


class InputFileError(CepsError):
    """An input file cannot be used; the message says why, without the file name (the caller adds it)."""


def check_regular(path: str | Path, limit: int | None = None) -> os.stat_result:
    """The ``stat`` of ``path`` if it is a regular file of at most ``limit`` bytes.

    Raises:
        InputFileError: the file does not exist or cannot be examined, is not a
            regular file (named: a folder, a FIFO, a device, a socket), or is larger
            than ``limit`` (both sizes in the message).
    """
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputFileError(f"cannot read file ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = next((text for test, text in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputFileError(f"{kind}, not a regular file; give the path of a file")
    if limit is not None and st.st_size > limit:
        raise InputFileError(
            f"{format_bytes(st.st_size)}, larger than the {format_bytes(limit)} an input of this kind "
            "may have; is it the right file?"
        )
    return st


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file ``path`` (:func:`check_regular`), at most ``limit`` of them.

    Raises:
        InputFileError: as :func:`check_regular`, or the file grew past ``limit`` while read.
    """
    check_regular(path, limit)
    try:
        # O_NONBLOCK: a path swapped for a FIFO after the check must not block the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise InputFileError(f"cannot read file ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise InputFileError("not a regular file (it changed while it was opened)")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise InputFileError(f"larger than the {format_bytes(limit)} an input of this kind may have")
    return data
