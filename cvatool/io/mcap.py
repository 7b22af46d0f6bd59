"""The MCAP form of a log (``CONTRACT.md`` section 2): read, stream, salvage, write.

Writing: one JSON message per channel and time step (``/cmd``, ``/obs/<agent>``,
``/reward``), each with an ``episode`` field and the step's ``log_time``
(``timestamp``, or ``step * 100 ms`` when the log has none), in zstd chunks;
``sequence`` is the row number.  Two Metadata records come first: ``cvatool``
holds :attr:`Log.metadata` (with ``cvatool.contract``, as in Parquet),
``cvatool.mcap`` the column order and whether the timestamps were
synthesized, so that reading gives back exactly the table.

Reading iterates the raw records with the plain stream reader (the ``mcap``
package has no JSON decoder) and decodes message data with :func:`json.loads`.
A row is the run of consecutive messages sharing ``log_time`` and ``episode``
in which no topic repeats.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import IO, Any

import numpy as np
import pandas as pd
from mcap.writer import CompressionType, Writer

from ..contract import CONTRACT_VERSION, NAME_RE, Log, agent_columns, agent_names, input_columns
from ..errors import LogError

META_NAME = "cvatool"
"""Name of the Metadata record holding :attr:`Log.metadata`."""
LAYOUT_NAME = "cvatool.mcap"
"""Name of the Metadata record with ``columns`` (JSON list) and ``timestamps``."""
SALVAGED_KEY = "cvatool.salvaged_messages"
"""Metadata key that ``read(..., salvage=True)`` sets when it stopped at a cut."""
STEP_NS = 100_000_000
"""Synthesized log_time step (ns) for a log without timestamps."""
JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_BLOCK = 65536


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
    """JSON text of a column's values: shortest round-trip floats, NaN as null."""
    if values.dtype == bool:
        return np.where(values, "true", "false")
    if values.dtype.kind in "iu":
        return values.astype(str)
    if np.isinf(values).any():
        raise LogError(path, f"column {name!r} has infinite values (JSON has no infinity)")
    return np.where(np.isnan(values), "null", values.astype(str))


def write(log: Log, stream: IO[bytes], path: str = "<stream>") -> None:
    """Write ``log`` (already conformed) as MCAP to a binary stream.

    Raises
    ------
    LogError
        Negative timestamps, infinite values, or a ``u.episode`` column
        (which would clash with the messages' ``episode`` field).
    """
    table = log.table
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
    writer = Writer(stream, compression=CompressionType.ZSTD)
    writer.start(profile="", library="cvatool")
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
        sid = writer.register_schema(schema_name, "jsonschema", json.dumps(schema).encode())
        cid = writer.register_channel(topic, "json", sid)
        template = "{" + ",".join(['"episode":%s'] + [f'"{f}":%s' for f, _ in fields]) + "}"
        plan.append((cid, template, [c for _, c in fields]))
    for start in range(0, n, _BLOCK):
        stop = min(start + _BLOCK, n)
        ep_text = episode[start:stop].astype(str)
        datas = []
        for cid, template, cols in plan:
            texts = [_text(path, c, table[c].to_numpy()[start:stop]) for c in cols]
            joined = "\n".join([template % row for row in zip(ep_text, *texts, strict=True)])
            datas.append((cid, joined.encode().split(b"\n")))
        for i, t in enumerate(times[start:stop].tolist()):
            row = start + i
            for cid, data in datas:
                writer.add_message(
                    cid, log_time=t, data=data[i], publish_time=t, sequence=row & 0xFFFFFFFF
                )
    writer.finish()
