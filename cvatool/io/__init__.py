"""Files in the contract's forms: logs (Parquet, MCAP), model files, result tables.

Every reader returns (or yields) the contract table of ``docs/contract.md``
section 1 and raises :class:`~cvatool.errors.LogError` with a short message for
anything wrong; library exceptions never escape.  Every writer is atomic.

The low-level reader of every format is :func:`iter_batches`: a stream of
``pyarrow.RecordBatch`` holding the contract's columns (a null in a data
column = not observed, like NaN).  :func:`iter_chunks` (DataFrames) and
:func:`read_log` (a :class:`~cvatool.contract.Log`) are built on it, and
:func:`batch_matrix` / :func:`batch_arrays` turn a batch into numpy without
pandas.  :func:`read_model` / :func:`write_model` are the one reader and
writer of model files (docs/contract.md, section 3).

Examples
--------
>>> from cvatool import io                                  # doctest: +SKIP
>>> log = io.read_log("run.mcap", columns=["u.*", "y.ball.*"])  # doctest: +SKIP
>>> io.write_log(log, "run.parquet")                        # doctest: +SKIP
>>> for batch in io.iter_batches("run.parquet", ["u.*"]):   # doctest: +SKIP
...     u = io.batch_matrix(batch, ["u.v", "u.phi"])
"""

from __future__ import annotations

import io as _stdio
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import pyarrow as pa

from ..contract import Log
from ..errors import LogError, OptionError
from . import _atomic, _progress, parquet
from ._atomic import atomic_output, check_output_path, save_figure, write_json_atomic, write_table
from ._batches import batch_arrays, batch_matrix
from ._describe import describe
from ._detect import STDIN, format_for_output, open_log
from ._json import SCHEMAS, json_safe, load_schema
from ._model import model_from_dict, model_to_dict, read_model, write_model
from ._progress import reading_progress
from ._routes import foreign_batches, foreign_columns, is_foreign, read_foreign, stream_mapped
from ._select import Selection, column_globs, select, split_globs
from ._summary import ColumnSummary, LogSummary, summarize
from ._validate import RowChecker, check_names, conform

if TYPE_CHECKING:
    import pandas as pd

    from ._mcap_reader import McapLogReader
    from .mapping import Mapping
    from .mcap import ExtraChannel

__all__ = [
    "LOG_FORMATS",
    "SALVAGED_KEY",
    "SCHEMAS",
    "ColumnSummary",
    "ExtraChannel",
    "LogSummary",
    "Selection",
    "atomic_output",
    "batch_arrays",
    "batch_matrix",
    "check_output_path",
    "column_globs",
    "describe",
    "is_foreign",
    "iter_batches",
    "iter_chunks",
    "json_safe",
    "load_schema",
    "model_from_dict",
    "model_to_dict",
    "read_columns",
    "read_log",
    "read_model",
    "reading_progress",
    "save_figure",
    "select",
    "split_globs",
    "summarize",
    "write_json_atomic",
    "write_log",
    "write_log_format",
    "write_mapped",
    "write_model",
    "write_table",
]

DEFAULT_CHUNK_ROWS = 65536


def __getattr__(name: str) -> Any:
    """``SALVAGED_KEY`` and ``ExtraChannel`` live with the MCAP form (imported when asked for)."""
    if name == "SALVAGED_KEY":
        from .mcap import SALVAGED_KEY

        return SALVAGED_KEY
    if name == "ExtraChannel":
        from .mcap import ExtraChannel

        return ExtraChannel
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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


def write_mapped(
    src: str | Path, dst: str | Path, mapping: Mapping, columns: Sequence[str] | None = None
) -> list[str]:
    """Align a foreign log through ``mapping`` and write it as a contract log; return warnings.

    To Parquet the rows stream (memory stays bounded, whatever the bag's
    size), not-observed values as nulls; to MCAP (or stdout) the table is
    built first.  The output appears only when complete; its metadata has
    ``cvatool.mapping`` (where each column came from).

    Raises
    ------
    LogError
        As for :func:`read_log`, or an unwritable output.
    """
    if format_for_output(dst) != "parquet" or str(dst) == STDIN:
        write_log(read_log(src, columns, mapping=mapping), dst)
        return []
    return stream_mapped(src, dst, mapping, columns)


def write_log_format(path: str | Path) -> str:
    """Return ``"parquet"`` or ``"mcap"``: the format :func:`write_log` gives ``path``.

    Raises
    ------
    LogError
        An extension other than ``.mcap``, ``.parquet`` or ``.pq`` (``-`` is Parquet).
    """
    return format_for_output(path)


LOG_FORMATS = ("parquet", "mcap")
"""The forms :func:`write_log` writes."""


def write_log(
    log: Log,
    path: str | Path,
    extra_channels: Sequence[ExtraChannel] = (),
    format: str | None = None,
) -> None:
    """Write a log by extension (``.mcap``, ``.parquet``/``.pq``; ``-`` = stdout).

    The table is validated (contract names and dtypes, increasing timestamps,
    at least one row) before anything is written; the file appears only when
    complete.  The salvage note (:data:`SALVAGED_KEY`) that ``read_log`` adds
    is not written.

    Parameters
    ----------
    log : Log
    path : str or pathlib.Path
        The file, or ``-`` for standard output.
    extra_channels : sequence of ExtraChannel
        MCAP only: channels written beside the contract's (e.g. Foxglove's
        ``/camera/*``, ``/scene``, ``/tf``), one optional message per row.
    format : {"parquet", "mcap"}, optional
        The form to write, whatever the extension; default by extension
        (Parquet for ``-``).

    Raises
    ------
    LogError
        An unknown extension, a table that breaks the contract, extra
        channels for a Parquet output, or a write failure.
    OptionError
        An unknown ``format``.
    """
    target = str(path)
    if format is not None and format not in LOG_FORMATS:
        raise OptionError("format", format, LOG_FORMATS)
    fmt = format_for_output(path) if format is None else format
    if extra_channels and fmt != "mcap":
        topics = ", ".join(e.topic for e in extra_channels)
        raise LogError(target, f"extra channels ({topics}) need an .mcap output")
    names = [str(c) for c in log.table.columns]
    check_names(target, names)
    table = conform(target, log.table)
    checker = RowChecker(target)
    checker.check(table)
    checker.finish()
    for k, v in log.metadata.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise LogError(target, f"metadata {k!r} is not a str -> str entry")
    from . import mcap

    meta = {k: v for k, v in log.metadata.items() if k != mcap.SALVAGED_KEY}
    clean = Log(table=table, metadata=meta, source=log.source)
    if target == STDIN:
        buf = _stdio.BytesIO()
        if fmt == "parquet":
            parquet.write(clean, buf)
        else:
            mcap.write(clean, buf, target, extra_channels)
        _atomic.write_all(sys.stdout.buffer, buf.getbuffer())
        sys.stdout.buffer.flush()
        return
    with atomic_output(path) as tmp:
        if fmt == "parquet":
            parquet.write(clean, str(tmp))
        else:
            with open(tmp, "wb") as f:
                mcap.write(clean, f, target, extra_channels)
