"""A streamed summary of a log, for ``cvatool inspect``: one pass, bounded memory."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from ..contract import INPUT_RE, OUTPUT_RE, TRUTH_RE
from ._batches import batch_arrays
from ._detect import open_log
from ._timing import Timing, timing_of_intervals, uneven_warnings

if TYPE_CHECKING:
    from .mapping import Mapping


@dataclass
class ColumnSummary:
    """Per-column figures, accumulated chunk by chunk.

    Attributes
    ----------
    name : str
        The column.
    kind : str
        ``input``, ``output``, ``truth``, ``reward``, ``done`` or ``truncated``.
    agent : str or None
        The agent of an output column, the object of a truth column.
    count : int
        Rows seen.
    observed : int
        Rows with a value (not NaN); for ``done`` and ``truncated``, the rows
        where it is true.
    minimum, maximum : float or None
        Over the observed values (None when there is none).
    """

    name: str
    kind: str
    agent: str | None
    count: int = 0
    observed: int = 0
    minimum: float | None = None
    maximum: float | None = None

    def add(self, values: np.ndarray) -> None:
        """Fold one chunk of this column in."""
        self.count += len(values)
        if values.dtype == bool:
            self.observed += int(values.sum())
            return
        seen = values[~np.isnan(values)]
        self.observed += len(seen)
        if len(seen):
            lo, hi = float(seen.min()), float(seen.max())
            self.minimum = lo if self.minimum is None else min(self.minimum, lo)
            self.maximum = hi if self.maximum is None else max(self.maximum, hi)

    @property
    def percent_observed(self) -> float:
        """Share of rows with a value, in percent (0 for no rows)."""
        return 100.0 * self.observed / self.count if self.count else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "kind": self.kind,
            "agent": self.agent,
            "count": self.count,
            "observed": self.observed,
            "percent_observed": round(self.percent_observed, 3),
            "min": self.minimum,
            "max": self.maximum,
        }


def _kind(name: str) -> tuple[str, str | None]:
    m = OUTPUT_RE.match(name)
    if m:
        return "output", m.group(1)
    if INPUT_RE.match(name):
        return "input", None
    t = TRUTH_RE.match(name)
    if t:
        return "truth", t.group(1)
    return name, None


@dataclass
class LogSummary:
    """What ``cvatool inspect`` shows about a log.

    Attributes
    ----------
    source, format : str
        The log and its format (``parquet`` or ``mcap``).
    steps, episodes : int
        Rows, and distinct episode numbers.
    first_timestamp, last_timestamp : int or None
        ns, of the first and last rows (None without timestamps).
    duration_ns : int or None
        Sum over episodes of (last - first timestamp).
    columns : list of ColumnSummary
        The selected columns (not timestamp/episode).
    metadata : dict of str to str
        The file metadata.
    salvaged : int or None
        Messages recovered from a cut MCAP (``salvage=True``), else None.
    other_topics : list of dict
        An MCAP's channels outside the contract (camera, scene, tf, ...), which
        analysis ignores: ``topic``, ``schema``, ``schema_encoding``,
        ``message_encoding``, ``messages`` (count).
    timing : Timing or None
        Intervals between timestamps within episodes: period, jitter, dropped ticks.
    warnings : list of str
        An uneven grid (jitter over 10 % of the period, dropped ticks) and, for a
        log read through a mapping, stale values; with the numbers.
    """

    source: str
    format: str
    steps: int = 0
    episodes: int = 0
    first_timestamp: int | None = None
    last_timestamp: int | None = None
    duration_ns: int | None = None
    columns: list[ColumnSummary] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
    salvaged: int | None = None
    other_topics: list[dict[str, Any]] = field(default_factory=list)
    timing: Timing | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float | None:
        """Logged time in seconds (None without timestamps)."""
        return None if self.duration_ns is None else self.duration_ns / 1e9

    @property
    def rate_hz(self) -> float | None:
        """Steps per second: (steps - episodes) intervals over the logged time."""
        if not self.duration_ns:
            return None
        return (self.steps - self.episodes) / (self.duration_ns / 1e9)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (one document for ``inspect --json``)."""
        return {
            "source": self.source,
            "format": self.format,
            "steps": self.steps,
            "episodes": self.episodes,
            "first_timestamp": self.first_timestamp,
            "last_timestamp": self.last_timestamp,
            "duration_s": self.duration_s,
            "rate_hz": self.rate_hz,
            "columns": [c.to_dict() for c in self.columns],
            "metadata": dict(self.metadata),
            "salvaged_messages": self.salvaged,
            "other_topics": [dict(t) for t in self.other_topics],
            "timing": self.timing.to_dict() if self.timing is not None else None,
            "warnings": list(self.warnings),
        }


