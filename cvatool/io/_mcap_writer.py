"""A small, fast MCAP writer for blocks of rows (``mcap``'s Writer adds one message at a time).

It writes the same records as :class:`mcap.writer.Writer` (Header, Metadata,
Schema, Channel, zstd Chunks, DataEnd, a summary with Schema, Channel,
Statistics, Metadata and Chunk indexes, Footer), except Message Index records,
which the format makes optional.  A chunk's message records are built with
numpy from the row block: a million rows take seconds instead of a minute.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_HEADER = np.dtype(
    [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)
_FIXED = _HEADER.itemsize - 9  # message record body before the data


class BlockWriter:
    """Write an MCAP file whose messages come in blocks of rows x channels.

    Parameters
    ----------
    stream : binary file object
        Where to write; need not be seekable.
    library : str
        The Header's ``library`` field.
    """

    def __init__(self, stream: IO[bytes], library: str = "cvatool") -> None:
        self._out = stream
        self._pos = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_index: list[MetadataIndex] = []
        self._chunk_index: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._messages = 0
        self._start: int | None = None
        self._end = 0
        self._zstd = zstandard.ZstdCompressor(level=3)
        self._write_raw(MAGIC)
        self._write(Header(profile="", library=library))

    def _write_raw(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def _write(self, record: McapRecord) -> int:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._write_raw(data)
        return len(data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        offset = self._pos
        length = self._write(Metadata(name=name, metadata=dict(data)))
        self._metadata_index.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_channel(self, topic: str, schema_name: str, schema: bytes) -> int:
        """Write a jsonschema Schema and a json Channel for it; return the channel id."""
        sid = len(self._schemas) + 1
        record = Schema(id=sid, name=schema_name, encoding="jsonschema", data=schema)
        self._schemas.append(record)
        self._write(record)
        cid = len(self._channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding="json", schema_id=sid, metadata={})
        self._channels.append(channel)
        self._counts[cid] = 0
        self._write(channel)
        return cid

    def add_block(
        self,
        channels: Sequence[int],
        log_times: np.ndarray,
        first_row: int,
        datas: Sequence[list[bytes]],
    ) -> None:
        """Write one chunk: for every row, one message on each channel, in that order.

        Parameters
        ----------
        channels : sequence of int
            Channel ids, in message order within a row.
        log_times : numpy.ndarray of int64, shape (R,)
            Each row's log (and publish) time in ns, non-negative.
        first_row : int
            Row number of the block's first row (messages' ``sequence``).
        datas : sequence of list of bytes
            ``datas[c][r]``: the message of channel ``channels[c]`` at row ``r``.
        """
        rows, width = len(log_times), len(channels)
        if rows == 0 or width == 0:
            return
        flat = [d for row in zip(*datas, strict=True) for d in row]
        header = np.zeros(rows * width, dtype=_HEADER)
        header["opcode"] = int(Opcode.MESSAGE)
        header["length"] = np.fromiter(map(len, flat), dtype=np.uint64, count=len(flat)) + _FIXED
        header["channel"] = np.tile(np.asarray(channels, dtype=np.uint16), rows)
        sequence = np.arange(first_row, first_row + rows, dtype=np.int64) & 0xFFFFFFFF
        header["sequence"] = np.repeat(sequence.astype(np.uint32), width)
        times = np.repeat(log_times.astype(np.uint64), width)
        header["log_time"] = times
        header["publish_time"] = times
        raw = header.tobytes()
        size = _HEADER.itemsize
        heads = [raw[i : i + size] for i in range(0, len(raw), size)]
        body = b"".join([x for pair in zip(heads, flat, strict=True) for x in pair])
        start, end = int(log_times.min()), int(log_times.max())
        chunk = Chunk(
            compression="zstd",
            data=self._zstd.compress(body),
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(body),
            uncompressed_size=len(body),
        )
        offset = self._pos
        length = self._write(chunk)
        self._chunk_index.append(
            ChunkIndex(
                chunk_length=length,
                chunk_start_offset=offset,
                compression="zstd",
                compressed_size=len(chunk.data),
                message_end_time=end,
                message_index_length=0,
                message_index_offsets={},
                message_start_time=start,
                uncompressed_size=len(body),
            )
        )
        for c in channels:
            self._counts[c] += rows
        self._messages += rows * width
        self._start = start if self._start is None else min(self._start, start)
        self._end = max(self._end, end)

    def finish(self) -> None:
        """Write DataEnd, the summary section and the Footer (the stream stays open)."""
        self._write(DataEnd(data_section_crc=0))
        summary_start = self._pos
        stats = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(self._counts),
            chunk_count=len(self._chunk_index),
            message_count=self._messages,
            message_end_time=self._end,
            message_start_time=self._start or 0,
            metadata_count=len(self._metadata_index),
            schema_count=len(self._schemas),
        )
        groups: list[tuple[Opcode, Sequence[McapRecord]]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [stats]),
            (Opcode.METADATA_INDEX, self._metadata_index),
            (Opcode.CHUNK_INDEX, self._chunk_index),
        ]
        offsets = []
        for opcode, records in groups:
            if not records:
                continue
            group_start = self._pos
            for r in records:
                self._write(r)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=group_start,
                    group_length=self._pos - group_start,
                )
            )
        offset_start = self._pos
        for o in offsets:
            self._write(o)
        self._write(
            Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=0)
        )
        self._write_raw(MAGIC)


__all__ = ["BlockWriter"]
