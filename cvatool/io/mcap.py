"""The MCAP form of a log (``docs/contract.md`` section 2): its layout, and writing it.

Writing: JSON messages on one channel per stream (``/cmd``, ``/obs/<agent>``,
``/reward``, ``/truth/<object>``), each with an ``episode`` field and the
step's ``log_time`` (``timestamp``, or ``step * 100 ms`` when the log has
none), ``sequence`` the row number.  A step writes no message on a channel
whose fields are all not observed (NaN) at that step, except that every step
keeps at least one message, so that the row exists; a reader fills the
missing fields with "not observed", which is what they were.

Two Metadata records come first: ``cvatool`` holds :attr:`Log.metadata`
(with ``cvatool.contract``, as in Parquet), ``cvatool.mcap`` the column order
and whether the timestamps were synthesized, so that reading gives back
exactly the table.  The file is indexed (see :mod:`cvatool.io._mcap_writer`):
chunks of at most :data:`CHUNK_STEPS` steps, each with its message indexes,
and a full summary, so that Foxglove (``@mcap/core``) and the ``mcap``
package's seeking reader read every message.

Other channels (camera images, scene annotations, transforms) are added with
:class:`ExtraChannel`: their own schema, encoding and one optional message per
step.  cvatool's reader lists them and ignores them.

Reading (streamed, ordered by log time, with salvage) is in
:mod:`cvatool.io._mcap_reader`.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import IO, Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from .. import __version__
from ..contract import (
    CONTRACT_KEY,
    CONTRACT_VERSION,
    FLAG_COLUMNS,
    NAME_RE,
    TRUTH_RE,
    Log,
    agent_columns,
    agent_names,
    input_columns,
)
from ..errors import LogError
from . import _mcap_build as build
from ._mcap_build import Plan
from ._mcap_writer import CHUNK_BYTES, CHUNK_STEPS, BlockWriter
from ._pool import POOL
from ._threads import map_all

META_NAME = "cvatool"
"""Name of the Metadata record holding :attr:`Log.metadata`."""
LAYOUT_NAME = "cvatool.mcap"
"""Name of the Metadata record with ``columns`` (JSON list) and ``timestamps``."""
SALVAGED_KEY = "cvatool.salvaged_messages"
"""Metadata key that ``read(..., salvage=True)`` sets when it stopped at a cut."""
STEP_NS = 100_000_000
"""Synthesized log_time step (ns) for a log without timestamps."""
JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
BLOCK_ROWS = 64 * CHUNK_STEPS
"""Rows turned into messages at a time (memory stays bounded by a block)."""
REWARD_FIELDS = ("reward", "done", "truncated")
"""The fields of ``/reward``, in column order."""

__all__ = [
    "CHUNK_BYTES",
    "CHUNK_STEPS",
    "LAYOUT_NAME",
    "META_NAME",
    "SALVAGED_KEY",
    "ExtraChannel",
    "channel_schema",
    "topic_prefix",
    "write",
]


def topic_prefix(topic: str) -> str | None:
    """The column prefix of a contract topic (``/cmd`` -> ``u.``), ``""`` for ``/reward``.

    None for a topic that is not part of the contract (the reader ignores it).
    """
    if topic == "/cmd":
        return "u."
    if topic == "/reward":
        return ""
    for head, prefix in (("/obs/", "y."), ("/truth/", "truth.")):
        if topic.startswith(head) and NAME_RE.match(topic[len(head) :]):
            return f"{prefix}{topic[len(head) :]}."
    return None


def channel_schema(topic: str, fields: Sequence[str]) -> dict[str, Any]:
    """The JSON Schema of one channel's messages, listing its fields in column order."""
    props: dict[str, Any] = {"episode": {"type": "integer"}}
    for f in fields:
        if topic == "/reward" and f in FLAG_COLUMNS:
            props[f] = {"type": "boolean"}
        else:
            props[f] = {"type": ["number", "null"]}
    flags = [f for f in fields if topic == "/reward" and f in FLAG_COLUMNS]
    return {
        "$schema": JSON_SCHEMA,
        "title": f"cvatool {topic}",
        "type": "object",
        "properties": props,
        "required": ["episode", *flags],
        "additionalProperties": False,
    }


