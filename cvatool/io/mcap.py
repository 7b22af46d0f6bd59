"""The MCAP form of a log (``docs/contract.md`` section 2): its layout, and writing it.

Writing: one JSON message per channel and time step (``/cmd``, ``/obs/<agent>``,
``/reward``), each with an ``episode`` field and the step's ``log_time``
(``timestamp``, or ``step * 100 ms`` when the log has none), in zstd chunks;
``sequence`` is the row number.  Two Metadata records come first: ``cvatool``
holds :attr:`Log.metadata` (with ``cvatool.contract``, as in Parquet),
``cvatool.mcap`` the column order and whether the timestamps were
synthesized, so that reading gives back exactly the table.

Reading (streamed, with salvage) is in :mod:`cvatool.io._mcap_reader`: a row
is the run of consecutive messages sharing ``log_time`` and ``episode`` in
which no topic repeats, so files from other writers that follow the contract
read too.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ..contract import (
    CONTRACT_VERSION,
    NAME_RE,
    TRUTH_RE,
    Log,
    agent_columns,
    agent_names,
    input_columns,
)
from ..errors import LogError
from ._mcap_writer import BlockWriter

if TYPE_CHECKING:
    import pandas as pd

META_NAME = "cvatool"
"""Name of the Metadata record holding :attr:`Log.metadata`."""
LAYOUT_NAME = "cvatool.mcap"
"""Name of the Metadata record with ``columns`` (JSON list) and ``timestamps``."""
SALVAGED_KEY = "cvatool.salvaged_messages"
"""Metadata key that ``read(..., salvage=True)`` sets when it stopped at a cut."""
STEP_NS = 100_000_000
"""Synthesized log_time step (ns) for a log without timestamps."""
JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
CHUNK_ROWS = 4096
"""Rows per MCAP chunk (a cut loses at most the chunk it falls in)."""


def topic_prefix(topic: str) -> str | None:
    """The column prefix of a contract topic (``/cmd`` -> ``u.``), ``""`` for ``/reward``."""
    if topic == "/cmd":
        return "u."
    if topic == "/reward":
        return ""
    if topic.startswith("/obs/") and NAME_RE.match(topic[5:]):
        return f"y.{topic[5:]}."
    return None


def channel_schema(topic: str, fields: Sequence[str]) -> dict[str, Any]:
    """The JSON Schema of one channel's messages, listing its fields in column order."""
    props: dict[str, Any] = {"episode": {"type": "integer"}}
    for f in fields:
        if f == "done":
            props[f] = {"type": "boolean"}
        else:
            props[f] = {"type": ["number", "null"]}
    return {
        "$schema": JSON_SCHEMA,
        "title": f"cvatool {topic}",
        "type": "object",
        "properties": props,
        "required": ["episode", *(["done"] if "done" in fields else [])],
        "additionalProperties": False,
    }


def _channels(table: pd.DataFrame) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(topic, schema name, [(field, column)]) for every channel of ``table``."""
    cols = list(table.columns)
    out = []
    inputs = input_columns(cols)
    if inputs:
        out.append(("/cmd", "cvatool.Command", [(c[2:], c) for c in inputs]))
    for agent in agent_names(cols):
        fields = [(c.split(".", 2)[2], c) for c in agent_columns(cols, agent)]
        out.append((f"/obs/{agent}", f"cvatool.Observation.{agent}", fields))
    rew: list[tuple[str, str]] = [(c, c) for c in ("reward", "done") if c in cols]
    if rew:
        out.append(("/reward", "cvatool.Reward", rew))
    return out


def _text(path: str, name: str, values: np.ndarray) -> np.ndarray:
    """JSON text of a column's values as an object array of str.

    Shortest round-trip floats (``repr``), NaN as ``null``, bools as
    ``true``/``false``.
    """
    out = np.empty(len(values), dtype=object)
    if values.dtype == bool:
        out[:] = np.where(values, "true", "false").tolist()
        return out
    if values.dtype.kind in "iu":
        out[:] = list(map(str, values.tolist()))
        return out
    if np.isinf(values).any():
        raise LogError(path, f"column {name!r} has infinite values (JSON has no infinity)")
    out[:] = list(map(float.__repr__, values.tolist()))
    out[np.isnan(values)] = "null"
    return out


def _messages(parts: list[str], texts: list[np.ndarray]) -> list[bytes]:
    """Join ``parts[0] + texts[0] + parts[1] + ... + parts[-1]`` row by row, as UTF-8."""
    acc = parts[0] + texts[0]
    for part, text in zip(parts[1:-1], texts[1:], strict=True):
        acc = acc + part + text
    acc = acc + parts[-1]
    return "\n".join(acc.tolist()).encode().split(b"\n")


def write(log: Log, stream: IO[bytes], path: str = "<stream>") -> None:
    """Write ``log`` (already conformed) as MCAP to a binary stream.

    Raises
    ------
    LogError
        Negative timestamps, infinite values, a ``u.episode`` column
        (which would clash with the messages' ``episode`` field), or
        ``truth.*`` / ``truncated`` columns, which this form does not carry yet
        (refused rather than dropped, so that a conversion never loses data).
    """
    table = log.table
    extra = [c for c in table.columns if c == "truncated" or TRUTH_RE.match(c)]
    if extra:
        shown = ", ".join(extra[:3]) + (", ..." if len(extra) > 3 else "")
        raise LogError(path, f"the MCAP form does not carry columns {shown} yet; "
                             "write Parquet (.parquet) to keep them")
    if "u.episode" in table.columns:
        raise LogError(path, "column 'u.episode' clashes with the MCAP 'episode' field")
    n = len(table)
    synthesized = "timestamp" not in table.columns
    if synthesized:
        times = np.arange(n, dtype=np.int64) * STEP_NS
    else:
        times = table["timestamp"].to_numpy(dtype=np.int64)
        if n and times.min() < 0:
            raise LogError(path, "negative timestamps cannot be MCAP log times")
    episode = table["episode"].to_numpy(dtype=np.int64)
    writer = BlockWriter(stream, library="cvatool")
    writer.add_metadata(META_NAME, {"cvatool.contract": CONTRACT_VERSION, **log.metadata})
    writer.add_metadata(
        LAYOUT_NAME,
        {
            "columns": json.dumps(list(table.columns)),
            "timestamps": "synthesized" if synthesized else "log_time",
        },
    )
    plan = []
    for topic, schema_name, fields in _channels(table):
        schema = channel_schema(topic, [f for f, _ in fields])
        cid = writer.add_channel(topic, schema_name, json.dumps(schema).encode())
        parts = ['{"episode":'] + [f',"{f}":' for f, _ in fields] + ["}"]
        names = [c for _, c in fields]
        plan.append((cid, parts, names, [table[c].to_numpy() for c in names]))
    for start in range(0, n, CHUNK_ROWS):
        stop = min(start + CHUNK_ROWS, n)
        ep_text = _text(path, "episode", episode[start:stop])
        datas = []
        for _, parts, names, arrays in plan:
            texts = [_text(path, c, a[start:stop]) for c, a in zip(names, arrays, strict=True)]
            datas.append(_messages(parts, [ep_text, *texts]))
        writer.add_block([p[0] for p in plan], times[start:stop], start, datas)
    writer.finish()
