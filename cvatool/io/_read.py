"""The log readers behind :mod:`cvatool.io`: every format's batches, chunks, tables, columns.

:func:`iter_batches` is the low-level reader of every format (Parquet, MCAP,
foreign logs through a mapping); :func:`iter_chunks` and :func:`read_log`
are built on it.  :mod:`cvatool.io` re-exports these names.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING

import pyarrow as pa

from ..contract import Log
from ..errors import OptionError
from . import _progress, parquet
from ._detect import open_log
from ._routes import foreign_batches, foreign_columns, is_foreign, read_foreign

if TYPE_CHECKING:
    import pandas as pd

    from ._mcap_reader import McapLogReader
    from .mapping import Mapping

DEFAULT_CHUNK_ROWS = 65536


def _open_mcap(
    source: str, stream: IO[bytes], columns: Sequence[str] | None, salvage: bool
) -> McapLogReader:
    from ._mcap_reader import McapLogReader

    return McapLogReader(source, stream, columns, salvage)


def _salvage_metadata(reader: McapLogReader) -> dict[str, str]:
    from ._mcap_reader import salvage_metadata

    return salvage_metadata(reader)


def read_log(
    path: str | Path,
    columns: Sequence[str] | None = None,
    salvage: bool = False,
    *,
    mapping: Mapping | None = None,
) -> Log:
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
    mapping : Mapping, optional
        For a foreign log (a ROS bag, another writer's MCAP): which message
        fields fill which columns, and the time grid
        (:class:`~cvatool.io.mapping.Mapping`); the metadata then has
        ``cvatool.mapping``.  A foreign log without one raises
        :class:`~cvatool.errors.UnmappedLogError`.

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
    if is_foreign(path, mapping):
        assert mapping is not None
        table, metadata = read_foreign(path, mapping, columns, DEFAULT_CHUNK_ROWS)
        return Log(table=parquet.to_frame(source, table), metadata=metadata, source=source)
    fmt, stream = open_log(path)
    hook = _progress.current()
    with stream:
        if fmt == "parquet":
            table, metadata = parquet.read_table(source, stream, columns)
            if hook is not None:
                hook(source, table.num_rows, table.num_rows)
        else:
            reader = _open_mcap(source, stream, columns, salvage)
            if hook is None:
                table = reader.read_table()
            else:
                from ._mcap_rows import unify

                table = unify(list(_progress.reported(reader.checked_batches(), source, stream)))
            metadata = _salvage_metadata(reader)
    return Log(table=parquet.to_frame(source, table), metadata=metadata, source=source)


def iter_batches(
    path: str | Path,
    columns: Sequence[str] | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    salvage: bool = False,
    *,
    mapping: Mapping | None = None,
) -> Iterator[pa.RecordBatch]:
    """Stream a log as record batches of at most about ``chunk_rows`` rows, selected columns only.

    The low-level reader of every format.  Each batch holds the contract's
    columns with the contract's types (``timestamp`` and ``episode`` int64,
    ``u.*``, ``y.*.*`` and ``reward`` float64, ``done`` bool; ``episode``
    always present), and is validated as :func:`read_log` validates the whole
    table (timestamps are checked across batches too).  In a data column a
    null and a NaN both mean "not observed".

    Parameters
    ----------
    path, columns, salvage, mapping
        As for :func:`read_log`.
    chunk_rows : int, default 65536
        Rows per batch (the last batch may be shorter).

    Yields
    ------
    pyarrow.RecordBatch

    Raises
    ------
    LogError
        As for :func:`read_log`, possibly after some batches were yielded.
    """
    if chunk_rows < 1:
        raise OptionError("chunk_rows", chunk_rows, "a positive integer")
    source = str(path)
    if is_foreign(path, mapping):
        assert mapping is not None
        yield from foreign_batches(path, mapping, columns, chunk_rows)[1]
        return
    fmt, stream = open_log(path)
    with stream:
        if fmt == "parquet":
            rows = parquet.row_count(stream) if _progress.current() is not None else None
            yield from _progress.reported(
                parquet.iter_batches(source, stream, columns, chunk_rows), source, stream, rows
            )
        else:
            reader = _open_mcap(source, stream, columns, salvage)
            yield from _progress.reported(reader.checked_batches(chunk_rows), source, stream)


def iter_chunks(
    path: str | Path,
    columns: Sequence[str] | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    salvage: bool = False,
    *,
    mapping: Mapping | None = None,
) -> Iterator[pd.DataFrame]:
    """Stream a log as DataFrames: :func:`iter_batches`, each batch converted to pandas.

    Parameters
    ----------
    path, columns, salvage, mapping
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
    source = str(path)
    for batch in iter_batches(path, columns, chunk_rows, salvage, mapping=mapping):
        yield parquet.to_frame(source, batch)


def read_columns(
    path: str | Path, *, mapping: Mapping | None = None
) -> tuple[list[str], dict[str, str]]:
    """Return a log's column names and file metadata without reading its data.

    For Parquet only the footer is read; for MCAP, the records up to the
    first rows (the column list is in cvatool's layout record, or in the
    channels' schemas).  The names are as stored (``episode`` may be absent).
    For a foreign log (``mapping``), the mapped columns, once the mapping is
    checked against the file.

    Raises
    ------
    LogError
        As for :func:`read_log`.
    """
    source = str(path)
    if is_foreign(path, mapping):
        assert mapping is not None
        return foreign_columns(path, mapping)
    fmt, stream = open_log(path)
    with stream:
        if fmt == "parquet":
            return parquet.read_columns(source, stream)
        from ._mcap_reader import read_columns as mcap_columns

        return mcap_columns(source, stream)
