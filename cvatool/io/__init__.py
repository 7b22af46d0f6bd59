"""The log layer: read, stream and write logs in the contract's Parquet and MCAP forms.

Every reader returns (or yields) the contract table of ``CONTRACT.md``
section 1 and raises :class:`~cvatool.errors.LogError` with a short message for
anything wrong; library exceptions never escape.  Every writer is atomic.

Examples
--------
>>> from cvatool import io                                  # doctest: +SKIP
>>> log = io.read_log("run.mcap", columns=["u.*", "y.ball.*"])  # doctest: +SKIP
>>> io.write_log(log, "run.parquet")                        # doctest: +SKIP
"""

from __future__ import annotations

import io as _stdio
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import pandas as pd

from ..contract import Log
from ..errors import LogError
from . import _mcap_reader, mcap, parquet
from ._atomic import atomic_output, write_json_atomic, write_table
from ._detect import STDIN, format_for_output, open_log
from ._select import Selection, column_globs, select, split_globs
from ._summary import ColumnSummary, LogSummary, summarize
from ._validate import RowChecker, check_names, conform
from .mcap import SALVAGED_KEY

__all__ = [
    "SALVAGED_KEY",
    "ColumnSummary",
    "LogSummary",
    "Selection",
    "atomic_output",
    "column_globs",
    "iter_chunks",
    "read_columns",
    "read_log",
    "select",
    "split_globs",
    "summarize",
    "write_json_atomic",
    "write_log",
    "write_log_format",
    "write_table",
]

DEFAULT_CHUNK_ROWS = 65536


def read_log(path: str | Path, columns: Sequence[str] | None = None, salvage: bool = False) -> Log:
    """Read a Parquet or MCAP log (chosen by content) into a validated :class:`Log`.

    Parameters
    ----------
    path : str or pathlib.Path
        The log file, or ``-`` for standard input.
    columns : sequence of str, optional
        Globs of the data columns to keep (e.g. ``["u.*", "y.ball.*"]``);
        ``timestamp``, ``episode``, ``reward`` and ``done`` are always kept
        when present.  Default: every column.
    salvage : bool, default False
        For a truncated or corrupt MCAP, return what precedes the cut
        instead of raising; the metadata then has :data:`SALVAGED_KEY`
        (the number of messages recovered).  No effect on Parquet.

    Returns
    -------
    Log
        ``table`` with the contract's dtypes and an int64 ``episode`` column
        (0 when the file has none); ``metadata`` the file's key-value metadata.

    Raises
    ------
    LogError
        Missing file, unknown format, truncated or corrupt file, bad, duplicate,
        missing or non-numeric columns, timestamps not strictly increasing
        within an episode, or no rows.
    """
    source = str(path)
    fmt, stream = open_log(path)
    with stream:
        if fmt == "parquet":
            return parquet.read(source, stream, columns)
        reader = _mcap_reader.McapLogReader(source, stream, columns, salvage)
        frames = list(reader.chunks(DEFAULT_CHUNK_ROWS))
        table = _mcap_reader.frames_to_table(frames)
        return Log(table=table, metadata=_mcap_reader.salvage_metadata(reader), source=source)


def iter_chunks(
    path: str | Path,
    columns: Sequence[str] | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    salvage: bool = False,
) -> Iterator[pd.DataFrame]:
    """Stream a log as DataFrames of at most about ``chunk_rows`` rows, selected columns only.

    Each chunk is validated as :func:`read_log` validates the whole table
    (timestamps are checked across chunks too).  Parquet is read by
    ``iter_batches``; MCAP chunk by chunk.

    Parameters
    ----------
    path, columns, salvage
        As for :func:`read_log`.
    chunk_rows : int, default 65536
        Rows per chunk (the last chunk may be shorter).

    Yields
    ------
    pandas.DataFrame

    Raises
    ------
    LogError
        As for :func:`read_log`, possibly after some chunks were yielded.
    """
    if chunk_rows < 1:
        raise ValueError("chunk_rows must be at least 1")
    source = str(path)
    fmt, stream = open_log(path)
    with stream:
        if fmt == "parquet":
            yield from parquet.iter_chunks(source, stream, columns, chunk_rows)
        else:
            reader = _mcap_reader.McapLogReader(source, stream, columns, salvage)
            yield from reader.chunks(chunk_rows)


def read_columns(path: str | Path) -> tuple[list[str], dict[str, str]]:
    """Return a log's column names and file metadata without reading its data.

    For Parquet only the footer is read; for MCAP, the records up to the
    first rows (the column list is in cvatool's layout record, or in the
    channels' schemas).  The names are as stored (``episode`` may be absent).

    Raises
    ------
    LogError
        As for :func:`read_log`.
    """
    source = str(path)
    fmt, stream = open_log(path)
    with stream:
        if fmt == "parquet":
            return parquet.read_columns(source, stream)
        return _mcap_reader.read_columns(source, stream)


def write_log_format(path: str | Path) -> str:
    """Return ``"parquet"`` or ``"mcap"``: the format :func:`write_log` gives ``path``.

    Raises
    ------
    LogError
        An extension other than ``.mcap``, ``.parquet`` or ``.pq`` (``-`` is Parquet).
    """
    return format_for_output(path)


def write_log(log: Log, path: str | Path) -> None:
    """Write a log by extension (``.mcap``, ``.parquet``/``.pq``; ``-`` = Parquet on stdout).

    The table is validated (contract names and dtypes, increasing timestamps,
    at least one row) before anything is written; the file appears only when
    complete.  The salvage note (:data:`SALVAGED_KEY`) that ``read_log`` adds
    is not written.

    Raises
    ------
    LogError
        An unknown extension, a table that breaks the contract, or a write failure.
    """
    target = str(path)
    fmt = format_for_output(path)
    names = [str(c) for c in log.table.columns]
    check_names(target, names)
    table = conform(target, log.table)
    checker = RowChecker(target)
    checker.check(table)
    checker.finish()
    for k, v in log.metadata.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise LogError(target, f"metadata {k!r} is not a str -> str entry")
    meta = {k: v for k, v in log.metadata.items() if k != SALVAGED_KEY}
    clean = Log(table=table, metadata=meta, source=log.source)
    if target == STDIN:
        buf = _stdio.BytesIO()
        parquet.write(clean, buf)
        sys.stdout.buffer.write(buf.getvalue())
        sys.stdout.buffer.flush()
        return
    with atomic_output(path) as tmp:
        if fmt == "parquet":
            parquet.write(clean, str(tmp))
        else:
            with open(tmp, "wb") as f:
                mcap.write(clean, f, target)