@dataclass(frozen=True)
class ExtraChannel:
    """A channel beyond the contract's, written beside a log's own (e.g. Foxglove topics).

    Each step (row) of the log gets at most one message on the channel, at the
    step's log time.  cvatool's reader lists such topics and ignores them.

    Attributes
    ----------
    topic : str
        E.g. ``/camera/learner``, ``/scene``, ``/tf``; not a contract topic
        (``/cmd``, ``/reward``, ``/obs/*``, ``/truth/*``).
    schema_name : str
        E.g. ``foxglove.CompressedImage``, the name Foxglove recognises.
    schema_data : bytes
        The schema itself (for ``jsonschema``, the JSON Schema document).
    messages : sequence of (bytes or None), or callable
        One entry per row, ``None`` for no message at that step; or a function
        ``messages(start, stop)`` returning the entries of rows
        ``start .. stop - 1`` (called block by block, in order, so messages
        can be rendered as they are written), as a sequence or as a binary
        ``pyarrow.Array`` (null = none).  It runs in a thread of its own, one
        block ahead of the writing (the extra channels of a block in order,
        while the previous block's records are built and compressed).
    schema_encoding : str, default "jsonschema"
    message_encoding : str, default "json"

    Examples
    --------
    >>> import json
    >>> def scene(start, stop):
    ...     return [json.dumps({"step": i}).encode() for i in range(start, stop)]
    >>> extra = ExtraChannel("/scene", "foxglove.SceneUpdate", b"{}", messages=scene)
    >>> extra.block(0, 2, "x").to_pylist()
    [b'{"step": 0}', b'{"step": 1}']
    """

    topic: str
    schema_name: str
    schema_data: bytes
    messages: Sequence[bytes | None] | Callable[[int, int], Sequence[bytes | None] | pa.Array]
    schema_encoding: str = "jsonschema"
    message_encoding: str = "json"

    def block(self, start: int, stop: int, path: str) -> pa.Array:
        """The messages of rows ``start .. stop - 1`` as a binary array (null = none)."""
        if callable(self.messages):
            got = self.messages(start, stop)
        else:
            got = self.messages[start:stop]
        if isinstance(got, pa.Array):
            if not (pa.types.is_binary(got.type) or pa.types.is_string(got.type)):
                raise ValueError(f"{self.topic}: messages must be binary, got {got.type}")
            arr = pc.cast(got, pa.binary(), memory_pool=POOL)
        else:
            entries = list(got)
            if not all(m is None or isinstance(m, bytes | bytearray | memoryview) for m in entries):
                raise ValueError(f"{self.topic}: messages must be bytes or None")
            arr = pa.array(entries, type=pa.binary())
        if len(arr) != stop - start:
            raise ValueError(
                f"{self.topic}: got {len(arr)} messages for rows {start}..{stop - 1}, "
                "expected one entry (bytes or None) per row"
            )
        return arr


def _call(job: Callable[[], pa.Array]) -> pa.Array:
    return job()


