"""MCAP record layouts shared by cvatool's MCAP writer and reader.

The layouts are those of the MCAP specification (``mcap.records`` in the
``mcap`` package builds the same bytes): every record is ``opcode u8,
length u64, body``; integers little-endian; a string is ``u32 length +
UTF-8``; a byte array ``u64 length + bytes`` (``u32`` in Schema records).
The message and message-index layouts are numpy dtypes so that whole chunks
are built and split without a Python loop per message.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np
import zstandard
from mcap.opcode import Opcode

MAGIC = b"\x89MCAP0\r\n"
RECORD = struct.Struct("<BQ")
"""Every record's prefix: opcode, body length."""
MESSAGE = np.dtype(
    [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)
"""A Message record up to its data (31 bytes: prefix, then 22 bytes of fields)."""
MESSAGE_FIXED = MESSAGE.itemsize - RECORD.size
"""Message body bytes before the data (22)."""
INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
"""One MessageIndex entry: a message's log time and its offset in the uncompressed chunk."""
MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")
"""MessageIndex prefix: opcode, length, channel id, entries byte length."""
CHUNK_HEAD = struct.Struct("<QQQI")
"""Chunk body start: message start time, end time, uncompressed size, uncompressed CRC."""
FOOTER = struct.Struct("<BQQQI")
"""Footer record: opcode, length (20), summary start, summary offset start, summary CRC."""
FOOTER_SIZE = FOOTER.size + len(MAGIC)
"""Bytes from the Footer record to the end of a whole file."""


def record(opcode: int, body: bytes) -> bytes:
    """One whole record."""
    return RECORD.pack(opcode, len(body)) + body


def string(text: str) -> bytes:
    """An MCAP string: u32 byte length, then UTF-8."""
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def message_index(channel: int, entries: np.ndarray) -> bytes:
    """A MessageIndex record for ``entries`` (an :data:`INDEX_ENTRY` array)."""
    data = entries.tobytes()
    return MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(data), channel, len(data)) + data


@dataclass
class ChunkHead:
    """The fields of a Chunk record before its compressed data."""

    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int
    """Offset of the compressed data within the record body."""
    data_size: int


def parse_chunk_head(body: bytes | memoryview) -> ChunkHead:
    """Read a Chunk record's fixed fields (``body`` may be cut inside the data).

    Raises
    ------
    EOFError
        The body ends before the data starts.
    ValueError
        A compression name that is not UTF-8.
    """
    pos = CHUNK_HEAD.size
    if len(body) < pos + 4:
        raise EOFError("chunk header cut")
    start, end, size, crc = CHUNK_HEAD.unpack_from(body, 0)
    (name_len,) = struct.unpack_from("<I", body, pos)
    pos += 4
    if len(body) < pos + name_len + 8:
        raise EOFError("chunk header cut")
    compression = bytes(body[pos : pos + name_len]).decode()
    pos += name_len
    (data_size,) = struct.unpack_from("<Q", body, pos)
    return ChunkHead(start, end, size, crc, compression, pos + 8, data_size)


class _CorruptChunk(Exception):
    """A chunk that cannot be decompressed, has the wrong size, or fails its CRC."""


def decompress(head: ChunkHead, data: bytes | memoryview) -> bytes:
    """The uncompressed records of a whole chunk, checked against its size and CRC.

    Raises
    ------
    _CorruptChunk
        Unknown compression, a decompression failure, a wrong size or CRC.
    """
    try:
        if head.compression == "":
            out = bytes(data)
        elif head.compression == "zstd":
            out = zstandard.ZstdDecompressor().decompress(
                data, max_output_size=head.uncompressed_size
            )
        elif head.compression == "lz4":
            import lz4.frame

            out = lz4.frame.decompress(bytes(data))
        else:
            raise _CorruptChunk(f"unknown chunk compression {head.compression!r}")
    except _CorruptChunk:
        raise
    except Exception as err:  # the codec's own error: corrupt data
        raise _CorruptChunk(f"{head.compression} data does not decompress") from err
    if len(out) != head.uncompressed_size:
        raise _CorruptChunk("chunk size does not match its header")
    if head.crc and zlib.crc32(out) != head.crc:
        raise _CorruptChunk("chunk CRC mismatch")
    return out


