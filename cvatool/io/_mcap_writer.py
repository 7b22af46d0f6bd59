"""A fast, indexed MCAP writer for blocks of time steps.

``mcap.writer.Writer`` adds one message at a time; this writer takes the
records of many steps at once (built with Arrow and numpy by
:mod:`cvatool.io.mcap`) and writes the same file structure as the reference
writer with every index turned on:

* Header, then Metadata, Schema and Channel records;
* zstd Chunks, each followed by one MessageIndex record per channel in it;
* DataEnd (with the data section's CRC), then a summary section with Schema,
  Channel, Statistics, MetadataIndex and ChunkIndex records (each chunk's
  message-index offsets), SummaryOffset records, and the Footer (with the
  summary CRC).

A chunk holds whole steps only: at most ``chunk_steps`` steps and, unless one
step alone is larger, at most ``chunk_bytes`` bytes of records.  So a cut at
any byte loses at most one chunk of what was written before it; and since a
zstd frame is a sequence of blocks of at most 128 KiB, a reader also gets back
the messages of the cut chunk's whole blocks.
"""

from __future__ import annotations

import struct
import threading
import zlib
from collections.abc import Sequence
from typing import IO

import numpy as np
import zstandard
from mcap.opcode import Opcode

from ._mcap_records import (
    CHUNK_HEAD,
    INDEX_ENTRY,
    MAGIC,
    RECORD,
    message_index,
    record,
    string,
)
from ._threads import map_all

CHUNK_STEPS = 256
"""Most steps in one chunk (the salvage bound: a cut loses at most this many steps)."""
CHUNK_BYTES = 1 << 20
"""Most uncompressed record bytes in one chunk (unless a single step is larger)."""
ZSTD_LEVEL = 1
"""On cvatool's messages level 1 compresses as well as 3 (measured), and faster."""
ZSTD_TUNING = {"window_log": 17, "hash_log": 13, "min_match": 7}
"""Level 1's search tuned to JSON records (longer matches, a smaller table and window: a chunk
holds a few hundred steps of the same messages).  Measured on sim logs' chunks: the Foxglove
topics' 1.7 KB/row compress 1.2-1.7x faster at the same ratio (10.2 against 10.4), the contract
topics' alone about as fast, and 1-2 % smaller."""


def _map(entries: dict[str, str]) -> bytes:
    body = b"".join(string(k) + string(v) for k, v in entries.items())
    return struct.pack("<I", len(body)) + body