def _channels(columns: Sequence[str]) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(topic, schema name, [(field, column)]) for every contract channel of a table."""
    cols = list(columns)
    out = []
    inputs = input_columns(cols)
    if inputs:
        out.append(("/cmd", "cvatool.Command", [(c[2:], c) for c in inputs]))
    for agent in agent_names(cols):
        fields = [(c.split(".", 2)[2], c) for c in agent_columns(cols, agent)]
        out.append((f"/obs/{agent}", f"cvatool.Observation.{agent}", fields))
    rew = [(c, c) for c in REWARD_FIELDS if c in cols]
    if rew:
        out.append(("/reward", "cvatool.Reward", rew))
    objects: dict[str, list[tuple[str, str]]] = {}
    for c in cols:
        m = TRUTH_RE.match(c)
        if m:
            objects.setdefault(m.group(1), []).append((m.group(2), c))
    for obj, fields in objects.items():
        out.append((f"/truth/{obj}", f"cvatool.Truth.{obj}", fields))
    return out


def write(
    log: Log,
    stream: IO[bytes],
    path: str = "<stream>",
    extra_channels: Sequence[ExtraChannel] = (),
    *,
    chunk_steps: int = CHUNK_STEPS,
    chunk_bytes: int = CHUNK_BYTES,
) -> None:
    """Write ``log`` (already conformed) as an indexed MCAP file to a binary stream.

    Parameters
    ----------
    log : Log
        A conformed contract log.
    stream : binary file object
        Where to write (need not be seekable).
    path : str
        The target, for messages.
    extra_channels : sequence of ExtraChannel
        Channels written beside the contract's, e.g. Foxglove topics.
    chunk_steps, chunk_bytes : int
        Chunk limits: a cut at any byte loses at most ``chunk_steps`` steps
        (or ``chunk_bytes`` of records) of what was written before it.

    Raises
    ------
    LogError
        Negative timestamps, infinite values, or a column named ``episode``
        inside a channel (it would clash with the messages' ``episode`` field).
    ValueError
        An extra channel on a contract topic, two channels on one topic, or
        messages that are not one ``bytes``/``None`` entry per row.
    """
    table = log.table
    columns = [str(c) for c in table.columns]
    plan_spec = _channels(columns)
    for _, _, fields in plan_spec:
        for field, col in fields:
            if field == "episode":
                raise LogError(path, f"column {col!r} clashes with the MCAP 'episode' field")
    topics = {t for t, _, _ in plan_spec}
    for extra in extra_channels:
        if topic_prefix(extra.topic) is not None:
            raise ValueError(f"extra channel {extra.topic!r} is a contract topic")
        if extra.topic in topics:
            raise ValueError(f"two channels on topic {extra.topic!r}")
        topics.add(extra.topic)
    n = len(table)
    synthesized = "timestamp" not in table.columns
    if synthesized:
        times = np.arange(n, dtype=np.int64) * STEP_NS
    else:
        times = table["timestamp"].to_numpy(dtype=np.int64)
        if n and times.min() < 0:
            raise LogError(path, "negative timestamps cannot be MCAP log times")
    episode = table["episode"].to_numpy(dtype=np.int64)
    writer = BlockWriter(
        stream, library=f"cvatool {__version__}", chunk_steps=chunk_steps, chunk_bytes=chunk_bytes
    )
    writer.add_metadata(META_NAME, {CONTRACT_KEY: CONTRACT_VERSION, **log.metadata})
    writer.add_metadata(
        LAYOUT_NAME,
        {
            "columns": json.dumps(columns),
            "timestamps": "synthesized" if synthesized else "log_time",
        },
    )
    plans: list[Plan] = []
    for topic, schema_name, fields in plan_spec:
        schema = channel_schema(topic, [f for f, _ in fields])
        cid = writer.add_channel(topic, schema_name, json.dumps(schema).encode())
        plans.append(Plan(cid, fields))
    extra_ids = [
        writer.add_channel(
            e.topic,
            e.schema_name,
            e.schema_data,
            schema_encoding=e.schema_encoding,
            message_encoding=e.message_encoding,
        )
        for e in extra_channels
    ]
    arrays = {c: table[c].to_numpy() for c in columns}
    step = max(chunk_steps, 1) * 64
    blocks = [(a, min(a + step, n)) for a in range(0, n, step)]

    def extras(start: int, stop: int) -> list[pa.Array]:
        return [e.block(start, stop, path) for e in extra_channels]

    # the extra channels of the next block are made in their own thread while this block's
    # contract channels are built and its records compressed in the pool: a long extra
    # channel (Foxglove's, a few us a row) then costs little more wall time than none
    ahead = ThreadPoolExecutor(1, thread_name_prefix="cvatool-extra") if extra_channels else None
    pending: Future[list[pa.Array]] | None = None
    try:
        if ahead is not None and blocks:
            pending = ahead.submit(extras, *blocks[0])
        for k, (start, stop) in enumerate(blocks):
            block = {c: a[start:stop] for c, a in arrays.items()}
            present = build.present(plans, block, stop - start)
            # channel by channel, two at a time (Arrow's casts and joins let go of the GIL)
            make = functools.partial(build.payloads, path, block=block, episode=episode[start:stop])
            jobs = [functools.partial(make, p, q) for p, q in zip(plans, present, strict=True)]
            payloads = map_all(_call, jobs) if len(jobs) > 1 else [job() for job in jobs]
            done: list[pa.Array] = []
            if pending is not None and ahead is not None:
                done, pending = pending.result(), None
                if k + 1 < len(blocks):
                    pending = ahead.submit(extras, *blocks[k + 1])
            for arr in done:
                keep = np.asarray(arr.is_valid())
                payloads.append(arr if keep.all() else pc.filter(arr, keep, memory_pool=POOL))
                present.append(keep)
            build.write_block(
                writer, [p.cid for p in plans] + extra_ids, payloads, present, times, start, stop
            )
    finally:
        if pending is not None:  # an error: let the next block's work end before leaving
            wait([pending])
        if ahead is not None:
            ahead.shutdown(wait=True)
    writer.finish()
