"""Reading the MCAP form of a log, streamed chunk by chunk, with optional salvage."""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Sequence
from typing import IO, Any

import numpy as np
import pandas as pd
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ..contract import NAME_RE
from ..errors import LogError
from ._select import resolve_globs
from ._validate import RowChecker, check_names, conform
from .mcap import LAYOUT_NAME, META_NAME, SALVAGED_KEY, topic_prefix

_NUMBER_TYPES = frozenset({float, int, type(None)})


class _Topic:
    """A contract channel: its topic, column prefix and field -> column cache."""

    def __init__(self, topic: str, prefix: str) -> None:
        self.topic = topic
        self.prefix = prefix
        self.columns: dict[str, str] = {}

    def column(self, path: str, field: str) -> str:
        col = self.columns.get(field)
        if col is None:
            if self.prefix == "":
                if field not in ("reward", "done"):
                    raise LogError(path, f"unexpected field {field!r} on /reward")
            elif not NAME_RE.match(field):
                raise LogError(path, f"bad field name {field!r} on {self.topic}")
            col = self.columns[field] = self.prefix + field
        return col


class McapLogReader:
    """One pass over an MCAP log, yielding contract DataFrames.

    Parameters
    ----------
    path : str
        The log, for messages.
    stream : binary file object
        The MCAP bytes, at the start.
    globs : sequence of str, optional
        Column globs to keep (special columns always kept).
    salvage : bool
        Stop quietly at a cut or corruption instead of raising; then
        :attr:`salvaged` is the number of messages recovered.

    Attributes
    ----------
    metadata : dict of str to str
        The ``cvatool`` Metadata record (complete once iteration ends).
    salvaged : int or None
        Messages recovered before a cut, or None if the file was whole.
    """

    def __init__(
        self, path: str, stream: IO[bytes], globs: Sequence[str] | None, salvage: bool
    ) -> None:
        self.path = path
        self.stream = stream
        self.globs = globs
        self.salvage = salvage
        self.metadata: dict[str, str] = {}
        self.salvaged: int | None = None
        self._layout: list[str] | None = None
        self._synthesized = False
        self._known: dict[str, None] = {}  # every column, in order
        self._keep: set[str] | None = None
        self._topics: dict[int, _Topic | None] = {}
        self._schemas: dict[int, Schema] = {}
        self._foreign: list[str] = []
        self._dropped = 0
        self._reset_block()

    def _reset_block(self) -> None:
        self._times: list[int] = []
        self._episodes: list[int] = []
        self._values: dict[str, tuple[list[int], list[Any]]] = {}
        self._row_topics: set[str] = set()
        self._row_messages = 0
        self._kept_messages = 0

    def _fail_cut(self, err: Exception, messages: int) -> None:
        what = "truncated" if isinstance(err, EndOfFile | EOFError | struct.error) else "corrupt"
        raise LogError(
            self.path, f"{what} MCAP file after {messages} messages (--salvage reads them)"
        )

    def _channel(self, ch: Channel) -> None:
        prefix = topic_prefix(ch.topic)
        if prefix is None:
            self._topics[ch.id] = None
            self._foreign.append(ch.topic)
            return
        if ch.message_encoding != "json":
            raise LogError(
                self.path,
                f"channel {ch.topic} has message encoding {ch.message_encoding!r}, not 'json'",
            )
        topic = _Topic(ch.topic, prefix)
        self._topics[ch.id] = topic
        schema = self._schemas.get(ch.schema_id)
        if self._layout is None and schema is not None and schema.encoding == "jsonschema":
            try:
                props = json.loads(schema.data).get("properties", {})
            except (ValueError, AttributeError):
                props = {}
            for field in props:
                if field != "episode":
                    self._known.setdefault(topic.column(self.path, field), None)

    def chunks(self, chunk_rows: int) -> Iterator[pd.DataFrame]:
        """Yield conformed, checked DataFrames of about ``chunk_rows`` rows."""
        checker = RowChecker(self.path)
        reader = StreamReader(self.stream, validate_crcs=True)
        records = reader.records
        messages = 0
        cur_time: int | None = None
        cur_episode = 0
        path = self.path
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as err:  # the library's own failure: a cut or corrupt file
                if not self.salvage:
                    self._fail_cut(err, messages)
                self._drop_partial_row()
                self.salvaged = messages - self._dropped
                break
            if isinstance(rec, Message):
                topic = self._topics.get(rec.channel_id)
                if topic is None:
                    continue
                try:
                    doc = json.loads(rec.data)
                except ValueError as err:
                    raise LogError(path, f"message on {topic.topic} is not valid JSON") from err
                if not isinstance(doc, dict):
                    raise LogError(path, f"message on {topic.topic} is not a JSON object")
                episode = doc.pop("episode", 0)
                if type(episode) is not int:
                    raise LogError(path, f"message on {topic.topic}: episode is not an integer")
                if (
                    cur_time is None
                    or rec.log_time != cur_time
                    or episode != cur_episode
                    or topic.topic in self._row_topics
                ):
                    if len(self._times) >= chunk_rows:
                        yield self._flush(checker)
                    cur_time, cur_episode = rec.log_time, episode
                    self._times.append(cur_time)
                    self._episodes.append(episode)
                    self._row_topics = set()
                    self._kept_messages += self._row_messages
                    self._row_messages = 0
                self._row_topics.add(topic.topic)
                self._row_messages += 1
                messages += 1
                row = len(self._times) - 1
                for field, value in doc.items():
                    col = topic.column(path, field)
                    slot = self._values.get(col)
                    if slot is None:
                        slot = self._values[col] = ([], [])
                        self._known.setdefault(col, None)
                    slot[0].append(row)
                    slot[1].append(value)
            elif isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                if rec.id not in self._topics:
                    self._channel(rec)
            elif isinstance(rec, Metadata):
                self._metadata(rec)
        if not any(t is not None for t in self._topics.values()):
            seen = ", ".join(sorted(set(self._foreign))[:5]) or "none"
            raise LogError(
                path,
                f"not a cvatool log: no /cmd, /obs/<agent> or /reward channel (channels: {seen})",
            )
        if self._times:
            yield self._flush(checker)
        checker.finish()

    def _drop_partial_row(self) -> None:
        """At a cut, forget the last row if it lacks some channel (it was cut mid-step)."""
        channels = sum(t is not None for t in self._topics.values())
        if self._times and len(self._row_topics) < channels:
            row = len(self._times) - 1
            self._times.pop()
            self._episodes.pop()
            for rows, values in self._values.values():
                while rows and rows[-1] == row:
                    rows.pop()
                    values.pop()
            self._dropped = self._row_messages
            self._row_messages = 0

    def _metadata(self, rec: Metadata) -> None:
        if rec.name == META_NAME:
            self.metadata.update(rec.metadata)
        elif rec.name == LAYOUT_NAME:
            try:
                layout = json.loads(rec.metadata.get("columns", "null"))
            except ValueError:
                layout = None
            if isinstance(layout, list) and all(isinstance(c, str) for c in layout):
                self._layout = layout
            self._synthesized = rec.metadata.get("timestamps") == "synthesized"

    def columns(self) -> list[str]:
        """Every column of the log as known so far, in table order."""
        if self._layout is not None:
            return list(self._layout)
        names = ["episode"] if self._synthesized else ["timestamp", "episode"]
        return names + [c for c in self._known if c not in names]

    def _flush(self, checker: RowChecker) -> pd.DataFrame:
        names = self.columns()
        if self._keep is None:
            check_names(self.path, names)
            self._keep = set(resolve_globs(self.path, names, self.globs))
        n = len(self._times)
        data: dict[str, np.ndarray] = {}
        for name in names:
            if name not in self._keep:
                continue
            if name == "timestamp":
                if self._synthesized:
                    continue
                data[name] = _int64(self.path, name, self._times)
            elif name == "episode":
                data[name] = _int64(self.path, name, self._episodes)
            else:
                data[name] = self._column(name, n)
        extra = [c for c in self._values if c not in names]
        if extra:
            raise LogError(self.path, f"column {extra[0]!r} is not in the file's column list")
        self._reset_block()
        frame = conform(self.path, pd.DataFrame(data, copy=False))
        checker.check(frame)
        return frame

    def _column(self, name: str, n: int) -> np.ndarray:
        rows, values = self._values.get(name, ([], []))
        if name == "done":
            out_b = np.zeros(n, dtype=bool)
            if not all(type(v) is bool for v in values):
                raise LogError(self.path, "field 'done' on /reward is not a boolean")
            out_b[rows] = values
            return out_b
        if not set(map(type, values)) <= _NUMBER_TYPES:
            raise LogError(self.path, f"column {name!r}: a message value is not a number")
        out = np.full(n, np.nan)
        out[rows] = np.array(values, dtype=np.float64)
        return out


def _int64(path: str, name: str, values: list[int]) -> np.ndarray:
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError as err:
        raise LogError(path, f"{name} out of the int64 range") from err


def frames_to_table(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Concatenate chunks with the same columns into one table (index 0..n-1)."""
    if len(frames) == 1:
        return frames[0]
    return pd.concat(frames, ignore_index=True)


def read_columns(path: str, stream: IO[bytes]) -> tuple[list[str], dict[str, str]]:
    """Column names and metadata of an MCAP log, from its first chunk."""
    reader = McapLogReader(path, stream, None, salvage=True)
    for _ in reader.chunks(1):
        break
    return reader.columns(), dict(reader.metadata)


def salvage_metadata(reader: McapLogReader) -> dict[str, str]:
    """The log metadata, plus :data:`SALVAGED_KEY` when the reader stopped at a cut."""
    meta = dict(reader.metadata)
    if reader.salvaged is not None:
        meta[SALVAGED_KEY] = str(reader.salvaged)
    return meta
