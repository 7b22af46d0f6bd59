"""The aligner: samples of many topics, each at its own times, onto one grid of ticks.

For every mapped column, the value at tick ``t`` is the latest sample of its
topic at or before ``t`` (``searchsorted(..., side="right") - 1``): a
zero-order hold for the inputs, the last observation for the outputs.  A
sample older than ``max_age``, or from an earlier episode, is not observed
(NaN).  ``reward`` at a tick is the sum of the reward samples after it, up to
and including the next tick (the reward that follows the tick's command,
CONTRACT section 1); ``done`` and ``truncated`` are whether any of those
samples is true.

Episodes: a new one starts at the first sample after a stretch longer than
``gap`` in which no mapped topic has a sample, and where a mapped
``episode`` field changes value.  Output episodes are numbered 0, 1, 2, ...

Streaming: samples arrive in batches in the file's (log-time) order.  Ticks
before the horizon ``H`` are final: ``H`` is the oldest of the newest stamps
of the topics that are not silent (a topic with no sample for ``gap`` while
others have some is silent and does not hold ``H`` back).  A topic's stamps
are assumed to arrive in order up to that: a sample stamped before ticks
already written is *late*; it is counted, and it still serves later ticks.
Memory is what lies between the horizon and the newest samples.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ._stats import AlignStats, ColumnStats

I64_MAX = np.iinfo(np.int64).max
EVENTS = ("reward", "done", "truncated")
"""Columns of what follows a tick (up to the next one), not of what held at it."""
CLOCK_ESTIMATE_MESSAGES = 1001
"""A clock topic's period is the median interval of its first this many stamps."""


@dataclass(frozen=True)
class ColumnSpec:
    """One output column: which topic and which decoded field fill it."""

    column: str
    topic: str
    key: str  # the field's key in the topic's decoded values


class _Topic:
    """The pending samples of one topic: sorted stamps and each decoded field."""

    def __init__(self, keys: list[str]) -> None:
        self.stamps = np.empty(0, np.int64)
        self.values = {k: np.empty(0) for k in keys}
        self.newest: int | None = None
        self.count = 0

    def push(self, stamps: np.ndarray, values: dict[str, np.ndarray]) -> None:
        if not len(stamps):
            return
        self.count += len(stamps)
        all_t = np.concatenate([self.stamps, stamps])
        order = np.argsort(all_t, kind="stable")
        sorted_already = bool(np.all(order[1:] > order[:-1])) if len(order) > 1 else True
        self.stamps = all_t if sorted_already else all_t[order]
        for k in self.values:
            v = np.concatenate([self.values[k], values[k]])
            self.values[k] = v if sorted_already else v[order]
        top = int(stamps.max())
        self.newest = top if self.newest is None else max(self.newest, top)

    def prune(self, horizon: int) -> None:
        """Keep the last sample before ``horizon`` and every one from it on."""
        keep = max(int(np.searchsorted(self.stamps, horizon, side="left")) - 1, 0)
        if keep:
            self.stamps = self.stamps[keep:]
            for k in self.values:
                self.values[k] = self.values[k][keep:]