def summarize(
    path: str | Path,
    columns: Sequence[str] | None = None,
    *,
    salvage: bool = False,
    chunk_rows: int = 65536,
    mapping: Mapping | None = None,
) -> LogSummary:
    """Summarize a log in one streamed pass (memory bounded by ``chunk_rows``).

    Parameters
    ----------
    path : str or pathlib.Path
        The log, or ``-`` for stdin.
    columns : sequence of str, optional
        Column globs, as for :func:`cvatool.io.read_log`.
    salvage : bool, default False
        Read a cut MCAP up to the cut.
    chunk_rows : int, default 65536
        Rows per chunk.
    mapping : Mapping, optional
        For a foreign log: the columns and grid to summarize.

    Returns
    -------
    LogSummary

    Raises
    ------
    LogError
        As for :func:`cvatool.io.read_log`.
    """
    from . import _mcap_reader, _progress, parquet  # local: avoids an import cycle
    from ._routes import foreign_batches, is_foreign

    source = str(path)
    spans: dict[int, list[int]] = {}
    episodes: set[int] = set()
    gaps: list[np.ndarray] = []
    if is_foreign(path, mapping):
        assert mapping is not None
        fr, frames = foreign_batches(path, mapping, columns, chunk_rows)
        out = LogSummary(source=source, format=fr.source.format)
        for batch in frames:
            _fold(out, batch, spans, episodes, gaps)
        out.metadata = fr.metadata()
        _finish(out, spans, episodes, gaps)
        out.warnings = fr.warnings()  # the grid's own: clock jitter, dropped ticks, stale values
        return out
    fmt, stream = open_log(path)
    out = LogSummary(source=source, format=fmt)
    with stream:
        reader = None
        if fmt == "parquet":
            _, out.metadata = parquet.read_columns(source, stream)
            stream.seek(0)
            rows = parquet.row_count(stream) if _progress.current() is not None else None
            batches = _progress.reported(
                parquet.iter_batches(source, stream, columns, chunk_rows), source, stream, rows
            )
        else:
            reader = _mcap_reader.McapLogReader(source, stream, columns, salvage)
            batches = _progress.reported(reader.checked_batches(chunk_rows), source, stream)
        for batch in batches:
            _fold(out, batch, spans, episodes, gaps)
        if reader is not None:
            out.metadata = dict(reader.metadata)
            out.salvaged = reader.salvaged
            out.other_topics = reader.other_topics()
    _finish(out, spans, episodes, gaps)
    return out


def _finish(
    out: LogSummary, spans: dict[int, list[int]], episodes: set[int], gaps: list[np.ndarray]
) -> None:
    out.episodes = len(episodes)
    if spans:
        out.duration_ns = sum(last - first for first, last in spans.values())
        d = np.concatenate(gaps) if gaps else np.empty(0, np.float32)
        first = out.first_timestamp if out.first_timestamp is not None else 0
        last = out.last_timestamp if out.last_timestamp is not None else 0
        out.timing = timing_of_intervals(d, out.steps, first, last, out.duration_ns / 1e9)
        out.warnings = uneven_warnings(out.source, out.timing)


def _fold(
    out: LogSummary,
    batch: pa.RecordBatch,
    spans: dict[int, list[int]],
    eps: set[int],
    gaps: list[np.ndarray],
) -> None:
    chunk = batch_arrays(batch)
    if not out.columns:
        out.columns = [
            ColumnSummary(c, *_kind(c)) for c in chunk if c not in ("timestamp", "episode")
        ]
    out.steps += batch.num_rows
    episode = chunk["episode"]
    eps.update(np.unique(episode).tolist())
    if "timestamp" in chunk and batch.num_rows:
        ts = chunk["timestamp"]
        if out.first_timestamp is None:
            out.first_timestamp = int(ts[0])
        out.last_timestamp = int(ts[-1])
        order = np.argsort(episode, kind="stable")
        ep, t = episode[order], ts[order]
        starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
        lows, highs = np.minimum.reduceat(t, starts), np.maximum.reduceat(t, starts)
        # Intervals within an episode (rows are in time order within each): float32 keeps
        # the memory at half a column; the figures need ns precision only to a few ns.
        same = ep[1:] == ep[:-1]
        d = np.diff(t)[same]
        firsts = t[starts]
        for e, lo in zip(ep[starts].tolist(), firsts.tolist(), strict=True):
            if e in spans:  # the episode goes on from an earlier chunk
                d = np.r_[d, lo - spans[e][1]]
        gaps.append(d.astype(np.float32))
        for e, lo, hi in zip(ep[starts].tolist(), lows.tolist(), highs.tolist(), strict=True):
            span = spans.setdefault(e, [lo, hi])
            span[0], span[1] = min(span[0], lo), max(span[1], hi)
    for col in out.columns:
        col.add(chunk[col.name])
