"""Progress of reading a log: a hook the caller installs, called as the data streams in.

The library never prints: a caller that wants progress (the CLI's bar)
installs a function with :func:`reading_progress`; every log read in that
context (:func:`cvatool.io.iter_batches`, :func:`cvatool.io.read_log`) then
calls it with ``(source, done, total)`` after each part it reads.  ``total``
is the log's length where the format gives it (Parquet: rows, from the
footer), else the file's size with ``done`` the bytes read so far (MCAP;
None for a stream of unknown length).  A context variable holds the hook,
so threads and tasks that did not install one see none.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import IO, TypeVar

T = TypeVar("T")

ProgressHook = Callable[[str, float, float | None], None]
"""``hook(source, done, total)``: parts of a log read so far (rows or bytes), and the total."""

_HOOK: ContextVar[ProgressHook | None] = ContextVar("cvatool_reading_progress", default=None)


@contextmanager
def reading_progress(hook: ProgressHook) -> Iterator[None]:
    """Call ``hook(source, done, total)`` as every log read inside this block streams in.

    Examples
    --------
    >>> seen = []
    >>> with reading_progress(lambda src, done, total: seen.append((done, total))):
    ...     pass
    """
    token = _HOOK.set(hook)
    try:
        yield
    finally:
        _HOOK.reset(token)


def current() -> ProgressHook | None:
    """The hook installed in this context, if any."""
    return _HOOK.get()


def stream_size(stream: IO[bytes]) -> int | None:
    """The length of a seekable stream (None if it cannot tell)."""
    try:
        pos = stream.tell()
        end = stream.seek(0, 2)
        stream.seek(pos)
        return int(end)
    except (OSError, ValueError, AttributeError):
        return None


def stream_position(stream: IO[bytes]) -> float:
    """Bytes read so far (0 if the stream cannot tell)."""
    try:
        return float(stream.tell())
    except (OSError, ValueError, AttributeError):
        return 0.0


def reported(
    parts: Iterator[T], source: str, stream: IO[bytes], rows: int | None = None
) -> Iterator[T]:
    """``parts`` (batches or frames of a log), calling the installed hook after each.

    With ``rows`` (the log's length) the hook gets rows read; without, bytes
    of ``stream`` read and its size.  Without a hook, ``parts`` unchanged.
    """
    hook = current()
    if hook is None:
        yield from parts
        return
    total: float | None = rows if rows is not None else stream_size(stream)
    done = 0
    for part in parts:
        done += len(part)  # type: ignore[arg-type]
        hook(source, done if rows is not None else stream_position(stream), total)
        yield part
