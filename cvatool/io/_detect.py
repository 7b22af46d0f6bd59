"""Find a log's format from its first bytes, and open it (``-`` = stdin, buffered)."""

from __future__ import annotations

import io
import sys
from pathlib import Path
from typing import BinaryIO, Literal

from ..errors import LogError

Format = Literal["parquet", "mcap"]

PARQUET_MAGIC = b"PAR1"
MCAP_MAGIC = b"\x89MCAP0\r\n"
STDIN = "-"


_stdin: list[tuple[object, bytes]] = []


def read_stdin() -> bytes:
    """Return every byte of standard input, read once and kept for later calls.

    A log on stdin is buffered whole, so that a command may open ``-`` more
    than once (say :func:`~cvatool.io.read_columns`, then :func:`~cvatool.io.read_log`).
    """
    # Keyed by the stdin object, so that a new stdin (a test runner's, an
    # embedding program's) is read afresh rather than served stale bytes.
    # The object itself is kept, so its identity cannot be reused by another.
    if not _stdin or _stdin[0][0] is not sys.stdin:
        _stdin[:] = [(sys.stdin, sys.stdin.buffer.read())]
    return _stdin[0][1]


def format_of(head: bytes) -> Format | None:
    """Return the log format that the file's first bytes announce, or None.

    Parameters
    ----------
    head : bytes
        The first (at least 8) bytes of the file.
    """
    if head.startswith(PARQUET_MAGIC):
        return "parquet"
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    return None


def open_log(path: str | Path) -> tuple[Format, BinaryIO]:
    """Open a log for reading and say which format its content is.

    Parameters
    ----------
    path : str or pathlib.Path
        A file path, or ``-`` for standard input (read into memory).

    Returns
    -------
    format : {"parquet", "mcap"}
        Decided by the magic bytes, whatever the extension.
    stream : binary file object
        Seekable, positioned at the start; the caller closes it.

    Raises
    ------
    LogError
        No such file, a folder, an empty file, or neither Parquet nor MCAP.
    """
    stream: BinaryIO
    if str(path) == STDIN:
        stream = io.BytesIO(read_stdin())
    else:
        p = Path(path)
        if not p.exists():
            raise LogError(path, "no such file")
        if p.is_dir():
            raise LogError(path, "is a folder, not a log file")
        try:
            stream = open(p, "rb")  # noqa: SIM115  (returned to the caller)
        except OSError as err:
            raise LogError(path, f"cannot open: {err.strerror or err}") from err
    try:
        head = stream.read(8)
        stream.seek(0)
    except OSError as err:
        stream.close()
        raise LogError(path, f"cannot read: {err.strerror or err}") from err
    if not head:
        stream.close()
        raise LogError(path, "empty file (not a log)")
    fmt = format_of(head)
    if fmt is None:
        stream.close()
        raise LogError(path, "unknown format (neither Parquet nor MCAP)")
    return fmt, stream


def format_for_output(path: str | Path) -> Format:
    """Return the format a log written to ``path`` gets, from its extension.

    ``.mcap`` is MCAP; ``.parquet``, ``.pq`` and ``-`` (stdout) are Parquet.

    Raises
    ------
    LogError
        Any other extension, or a path that exists and is not a regular file
        (:func:`~cvatool.io._atomic.check_output_path`).
    """
    if str(path) == STDIN:
        return "parquet"
    suffix = Path(path).suffix.lower()
    fmt: Format
    if suffix == ".mcap":
        fmt = "mcap"
    elif suffix in (".parquet", ".pq"):
        fmt = "parquet"
    else:
        raise LogError(
            path, f"unknown output extension {suffix or '(none)'!r} (use .parquet or .mcap)"
        )
    from ._atomic import check_output_path

    check_output_path(path)
    return fmt
