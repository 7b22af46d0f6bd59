"""Atomic outputs: write a temporary file next to the target, rename on success only."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import LogError
from ._json import json_safe

if TYPE_CHECKING:
    import pandas as pd


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success only.

    On any exception the temporary file is removed and ``path`` is left as it
    was (absent, or its previous content).

    Parameters
    ----------
    path : str or pathlib.Path
        The final file.  Its folder must exist.

    Yields
    ------
    pathlib.Path
        Where to write.

    Raises
    ------
    LogError
        The folder does not exist or cannot be written.
    """
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise LogError(path, f"folder {str(folder)!r} does not exist")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise LogError(path, f"cannot write: {err.strerror or err}") from err
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        # mkstemp makes the file private (0600); outputs get the usual umask mode.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise LogError(path, f"cannot write: {err.strerror or err}") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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
