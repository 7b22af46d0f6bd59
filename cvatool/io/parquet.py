"""The Parquet form of a log (``docs/contract.md`` section 1): read, stream, write.

Reading yields conformed Arrow record batches (:func:`iter_batches`); the
DataFrame forms are built on them.  pandas is imported only where a DataFrame
is made or written.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import IO, TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..contract import (
    CONTRACT_KEY,
    CONTRACT_VERSION,
    FLAG_COLUMNS,
    INPUT_RE,
    OUTPUT_RE,
    TRUTH_RE,
    Log,
)
from ..errors import LogError
from ._select import resolve_globs
from ._validate import RowChecker, check_contract, check_names, conform_arrow

if TYPE_CHECKING:
    import pandas as pd

HIDDEN_METADATA = ("pandas", "ARROW:schema")
"""File metadata keys that belong to the libraries, not to the log."""


def unit_of(name: str) -> str | None:
    """The unit recorded in a column's field metadata: y pixels, u unitless, timestamp ns.

    Ground truth: ``x``, ``y`` m, ``theta`` rad, ``vx``, ``vy`` m/s (docs/contract.md, section 1).
    """
    if OUTPUT_RE.match(name):
        return "pixels"
    truth = TRUTH_RE.match(name)
    if truth:
        return {"x": "m", "y": "m", "theta": "rad", "vx": "m/s", "vy": "m/s"}.get(truth.group(2))
    if INPUT_RE.match(name):
        return "unitless"
    if name == "timestamp":
        return "ns"
    return None


def arrow_type(name: str) -> pa.DataType:
    """The Parquet column type of a contract column."""
    if name in ("timestamp", "episode"):
        return pa.int64()
    if name in FLAG_COLUMNS:
        return pa.bool_()
    return pa.float64()


FOOTER_LIMIT = 64 * 2**20
"""Largest Parquet footer read (a log's footer takes kilobytes; one of many row groups, MBs)."""
NO_FOOTER = "truncated or corrupt Parquet file (no valid footer)"


def check_footer(path: str, stream: IO[bytes]) -> None:
    """Check the footer's length against the file size before anything reads it.

    A Parquet file ends with its footer (Thrift ``FileMetaData``), the
    footer's length (4 bytes, little endian) and ``PAR1``.  A length larger
    than the file, or than :data:`FOOTER_LIMIT`, or a footer that does not
    start as ``FileMetaData`` does (field 1, ``version``, an i32: byte 0x15),
    is refused without reading it (a fake footer would cost its claimed size
    in memory).
    """
    try:
        size = stream.seek(0, 2)
        if size < 12:
            raise LogError(path, NO_FOOTER)
        stream.seek(size - 8)
        tail = stream.read(8)
        length = int.from_bytes(tail[:4], "little")
        if tail[4:] != b"PAR1" or length > size - 12:
            raise LogError(path, NO_FOOTER)
        if length > FOOTER_LIMIT:
            raise LogError(
                path,
                f"corrupt Parquet file (a footer of {length / 2**20:.0f} MiB; "
                f"cvatool reads footers up to {FOOTER_LIMIT // 2**20} MiB)",
            )
        stream.seek(size - 8 - length)
        if stream.read(1) != b"\x15":
            raise LogError(path, NO_FOOTER)
        stream.seek(0)
    except OSError as err:
        raise LogError(path, f"cannot read: {err.strerror or err}") from err


def _open(path: str, stream: IO[bytes]) -> pq.ParquetFile:
    check_footer(path, stream)
    try:
        pf = pq.ParquetFile(stream, page_checksum_verification=True)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise LogError(path, NO_FOOTER) from err
    check_contract(path, _metadata(pf))
    return pf


def _metadata(pf: pq.ParquetFile) -> dict[str, str]:
    raw = pf.schema_arrow.metadata or {}
    out: dict[str, str] = {}
    for k, v in raw.items():
        key = k.decode("utf-8", "replace")
        if key not in HIDDEN_METADATA:
            out[key] = v.decode("utf-8", "replace")
    return out


def read_columns(path: str, stream: IO[bytes]) -> tuple[list[str], dict[str, str]]:
    """Return the column names and the file metadata, reading only the footer."""
    pf = _open(path, stream)
    names = list(pf.schema_arrow.names)
    check_names(path, names)
    return names, _metadata(pf)


def row_count(stream: IO[bytes]) -> int | None:
    """The rows of the Parquet file ``stream``, from its footer (None if unreadable)."""
    try:
        pos = stream.tell()
        rows = pq.ParquetFile(stream).metadata.num_rows
        stream.seek(pos)
        return int(rows)
    except (pa.ArrowException, OSError, ValueError):
        return None


def to_frame(path: str, data: pa.Table | pa.RecordBatch) -> pd.DataFrame:
    """A conformed batch or table as a DataFrame (nulls in data columns become NaN)."""
    try:
        frame: pd.DataFrame = data.to_pandas()
        return frame
    except (pa.ArrowException, ValueError) as err:
        raise LogError(path, f"cannot convert Parquet data: {err}") from err


def iter_batches(
    path: str, stream: IO[bytes], globs: Sequence[str] | None, chunk_rows: int
) -> Iterator[pa.RecordBatch]:
    """Yield the log as conformed record batches of up to ``chunk_rows`` rows, selected columns.

    Raises
    ------
    LogError
        A corrupt file, bad columns, timestamps not increasing, or no rows.
    """
    pf = _open(path, stream)
    names = list(pf.schema_arrow.names)
    check_names(path, names)
    keep = resolve_globs(path, names, globs)
    checker = RowChecker(path)
    batches = pf.iter_batches(batch_size=chunk_rows, columns=keep, use_threads=False)
    while True:
        try:
            raw = next(batches)
        except StopIteration:
            break
        except (pa.ArrowException, OSError, ValueError) as err:
            raise LogError(path, "corrupt Parquet data") from err
        batch = conform_arrow(path, raw, checker.rows)
        checker.check(batch)
        yield batch
    checker.finish()


def iter_chunks(
    path: str, stream: IO[bytes], globs: Sequence[str] | None, chunk_rows: int
) -> Iterator[pd.DataFrame]:
    """Yield the log as conformed DataFrames of up to ``chunk_rows`` rows (:func:`iter_batches`).

    Raises
    ------
    LogError
        As for :func:`iter_batches`.
    """
    for batch in iter_batches(path, stream, globs, chunk_rows):
        yield to_frame(path, batch)


def read_table(
    path: str, stream: IO[bytes], globs: Sequence[str] | None
) -> tuple[pa.Table, dict[str, str]]:
    """Read a whole Parquet log (selected columns) as one conformed, checked table, and metadata."""
    pf = _open(path, stream)
    names = list(pf.schema_arrow.names)
    check_names(path, names)
    keep = resolve_globs(path, names, globs)
    try:
        table = pf.read(columns=keep, use_threads=False)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise LogError(path, "corrupt Parquet data") from err
    table = conform_arrow(path, table)
    checker = RowChecker(path)
    checker.check(table)
    checker.finish()
    return table, _metadata(pf)


def read(path: str, stream: IO[bytes], globs: Sequence[str] | None) -> Log:
    """Read a whole Parquet log (selected columns only) into a validated :class:`Log`."""
    table, metadata = read_table(path, stream, globs)
    return Log(table=to_frame(path, table), metadata=metadata, source=path)


def to_arrow(log: Log) -> pa.Table:
    """The contract's Arrow table for ``log``: typed columns, units, file metadata.

    A NaN in a data column (``u.*``, ``y.*``, ``reward``, ``truth.*``: the
    float64 columns) is written as a null, the Arrow convention for "not
    observed" that duckdb, polars and pandas aggregate correctly
    (docs/contract.md, section 1); ``timestamp``, ``episode`` and the flags
    are never null.
    """
    table = log.table
    fields, arrays = [], []
    for name in table.columns:
        typ = arrow_type(name)
        unit = unit_of(name)
        meta = {"unit": unit} if unit else None
        data = typ == pa.float64()
        fields.append(pa.field(name, typ, nullable=data, metadata=meta))
        dtype = np.int64 if typ == pa.int64() else bool if typ == pa.bool_() else np.float64
        values = table[name].to_numpy(dtype=dtype)
        if data:
            missing = np.isnan(values)
            arrays.append(
                pa.array(values, type=typ, mask=missing)
                if missing.any()
                else pa.array(values, type=typ)
            )
        else:
            arrays.append(pa.array(values, type=typ))
    metadata = {CONTRACT_KEY: CONTRACT_VERSION, **log.metadata}
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=metadata))


def write(log: Log, where: str | IO[bytes]) -> None:
    """Write ``log`` (conformed) as zstd Parquet with page checksums, to a path or stream."""
    pq.write_table(to_arrow(log), where, compression="zstd", write_page_checksum=True)
