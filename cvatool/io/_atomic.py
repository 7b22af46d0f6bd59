"""Atomic outputs: write a temporary file next to the target, rename on success only.

The temporary file is ``.<name>.<pid>@<host>.<random>.tmp`` in the target's
folder.  It is flushed to disk (``fsync``) before the rename, and the folder
after it, so that a crash leaves either the old file or the whole new one.
A process killed outright (``kill -9``, power loss) cannot remove its
temporary file; the next write to the same target removes the temporary
files of that target whose process is gone (same host, pid not running).

An output path that exists and is not a regular file (a device such as
``/dev/full``, a FIFO, a socket, a folder) is refused and left as it was:
renaming onto it would replace it.
"""

from __future__ import annotations

import errno
import json
import os
import re
import secrets
import socket
import stat
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from ..errors import LogError
from ._json import json_safe

if TYPE_CHECKING:
    import pandas as pd

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def _host() -> str:
    """The host name as it goes into temporary file names ([A-Za-z0-9-] only)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def check_output_path(path: str | Path) -> None:
    """Refuse an output path whose folder is missing, or that exists and is not a regular file.

    Commands call it before their work, so that a bad output fails at once;
    :func:`atomic_output` calls it again before writing and before renaming.

    Raises
    ------
    LogError
        The folder does not exist, or the path is a folder, a device, a FIFO
        or a socket (which a rename would replace).
    """
    target = Path(path)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise LogError(path, f"cannot write: {err.strerror or err}") from err
    if mode is not None and not stat.S_ISREG(mode):
        kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
        raise LogError(path, f"is {kind}, not a regular file: refusing to replace it")
    folder = target.parent
    if mode is None and not folder.is_dir():
        raise LogError(path, f"folder {str(folder)!r} does not exist")


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs: it exists and is not a zombie (dead, not yet reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        pass
    return not _zombie(pid)


def _zombie(pid: int) -> bool:
    """Whether ``pid`` has ended but is not reaped (Linux ``/proc``; False where it cannot tell).

    A writer killed with its parent stays a zombie until the init process reaps
    it, which some never do (a container whose PID 1 is the command itself):
    ``kill(pid, 0)`` still succeeds on it, yet it will never write again.
    """
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return False
    return bool(fields) and fields[0] == b"Z"


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporary files of ``path`` left by processes that are gone.

    Only files named as :func:`atomic_output` names them, for this target, made
    on this host by a process id that no longer runs, are removed (a temporary
    file of a live writer, or of another host sharing the folder, is kept).

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    target = Path(path)
    pattern = re.compile(
        r"^\." + re.escape(target.name) + r"\.(\d+)@([A-Za-z0-9-]+)\.[A-Za-z0-9_]+\.tmp$"
    )
    host = _host()
    removed: list[Path] = []
    try:
        names = os.listdir(target.parent)
    except OSError:
        return removed
    for name in names:
        match = pattern.match(name)
        if match is None or match.group(2) != host:
            continue
        pid = int(match.group(1))
        if pid == os.getpid() or _alive(pid):
            continue
        stale = target.parent / name
        try:
            if stat.S_ISREG(os.lstat(stale).st_mode):
                stale.unlink()
                removed.append(stale)
        except OSError:
            continue
    return removed


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    """Flush a folder to disk (the rename in it); filesystems that cannot are let be."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as err:
        if err.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF, errno.EACCES):
            raise
    finally:
        os.close(fd)


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success only.

    On any exception (Ctrl-C included) the temporary file is removed and
    ``path`` is left as it was (absent, or its previous content).  On success
    the file is fsynced, renamed onto ``path``, and the folder fsynced.
    Temporary files of ``path`` left by killed processes are removed first.

    Parameters
    ----------
    path : str or pathlib.Path
        The final file.  Its folder must exist; if it exists it must be a
        regular file.

    Yields
    ------
    pathlib.Path
        Where to write.

    Raises
    ------
    LogError
        The folder does not exist or cannot be written, ``path`` is not a
        regular file, or a write, fsync or rename fails (a full disk, an I/O
        error).
    """
    target = Path(path)
    check_output_path(path)
    folder = target.parent
    remove_stale_temporaries(target)
    tmp: Path | None = None
    try:
        # The name is known before the file exists, so that an interrupt at any point
        # after its creation still removes it (mkstemp returns the name only after).
        for _attempt in range(100):
            tmp = folder / f".{target.name}.{os.getpid()}@{_host()}.{secrets.token_hex(4)}.tmp"
            try:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
                break
            except FileExistsError:
                tmp = None
        if tmp is None:
            raise FileExistsError(errno.EEXIST, "no free temporary file name", str(folder))
        yield tmp
        _fsync_file(tmp)
        check_output_path(path)  # still not a device or FIFO (it may have appeared meanwhile)
        os.replace(tmp, target)
        tmp = None
        _fsync_dir(folder)
    except OSError as err:
        raise LogError(path, f"cannot write: {os_reason(err)}") from err
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def os_reason(err: OSError) -> str:
    """The system's words for an OSError, also when a library (pyarrow) kept only the text.

    pyarrow raises ``OSError(28, "Error writing bytes to file. Detail: [errno 28] No space
    left on device")``; this gives ``"No space left on device"``.
    """
    if err.errno is not None:
        return os.strerror(err.errno)
    found = re.search(r"\[errno (\d+)\]", str(err))
    if found:
        return os.strerror(int(found.group(1)))
    return " ".join(str(err).split()) or type(err).__name__


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as one indented JSON document, atomically.

    numpy arrays and scalars are written as lists and numbers; non-finite
    floats are refused (JSON has no NaN), so write them as ``None``.

    Raises
    ------
    LogError
        The file cannot be written.
    ValueError
        ``obj`` holds NaN or infinity.
    TypeError
        ``obj`` holds something JSON cannot represent.
    """
    text = json.dumps(json_safe(obj, strict=True), indent=2) + "\n"
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_table(
    table: pd.DataFrame, path: str | Path, metadata: Mapping[str, str] | None = None
) -> None:
    """Write a result table by extension, atomically: ``.parquet``/``.pq``, ``.csv``, ``.jsonl``.

    Parameters
    ----------
    table : pandas.DataFrame
        Written without its index.
    path : str or pathlib.Path
        The output file; the extension chooses the format.
    metadata : mapping of str to str, optional
        Parquet file key-value metadata (ignored for CSV and JSON lines).

    Raises
    ------
    LogError
        An unknown extension, or the file cannot be written.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in (".parquet", ".pq", ".csv", ".jsonl"):
        raise LogError(
            path, f"unknown table extension {suffix or '(none)'!r} (use .parquet, .csv or .jsonl)"
        )
    with atomic_output(path) as tmp:
        if suffix == ".csv":
            table.to_csv(tmp, index=False)
        elif suffix == ".jsonl":
            from ._jsonl import write_jsonl

            with open(tmp, "w", encoding="utf-8") as f:
                write_jsonl(table, f)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            arrow = pa.Table.from_pandas(table, preserve_index=False)
            meta = dict(arrow.schema.metadata or {})
            meta.update({k.encode(): v.encode() for k, v in (metadata or {}).items()})
            pq.write_table(arrow.replace_schema_metadata(meta), tmp, compression="zstd")


def save_figure(fig: Any, path: str | Path) -> None:
    """Write a matplotlib figure by extension (``.png``, ``.svg``, ``.pdf``), atomically; close it.

    Raises
    ------
    LogError
        The file cannot be written.
    """
    import matplotlib.pyplot as plt

    try:
        with atomic_output(path) as tmp:
            fig.savefig(tmp, format=Path(path).suffix.lower().lstrip("."))
    finally:
        plt.close(fig)


def write_all(stream: IO[bytes], data: bytes | memoryview) -> None:
    """Write every byte of ``data``: a large write to a pipe can return short (a signal).

    Raises
    ------
    OSError
        The write failed (a closed pipe: ``BrokenPipeError``).
    """
    view = memoryview(data).cast("B")
    done = 0
    while done < len(view):
        n = stream.write(view[done:])
        if n is None or n <= 0:  # a non-blocking stream that took nothing: no way to wait
            raise BlockingIOError(0, "standard output would block", done)
        done += n