class Aligner:
    """Streamed alignment of topics onto a rate or clock grid (see the module docstring).

    Parameters
    ----------
    columns : list of ColumnSpec
        The output columns in order (``episode``, ``reward``, ``done`` get their rules).
    topics : list of str
        Every topic that counts for episode gaps (the mapped ones and the clock).
    rate : float or None
        Grid rate in Hz; else ``clock`` gives the ticks.
    clock : str or None
        The topic whose stamps are the ticks.
    max_age_s, gap_s : callables of the period (s) -> seconds
        Resolved once the period is known.
    """

    def __init__(
        self,
        columns: list[ColumnSpec],
        topics: list[str],
        *,
        rate: float | None,
        clock: str | None,
        max_age_s: Callable[[float], float],
        gap_s: Callable[[float], float],
    ) -> None:
        self.columns = columns
        keys: dict[str, list[str]] = {t: [] for t in topics}
        for c in columns:
            keys.setdefault(c.topic, []).append(c.key)
        self.topics = {t: _Topic(list(dict.fromkeys(k))) for t, k in keys.items()}
        self.rate = rate
        self.clock = clock
        self._max_age_fn = max_age_s
        self._gap_fn = gap_s
        self.period_ns: float | None = 1e9 / rate if rate else None
        self.stats = AlignStats()
        self.stats.columns = {
            c.column: ColumnStats(c.column) for c in columns if c.column != "episode"
        }
        self._held = any(c.column in EVENTS for c in columns)
        self._episode_col = next((c for c in columns if c.column == "episode"), None)
        self._ready = False
        self.done_h: int | None = None  # ticks before it are written
        self.seen_h: int | None = None  # stamps before it are scanned for boundaries
        self._last_stamp: int | None = None  # newest scanned stamp
        self._last_episode_value: float | None = None
        self._bounds: list[tuple[int, int]] = []  # (last stamp before, first stamp of) new episodes
        self._ep_start: int | None = None
        self._ep_index = 0
        self._next_i = 0
        self._last_clock: int | None = None

    # -- input ----------------------------------------------------------------------------

    def push(self, topic: str, stamps: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Add one topic's samples (stamps in ns, int64) from the next batch."""
        t = self.topics[topic]
        if self.done_h is not None and len(stamps):
            late = int(np.count_nonzero(stamps < self.done_h))
            if late:
                self.stats.late[topic] = self.stats.late.get(topic, 0) + late
        t.push(np.asarray(stamps, dtype=np.int64), values)

    def _resolve(self, final: bool) -> bool:
        if self._ready:
            return True
        if self.period_ns is None:
            clock = self.topics[self.clock] if self.clock else None
            if clock is None:
                return False
            if clock.count < CLOCK_ESTIMATE_MESSAGES and not final:
                return False
            first = np.unique(clock.stamps[:CLOCK_ESTIMATE_MESSAGES])
            if len(first) < 2:
                return False
            self.period_ns = float(np.median(np.diff(first)))
        period_s = self.period_ns / 1e9
        self.max_age_ns = round(self._max_age_fn(period_s) * 1e9)
        self.gap_ns = round(self._gap_fn(period_s) * 1e9)
        self.stats.period_ns = self.period_ns
        self.stats.max_age_ns = self.max_age_ns
        self.stats.gap_ns = self.gap_ns
        self._ready = True
        return True

    def _horizon(self) -> int | None:
        newest = [t.newest for t in self.topics.values()]
        if any(n is None for n in newest):
            return None  # a topic not heard from yet may still bring early samples
        top = max(n for n in newest if n is not None)
        active = [n for n in newest if n is not None and n >= top - self.gap_ns]
        return min(active)

    # -- output ---------------------------------------------------------------------------

    def advance(self, final: bool = False) -> pa.RecordBatch | None:
        """The rows that became final (all the rest when ``final``), or None if none did."""
        if not self._resolve(final):
            return None
        horizon = I64_MAX if final else self._horizon()
        if horizon is None:
            return None
        if self.seen_h is not None and horizon <= self.seen_h and not final:
            return None
        last_clock = self._last_clock
        self._scan(horizon)
        ticks, episodes, starts, open_count = self._ticks(horizon, final)
        emit = len(ticks)
        if self._held and open_count and not final:
            # The last tick's reward interval reaches past the horizon: keep it for later.
            emit -= 1
            if self.rate is not None:
                self._next_i -= 1
            else:
                self._last_clock = int(ticks[-2]) if len(ticks) > 1 else last_clock
        batch = self._fill(ticks, episodes, starts, emit) if emit else None
        self._prune()
        return batch

    def _scan(self, horizon: int) -> None:
        """Find episode boundaries among the stamps in [seen_h, horizon)."""
        lo = self.seen_h
        parts = []
        for t in self.topics.values():
            a = 0 if lo is None else int(np.searchsorted(t.stamps, lo, side="left"))
            b = int(np.searchsorted(t.stamps, horizon, side="left"))
            parts.append(t.stamps[a:b])
        stamps = np.sort(np.concatenate(parts)) if parts else np.empty(0, np.int64)
        if len(stamps):
            if self._ep_start is None:
                self._ep_start = int(stamps[0])
            prev = np.concatenate(
                [[self._last_stamp if self._last_stamp is not None else stamps[0]], stamps[:-1]]
            )
            cut = np.flatnonzero(stamps - prev > self.gap_ns)
            self._bounds += [(int(prev[i]), int(stamps[i])) for i in cut]
            self._last_stamp = int(stamps[-1])
        if self._episode_col is not None:
            t = self.topics[self._episode_col.topic]
            a = 0 if lo is None else int(np.searchsorted(t.stamps, lo, side="left"))
            b = int(np.searchsorted(t.stamps, horizon, side="left"))
            vals = t.values[self._episode_col.key][a:b]
            st = t.stamps[a:b]
            if len(vals):
                before = self._last_episode_value
                prevv = np.concatenate([[vals[0] if before is None else before], vals[:-1]])
                change = np.flatnonzero((vals != prevv) & ~(np.isnan(vals) & np.isnan(prevv)))
                for i in change:
                    s = int(st[i])
                    self._bounds.append((s - 1, s))
                self._last_episode_value = float(vals[-1])
            self._bounds.sort(key=lambda b: b[1])
        self.seen_h = horizon

    def _ticks(self, horizon: int, final: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Ticks in [done_h, horizon) with their episodes and episode starts.

        The fourth value counts the ticks of the episode still open.
        """
        out_t: list[np.ndarray] = []
        out_e: list[np.ndarray] = []
        out_s: list[np.ndarray] = []
        if self._ep_start is None:
            e = np.empty(0, np.int64)
            return e, e, e, 0
        lo = self.done_h if self.done_h is not None else np.iinfo(np.int64).min
        end_all = self._last_stamp if final else None
        if self.clock is not None and self.rate is None:
            clock = self.topics[self.clock].stamps
            a = int(np.searchsorted(clock, lo, side="left"))
            b = int(np.searchsorted(clock, horizon, side="left"))
            cand = np.unique(clock[a:b])
            if self._last_clock is not None:
                cand = cand[cand > self._last_clock]
        while True:
            bound = self._bounds[0] if self._bounds else None
            limit = horizon - 1 if bound is None else min(horizon - 1, bound[0])
            if final and bound is None and end_all is not None:
                limit = min(limit, end_all)
            if self.clock is not None and self.rate is None:
                seg = cand[(cand >= self._ep_start) & (cand <= limit)]
            else:
                assert self.period_ns is not None
                last_i = int(np.floor((limit - self._ep_start) / self.period_ns))
                idx = np.arange(self._next_i, max(last_i + 1, self._next_i), dtype=np.int64)
                seg = self._ep_start + np.rint(idx * self.period_ns).astype(np.int64)
                seg = seg[seg <= limit]
                self._next_i += len(seg)
            out_t.append(seg)
            out_e.append(np.full(len(seg), self._ep_index, np.int64))
            out_s.append(np.full(len(seg), self._ep_start, np.int64))
            if bound is None or bound[1] >= horizon:
                break
            self._bounds.pop(0)
            self._ep_index += 1
            self._ep_start = bound[1]
            self._next_i = 0
        ticks = np.concatenate(out_t)
        if len(ticks) and self.clock is not None and self.rate is None:
            self._last_clock = int(ticks[-1])
        return ticks, np.concatenate(out_e), np.concatenate(out_s), len(out_t[-1])

    def _fill(
        self, ticks: np.ndarray, episodes: np.ndarray, starts: np.ndarray, emit: int
    ) -> pa.RecordBatch:
        """Values of the first ``emit`` ticks (the others only bound their reward intervals)."""
        # Where each tick's reward interval (t, end] ends: the next tick of its episode,
        # else just before the next episode's first sample, else (at the very end) nowhere.
        ends = np.concatenate([ticks[1:], [I64_MAX]])
        change = np.flatnonzero(episodes[1:] != episodes[:-1])
        ends[change] = starts[change + 1] - 1
        if episodes[-1] < self._ep_index and self._ep_start is not None:
            ends[-1] = self._ep_start - 1
        ticks, episodes, starts, ends = ticks[:emit], episodes[:emit], starts[:emit], ends[:emit]
        arrays: dict[str, pa.Array] = {"timestamp": pa.array(ticks, pa.int64())}
        arrays["episode"] = pa.array(episodes, pa.int64())
        for c in self.columns:
            if c.column == "episode":
                continue
            t = self.topics[c.topic]
            v = t.values[c.key]
            st = self.stats.columns[c.column]
            st.ticks += len(ticks)
            if c.column in EVENTS:
                lo = np.searchsorted(t.stamps, ticks, side="right")
                hi = np.searchsorted(t.stamps, ends, side="right")
                if c.column == "reward":
                    fin = np.where(np.isnan(v), 0.0, v)
                    cs = np.concatenate([[0.0], np.cumsum(fin)])
                    cnt = np.concatenate([[0], np.cumsum(~np.isnan(v))])
                    total = cs[hi] - cs[lo]
                    seen = (cnt[hi] - cnt[lo]) > 0
                    st.observed += int(seen.sum())
                    arrays[c.column] = pa.array(total, pa.float64(), mask=~seen)
                else:
                    flag = np.concatenate([[0], np.cumsum(np.nan_to_num(v) != 0)])
                    hit = (flag[hi] - flag[lo]) > 0
                    st.observed += int(hit.sum())
                    arrays[c.column] = pa.array(hit, pa.bool_())
                continue
            idx = np.searchsorted(t.stamps, ticks, side="right") - 1
            have = idx >= 0
            safe = np.where(have, idx, 0)
            stamp = t.stamps[safe] if len(t.stamps) else np.zeros(len(ticks), np.int64)
            in_ep = have & (stamp >= starts)
            fresh = in_ep & (ticks - stamp <= self.max_age_ns)
            vals = v[safe] if len(v) else np.full(len(ticks), np.nan)
            ok = fresh & ~np.isnan(vals)
            st.observed += int(ok.sum())
            st.stale += int((in_ep & ~fresh).sum())
            st.never += int((~in_ep).sum())
            arrays[c.column] = pa.array(np.where(ok, vals, 0.0), pa.float64(), mask=~ok)
        if self.clock is not None and self.rate is None and len(ticks) > 1:
            d = np.diff(ticks)
            self.stats.add_clock_intervals(d[episodes[1:] == episodes[:-1]])
        self.stats.ticks += len(ticks)
        self.stats.episodes = int(episodes[-1]) + 1
        self.done_h = int(ticks[-1]) + 1
        return pa.RecordBatch.from_pydict(arrays)

    def _prune(self) -> None:
        if self.done_h is None:
            return
        for t in self.topics.values():
            t.prune(self.done_h)
