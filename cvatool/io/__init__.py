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

from typing import TYPE_CHECKING, Any

from ._atomic import atomic_output, check_output_path, save_figure, write_json_atomic, write_table
from ._batches import batch_arrays, batch_matrix
from ._describe import describe
from ._json import SCHEMAS, json_safe, load_schema
from ._model import model_from_dict, model_to_dict, read_model, write_model
from ._progress import reading_progress
from ._read import DEFAULT_CHUNK_ROWS as DEFAULT_CHUNK_ROWS
from ._read import iter_batches, iter_chunks, read_columns, read_log
from ._routes import is_foreign
from ._select import Selection, column_globs, select, split_globs
from ._summary import ColumnSummary, LogSummary, summarize
from ._write import LOG_FORMATS, write_log, write_log_format, write_mapped

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    """``SALVAGED_KEY`` and ``ExtraChannel`` live with the MCAP form (imported when asked for)."""
    if name == "SALVAGED_KEY":
        from .mcap import SALVAGED_KEY

        return SALVAGED_KEY
    if name == "ExtraChannel":
        from .mcap import ExtraChannel

        return ExtraChannel
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
