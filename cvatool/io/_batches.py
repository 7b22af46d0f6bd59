"""Record batches, the common chunk currency of the readers: conversions and concatenation.

A batch holds the contract's columns with their contract types (``timestamp``
and ``episode`` int64, data columns and ``reward`` float64, ``done`` bool).
In a data column a null and a NaN both mean "not observed"; numpy views of a
batch turn nulls into NaN.  Consecutive batches of one log may differ in
their columns only where a reader learns of a column late (an MCAP file
without cvatool's layout record); :func:`concat_batches` aligns them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..contract import FLAG_COLUMNS

if TYPE_CHECKING:
    import pandas as pd


def _bits(buf: pa.Buffer, offset: int, length: int) -> NDArray[np.bool_]:
    """An Arrow bitmap (validity or boolean data) as a numpy bool array."""
    raw = np.frombuffer(buf, dtype=np.uint8)
    return np.unpackbits(raw, bitorder="little")[offset : offset + length].astype(bool)


def to_numpy(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """A contract column (float64, int64 or bool) as numpy, nulls as NaN, without pandas.

    ``pyarrow``'s own ``to_numpy(zero_copy_only=False)`` imports pandas; this
    reads the buffers: a column without nulls is a zero-copy (read-only) view,
    a float64 column's nulls become NaN, a boolean column is unpacked.
    """
    if isinstance(column, pa.ChunkedArray):
        chunks = [to_numpy(c) for c in column.chunks]
        if len(chunks) == 1:
            return chunks[0]
        return np.concatenate(chunks) if chunks else np.zeros(0, column.type.to_pandas_dtype())
    n, off = len(column), column.offset
    validity, data = column.buffers()[:2]
    if pa.types.is_boolean(column.type):
        values = _bits(data, off, n) if data is not None else np.zeros(n, dtype=bool)
    elif pa.types.is_null(column.type):
        return np.full(n, np.nan)
    elif data is None:
        return np.full(n, np.nan)
    else:
        dtype = np.dtype(column.type.to_pandas_dtype())
        values = np.frombuffer(data, dtype=dtype, count=off + n)[off:]
    if column.null_count:
        valid = _bits(validity, off, n)
        values = values.astype(np.float64)  # a copy: nulls become NaN
        values[~valid] = np.nan
    return values


def batch_arrays(batch: pa.RecordBatch) -> dict[str, np.ndarray]:
    """Every column of a batch as a numpy array, by name, in order (nulls as NaN).

    Columns without nulls are zero-copy views (read-only).  No pandas import.
    """
    return {name: to_numpy(batch.column(i)) for i, name in enumerate(batch.schema.names)}


def batch_matrix(batch: pa.RecordBatch, columns: Sequence[str]) -> NDArray[np.float64]:
    """The named columns of a batch as one float64 array ``(rows, len(columns))``, nulls NaN."""
    out = np.empty((batch.num_rows, len(columns)), dtype=np.float64)
    for j, name in enumerate(columns):
        out[:, j] = to_numpy(batch.column(name))
    return out


def frame_to_batch(frame: pd.DataFrame) -> pa.RecordBatch:
    """A conformed DataFrame as a record batch (NaN stays NaN; no copy where numpy allows)."""
    names = [str(c) for c in frame.columns]
    return pa.RecordBatch.from_arrays([pa.array(frame[c].to_numpy()) for c in names], names=names)


def _filler(name: str, rows: int) -> pa.Array:
    if name in FLAG_COLUMNS:
        return pa.array(np.zeros(rows, dtype=bool))
    return pa.nulls(rows, pa.float64())


def concat_batches(batches: Iterable[pa.RecordBatch]) -> pa.Table:
    """One table of consecutive batches; a column absent from early batches is not observed there.

    The column order is the last batch's (a reader's column list only
    grows), followed by any column only earlier batches had.
    """
    parts = list(batches)
    if not parts:
        return pa.table({})
    names = list(parts[-1].schema.names)
    for b in parts[:-1]:
        names += [n for n in b.schema.names if n not in names]
    aligned = []
    for b in parts:
        have = set(b.schema.names)
        arrays = [b.column(n) if n in have else _filler(n, b.num_rows) for n in names]
        aligned.append(pa.RecordBatch.from_arrays(arrays, names=names))
    return pa.Table.from_batches(aligned)
