"""Reading the MCAP form of a log, streamed chunk by chunk, with optional salvage.

The ``mcap`` package's stream reader delivers the records (with
``emit_chunks=True``, each Chunk whole); this module splits a chunk's message
records itself and decodes the JSON of all its messages with one
:func:`json.loads`, which is many times faster than message-by-message
decoding.  A row is a run of consecutive messages sharing ``log_time`` and
``episode`` in which no topic repeats.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Sequence
from io import BytesIO
from itertools import chain
from typing import IO, Any

import numpy as np
import pandas as pd
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream

from ..contract import NAME_RE
from ..errors import LogError
from ._select import resolve_globs
from ._validate import RowChecker, check_names, conform
from .mcap import LAYOUT_NAME, META_NAME, SALVAGED_KEY, topic_prefix

_NUMBER_TYPES = frozenset({float, int, type(None)})
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")


class _Cut(Exception):
    """The file ends or breaks here (wraps the library's exception)."""

    def __init__(self, err: Exception) -> None:
        super().__init__(str(err))
        self.err = err


class _Topic:
    """A contract channel: topic, column prefix, and the block's messages on it."""

    def __init__(self, topic: str, prefix: str, bit: int) -> None:
        self.topic = topic
        self.prefix = prefix
        self.bit = bit
        self.columns: dict[str, str] = {}
        self.rows: list[int] = []
        self.docs: list[dict[str, Any]] = []

    def column(self, path: str, field: str) -> str:
        """The table column of a message field (checked once per field)."""
        col = self.columns.get(field)
        if col is None:
            if self.prefix == "":
                if field not in ("reward", "done"):
                    raise LogError(path, f"unexpected field {field!r} on /reward")
            elif not NAME_RE.match(field):
                raise LogError(path, f"bad field name {field!r} on {self.topic}")
            col = self.columns[field] = self.prefix + field
        return col


def _chunk_messages(chunk: Chunk) -> tuple[list[tuple[int, int, bytes]], list[Schema | Channel]]:
    """Split a chunk into (channel id, log time, data) messages and Schema/Channel records."""
    stream, length = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(length)
    pos, end = 0, len(data)
    messages: list[tuple[int, int, bytes]] = []
    others: list[Schema | Channel] = []
    record, message, append = _RECORD.unpack_from, _MESSAGE.unpack_from, messages.append
    while pos < end:
        opcode, size = record(data, pos)
        body, pos = pos + 9, pos + 9 + size
        if pos > end:
            raise EndOfFile()
        if opcode == Opcode.MESSAGE:
            cid, _, log_time, _ = message(data, body)
            append((cid, log_time, data[body + 22 : pos]))
        elif opcode == Opcode.SCHEMA:
            others.append(Schema.read(ReadDataStream(BytesIO(data[body:pos]))))
        elif opcode == Opcode.CHANNEL:
            others.append(Channel.read(ReadDataStream(BytesIO(data[body:pos]))))
    return messages, others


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
        self._known: dict[str, None] = {}  # every column seen, in order
        self._keep: set[str] | None = None
        self._topics: dict[int, _Topic | None] = {}
        self._schemas: dict[int, Schema] = {}
        self._foreign: list[str] = []
        self._messages = 0
        self._times: list[int] = []
        self._episodes: list[int] = []
        self._row_mask = 0
        self._row_messages = 0

    # -- records -------------------------------------------------------------------------

    def _records(self) -> Iterator[tuple[list[tuple[int, int, bytes]], list[Any]]]:
        """(messages, other records) per chunk, or for one record outside chunks.

        Messages are (channel id, log time, data).  A library failure (a cut or
        corrupt file) becomes :class:`_Cut`.
        """
        records = StreamReader(self.stream, emit_chunks=True, validate_crcs=True).records
        while True:
            try:
                rec = next(records)
                if isinstance(rec, Chunk):
                    parts = _chunk_messages(rec)
            except StopIteration:
                return
            except Exception as err:  # the library's own failure: a cut or corrupt file
                raise _Cut(err) from err
            if isinstance(rec, Chunk):
                yield parts
            elif isinstance(rec, Message):
                yield [(rec.channel_id, rec.log_time, rec.data)], []
            else:
                yield [], [rec]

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
        topic = _Topic(ch.topic, prefix, 1 << len(self._topics))
        self._topics[ch.id] = topic
        schema = self._schemas.get(ch.schema_id)
        if schema is not None and schema.encoding == "jsonschema":
            try:
                props = json.loads(schema.data).get("properties", {})
            except (ValueError, AttributeError):
                props = {}
            for field in props:
                if field != "episode":
                    self._known.setdefault(topic.column(self.path, field), None)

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

    # -- rows ----------------------------------------------------------------------------

    def chunks(self, chunk_rows: int) -> Iterator[pd.DataFrame]:
        """Yield conformed, checked DataFrames of about ``chunk_rows`` rows."""
        checker = RowChecker(self.path)
        pending: list[tuple[_Topic, int, bytes]] = []
        records = self._records()
        topics = self._topics
        while True:
            try:
                batch = next(records)
            except StopIteration:
                break
            except _Cut as cut:
                yield from self._decode(pending, chunk_rows, checker)
                if not self.salvage:
                    self._fail_cut(cut.err)
                self._drop_partial_row()
                self.salvaged = self._messages
                break
            messages, others = batch
            for rec in others:  # a chunk's Channel records precede their messages
                if isinstance(rec, Schema):
                    self._schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if rec.id not in topics:
                        self._channel(rec)
                elif isinstance(rec, Metadata):
                    self._metadata(rec)
            if messages:
                get = topics.get
                pending.extend([(t, m[1], m[2]) for m in messages if (t := get(m[0])) is not None])
            if len(pending) >= 8192:
                yield from self._decode(pending, chunk_rows, checker)
        yield from self._decode(pending, chunk_rows, checker)
        if not any(t is not None for t in self._topics.values()):
            seen = ", ".join(sorted(set(self._foreign))[:5]) or "none"
            raise LogError(
                self.path,
                f"not a cvatool log: no /cmd, /obs/<agent> or /reward channel (channels: {seen})",
            )
        if self._times:
            yield self._flush(checker)
        checker.finish()

    def _fail_cut(self, err: Exception) -> None:
        what = "truncated" if isinstance(err, EndOfFile | EOFError | struct.error) else "corrupt"
        raise LogError(
            self.path, f"{what} MCAP file after {self._messages} messages (salvage mode reads them)"
        )

    def _decode(
        self, pending: list[tuple[_Topic, int, bytes]], chunk_rows: int, checker: RowChecker
    ) -> Iterator[pd.DataFrame]:
        """Decode a batch of messages (one json.loads) and assign them to rows."""
        if not pending:
            return
        try:
            docs = json.loads(b"[" + b",".join([p[2] for p in pending]) + b"]")
        except ValueError as err:
            raise LogError(self.path, "a message is not valid JSON") from err
        times, episodes = self._times, self._episodes
        cur_t = times[-1] if times else None
        cur_e = episodes[-1] if episodes else None
        mask, row_messages, row = self._row_mask, self._row_messages, len(times) - 1
        count = 0
        for (topic, log_time, _), doc in zip(pending, docs, strict=True):
            if type(doc) is not dict:
                raise LogError(self.path, f"a message on {topic.topic} is not a JSON object")
            episode = doc.get("episode", 0)
            if type(episode) is not int:
                raise LogError(self.path, f"a message on {topic.topic} has a non-integer episode")
            bit = topic.bit
            if log_time != cur_t or episode != cur_e or mask & bit:
                if len(times) >= chunk_rows:
                    self._messages += count
                    count = 0
                    yield self._flush(checker)
                    times, episodes = self._times, self._episodes
                cur_t, cur_e = log_time, episode
                times.append(log_time)
                episodes.append(episode)
                row = len(times) - 1
                mask = row_messages = 0
            mask |= bit
            row_messages += 1
            count += 1
            topic.rows.append(row)
            topic.docs.append(doc)
        self._row_mask, self._row_messages = mask, row_messages
        self._messages += count
        pending.clear()

    def _drop_partial_row(self) -> None:
        """At a cut, forget the last row if it lacks some channel (it was cut mid-step)."""
        channels = [t for t in self._topics.values() if t is not None]
        full = sum(t.bit for t in channels)
        if self._times and self._row_mask != full:
            row = len(self._times) - 1
            self._times.pop()
            self._episodes.pop()
            for t in channels:
                while t.rows and t.rows[-1] == row:
                    t.rows.pop()
                    t.docs.pop()
            self._messages -= self._row_messages
            self._row_mask = full

    def columns(self) -> list[str]:
        """Every column of the log as known so far, in table order."""
        if self._layout is not None:
            return list(self._layout)
        names = ["episode"] if self._synthesized else ["timestamp", "episode"]
        return names + [c for c in self._known if c not in names]

    def _flush(self, checker: RowChecker) -> pd.DataFrame:
        n = len(self._times)
        fields: list[tuple[_Topic, list[tuple[str, str]]]] = []
        for topic in self._topics.values():
            if topic is None or not topic.docs:
                continue
            keys = dict.fromkeys(chain.from_iterable(topic.docs))  # first-seen order
            keys.pop("episode", None)
            pairs = [(f, topic.column(self.path, f)) for f in keys]
            for _, col in pairs:
                self._known.setdefault(col, None)
            fields.append((topic, pairs))
        names = self.columns()
        extra = [c for _, pairs in fields for _, c in pairs if c not in names]
        if extra:
            raise LogError(self.path, f"column {extra[0]!r} is not in the file's column list")
        if self._keep is None:
            check_names(self.path, names)
            self._keep = set(resolve_globs(self.path, names, self.globs))
        values: dict[str, np.ndarray] = {}
        for topic, pairs in fields:  # only the selected columns are built (and checked)
            kept = [(f, c) for f, c in pairs if c in self._keep]
            if kept:
                rows = np.asarray(topic.rows, dtype=np.int64)
                for field, col in kept:
                    values[col] = self._column(col, n, rows, [d.get(field) for d in topic.docs])
            topic.rows, topic.docs = [], []
        data: dict[str, np.ndarray] = {}
        for name in names:
            if name not in self._keep or (name == "timestamp" and self._synthesized):
                continue
            if name == "timestamp":
                data[name] = _int64(self.path, name, self._times)
            elif name == "episode":
                data[name] = _int64(self.path, name, self._episodes)
            elif name in values:
                data[name] = values[name]
            else:
                data[name] = np.zeros(n, dtype=bool) if name == "done" else np.full(n, np.nan)
        self._times, self._episodes = [], []
        frame = conform(self.path, pd.DataFrame(data, copy=False))
        checker.check(frame)
        return frame

    def _column(self, name: str, n: int, rows: np.ndarray, vals: list[Any]) -> np.ndarray:
        if name == "done":
            if not all(type(v) is bool for v in vals):
                raise LogError(self.path, "field 'done' on /reward is not a boolean")
            flags = np.zeros(n, dtype=bool)
            flags[rows] = vals
            return flags
        if not set(map(type, vals)) <= _NUMBER_TYPES:
            raise LogError(self.path, f"column {name!r}: a message value is not a number")
        out = np.full(n, np.nan)
        out[rows] = np.array(vals, dtype=np.float64)
        return out


def _int64(path: str, name: str, values: list[int]) -> np.ndarray:
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError as err:
        raise LogError(path, f"{name} out of the int64 range") from err


def frames_to_table(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Concatenate chunks into one table (index 0..n-1), columns as in the last chunk."""
    if len(frames) == 1:
        return frames[0]
    columns = list(frames[-1].columns)
    fixed = []
    for f in frames:
        missing = [c for c in columns if c not in f.columns]
        for c in missing:
            f[c] = np.zeros(len(f), dtype=bool) if c == "done" else np.full(len(f), np.nan)
        fixed.append(f[columns])
    return pd.concat(fixed, ignore_index=True)


def read_columns(path: str, stream: IO[bytes]) -> tuple[list[str], dict[str, str]]:
    """Column names and metadata of an MCAP log, from its first rows."""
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
