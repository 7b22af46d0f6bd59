"""Checks that make a table a contract log (``docs/contract.md`` section 1).

Name checks run on the column names alone (before any data is read); dtype and
timestamp checks run chunk by chunk, so that a streamed log is checked as it
is read.  Every failure is a :class:`~cvatool.errors.LogError` with a short,
exact message.

Chunks are Arrow record batches (:func:`conform_arrow`, the readers' common
currency) or pandas DataFrames (:func:`conform`, for tables built in memory);
both get the same checks and the same messages.  pandas is imported only by
:func:`conform`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import pyarrow as pa

from ..contract import (
    CONTRACT_KEY,
    CONTRACT_VERSION,
    FLAG_COLUMNS,
    INPUT_RE,
    OUTPUT_RE,
    SPECIAL_COLUMNS,
    TRUTH_RE,
)
from ..errors import LogError
from ._batches import to_numpy
from ._rowcheck import RowChecker as RowChecker  # the readers import it from here

if TYPE_CHECKING:
    import pandas as pd

ArrowData = TypeVar("ArrowData", pa.RecordBatch, pa.Table)

INTEGER_COLUMNS = ("timestamp", "episode")
INT64_MAX = np.iinfo(np.int64).max
EXACT_INTEGER = 2**53
"""Integers up to this magnitude convert to float64 exactly; larger ones in a data column are
refused (docs/contract.md, section 1: integer and float32 data columns are read as float64)."""


def check_contract(path: str, metadata: dict[str, str]) -> None:
    """Refuse a log whose ``cvatool.contract`` names a version this cvatool does not read.

    A log without the key (a user's own file) is read as contract 1.
    """
    version = metadata.get(CONTRACT_KEY)
    if version is not None and version != CONTRACT_VERSION:
        raise LogError(
            path,
            f"contract version {version!r} is not supported (this cvatool "
            f"reads contract {CONTRACT_VERSION!r}; a newer cvatool may)",
        )


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def is_data_column(name: str) -> bool:
    """Whether ``name`` is an input (``u.*``) or output (``y.<agent>.*``) column."""
    return bool(INPUT_RE.match(name) or OUTPUT_RE.match(name))


def check_names(path: str, names: Sequence[str]) -> None:
    """Check a log's column names: contract names, no duplicates, some data columns.

    Parameters
    ----------
    path : str
        The log, for messages.
    names : sequence of str
        The column names in file order.

    Raises
    ------
    LogError
        A duplicate name, a name that is not a contract column, ``truncated``
        without ``done``, or no ``u.*`` / ``y.*.*`` column at all.
    """
    for name, count in Counter(names).items():
        if count > 1:
            raise LogError(path, f"duplicate column {name!r}")
    for name in names:
        if name not in SPECIAL_COLUMNS and not is_data_column(name) and not TRUTH_RE.match(name):
            raise LogError(
                path,
                f"bad column name {name!r} (expected u.<name>, y.<agent>.<name>, "
                "truth.<object>.<name>, timestamp, episode, reward, done or truncated)",
            )
    if "truncated" in names and "done" not in names:
        raise LogError(path, "column 'truncated' needs a 'done' column beside it")
    if not any(is_data_column(n) for n in names):
        raise LogError(path, "no u.<name> or y.<agent>.<name> columns")


def _integer(path: str, name: str, s: pd.Series, offset: int = 0) -> np.ndarray:
    import pandas as pd

    if s.hasnans:
        row = offset + _first(s.isna().to_numpy())
        raise LogError(path, f"column {name!r} has missing values (row {row})")
    if pd.api.types.is_datetime64_any_dtype(s.dtype):  # ns since the epoch (UTC)
        return np.asarray(pd.DatetimeIndex(s).as_unit("ns").asi8, dtype=np.int64)
    if pd.api.types.is_integer_dtype(s.dtype) and not pd.api.types.is_bool_dtype(s.dtype):
        if pd.api.types.is_unsigned_integer_dtype(s.dtype) and len(s) and s.max() > INT64_MAX:
            raise LogError(path, f"column {name!r} is out of the int64 range")
        return s.to_numpy(dtype=np.int64)
    raise LogError(path, f"column {name!r} is not integer ({s.dtype})")


def _number(path: str, name: str, s: pd.Series, offset: int = 0) -> np.ndarray:
    import pandas as pd

    if (
        pd.api.types.is_numeric_dtype(s.dtype)
        and not pd.api.types.is_complex_dtype(s.dtype)
        and not pd.api.types.is_bool_dtype(s.dtype)
    ):
        if pd.api.types.is_integer_dtype(s.dtype):
            _check_exact(
                path,
                name,
                s.to_numpy(dtype=np.float64, na_value=0.0) if s.hasnans else s.to_numpy(),
                offset,
            )
        return s.to_numpy(dtype=np.float64, na_value=np.nan)
    raise LogError(path, f"column {name!r} is not numeric ({s.dtype})")


def _check_exact(path: str, name: str, values: np.ndarray, offset: int) -> None:
    """Integers beyond 2**53 in a data column would be rounded by float64: refuse them."""
    if values.dtype.kind in "iu":
        big = (values > EXACT_INTEGER) | (values < -EXACT_INTEGER)
    else:
        with np.errstate(invalid="ignore"):
            big = np.abs(values) > EXACT_INTEGER
    if big.any():
        row = _first(big)
        raise LogError(
            path,
            f"column {name!r} holds the integer {int(values[row])} (row "
            f"{offset + row}), beyond 2**53: float64 cannot hold it exactly",
        )


def _flag(path: str, name: str, s: pd.Series, offset: int = 0) -> np.ndarray:
    import pandas as pd

    if s.hasnans:
        row = offset + _first(s.isna().to_numpy())
        raise LogError(path, f"column {name!r} has missing values (row {row})")
    if pd.api.types.is_bool_dtype(s.dtype):
        return s.to_numpy(dtype=bool)
    where = _not_flag(s.to_numpy(), offset)
    raise LogError(path, f"column {name!r} is not bool ({s.dtype}{where})")


def _not_flag(values: np.ndarray, offset: int) -> str:
    """``"; row 3 holds 0.5"`` for the first value that is neither 0 nor 1 (if numeric)."""
    if values.dtype.kind not in "iuf":
        return ""
    bad = (values != 0) & (values != 1)
    if not bad.any():
        return ""
    row = _first(bad)
    return f"; row {offset + row} holds {values[row].item()!r}"


def conform(path: str, table: pd.DataFrame, first_row: int = 0) -> pd.DataFrame:
    """Return ``table`` with the contract's dtypes and an ``episode`` column.

    ``timestamp`` and ``episode`` become int64, ``u.*``, ``y.*.*`` and
    ``reward`` and ``truth.*`` float64 (missing values NaN), ``done`` and
    ``truncated`` bool.  A missing
    ``episode`` is added (all 0) after ``timestamp``, or first.  The index is
    reset to 0..n-1.

    ``first_row`` is the row number of the table's first row in the log (for
    messages that name a row).

    Raises
    ------
    LogError
        A column of the wrong kind (a bool data column included), integers
        beyond 2**53 in a data column, or missing values in ``timestamp``,
        ``episode`` or ``done``.
    """
    import pandas as pd

    columns: dict[str, np.ndarray] = {}
    if "episode" not in table.columns:
        if "timestamp" not in table.columns:
            columns["episode"] = np.zeros(len(table), dtype=np.int64)
    for name in table.columns:
        s = table[name]
        try:
            if name in INTEGER_COLUMNS:
                columns[name] = _integer(path, name, s, first_row)
            elif name in FLAG_COLUMNS:
                columns[name] = _flag(path, name, s, first_row)
            else:
                columns[name] = _number(path, name, s, first_row)
        except (TypeError, ValueError, OverflowError) as err:
            if isinstance(err, LogError):
                raise
            raise LogError(path, f"column {name!r} cannot be converted ({s.dtype})") from err
        if name == "timestamp" and "episode" not in table.columns:
            columns["episode"] = np.zeros(len(table), dtype=np.int64)
    return pd.DataFrame(columns, copy=False)


def type_name(t: pa.DataType) -> str:
    """The dtype name a message gives an Arrow type (as pandas would name the column)."""
    if pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_string_view(t):
        return "str"
    if pa.types.is_dictionary(t):
        return "category"
    try:
        return str(np.dtype(t.to_pandas_dtype()).name)
    except (NotImplementedError, TypeError):
        return str(t)


def int64_array(values: np.ndarray) -> pa.Array:
    """An int64 numpy array as an Arrow array, sharing its memory.

    (``pyarrow.array`` on a numpy array first asks whether it is a pandas
    Series, which imports pandas.)
    """
    data = np.ascontiguousarray(values, dtype=np.int64)
    return pa.Array.from_buffers(pa.int64(), len(data), [None, pa.py_buffer(data)])


def _missing_row(col: pa.Array | pa.ChunkedArray) -> int | None:
    """The first missing value (a null, or NaN in a floating-point column), or None."""
    if not col.null_count and not pa.types.is_floating(col.type):
        return None
    values = to_numpy(col)
    if values.dtype.kind != "f":
        values = np.asarray(values, dtype=np.float64)
    missing = np.isnan(values)
    return _first(missing) if missing.any() else None


def _arrow_integer(path: str, name: str, col: Any, offset: int = 0) -> Any:
    row = _missing_row(col)
    if row is not None:
        raise LogError(path, f"column {name!r} has missing values (row {offset + row})")
    t = col.type
    if pa.types.is_timestamp(t):  # ns since the epoch (UTC)
        return col.cast(pa.timestamp("ns", t.tz)).cast(pa.int64())
    if pa.types.is_integer(t):
        if pa.types.is_uint64(t) and len(col) and to_numpy(col).max() > INT64_MAX:
            raise LogError(path, f"column {name!r} is out of the int64 range")
        return col if t == pa.int64() else col.cast(pa.int64())
    raise LogError(path, f"column {name!r} is not integer ({type_name(t)})")


def _arrow_number(path: str, name: str, col: Any, offset: int = 0) -> Any:
    t = col.type
    if pa.types.is_null(t):  # a column never observed
        return pa.nulls(len(col), pa.float64())
    if t == pa.float64():  # already the contract's type (casting would load pyarrow.compute)
        return col
    if pa.types.is_integer(t):  # exact up to 2**53 (docs/contract.md, section 1)
        _check_exact(path, name, to_numpy(col), offset)
        return col.cast(pa.float64(), safe=False)
    if pa.types.is_floating(t):  # float16/float32 widen exactly
        return col.cast(pa.float64(), safe=False)
    raise LogError(path, f"column {name!r} is not numeric ({type_name(t)})")


def _arrow_flag(path: str, name: str, col: Any, offset: int = 0) -> Any:
    row = _missing_row(col)
    if row is not None:
        raise LogError(path, f"column {name!r} has missing values (row {offset + row})")
    if pa.types.is_boolean(col.type):
        return col
    where = (
        _not_flag(to_numpy(col), offset)
        if pa.types.is_integer(col.type) or pa.types.is_floating(col.type)
        else ""
    )
    raise LogError(path, f"column {name!r} is not bool ({type_name(col.type)}{where})")


def conform_arrow(path: str, data: ArrowData, first_row: int = 0) -> ArrowData:
    """Return a batch (or table) with the contract's types and an ``episode`` column.

    The Arrow form of :func:`conform`: ``timestamp`` and ``episode`` become
    int64, ``u.*``, ``y.*.*``, ``reward`` and ``truth.*`` float64 (a null
    stays a null: not observed, like NaN), ``done`` and ``truncated`` bool.
    A missing ``episode`` is added (all 0) after ``timestamp``, or first.

    ``first_row`` is the row number of the batch's first row in the log.

    Raises
    ------
    LogError
        As for :func:`conform`, with the same messages.
    """
    names = list(data.schema.names)
    arrays: list[Any] = []
    out: list[str] = []
    zeros = int64_array(np.zeros(data.num_rows, dtype=np.int64))
    if "episode" not in names and "timestamp" not in names:
        arrays.append(zeros)
        out.append("episode")
    for i, name in enumerate(names):
        col = data.column(i)
        try:
            if name in INTEGER_COLUMNS:
                col = _arrow_integer(path, name, col, first_row)
            elif name in FLAG_COLUMNS:
                col = _arrow_flag(path, name, col, first_row)
            else:
                col = _arrow_number(path, name, col, first_row)
        except pa.ArrowException as err:
            raise LogError(
                path, f"column {name!r} cannot be converted ({type_name(col.type)})"
            ) from err
        arrays.append(col)
        out.append(name)
        if name == "timestamp" and "episode" not in names:
            arrays.append(zeros)
            out.append("episode")
    if isinstance(data, pa.Table):
        return pa.Table.from_arrays(arrays, names=out)
    return pa.RecordBatch.from_arrays(arrays, names=out)
