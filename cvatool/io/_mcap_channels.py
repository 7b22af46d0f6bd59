"""What an MCAP file declares: schemas, channels (the contract's and others), metadata, layout.

:class:`Registry` takes every Schema, Channel and Metadata record as the
reader meets it.  A channel is one of the log's (a :class:`~cvatool.io._mcap_json.Topic`)
if its topic is a contract topic and its schema is not one of Foxglove's
well-known types; two channels on one topic are one stream.  Other channels
are listed (:meth:`Registry.other_topics`) and ignored.
"""

from __future__ import annotations

import functools
import json
from typing import Any

import numpy as np
from mcap.opcode import Opcode

from ..errors import LogError
from ._mcap_json import ChannelDecoder, Topic
from ._mcap_records import parse_channel, parse_metadata, parse_schema
from ._validate import check_contract
from .mcap import LAYOUT_NAME, META_NAME, topic_prefix

FOXGLOVE = "foxglove."
"""Schema names of Foxglove's well-known types (their channels are never the log's)."""


class Registry:
    """The schemas, channels and metadata of one file, as read so far.

    Attributes
    ----------
    metadata : dict of str to str
        The ``cvatool`` Metadata record.
    layout : list of str or None
        The column list of cvatool's ``cvatool.mcap`` record.
    synthesized : bool
        Whether that record says the log times were made up (no timestamp column).
    contract : list of Topic
        The log's streams, by index.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        self.metadata: dict[str, str] = {}
        self.layout: list[str] | None = None
        self.synthesized = False
        self.known: dict[str, None] = {}
        """Every column met so far (schemas, then messages), in order."""
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[str, str, int]] = {}
        self.topics: dict[int, Topic | None] = {}
        self.contract: list[Topic] = []
        self.counts = np.zeros(0, dtype=np.int64)

    def record(self, opcode: int, body: bytes) -> None:
        """Take a Schema, Channel or Metadata record (others are ignored)."""
        if opcode == Opcode.SCHEMA:
            sid, schema = parse_schema(body)
            self.schemas.setdefault(sid, schema)
        elif opcode == Opcode.CHANNEL:
            self.channel(*parse_channel(body))
        elif opcode == Opcode.METADATA:
            self.take_metadata(*parse_metadata(body))

    def channel(self, cid: int, info: tuple[str, str, int]) -> None:
        """Take a channel: (topic, message encoding, schema id).

        Raises
        ------
        LogError
            A contract topic whose messages are not JSON.
        """
        if cid in self.topics:
            return
        self.channels[cid] = info
        topic, encoding, sid = info
        prefix = topic_prefix(topic)
        schema = self.schemas.get(sid)
        if prefix is None or (schema is not None and schema[0].startswith(FOXGLOVE)):
            self.topics[cid] = None
            return
        if encoding != "json":
            raise LogError(
                self.path, f"channel {topic} has message encoding {encoding!r}, not 'json'"
            )
        same = [t for t in self.contract if t.topic == topic]
        if same:
            t = same[0]
        else:
            t = Topic(len(self.contract), topic, prefix)
            t.decoder = ChannelDecoder(self.path, topic, functools.partial(t.column, self.path))
            self.contract.append(t)
        self.topics[cid] = t
        if schema is not None and schema[1] == "jsonschema":
            try:
                props = json.loads(schema[2]).get("properties", {})
            except (ValueError, AttributeError, UnicodeDecodeError):
                props = {}
            if isinstance(props, dict):
                for name in props:
                    if name != "episode":
                        self.known.setdefault(t.column(self.path, name), None)

    def take_metadata(self, name: str, data: dict[str, str]) -> None:
        """Take a Metadata record (cvatool's two; others are ignored)."""
        if name == META_NAME:
            check_contract(self.path, data)
            self.metadata.update(data)
        elif name == LAYOUT_NAME:
            try:
                layout = json.loads(data.get("columns", "null"))
            except ValueError:
                layout = None
            if isinstance(layout, list) and all(isinstance(c, str) for c in layout):
                self.layout = layout
            self.synthesized = data.get("timestamps") == "synthesized"

    def count(self, channel_ids: np.ndarray) -> None:
        """Count messages by channel id (for :meth:`other_topics`)."""
        counted = np.bincount(channel_ids)
        if len(counted) > len(self.counts):
            grown = np.zeros(len(counted), dtype=np.int64)
            grown[: len(self.counts)] = self.counts
            self.counts = grown
        self.counts[: len(counted)] += counted

    def stream_of(self, channel_ids: np.ndarray) -> np.ndarray:
        """The contract stream index of each message, -1 for a message not of the log."""
        lut = np.full(max(self.topics, default=0) + 1, -1, dtype=np.int64)
        for cid, topic in self.topics.items():
            if topic is not None:
                lut[cid] = topic.index
        known = channel_ids < len(lut)  # a message on a channel never declared is not the log's
        out: np.ndarray = np.where(known, lut[np.where(known, channel_ids, 0)], -1)
        return out

    def columns(self) -> list[str]:
        """Every column of the log as known so far, in table order."""
        if self.layout is not None:
            return list(self.layout)
        names = ["episode"] if self.synthesized else ["timestamp", "episode"]
        return names + [c for c in self.known if c not in names]

    def other_topics(self) -> list[dict[str, Any]]:
        """The channels outside the contract: topic, schema, encodings, message count."""
        out = []
        for cid, t in self.topics.items():
            if t is not None:
                continue
            topic, encoding, sid = self.channels[cid]
            schema = self.schemas.get(sid)
            out.append(
                {
                    "topic": topic,
                    "schema": schema[0] if schema else "",
                    "schema_encoding": schema[1] if schema else "",
                    "message_encoding": encoding,
                    "messages": int(self.counts[cid]) if cid < len(self.counts) else 0,
                }
            )
        return sorted(out, key=lambda d: d["topic"])


__all__ = ["FOXGLOVE", "Registry"]
