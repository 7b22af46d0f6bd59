"""JSON lines with the table's types: what duckdb and polars read back as the same columns.

pandas' ``to_json`` rounds floats to 10 significant digits and writes an
integer-valued float as an integer where the column allows; this writer
keeps every column's type on every line: a float column's values always as
JSON numbers with a fraction or an exponent (``2.0``, never ``2``) in full
precision (Python's shortest round-trip form), not-observed values (NaN) as
``null``, int64 as integers, bools as ``true``/``false``, text as strings.
"""

from __future__ import annotations

import json
import math
from typing import IO, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd


def _column(values: Any) -> list[Any]:
    """One column as JSON-ready Python values of its own type."""
    arr = np.asarray(values)
    if arr.dtype.kind == "f":
        return [None if not math.isfinite(v) else v for v in arr.astype(np.float64).tolist()]
    if arr.dtype.kind in "iu":
        return [int(v) for v in arr.tolist()]
    if arr.dtype.kind == "b":
        return [bool(v) for v in arr.tolist()]
    from ._json import json_safe

    out: list[Any] = []
    for v in arr.tolist():
        if isinstance(v, float) and not math.isfinite(v):
            out.append(None)
        else:
            out.append(json_safe(v))
    return out


def write_jsonl(table: pd.DataFrame, stream: IO[str]) -> None:
    """Write ``table`` (without its index) as JSON lines, one object per row, typed by column."""
    names = [str(c) for c in table.columns]
    columns = [_column(table[c].to_numpy()) for c in table.columns]
    dumps = json.JSONEncoder(allow_nan=False, ensure_ascii=False, separators=(",", ":")).encode
    for row in zip(*columns, strict=True):
        stream.write(dumps(dict(zip(names, row, strict=True))) + "\n")
