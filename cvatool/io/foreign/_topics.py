"""The topics of a foreign log, with their timing and fields: what ``inspect`` lists.

The habits of ``ros2 bag info`` and ``mcap info`` (topic, type, count), plus
the figures that say whether the topics can share a grid: rate, interval
jitter, span, and how far log times trail header stamps.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import LogError
from .._timing import Timing, timing_of, uneven_warnings
from ._cdr import _MessageDecodeError
from ._decoders import JsonDecoder, TopicDecoder
from ._rostypes import _FieldPathError
from ._sources import open_source

BATCH_MESSAGES = 65536
"""Messages decoded at a time."""


@dataclass
class TopicSummary:
    """What ``inspect`` lists for one topic (ROS ``bag info`` habits)."""

    topic: str
    msgtype: str
    encoding: str
    timing: Timing
    stamp: str  # "header.stamp" or "log_time": what the timing is of
    lag_median_s: float | None = None  # log time - header stamp
    fields: list[tuple[str, str]] | None = None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        out: dict[str, Any] = {
            "topic": self.topic,
            "type": self.msgtype,
            "encoding": self.encoding,
            "stamp": self.stamp,
            **self.timing.to_dict(),
            "stamp_lag_median_s": self.lag_median_s,
        }
        if self.fields is not None:
            out["fields"] = [{"path": p, "type": t} for p, t in self.fields]
        if self.error is not None:
            out["error"] = self.error
        return out


@dataclass
class LogTopics:
    """Every topic of a foreign log."""

    source: str
    format: str
    topics: list[TopicSummary] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "log": self.source,
            "format": self.format,
            "topics": [t.to_dict() for t in self.topics],
        }

    def warnings(self) -> list[str]:
        """Uneven topics, with the numbers."""
        out: list[str] = []
        for t in self.topics:
            out += uneven_warnings(self.source, t.timing, f"{t.topic} ({t.stamp})")
        return out


def summarize_topics(path: str | Path, *, fields: bool = False, stamp: str = "header") -> LogTopics:
    """List the topics of a foreign log with their timing (one streamed pass).

    Parameters
    ----------
    path : str or pathlib.Path
        The log.
    fields : bool
        Also list each topic's numeric field paths.
    stamp : {"header", "log"}
        Which times the figures are of (header stamps where a type has one).

    Raises
    ------
    LogError
        The file cannot be opened or read.
    """
    with open_source(path) as src:
        out = LogTopics(str(path), src.format)
        decoders: dict[str, TopicDecoder | None] = {}
        errors: dict[str, str] = {}
        for name in sorted(src.topics):
            try:
                decoders[name] = src.decoder(name)
            except LogError as err:
                decoders[name] = None
                errors[name] = err.problem
        logs: dict[str, list[np.ndarray]] = {t: [] for t in src.topics}
        heads: dict[str, list[np.ndarray]] = {t: [] for t in src.topics}
        pending: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in src.topics}

        def flush() -> None:
            for t, (times, raws) in pending.items():
                if not raws:
                    continue
                logs[t].append(np.asarray(times, dtype=np.int64))
                dec = decoders[t]
                if dec is not None and t not in errors:
                    try:
                        if isinstance(dec, JsonDecoder) and dec.schema is None and fields:
                            dec.learn([json.loads(r) for r in raws[:100]])
                        st, _ = dec.decode(raws, [], True)
                        if st is not None:
                            heads[t].append(st)
                    except (_MessageDecodeError, _FieldPathError, ValueError) as err:
                        errors[t] = f"cannot decode: {err}"
                times.clear()
                raws.clear()

        n = 0
        for topic, log_time, raw in src.messages(list(src.topics)):
            pending[topic][0].append(log_time)
            pending[topic][1].append(raw)
            n += 1
            if n % BATCH_MESSAGES == 0:
                flush()
        flush()
        for name in sorted(src.topics):
            t = src.topics[name]
            lt = np.concatenate(logs[name]) if logs[name] else np.empty(0, np.int64)
            hd = np.concatenate(heads[name]) if heads[name] else None
            head = hd if hd is not None and len(hd) == len(lt) else None
            use = head if stamp == "header" else None
            times = np.sort(use) if use is not None else lt
            lag = float(np.median(lt - head)) / 1e9 if head is not None and len(lt) else None
            dec = decoders[name]
            out.topics.append(
                TopicSummary(
                    name,
                    t.msgtype or (dec.msgtype if dec else ""),
                    t.encoding,
                    timing_of(times),
                    "header.stamp" if use is not None else "log_time",
                    lag,
                    (dec.fields() if dec is not None else []) if fields else None,
                    errors.get(name),
                )
            )
        return out
