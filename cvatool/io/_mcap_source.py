"""Where an MCAP reader's messages come from: the file, front to back or by its chunk index.

:class:`Source` finds the file's size and its summary (if the footer, the
summary CRC and the records are sound), then yields :class:`Piece` objects:
the records of one chunk (compressed until a batch is decoded) with its
MessageIndex entries, or one Message record outside chunks.  Schema, Channel
and Metadata records, wherever they are (data section, chunks, the summary's
metadata index), go to the ``on_record`` callback as soon as they are read,
before any message that may use them.

A cut or damaged file raises :class:`_Cut` after the pieces before it; a chunk
cut short yields what its codec still decodes first (``partial``).
"""

from __future__ import annotations

import io as stdio
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import IO

import numpy as np
from mcap.opcode import Opcode

from ..errors import LogError
from ._mcap_records import (
    FOOTER,
    FOOTER_SIZE,
    INDEX_ENTRY,
    MAGIC,
    MESSAGE_FIXED,
    RECORD,
    ChunkHead,
    Summary,
    decompress_prefix,
    parse_chunk_head,
    parse_summary,
)

INT64_MAX = np.iinfo(np.int64).max
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_BAD_RECORD = (ValueError, struct.error, UnicodeDecodeError)
"""What a malformed record raises while parsed (a LogError is re-raised as such)."""


class _Cut(Exception):
    """The file ends (``truncated``) or breaks (``corrupt``) at byte ``at``.

    ``time`` is the first log time of the damaged chunk, in indexed reading.
    """

    def __init__(self, kind: str, at: int, time: int | None = None) -> None:
        super().__init__(kind)
        self.kind = kind
        self.at = at
        self.time = time


@dataclass
class Piece:
    """The messages of one chunk (or one loose Message record), split lazily.

    ``index`` holds the chunk's MessageIndex entries until the messages are
    located (:mod:`cvatool.io._mcap_split`); then ``start``/``size`` are the
    payload spans in ``buf``.
    """

    buf: bytes
    at: int
    index: list[tuple[int, bytes]] | None = None
    """(channel id, raw entries) per MessageIndex record."""
    start: np.ndarray | None = None
    size: np.ndarray | None = None
    channel: np.ndarray | None = None
    log_time: np.ndarray | None = None
    partial: bool = False
    """From a chunk cut short (its last step may lack messages)."""
    start_time: int | None = None
    """In indexed reading, the chunk's first log time (from its ChunkIndex)."""
    packed: tuple[ChunkHead, memoryview] | None = None
    """A whole chunk's head and compressed records, until ``_mcap_split.unpack`` (then ``buf``)."""

    @property
    def nbytes(self) -> int:
        """The size of the uncompressed records."""
        return self.packed[0].uncompressed_size if self.packed is not None else len(self.buf)

    tiled: bool = False
    """Whether the message records tile ``buf`` exactly (no other records, no gaps)."""


OnRecord = Callable[[int, bytes], None]


def scan(piece: Piece, on_record: OnRecord) -> None:
    """Split a chunk's records one by one (Schema and Channel records inside go to ``on_record``).

    Raises
    ------
    _Cut
        A record that runs past the chunk or is malformed (for a partial
        chunk, the scan just stops there).
    """
    records, partial = piece.buf, piece.partial
    starts, sizes, cids, times = [], [], [], []
    pos, end = 0, len(records)
    unpack_record, unpack_message = RECORD.unpack_from, _MESSAGE_HEAD.unpack_from
    while pos < end:
        body = pos + RECORD.size
        if body > end:
            if partial:
                break
            raise _Cut("corrupt", piece.at, piece.start_time)
        opcode, size = unpack_record(records, pos)
        if body + size > end or (opcode == Opcode.MESSAGE and size < MESSAGE_FIXED):
            if partial:
                break
            raise _Cut("corrupt", piece.at, piece.start_time)
        if opcode == Opcode.MESSAGE:
            cid, _, log_time, _ = unpack_message(records, body)
            starts.append(body + MESSAGE_FIXED)
            sizes.append(size - MESSAGE_FIXED)
            cids.append(cid)
            times.append(log_time)
        else:
            try:
                on_record(opcode, records[body : body + size])
            except LogError:
                raise
            except _BAD_RECORD as err:
                if partial:
                    break
                raise _Cut("corrupt", piece.at, piece.start_time) from err
        pos = body + size
    piece.start = np.array(starts, dtype=np.int64)
    piece.size = np.array(sizes, dtype=np.int64)
    piece.channel = np.array(cids, dtype=np.int64)
    piece.log_time = np.array(times, dtype=np.uint64)


