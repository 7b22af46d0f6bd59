"""Building a block of rows' MCAP records with Arrow (the writer's inner loop).

Per contract channel, the rows that get a message (some field observed),
their JSON text (Arrow's shortest round-trip float cast, ``-0.0`` kept; small
integers by table lookup) joined with the channel's key template; then every
message's 31-byte record header with numpy, and the records in step order,
handed to :class:`~cvatool.io._mcap_writer.BlockWriter`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ..contract import FLAG_COLUMNS
from ._mcap_records import MESSAGE, MESSAGE_FIXED
from ._mcap_writer import BlockWriter
from ._pool import POOL
from .json_text import float_text, int_text, join_text


@dataclass
class Plan:
    """One contract channel: its id and the (field, column) pairs it carries."""

    cid: int
    fields: list[tuple[str, str]]


def present(plans: list[Plan], block: dict[str, np.ndarray], rows: int) -> list[np.ndarray]:
    """Per contract channel, the rows that get a message: those with some field observed.

    A flag (``done``) is always observed.  A row with no message at all keeps
    the first channel's, so that it exists in the file.
    """
    present = []
    for plan in plans:
        empty = np.ones(rows, dtype=bool)
        for _, col in plan.fields:
            if col in FLAG_COLUMNS:
                empty[:] = False
                break
            empty &= np.isnan(block[col])
        present.append(~empty)
    if plans:
        present[0] = present[0] | ~np.logical_or.reduce(present, axis=0)
    return present


def payloads(
    path: str, plan: Plan, keep: np.ndarray, *, block: dict[str, np.ndarray], episode: np.ndarray
) -> pa.Array:
    """The JSON messages of one channel at the rows ``keep`` of a block."""
    idx = None if keep.all() else np.flatnonzero(keep)

    def pick(values: np.ndarray) -> np.ndarray:
        return values if idx is None else values[idx]

    texts = [int_text(pick(episode))]
    for _, col in plan.fields:
        values = pick(block[col])
        if col in FLAG_COLUMNS:
            texts.append(
                pc.if_else(pa.array(values, type=pa.bool_()), "true", "false", memory_pool=POOL)
            )
        else:
            texts.append(float_text(path, col, values))
    parts = ['{"episode":'] + [f',"{f}":' for f, _ in plan.fields] + ["}"]
    return join_text(parts, texts)


def write_block(
    writer: BlockWriter,
    ids: list[int],
    payloads: list[pa.Array],
    present: list[np.ndarray],
    times: np.ndarray,
    start: int,
    stop: int,
) -> None:
    """Turn a block's messages (channel by channel, present rows only) into records; write them."""
    width = len(ids)
    rows = [np.flatnonzero(p) for p in present]
    keys = np.concatenate([r * width + j for j, r in enumerate(rows)])
    order = np.argsort(keys, kind="stable")
    count = len(keys)
    if sum(p.nbytes for p in payloads) + count * MESSAGE.itemsize > 1 << 30:  # past 32-bit offsets
        payloads = [pc.cast(p, pa.large_binary(), memory_pool=POOL) for p in payloads]
    large = payloads[0].type == pa.large_binary()
    width_t = np.int64 if large else np.int32
    lengths = np.concatenate([np.diff(_offsets(p, width_t)) for p in payloads])[order]
    keys = keys[order]
    row = keys // width
    head = np.zeros(count, dtype=MESSAGE)
    head["opcode"] = 5
    head["length"] = lengths + MESSAGE_FIXED
    channel = np.asarray(ids, dtype=np.uint16)[keys % width]
    head["channel"] = channel
    head["sequence"] = ((row + start) & 0xFFFFFFFF).astype(np.uint32)
    log_time = times[start:stop][row].astype(np.uint64)
    head["log_time"] = log_time
    head["publish_time"] = log_time
    head_offsets = pa.py_buffer(np.arange(count + 1, dtype=width_t) * MESSAGE.itemsize)
    heads = pa.Array.from_buffers(payloads[0].type, count, [None, head_offsets, pa.py_buffer(head)])
    # every record is its header then its message: one take over [headers, *payloads] that
    # interleaves them puts the records' bytes in order in one buffer (Arrow concatenates the
    # chunks inside the take: two copies of the messages, where a join of headers with the
    # taken messages made three)
    pick = np.empty(2 * count, dtype=np.int64)
    pick[0::2] = np.arange(count)
    pick[1::2] = count + order
    recs = pc.take(pa.chunked_array([heads, *payloads]), pick, memory_pool=POOL)
    recs = recs.chunk(0) if recs.num_chunks == 1 else recs.combine_chunks(memory_pool=POOL)
    rec_offsets = _offsets(recs, width_t)[0::2]
    step_starts = np.searchsorted(row, np.arange(stop - start + 1), side="left")
    writer.add_steps(recs.buffers()[2], rec_offsets, channel, log_time, step_starts)


def _offsets(arr: pa.Array, width: type) -> np.ndarray:
    """The value offsets of a (large_)binary array, as numpy."""
    raw: np.ndarray = np.frombuffer(arr.buffers()[1], dtype=width)
    return raw[arr.offset : arr.offset + len(arr) + 1]


__all__ = ["Plan", "payloads", "present", "write_block"]
