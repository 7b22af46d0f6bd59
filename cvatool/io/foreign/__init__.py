"""Foreign logs (ROS 2 and ROS 1 bags, any MCAP) read as contract tables through a mapping.

The layer has three parts: a decoder per source format (:mod:`._sources`,
with the per-topic field decoders of :mod:`._decoders`), one aligner
(:mod:`._align`), and the contract table out, as ``pyarrow.RecordBatch``
chunks of the contract's columns (null = not observed) plus the
``cvatool.mapping`` metadata that says where each column came from.

Examples
--------
>>> from cvatool.io.mapping import Mapping                        # doctest: +SKIP
>>> m = Mapping.parse(["u.v=/cmd_vel:twist.linear.x"], rate=10)    # doctest: +SKIP
>>> with ForeignReader("bag.mcap", m) as r:                       # doctest: +SKIP
...     table = r.read()
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ...contract import CONTRACT_KEY, CONTRACT_VERSION, INPUT_RE, OUTPUT_RE
from ...errors import LogError
from .._sniff import foreign_kind, is_contract_mcap, mcap_channels
from .._timing import Timing, uneven_warnings
from ..mapping import Mapping
from ._align import Aligner, ColumnSpec
from ._cdr import _MessageDecodeError
from ._decoders import TopicDecoder
from ._rostypes import _FieldPathError
from ._sources import Source, Topic, open_source
from ._stats import AlignStats
from ._topics import LogTopics, TopicSummary, summarize_topics

__all__ = [
    "MAPPING_KEY",
    "ForeignReader",
    "LogTopics",
    "Topic",
    "TopicSummary",
    "foreign_kind",
    "is_contract_mcap",
    "mcap_channels",
    "open_source",
    "summarize_topics",
]

MAPPING_KEY = "cvatool.mapping"
"""File metadata key: JSON of where each column came from (CONTRACT section 1)."""
BATCH_MESSAGES = 65536
"""Messages decoded at a time."""
LISTED_FIELDS = 40


def _nearest(name: str, names: list[str]) -> str:
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.5)
    return f"; did you mean {close[0]}?" if close else ""


def _field_list(decoder: TopicDecoder) -> str:
    names = [f for f, _ in decoder.fields()]
    if not names:
        return "it has no numeric field"
    more = f", ... ({len(names)} in all)" if len(names) > LISTED_FIELDS else ""
    return "numeric fields: " + ", ".join(names[:LISTED_FIELDS]) + more


def _order(columns: list[str]) -> list[str]:
    """Output order: inputs, outputs, ground truth, reward, done (each as mapped)."""

    def rank(c: str) -> int:
        if INPUT_RE.match(c):
            return 0
        if OUTPUT_RE.match(c):
            return 1
        return {"reward": 3, "done": 4, "truncated": 5, "episode": 6}.get(c, 2)

    return sorted(columns, key=rank)


class ForeignReader:
    """A foreign log open for aligned reading through a :class:`Mapping`.

    Opening checks the mapping against the file: every topic exists, every
    field is a numeric field of its topic's type, the message definitions
    are there, the encodings are decodable, and no mapped topic is empty
    (where the file's index tells).

    Parameters
    ----------
    path : str or pathlib.Path
        ROS 2 MCAP, rosbag2 folder or ``.db3``, ROS 1 ``.bag``, other MCAP; ``-`` = stdin.
    mapping : Mapping
        Columns and time options.

    Raises
    ------
    LogError
        With one line naming the file and the problem.
    """

    def __init__(self, path: str | Path, mapping: Mapping) -> None:
        self.path = str(path)
        self.mapping = mapping
        self.source: Source = open_source(path)
        try:
            self._check()
        except BaseException:
            self.source.close()
            raise
        names = _order([c.column for c in mapping.columns])
        self._specs = [
            ColumnSpec(c.column, c.topic, c.field)
            for name in names
            for c in mapping.columns
            if c.column == name
        ]
        self.stats = AlignStats()
        self.columns = [
            "timestamp",
            "episode",
            *[s.column for s in self._specs if s.column != "episode"],
        ]
        self.schema = pa.schema(
            [
                pa.field(
                    c,
                    pa.int64()
                    if c in ("timestamp", "episode")
                    else pa.bool_()
                    if c in ("done", "truncated")
                    else pa.float64(),
                )
                for c in self.columns
            ]
        )

    def _check(self) -> None:
        topics = self.source.topics
        names = sorted(topics)
        clock = self.mapping.clock_topic
        self.decoders: dict[str, TopicDecoder] = {}
        for t in (
            self.mapping.topics if clock is None else dict.fromkeys([*self.mapping.topics, clock])
        ):
            if t not in topics:
                listed = ", ".join(names[:20]) + (", ..." if len(names) > 20 else "") or "none"
                raise LogError(self.path, f"no topic {t}{_nearest(t, names)} (topics: {listed})")
            if topics[t].count == 0:
                raise LogError(self.path, f"mapped topic {t} has no messages")
            self.decoders[t] = self.source.decoder(t)
        for c in self.mapping.columns:
            why = self.decoders[c.topic].check(c.path)
            if why is not None:
                dec = self.decoders[c.topic]
                raise LogError(
                    self.path,
                    f"{c.column}: topic {c.topic} ({dec.msgtype}) has no numeric field "
                    f"{c.field!r} ({why}); {_field_list(dec)}",
                )

    def __enter__(self) -> ForeignReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the file."""
        self.source.close()

    # -- reading --------------------------------------------------------------------------

    def stamp_source(self, topic: str) -> str:
        """``header.stamp`` or ``log_time``: what the times of one topic are."""
        if self.mapping.stamp == "header" and self.decoders[topic].has_header:
            return "header.stamp"
        return "log_time"

    def batches(self, batch_messages: int = BATCH_MESSAGES) -> Iterator[pa.RecordBatch]:
        """The aligned table, as record batches of :attr:`schema` (null = not observed).

        Raises
        ------
        LogError
            A message that cannot be decoded, a field the messages show to be
            absent or not numeric, a mapped topic with no message, or no rows.
        """
        m = self.mapping
        aligner = Aligner(
            self._specs,
            list(self.decoders),
            rate=m.rate,
            clock=m.clock_topic,
            max_age_s=m.max_age_s,
            gap_s=m.gap_s,
        )
        self.stats = aligner.stats
        paths: dict[str, list[tuple[str, Any]]] = {t: [] for t in self.decoders}
        for c in m.columns:
            paths[c.topic].append((c.field, c.path))
        pending: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in self.decoders}
        seen: dict[str, int] = dict.fromkeys(self.decoders, 0)
        rows = 0
        count = 0
        for topic, log_time, raw in self.source.messages(list(self.decoders)):
            times, raws = pending[topic]
            times.append(log_time)
            raws.append(raw)
            count += 1
            if count >= batch_messages:
                self._push(aligner, pending, paths, seen)
                count = 0
                batch = aligner.advance()
                if batch is not None:
                    rows += batch.num_rows
                    yield self._conform(batch)
        self._push(aligner, pending, paths, seen)
        empty = [t for t, n in seen.items() if n == 0]
        if empty:
            raise LogError(self.path, f"mapped topic {empty[0]} has no messages")
        if m.clock_topic is not None and seen[m.clock_topic] < 2:
            raise LogError(self.path, f"clock topic {m.clock_topic} has fewer than 2 messages")
        batch = aligner.advance(final=True)
        if batch is not None:
            rows += batch.num_rows
            yield self._conform(batch)
        if rows == 0:
            raise LogError(self.path, "the mapping gives no rows")

    def _push(
        self,
        aligner: Aligner,
        pending: dict[str, tuple[list[int], list[bytes]]],
        paths: dict[str, list[tuple[str, Any]]],
        seen: dict[str, int],
    ) -> None:
        for topic, (times, raws) in pending.items():
            if not raws:
                continue
            dec = self.decoders[topic]
            want = [p for _, p in paths[topic]]
            try:
                stamps, values = dec.decode(raws, want, self.mapping.stamp == "header")
            except _MessageDecodeError as err:
                raise LogError(
                    self.path,
                    f"topic {topic}: message {seen[topic] + err.index} cannot be decoded "
                    f"as {dec.msgtype}: {err.problem}",
                ) from err
            except _FieldPathError as err:
                raise LogError(self.path, f"topic {topic}: {err}; {_field_list(dec)}") from err
            log_times = np.asarray(times, dtype=np.int64)
            aligner.push(
                topic,
                log_times if stamps is None else stamps,
                {f: values[p] for f, p in paths[topic]},
            )
            seen[topic] += len(raws)
            times.clear()
            raws.clear()

    def _conform(self, batch: pa.RecordBatch) -> pa.RecordBatch:
        return pa.RecordBatch.from_arrays(
            [batch.column(c) for c in self.columns], schema=self.schema
        )

    def read(self) -> pa.Table:
        """The whole aligned table, with its metadata."""
        table = pa.Table.from_batches(list(self.batches()), schema=self.schema)
        return table.replace_schema_metadata(self.metadata())

    # -- after reading --------------------------------------------------------------------

    def metadata(self) -> dict[str, str]:
        """File metadata of the aligned log: the contract version and :data:`MAPPING_KEY`."""
        m, st = self.mapping, self.stats
        grid: dict[str, Any] = {"period_s": st.period_ns / 1e9 if st.period_ns else None}
        if m.rate is not None:
            grid["rate_hz"] = m.rate
        else:
            grid["clock"] = m.clock_topic
        doc = {
            "file": Path(self.path).name if self.path != "-" else "-",
            "format": self.source.format,
            "stamp": m.stamp,
            "grid": grid,
            "max_age_s": st.max_age_ns / 1e9,
            "gap_s": st.gap_ns / 1e9,
            "columns": {
                c.column: {
                    "topic": c.topic,
                    "field": c.field,
                    "type": self.decoders[c.topic].msgtype,
                    "stamp": self.stamp_source(c.topic),
                }
                for c in m.columns
            },
        }
        if m.source is not None:
            doc["map_file"] = Path(m.source).name
        return {CONTRACT_KEY: CONTRACT_VERSION, MAPPING_KEY: json.dumps(doc)}

    def warnings(self) -> list[str]:
        """Warnings about the grid, with the numbers (after reading)."""
        out: list[str] = []
        st = self.stats
        jit = st.clock_jitter()
        if jit is not None and st.period_ns:
            _, p99, dropped = jit
            t = Timing(
                st.ticks,
                None,
                None,
                0.0,
                st.period_ns / 1e9,
                None,
                jit[0] / 1e9,
                p99 / 1e9,
                dropped,
            )
            out += uneven_warnings(self.path, t, f"clock {self.mapping.clock_topic}")
        for c in st.columns.values():
            if c.stale and c.ticks:
                out.append(
                    f"{self.path}: {c.column}: {c.stale} of {c.ticks} ticks "
                    f"({100 * c.stale / c.ticks:.1f} %) have a stale value "
                    f"(older than max age {st.max_age_ns / 1e6:.4g} ms): not observed"
                )
        for topic, n in st.late.items():
            out.append(
                f"{self.path}: {topic}: {n} messages arrived after their ticks were aligned "
                f"(stamps out of order, or more than the gap, {st.gap_ns / 1e9:.4g} s, behind "
                "the other topics: a longer gap waits for them); they count only for later ticks"
            )
        return out
