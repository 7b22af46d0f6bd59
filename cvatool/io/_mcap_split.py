"""Splitting chunks into messages, many chunks at once, and gathering their payloads with Arrow.

:func:`split` joins the uncompressed records of a batch of pieces and locates
every message: from the chunks' MessageIndex entries with numpy, checked to
tile each chunk exactly (opcode, channel, log time and length of every
record), or, for a chunk whose index is missing or disagrees, record by
record.  :meth:`Batch.payloads` then gathers the payloads of some messages
into one contiguous large_binary array: one Arrow slice when the records tile
the buffer, else a view array cast by Arrow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from mcap.opcode import Opcode

from ._mcap_records import INDEX_ENTRY, MESSAGE, MESSAGE_FIXED, RECORD, _CorruptChunk, decompress
from ._mcap_source import OnRecord, Piece, _Cut, scan
from ._threads import map_all

SCAN_BELOW = 256
"""Batches of fewer messages are split record by record (numpy's fixed cost is higher)."""


@dataclass
class Batch:
    """The messages of some pieces, in file order, over one joined buffer."""

    data: bytes | memoryview
    start: np.ndarray
    """Payload start of each message in ``data``."""
    size: np.ndarray
    channel: np.ndarray
    log_time: np.ndarray
    partial: np.ndarray
    tiled: bool
    """Whether the message records tile ``data`` exactly (then one slice gives payloads)."""

    def payloads(self, sel: np.ndarray) -> pa.Array:
        """The payloads of the messages ``sel`` (indices, in order), as large_binary."""
        return _gather(pa.py_buffer(self.data), self.start[sel], self.size[sel])


@dataclass
class _Located:
    start: np.ndarray
    size: np.ndarray
    channel: np.ndarray
    log_time: np.ndarray
    piece: np.ndarray
    good: np.ndarray
    """Per piece: whether its records tile it exactly as its index says."""


def _locate(pieces: list[Piece], raw: np.ndarray, bases: np.ndarray) -> _Located:
    """Locate the messages of indexed chunks (joined in ``raw`` at ``bases``) all at once.

    Only the entries' offsets are used: a chunk is good if the records at its
    indexed offsets, in order, are Message records that start at 0 and follow
    each other without a gap to the chunk's end, which is exactly what reading
    it record by record would find.  Channel and log time come from the
    records themselves.
    """
    blobs, owner = [], []
    for k, p in enumerate(pieces):
        assert p.index is not None
        for _, blob in p.index:
            blobs.append(blob)
            owner.append(k)
    entries = np.frombuffer(b"".join(blobs), dtype=INDEX_ENTRY)
    if not len(entries):
        z = np.zeros(0, dtype=np.int64)
        return _Located(z, z, z, z.astype(np.uint64), z, np.zeros(len(pieces), dtype=bool))
    counts = np.array([len(b) for b in blobs], dtype=np.int64) // INDEX_ENTRY.itemsize
    piece = np.repeat(np.asarray(owner, dtype=np.int64), counts)
    sizes = np.diff(bases)
    span = int(sizes.max()) + 1
    local = np.minimum(entries["offset"], sizes[piece]).astype(np.int64)  # garbage stays inside
    # by piece, then offset (each piece's entries are one sorted run per channel: a merge)
    key = np.sort(piece * span + local, kind="stable")
    piece, local = np.divmod(key, span)
    off = local + bases[piece]
    fits = local + MESSAGE.itemsize <= sizes[piece]
    heads = _heads(raw, np.where(fits, off, 0))  # (a record that does not fit fails below)
    opcode, channel, stamp = heads["opcode"], heads["channel"], heads["log_time"]
    length = heads["length"].astype(np.int64)
    nxt = np.empty_like(off)
    nxt[:-1] = off[1:]
    last = np.r_[piece[1:] != piece[:-1], True]
    nxt[last] = bases[1:][piece[last]]
    ok = (
        fits
        & (opcode == Opcode.MESSAGE)
        & (length >= MESSAGE_FIXED)
        & (off + RECORD.size + length == nxt)
    )
    first = np.r_[True, piece[1:] != piece[:-1]]
    ok[first] &= off[first] == bases[piece[first]]
    good = np.bincount(piece, minlength=len(pieces)) > 0
    good[piece[~ok]] = False
    return _Located(
        off + MESSAGE.itemsize, length - MESSAGE_FIXED, channel.astype(np.int64), stamp, piece, good
    )


def _heads(raw: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The Message headers (:data:`MESSAGE`) of the records starting at byte offsets ``at``."""
    count = len(raw) - MESSAGE.itemsize + 1
    if count <= 0:
        return np.zeros(len(at), dtype=MESSAGE)
    # every byte position read as a 31-byte item (an overlapping view), then one gather
    item = np.dtype((np.void, MESSAGE.itemsize))
    items = np.ndarray((count,), dtype=item, buffer=raw, strides=(1,))
    heads: np.ndarray = items[at].view(MESSAGE)
    return heads


def _split_each(pieces: list[Piece], on_record: OnRecord) -> _Cut | None:
    """Locate the messages of each piece, checked by its index where it has one, else scanned.

    Stops at the first piece that turns out corrupt and returns its cut
    (``pieces`` is shortened to those before it); None if all are sound.
    """
    todo = [p for p in pieces if p.start is None and p.index is not None]
    if todo:
        bases = np.cumsum([0] + [len(p.buf) for p in todo])
        found = _locate(todo, np.frombuffer(b"".join([p.buf for p in todo]), np.uint8), bases)
        bounds = np.searchsorted(found.piece, np.arange(len(todo) + 1))
        for k, p in enumerate(todo):
            if found.good[k]:
                a, b = int(bounds[k]), int(bounds[k + 1])
                p.start = found.start[a:b] - bases[k]
                p.size = found.size[a:b]
                p.channel = found.channel[a:b]
                p.log_time = found.log_time[a:b]
                p.tiled = True
    for k, p in enumerate(pieces):
        if p.start is None:
            try:
                scan(p, on_record)
            except _Cut as cut:
                del pieces[k:]
                return cut
    return None


def _unpack_one(piece: Piece) -> bytes | _CorruptChunk:
    assert piece.packed is not None
    try:
        return decompress(*piece.packed)
    except _CorruptChunk as err:
        return err


def unpack(pieces: list[Piece]) -> _Cut | None:
    """Decompress the pieces still compressed (two at a time: zstd lets go of the GIL).

    Stops at the first corrupt chunk: ``pieces`` is shortened to those before
    it and its cut returned; None if all are sound.
    """
    todo = [p for p in pieces if p.packed is not None]
    if not todo:
        return None
    results = map_all(_unpack_one, todo) if len(todo) > 1 else map(_unpack_one, todo)
    for p, out in zip(todo, list(results), strict=True):
        if isinstance(out, _CorruptChunk):
            del pieces[pieces.index(p) :]
            return _Cut("corrupt", p.at, p.start_time)
        p.buf, p.packed = out, None
    return None


class Scratch:
    """One buffer a reader reuses to join each batch's chunks (batches are decoded one at a time).

    A fresh ``bytes`` per batch (32 MiB and more) is mapped anew by the
    allocator every time, and faulting its pages in costs more than the copy.
    Nothing decoded from a batch refers to its buffer (payloads are copied
    out), so the next batch may overwrite it.
    """

    def __init__(self) -> None:
        self.buf = bytearray()

    def join(self, parts: list[bytes]) -> memoryview:
        """``b"".join(parts)``, in the reused buffer (valid until the next call)."""
        total = sum(len(p) for p in parts)
        if len(self.buf) < total:
            self.buf = bytearray(total + total // 4)  # (later batches are about as big)
        out = memoryview(self.buf)
        pos = 0
        for p in parts:
            out[pos : pos + len(p)] = p
            pos += len(p)
        return out[:total]


def split(
    pieces: list[Piece], on_record: OnRecord, scratch: Scratch | None = None
) -> tuple[Batch, _Cut | None]:
    """The messages of ``pieces``, and the cut at the first corrupt one (None if all are sound).

    With ``scratch``, the chunks are joined in its buffer: the batch is then
    valid until its next use.
    """
    damaged = unpack(pieces)
    total = sum(len(b) for p in pieces for _, b in (p.index or []))
    if total < SCAN_BELOW * INDEX_ENTRY.itemsize:  # a few messages: the loop is quicker
        for p in pieces:
            p.index = None
    if pieces and all(p.index is not None and p.start is None for p in pieces):
        bases = np.cumsum([0] + [len(p.buf) for p in pieces])
        bufs = [p.buf for p in pieces]
        data: bytes | memoryview = (
            bufs[0] if len(bufs) == 1 else b"".join(bufs) if scratch is None else scratch.join(bufs)
        )
        found = _locate(pieces, np.frombuffer(data, dtype=np.uint8), bases)
        if found.good.all():
            batch = Batch(
                data,
                found.start,
                found.size,
                found.channel,
                found.log_time,
                np.zeros(len(found.start), dtype=bool),
                tiled=True,
            )
            return batch, damaged
    cut = _split_each(pieces, on_record) or damaged
    bases = np.cumsum([0] + [len(p.buf) for p in pieces])
    data = pieces[0].buf if len(pieces) == 1 else b"".join([p.buf for p in pieces])
    parts = [_arrays(p) for p in pieces]
    if not parts:
        z = np.zeros(0, dtype=np.int64)
        return Batch(b"", z, z, z, z.astype(np.uint64), z > 0, tiled=False), cut
    batch = Batch(
        data,
        np.concatenate([a[0] + b for a, b in zip(parts, bases.tolist(), strict=False)]),
        np.concatenate([a[1] for a in parts]),
        np.concatenate([a[2] for a in parts]),
        np.concatenate([a[3] for a in parts]),
        np.concatenate([np.full(len(a[0]), p.partial) for a, p in zip(parts, pieces, strict=True)]),
        tiled=all(p.tiled for p in pieces),
    )
    return batch, cut


def _arrays(p: Piece) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    assert p.start is not None and p.size is not None
    assert p.channel is not None and p.log_time is not None
    return p.start, p.size, p.channel, p.log_time


_VIEW = np.dtype([("size", "<i4"), ("prefix", "V4"), ("buffer", "<i4"), ("offset", "<i4")])
"""Arrow's binary_view layout for a value over 12 bytes (shorter ones are inline)."""


def _overlapping(raw: np.ndarray, width: int) -> np.ndarray:
    """Every byte position of ``raw`` read as a ``width``-byte item (no copy)."""
    count = max(len(raw) - width + 1, 0)
    return np.ndarray((count,), dtype=np.dtype((np.void, width)), buffer=raw, strides=(1,))


def _gather(buf: pa.Buffer, starts: np.ndarray, sizes: np.ndarray) -> pa.Array:
    """The byte ranges of ``buf`` as one contiguous large_binary array (one Arrow copy).

    Through Arrow's view layout: per value 16 bytes, the size, then the bytes
    themselves if at most 12, else a 4-byte prefix, the buffer index and the
    offset (int32, so ``buf`` under 2 GiB).
    """
    n = len(starts)
    if n and int((starts + sizes).max()) >= 2**31:  # beyond int32 offsets: one by one
        data = buf.to_pybytes()
        spans = zip(starts.tolist(), sizes.tolist(), strict=True)
        return pa.array([data[s : s + z] for s, z in spans], type=pa.large_binary())
    raw = np.frombuffer(buf, dtype=np.uint8)
    views = np.zeros(n, dtype=_VIEW)
    views["size"] = sizes
    long = sizes > 12
    if len(raw) >= 4 and long.any():
        views["prefix"][long] = _overlapping(raw, 4)[starts[long]]
        views["offset"][long] = starts[long]
    short = np.flatnonzero(~long)
    if len(short):  # inline: the bytes themselves, zero-padded to 12
        inline = views.view(np.uint8).reshape(n, 16)
        pad = np.concatenate([raw, np.zeros(12, dtype=np.uint8)])
        got = _overlapping(pad, 12)[starts[short]].view(np.uint8).reshape(-1, 12)
        inline[short, 4:] = np.where(np.arange(12) < sizes[short, None], got, 0)
    arr = pa.Array.from_buffers(pa.binary_view(), n, [None, pa.py_buffer(views), buf])
    return arr.cast(pa.large_binary())


__all__ = ["SCAN_BELOW", "Batch", "Scratch", "split"]