def decompress_prefix(head: ChunkHead, data: bytes | memoryview) -> bytes:
    """As much of a cut chunk's records as its codec still decodes (maybe nothing)."""
    try:
        if head.compression == "":
            return bytes(data)
        if head.compression == "zstd":
            obj = zstandard.ZstdDecompressor().decompressobj()
            return obj.decompress(bytes(data))
        if head.compression == "lz4":
            import lz4.frame

            dec = lz4.frame.LZ4FrameDecompressor()
            got: bytes = dec.decompress(bytes(data))
            return got
    except Exception:  # the codec's own error past the decodable prefix
        return b""
    return b""


@dataclass
class Summary:
    """What a file's summary section says (only what the reader uses)."""

    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    """id -> (name, encoding, data)."""
    channels: dict[int, tuple[str, str, int]] = field(default_factory=dict)
    """id -> (topic, message encoding, schema id)."""
    chunks: list[tuple[int, int, int, int, int]] = field(default_factory=list)
    """(start time, end time, chunk offset, chunk length, message index length) per chunk."""
    metadata: list[tuple[int, int, str]] = field(default_factory=list)
    """(offset, length, name) per Metadata record."""
    message_count: int | None = None
    channel_counts: dict[int, int] = field(default_factory=dict)


class _Cursor:
    """Little-endian fields read one after another from a record body."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, fmt: str) -> int:
        (value,) = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += struct.calcsize(fmt)
        return int(value)

    def bytes_(self, size: int) -> bytes:
        if self.pos + size > len(self.data):
            raise ValueError("field runs past its record")
        out = self.data[self.pos : self.pos + size]
        self.pos += size
        return out

    def string(self) -> str:
        return self.bytes_(self.take("<I")).decode()


def parse_schema(body: bytes) -> tuple[int, tuple[str, str, bytes]]:
    """A Schema record: id -> (name, encoding, data)."""
    c = _Cursor(body)
    sid = c.take("<H")
    name, encoding = c.string(), c.string()
    return sid, (name, encoding, c.bytes_(c.take("<I")))


def parse_channel(body: bytes) -> tuple[int, tuple[str, str, int]]:
    """A Channel record: id -> (topic, message encoding, schema id)."""
    c = _Cursor(body)
    cid, sid = c.take("<H"), c.take("<H")
    return cid, (c.string(), c.string(), sid)


def parse_metadata(body: bytes) -> tuple[str, dict[str, str]]:
    """A Metadata record: name, key-value map."""
    c = _Cursor(body)
    name = c.string()
    end = c.take("<I") + c.pos
    out: dict[str, str] = {}
    while c.pos < end:
        key = c.string()
        out[key] = c.string()
    return name, out


def parse_summary(data: bytes) -> Summary:
    """Parse the records of a summary section.

    Raises
    ------
    ValueError, struct.error, UnicodeDecodeError
        A malformed record.
    """
    out = Summary()
    pos, end = 0, len(data)
    while pos < end:
        opcode, size = RECORD.unpack_from(data, pos)
        body = data[pos + RECORD.size : pos + RECORD.size + size]
        if len(body) != size:
            raise ValueError("summary record runs past the section")
        pos += RECORD.size + size
        if opcode == Opcode.SCHEMA:
            sid, schema = parse_schema(body)
            out.schemas[sid] = schema
        elif opcode == Opcode.CHANNEL:
            cid, channel = parse_channel(body)
            out.channels[cid] = channel
        elif opcode == Opcode.CHUNK_INDEX:
            c = _Cursor(body)
            start, stop, offset, length = (c.take("<Q") for _ in range(4))
            c.bytes_(c.take("<I"))
            index_length = c.take("<Q")
            out.chunks.append((start, stop, offset, length, index_length))
        elif opcode == Opcode.METADATA_INDEX:
            c = _Cursor(body)
            offset, length = c.take("<Q"), c.take("<Q")
            out.metadata.append((offset, length, c.string()))
        elif opcode == Opcode.STATISTICS:
            c = _Cursor(body)
            out.message_count = c.take("<Q")
            c.pos += 2 + 4 * 4 + 16
            counts_end = c.take("<I") + c.pos
            while c.pos < counts_end:
                cid = c.take("<H")
                out.channel_counts[cid] = c.take("<Q")
    return out


__all__ = [
    "CHUNK_HEAD",
    "FOOTER",
    "FOOTER_SIZE",
    "INDEX_ENTRY",
    "MAGIC",
    "MESSAGE",
    "MESSAGE_FIXED",
    "RECORD",
    "ChunkHead",
    "_CorruptChunk",
    "Summary",
    "decompress",
    "decompress_prefix",
    "message_index",
    "parse_channel",
    "parse_chunk_head",
    "parse_metadata",
    "parse_schema",
    "parse_summary",
    "record",
    "string",
]
