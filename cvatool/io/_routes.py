"""Which reader a log goes to: the contract readers, or the foreign one through a mapping.

A ROS bag (ROS 2 MCAP, rosbag2 folder or ``.db3``, ROS 1 ``.bag``) and an MCAP
without cvatool's ``/cmd`` and ``/obs/<agent>`` channels are *foreign*: they
are read through a :class:`~cvatool.io.mapping.Mapping` by
:mod:`cvatool.io.foreign`.  Everything else keeps the contract readers.  The
foreign package (and rosbags) is imported only when a foreign log is met.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import pyarrow as pa

from ..errors import LogError, UnmappedLogError
from ._detect import open_log
from ._sniff import foreign_kind, is_contract_mcap, mcap_channels

if TYPE_CHECKING:
    from .foreign import ForeignReader, LogTopics
    from .mapping import Mapping

Route = Literal["contract", "foreign", "unmapped"]

ROW_GROUP_ROWS = 65536
"""Rows per Parquet row group when a foreign log is streamed to Parquet."""

_KINDS = {
    "rosbag1": "a ROS 1 bag",
    "rosbag2": "a rosbag2 bag",
    "db3": "a rosbag2 bag",
    "mcap-ros2": "a ROS 2 bag (MCAP)",
}


def route(path: str | Path, mapping: Mapping | None) -> tuple[Route, str]:
    """``contract``, ``foreign`` or ``unmapped`` (foreign, no mapping), and what the log is.

    Raises
    ------
    LogError
        The file cannot be opened, or a mapping is given for a Parquet log.
    """
    kind = foreign_kind(path)
    what = _KINDS.get(kind or "", "")
    if kind is None:
        fmt, stream = open_log(path)
        with stream:
            if fmt == "parquet":
                if mapping is not None:
                    raise LogError(
                        path, "is a Parquet log: a mapping applies to ROS bags and MCAP files"
                    )
                return "contract", "a Parquet log"
            if mapping is not None:
                return "foreign", "an MCAP"
            if is_contract_mcap(stream):
                return "contract", "a cvatool MCAP log"
            topics = sorted({t for t, _ in mcap_channels(stream) or []})
            listed = ", ".join(topics[:5]) + (", ..." if len(topics) > 5 else "")
            what = (
                f"not a cvatool log: no /cmd, /obs/<agent> or /reward channel (channels: {listed})"
            )
    return ("unmapped" if mapping is None else "foreign"), what


def is_foreign(path: str | Path, mapping: Mapping | None = None) -> bool:
    """Whether ``path`` is read through a mapping (a ROS bag, or an MCAP not in contract form).

    Parameters
    ----------
    path : str or pathlib.Path
        The log.
    mapping : Mapping, optional
        With a mapping, any MCAP is foreign (its topics are mapped).

    Raises
    ------
    UnmappedLogError
        A foreign log without a mapping.
    LogError
        A mapping given for a Parquet log, or a file that cannot be opened.
    """
    where, what = route(path, mapping)
    if where == "unmapped":
        raise UnmappedLogError(path, f"{what}: its topics need a mapping onto columns")
    return where == "foreign"


def foreign_batches(
    path: str | Path, mapping: Mapping, columns: Sequence[str] | None, chunk_rows: int
) -> tuple[ForeignReader, Iterator[pa.RecordBatch]]:
    """The reader (for its metadata and warnings) and its batches of at most ``chunk_rows``."""
    from . import foreign
    from ._select import resolve_globs

    reader = foreign.ForeignReader(path, mapping)
    keep = resolve_globs(str(path), reader.columns, columns)

    def batches() -> Iterator[pa.RecordBatch]:
        with reader:
            for batch in reader.batches():
                for start in range(0, batch.num_rows, chunk_rows):
                    yield batch.slice(start, chunk_rows).select(keep)

    return reader, batches()


def read_foreign(
    path: str | Path, mapping: Mapping, columns: Sequence[str] | None, chunk_rows: int
) -> tuple[pa.Table, dict[str, str]]:
    """The whole aligned table of a foreign log and its metadata (``cvatool.mapping``)."""
    from ._batches import concat_batches

    reader, batches = foreign_batches(path, mapping, columns, chunk_rows)
    table = concat_batches(batches)
    return table, reader.metadata()


def foreign_columns(path: str | Path, mapping: Mapping) -> tuple[list[str], dict[str, str]]:
    """The mapped columns of a foreign log, once the mapping is checked against the file."""
    from ..contract import CONTRACT_KEY, CONTRACT_VERSION
    from . import foreign

    with foreign.ForeignReader(path, mapping) as reader:
        return list(reader.columns), {CONTRACT_KEY: CONTRACT_VERSION}


def describe_topics(path: str | Path, *, fields: bool, stamp: str) -> LogTopics:
    """The topics of a foreign log (see :func:`cvatool.io.foreign.summarize_topics`)."""
    from . import foreign

    return foreign.summarize_topics(path, fields=fields, stamp=stamp)


def stream_mapped(
    src: str | Path, dst: str | Path, mapping: Mapping, columns: Sequence[str] | None = None
) -> list[str]:
    """Align a foreign log through ``mapping`` and stream it to a Parquet file; return warnings.

    Memory stays bounded whatever the bag's size; not-observed values are
    nulls.  The file appears only when complete; its metadata has
    ``cvatool.mapping`` (where each column came from).

    Raises
    ------
    LogError
        As for :func:`cvatool.io.read_log`, or an unwritable output.
    """
    import pyarrow.parquet as pq

    from . import foreign, parquet
    from ._atomic import atomic_output
    from ._select import resolve_globs

    with foreign.ForeignReader(src, mapping) as reader:
        keep = resolve_globs(str(src), reader.columns, columns)
        fields = []
        for name in keep:
            unit = parquet.unit_of(name)
            field = reader.schema.field(name).with_nullable(name not in ("timestamp", "episode"))
            fields.append(field.with_metadata({"unit": unit}) if unit else field)
        schema = pa.schema(fields)
        with atomic_output(dst) as tmp:
            writer: pq.ParquetWriter | None = None
            pending: list[pa.RecordBatch] = []
            rows = 0
            try:
                for batch in reader.batches():
                    if writer is None:  # the grid is settled once the first rows are out
                        schema = pa.schema(fields, metadata=reader.metadata())
                        # Dictionary pages only where values repeat: for float columns they
                        # cost memory (a hash table per column chunk) and gain nothing on zstd.
                        low = [n for n in keep if n in ("episode", "done", "truncated")]
                        writer = pq.ParquetWriter(
                            str(tmp), schema, compression="zstd", write_page_checksum=True,
                            use_dictionary=low or False,
                        )  # fmt: skip
                    pending.append(pa.RecordBatch.from_arrays(
                        [batch.column(n) for n in keep], schema=schema
                    ))  # fmt: skip
                    rows += batch.num_rows
                    if rows >= ROW_GROUP_ROWS:
                        writer.write_table(pa.Table.from_batches(pending, schema=schema))
                        pending, rows = [], 0
                if writer is not None and pending:
                    writer.write_table(pa.Table.from_batches(pending, schema=schema))
            finally:
                if writer is not None:
                    writer.close()
        return reader.warnings()