class Source:
    """The records of one MCAP file, for :class:`~cvatool.io._mcap_reader.McapLogReader`.

    Parameters
    ----------
    path : str
        The file, for messages.
    stream : binary file object
        At the start; a stream that cannot seek is read into memory.
    on_record : callable
        ``on_record(opcode, body)`` for every Schema, Channel and Metadata
        record; may raise LogError.
    """

    def __init__(self, path: str, stream: IO[bytes], on_record: OnRecord) -> None:
        self.path = path
        self.stream = stream
        self.on_record = on_record
        self.size = 0
        self.summary: Summary | None = None
        self.complete = 0
        """Complete chunks (and loose messages) read so far."""
        self.opened = False

    def _read(self, size: int) -> bytes:
        try:
            return self.stream.read(size)
        except OSError as err:
            raise LogError(self.path, f"cannot read: {err.strerror or err}") from err

    def open(self, metadata: Callable[[bytes], None]) -> None:
        """Find the size, and read the summary if it is sound.

        ``metadata`` gets each Metadata body the summary indexes; if any part of
        the summary turns out malformed, :attr:`summary` stays None (the file
        is then read front to back).  A second call does nothing.
        """
        if self.opened:
            return
        self.opened = True
        s = self.stream
        try:
            seekable = s.seekable()
            if seekable:
                self.size = s.seek(0, 2)
                s.seek(0)
        except (OSError, ValueError):
            seekable = False
        if not seekable:
            data = self._read(-1)
            self.stream = stdio.BytesIO(data)
            self.size = len(data)
        try:
            summary, bodies = self._summary()
        except _BAD_RECORD:
            summary, bodies = None, []
        finally:
            self.stream.seek(0)
        if summary is not None and summary.channels:
            try:
                for body in bodies:
                    metadata(body)
            except _BAD_RECORD:  # a damaged Metadata record: read on without the summary
                return  # (the pass meets the record and says where it is corrupt)
            self.summary = summary

    def _summary(self) -> tuple[Summary | None, list[bytes]]:
        if self.size < 2 * len(MAGIC) + FOOTER_SIZE:
            return None, []
        s = self.stream
        s.seek(self.size - FOOTER_SIZE)
        tail = self._read(FOOTER_SIZE)
        if tail[-len(MAGIC) :] != MAGIC:
            return None, []
        opcode, length, start, offset_start, crc = FOOTER.unpack_from(tail, 0)
        footer_at = self.size - FOOTER_SIZE
        if opcode != Opcode.FOOTER or length != 20 or not 0 < start < footer_at:
            return None, []
        s.seek(start)
        data = self._read(footer_at - start)
        if crc and zlib.crc32(tail[: FOOTER.size - 4], zlib.crc32(data)) != crc:
            return None, []
        if offset_start:
            data = data[: max(0, offset_start - start)]
        summary = parse_summary(data)
        bodies = []
        for offset, size, _ in summary.metadata:
            s.seek(offset)
            rec = self._read(size)
            op, body_size = RECORD.unpack_from(rec, 0)
            if op != Opcode.METADATA or len(rec) != RECORD.size + body_size:
                return None, []
            bodies.append(rec[RECORD.size :])
        return summary, bodies

    def _record(self, opcode: int, body: bytes, at: int) -> None:
        try:
            self.on_record(opcode, body)
        except LogError:
            raise
        except _BAD_RECORD as err:
            raise _Cut("corrupt", at) from err

    def pieces(self) -> Iterator[Piece]:
        """Messages chunk by chunk, front to back.

        Raises _Cut at a cut or damage, or at the end of a file without a Footer.
        """
        s = self.stream
        s.seek(0)
        head = self._read(len(MAGIC))
        if head != MAGIC:
            raise _Cut("truncated" if MAGIC.startswith(head) else "corrupt", len(head))
        pos = len(MAGIC)
        crc = zlib.crc32(head)
        chunk: tuple[int, ChunkHead, bytes] | None = None
        indexes: list[bytes] = []
        while True:
            prefix = self._read(RECORD.size)
            if len(prefix) < RECORD.size:
                if chunk is not None:
                    yield self._whole_chunk(*chunk, indexes)
                raise _Cut("truncated", self.size)
            opcode, length = RECORD.unpack(prefix)
            body = self._read(length) if length <= self.size - pos - RECORD.size else None
            if body is None or len(body) < length:
                if chunk is not None:
                    yield self._whole_chunk(*chunk, indexes)
                if opcode == Opcode.CHUNK:
                    piece = self._cut_chunk(pos, body if body is not None else self._read(-1))
                    if piece is not None:
                        yield piece
                raise _Cut("truncated", self.size)
            if opcode != Opcode.MESSAGE_INDEX and chunk is not None:
                yield self._whole_chunk(*chunk, indexes)
                chunk, indexes = None, []
            if opcode == Opcode.CHUNK:
                try:
                    chunk = (pos, parse_chunk_head(body), body)
                except (EOFError, *_BAD_RECORD) as err:
                    raise _Cut("corrupt", pos) from err
            elif opcode == Opcode.MESSAGE_INDEX:
                if chunk is not None:
                    indexes.append(body)
            elif opcode == Opcode.MESSAGE:
                if length < MESSAGE_FIXED:
                    raise _Cut("corrupt", pos)
                cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(body, 0)
                self.complete += 1
                yield Piece(
                    body,
                    pos,
                    start=np.array([MESSAGE_FIXED]),
                    size=np.array([length - MESSAGE_FIXED]),
                    channel=np.array([cid]),
                    log_time=np.array([log_time], dtype=np.uint64),
                )
            elif opcode == Opcode.DATA_END:
                (stored,) = struct.unpack_from("<I", body, 0) if length >= 4 else (0,)
                if stored and stored != crc:
                    raise _Cut("corrupt", pos)
            elif opcode == Opcode.FOOTER:
                if self._read(len(MAGIC)) != MAGIC:
                    raise _Cut("truncated", self.size)
                return
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA):
                self._record(opcode, body, pos)
            crc = zlib.crc32(body, zlib.crc32(prefix, crc))
            pos += RECORD.size + length

    def indexed_pieces(self) -> Iterator[tuple[Piece, int]]:
        """Chunks in order of their first log time, each with the next chunk's first log time.

        No unread chunk holds a message earlier than that second number (the
        "horizon"): messages before it are final.
        """
        assert self.summary is not None
        chunks = sorted(self.summary.chunks, key=lambda c: (c[0], c[2]))
        s = self.stream
        for k, (start, _, offset, length, index_length) in enumerate(chunks):
            horizon = chunks[k + 1][0] if k + 1 < len(chunks) else INT64_MAX
            s.seek(offset)
            data = self._read(length + index_length)
            if len(data) < length + index_length or length < RECORD.size:
                raise _Cut("corrupt", offset, start)
            op, size = RECORD.unpack_from(data, 0)
            if op != Opcode.CHUNK or size != length - RECORD.size:
                raise _Cut("corrupt", offset, start)
            indexes, pos = [], length
            while pos + RECORD.size <= len(data):
                op, size = RECORD.unpack_from(data, pos)
                if op == Opcode.MESSAGE_INDEX:
                    indexes.append(data[pos + RECORD.size : pos + RECORD.size + size])
                pos += RECORD.size + size
            body = data[RECORD.size : length]
            try:
                head = parse_chunk_head(body)
            except (EOFError, *_BAD_RECORD) as err:
                raise _Cut("corrupt", offset, start) from err
            piece = self._whole_chunk(offset, head, body, indexes, start)
            piece.start_time = start
            yield piece, horizon

    def _whole_chunk(
        self, at: int, head: ChunkHead, body: bytes, indexes: list[bytes], start: int | None = None
    ) -> Piece:
        """A whole chunk, still compressed (``_mcap_split.unpack`` decompresses many at once)."""
        end = head.data_offset + head.data_size
        if end > len(body):
            raise _Cut("corrupt", at, start)
        self.complete += 1
        packed = (head, memoryview(body)[head.data_offset : end])
        entries = []
        for mi in indexes:
            if len(mi) < 6:
                return Piece(b"", at, packed=packed)
            cid, size = struct.unpack_from("<HI", mi, 0)
            if size % INDEX_ENTRY.itemsize or 6 + size > len(mi):
                return Piece(b"", at, packed=packed)
            entries.append((cid, mi[6 : 6 + size]))
        return Piece(b"", at, index=entries or None, packed=packed)

    def _cut_chunk(self, at: int, body: bytes) -> Piece | None:
        """The complete messages of a chunk cut short, as far as its codec decodes."""
        try:
            head = parse_chunk_head(body)
        except (EOFError, *_BAD_RECORD):
            return None
        records = decompress_prefix(head, memoryview(body)[head.data_offset :])
        if not records:
            return None
        piece = Piece(records, at, partial=True)
        scan(piece, self.on_record)
        return piece


__all__ = ["INT64_MAX", "OnRecord", "Piece", "Source", "_Cut", "scan"]