class BlockWriter:
    """Write an indexed MCAP file whose messages come in blocks of whole steps.

    Parameters
    ----------
    stream : binary file object
        Where to write; need not be seekable.
    library : str
        The Header's ``library`` field.
    chunk_steps, chunk_bytes : int
        Chunk limits (see the module docstring).
    """

    def __init__(
        self,
        stream: IO[bytes],
        library: str = "cvatool",
        chunk_steps: int = CHUNK_STEPS,
        chunk_bytes: int = CHUNK_BYTES,
    ) -> None:
        if chunk_steps < 1 or chunk_bytes < 1:
            raise ValueError("chunk limits must be positive")
        self._out = stream
        self._pos = 0
        self._crc = 0
        self._in_data = True
        self.chunk_steps = chunk_steps
        self.chunk_bytes = chunk_bytes
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._channel_ids: dict[str, int] = {}
        self._metadata_index: list[bytes] = []
        self._chunk_index: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._messages = 0
        self._start: int | None = None
        self._end = 0
        self._local = threading.local()
        self._write(MAGIC)
        self._write(record(Opcode.HEADER, string("") + string(library)))

    @property
    def chunk_count(self) -> int:
        """Chunks written so far."""
        return len(self._chunk_index)

    def _write(self, data: bytes | memoryview) -> None:
        self._out.write(data)
        self._pos += len(data)
        if self._in_data:
            self._crc = zlib.crc32(data, self._crc)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        offset = self._pos
        rec = record(Opcode.METADATA, string(name) + _map(data))
        self._write(rec)
        body = struct.pack("<QQ", offset, len(rec)) + string(name)
        self._metadata_index.append(record(Opcode.METADATA_INDEX, body))

    def add_channel(
        self,
        topic: str,
        schema_name: str,
        schema_data: bytes,
        *,
        schema_encoding: str = "jsonschema",
        message_encoding: str = "json",
    ) -> int:
        """Write a Schema (once per distinct schema) and a Channel record; return the channel id.

        Raises
        ------
        ValueError
            A topic that already has a channel.
        """
        if topic in self._channel_ids:
            raise ValueError(f"topic {topic!r} has a channel already")
        key = (schema_name, schema_encoding, bytes(schema_data))
        sid = self._schemas.get(key)
        if sid is None:
            sid = self._schemas[key] = len(self._schemas) + 1
            body = (
                struct.pack("<H", sid)
                + string(schema_name)
                + string(schema_encoding)
                + struct.pack("<I", len(key[2]))
                + key[2]
            )
            rec = record(Opcode.SCHEMA, body)
            self._schema_records.append(rec)
            self._write(rec)
        cid = len(self._channel_ids) + 1
        self._channel_ids[topic] = cid
        body = struct.pack("<HH", cid, sid) + string(topic) + string(message_encoding) + _map({})
        rec = record(Opcode.CHANNEL, body)
        self._channel_records.append(rec)
        self._write(rec)
        self._counts[cid] = 0
        return cid

    def add_steps(
        self,
        records: bytes | memoryview,
        offsets: np.ndarray,
        channels: np.ndarray,
        log_times: np.ndarray,
        step_starts: np.ndarray,
    ) -> None:
        """Write the Message records of whole steps, cut into chunks.

        Parameters
        ----------
        records : bytes-like
            The Message records, back to back, in file order.
        offsets : numpy.ndarray of int64, shape (n + 1,)
            Where each record starts in ``records`` (and where the last ends).
        channels, log_times : numpy.ndarray, shape (n,)
            Each message's channel id and log time (ns, non-negative).
        step_starts : numpy.ndarray of int64, shape (m + 1,)
            The first message of each step, then ``n``: step ``s`` is messages
            ``step_starts[s]`` to ``step_starts[s + 1] - 1``.  Every step has
            at least one message.
        """
        view = memoryview(records)
        offsets = np.asarray(offsets, dtype=np.int64)
        step_starts = np.asarray(step_starts, dtype=np.int64)
        ends = offsets[step_starts]  # byte position of each step
        steps = len(step_starts) - 1
        cuts = [0]
        while cuts[-1] < steps:
            i = cuts[-1]
            j = min(i + self.chunk_steps, steps)
            if ends[j] - ends[i] > self.chunk_bytes:
                fit = int(np.searchsorted(ends, ends[i] + self.chunk_bytes, side="right")) - 1
                j = max(i + 1, min(j, fit))
            cuts.append(j)
        bounds = step_starts[np.asarray(cuts)]  # message range of each chunk
        n = int(bounds[-1])
        chunk = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
        chan = np.asarray(channels[:n], dtype=np.int64)
        rel = offsets[:n] - offsets[bounds[:-1]][chunk]
        order = np.lexsort((np.arange(n), chan, chunk))  # by chunk, then channel, then position
        entries = np.empty(n, dtype=INDEX_ENTRY)
        entries["log_time"] = log_times[:n][order]
        entries["offset"] = rel[order]
        key = chunk[order] * (1 << 16) + chan[order]
        group = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        group_end = np.r_[group[1:], n]
        group_chunk = chunk[order][group]
        group_chan = chan[order][group]
        per_chunk = np.searchsorted(group_chunk, np.arange(len(bounds)))
        bodies = [
            view[int(offsets[bounds[k]]) : int(offsets[bounds[k + 1]])]
            for k in range(len(bounds) - 1)
        ]
        if len(bodies) > 1:  # zstd and crc32 let go of the GIL: chunks compress side by side
            packed = map_all(self._compress, bodies)
        else:
            packed = [self._compress(b) for b in bodies]
        for k, (data, crc) in enumerate(packed):
            a, b = int(bounds[k]), int(bounds[k + 1])
            g0, g1 = int(per_chunk[k]), int(per_chunk[k + 1])
            times = log_times[a:b]
            self._chunk(
                len(bodies[k]),
                data,
                crc,
                int(times.min()),
                int(times.max()),
                [
                    (int(group_chan[g]), entries[int(group[g]) : int(group_end[g])])
                    for g in range(g0, g1)
                ],
            )

    def _compress(self, body: memoryview) -> tuple[bytes, int]:
        """The chunk zstd-compressed in one frame, and its CRC.

        zstd cuts the frame into blocks of at most 128 KiB, each decodable once
        the ones before it are: a cut chunk gives back its whole blocks.  One
        call (no flush every 64 KiB, as before) compresses Foxglove-topic chunks
        1.3x faster and contract-only ones 1.15x (measured on sim logs).
        """
        zstd = getattr(self._local, "zstd", None)
        if zstd is None:  # a compressor per thread: they are not shared
            params = zstandard.ZstdCompressionParameters.from_level(ZSTD_LEVEL, **ZSTD_TUNING)
            zstd = self._local.zstd = zstandard.ZstdCompressor(compression_params=params)
        return zstd.compress(body), zlib.crc32(body)

    def _chunk(
        self,
        size: int,
        data: bytes,
        crc: int,
        start: int,
        end: int,
        groups: list[tuple[int, np.ndarray]],
    ) -> None:
        head = CHUNK_HEAD.pack(start, end, size, crc) + string("zstd")
        head += struct.pack("<Q", len(data))
        offset = self._pos
        self._write(RECORD.pack(Opcode.CHUNK, len(head) + len(data)) + head)
        self._write(data)
        chunk_length = self._pos - offset
        index_start = self._pos
        table, indexes = [], []
        pos = self._pos
        count = 0
        for cid, entries in groups:
            rec = message_index(cid, entries)
            table.append(struct.pack("<HQ", cid, pos))
            indexes.append(rec)
            pos += len(rec)
            self._counts[cid] += len(entries)
            count += len(entries)
        self._write(b"".join(indexes))
        index_length = self._pos - index_start
        offsets = b"".join(table)
        body_ = (
            struct.pack("<QQQQ", start, end, offset, chunk_length)
            + struct.pack("<I", len(offsets))
            + offsets
            + struct.pack("<Q", index_length)
            + string("zstd")
            + struct.pack("<QQ", len(data), size)
        )
        self._chunk_index.append(record(Opcode.CHUNK_INDEX, body_))
        self._messages += count
        self._start = start if self._start is None else min(self._start, start)
        self._end = max(self._end, end)

    def finish(self) -> None:
        """Write DataEnd, the summary section and the Footer (the stream stays open)."""
        self._write(record(Opcode.DATA_END, struct.pack("<I", self._crc)))
        self._in_data = False
        summary_start = self._pos
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._counts.items()))
        stats = (
            struct.pack(
                "<QHIIIIQQ",
                self._messages,
                len(self._schemas),
                len(self._channel_ids),
                0,
                len(self._metadata_index),
                len(self._chunk_index),
                self._start or 0,
                self._end,
            )
            + struct.pack("<I", len(counts))
            + counts
        )
        groups: list[tuple[int, Sequence[bytes]]] = [
            (Opcode.SCHEMA, self._schema_records),
            (Opcode.CHANNEL, self._channel_records),
            (Opcode.STATISTICS, [record(Opcode.STATISTICS, stats)]),
            (Opcode.METADATA_INDEX, self._metadata_index),
            (Opcode.CHUNK_INDEX, self._chunk_index),
        ]
        summary = bytearray()
        offsets = bytearray()
        for opcode, records in groups:
            if not records:
                continue
            group_start = summary_start + len(summary)
            for r in records:
                summary += r
            length = summary_start + len(summary) - group_start
            body = struct.pack("<BQQ", opcode, group_start, length)
            offsets += record(Opcode.SUMMARY_OFFSET, body)
        summary += offsets
        offset_start = summary_start + len(summary) - len(offsets)
        footer_head = RECORD.pack(Opcode.FOOTER, 20)
        footer_head += struct.pack("<QQ", summary_start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(bytes(summary))
        self._write(footer_head + struct.pack("<I", crc))
        self._write(MAGIC)


__all__ = ["CHUNK_BYTES", "CHUNK_STEPS", "BlockWriter"]
