"""The log writers behind :mod:`cvatool.io`: contract logs by form, and mapped foreign logs.

Every writer validates the table before writing anything, and the file
appears only when complete.  :mod:`cvatool.io` re-exports these names.
"""

from __future__ import annotations

import io as _stdio
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..contract import Log
from ..errors import LogError, OptionError
from . import _atomic, parquet
from ._atomic import atomic_output
from ._detect import STDIN, format_for_output
from ._read import read_log
from ._routes import stream_mapped
from ._validate import RowChecker, check_names, conform

if TYPE_CHECKING:
    from .mapping import Mapping
    from .mcap import ExtraChannel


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
