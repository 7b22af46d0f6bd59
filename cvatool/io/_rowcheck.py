"""The row checks of a contract log, chunk by chunk: episodes as blocks, timestamps increasing.

Split out of :mod:`cvatool.io._validate` (which re-exports :class:`RowChecker`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from ..contract import FLAG_COLUMNS
from ..errors import LogError
from ._batches import to_numpy

if TYPE_CHECKING:
    import pandas as pd


def _names(chunk: Any) -> list[str]:
    if isinstance(chunk, pa.RecordBatch | pa.Table):
        return list(chunk.schema.names)
    return [str(c) for c in chunk.columns]


def _values(chunk: Any, name: str) -> np.ndarray:
    """A column of a batch, table or DataFrame as numpy (nulls as NaN)."""
    if isinstance(chunk, pa.RecordBatch | pa.Table):
        return to_numpy(chunk.column(name))
    return np.asarray(chunk[name].to_numpy())


def _rows(chunk: Any) -> int:
    return int(chunk.num_rows) if isinstance(chunk, pa.RecordBatch | pa.Table) else len(chunk)


class RowChecker:
    """Check, chunk by chunk, that timestamps increase strictly within each episode.

    Each episode must also be one block of consecutive rows: an episode that
    comes back after another one started is refused, naming the row.

    Parameters
    ----------
    path : str
        The log, for messages.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        self.rows = 0
        self._last: dict[int, int] = {}
        self._episodes: set[int] = set()
        self._current: int | None = None
        self._run = self._longest_run = 0

    def check(self, chunk: pa.RecordBatch | pa.Table | pd.DataFrame) -> None:
        """Check the next chunk (already conformed); raise LogError on a violation.

        Besides the timestamps, no value may be infinite: NaN means "not
        observed", an infinity is always a broken recording; and a row can be
        ``truncated`` only where it is ``done``.
        """
        names = _names(chunk)
        rows = _rows(chunk)
        if "truncated" in names and "done" in names:
            bad = np.flatnonzero(_values(chunk, "truncated") & ~_values(chunk, "done"))
            if bad.size:
                raise LogError(
                    self.path,
                    f"column 'truncated' is true where 'done' is false "
                    f"(row {self.rows + int(bad[0])})",
                )
        for name in names:
            if name in ("timestamp", "episode", *FLAG_COLUMNS):
                continue
            values = _values(chunk, name)
            if values.dtype.kind == "f":
                bad = np.flatnonzero(np.isinf(values))
                if bad.size:
                    row = self.rows + int(bad[0])
                    raise LogError(self.path, f"column '{name}' has an infinite value (row {row})")
        if "episode" in names and rows:
            self._check_blocks(_values(chunk, "episode"))
        if "timestamp" in names and rows:
            episode = _values(chunk, "episode")
            stamp = _values(chunk, "timestamp")
            order = np.argsort(episode, kind="stable")
            ep, ts = episode[order], stamp[order]
            same = ep[1:] == ep[:-1]
            bad = np.flatnonzero(same & (ts[1:] <= ts[:-1]))
            if bad.size:
                row = int(order[1:][bad].min())
                self._fail(int(episode[row]), row)
            starts = np.flatnonzero(np.r_[True, ~same])
            ends = np.r_[starts[1:] - 1, len(ep) - 1]
            for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
                key = int(ep[s])
                last = self._last.get(key)
                if last is not None and int(ts[s]) <= last:
                    self._fail(key, int(order[s]))
                self._last[key] = int(ts[e])
        self.rows += rows

    def _check_blocks(self, episode: np.ndarray) -> None:
        """Episodes are contiguous blocks: one that comes back after another is refused."""
        starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
        lengths = np.diff(np.r_[starts, len(episode)])
        for start, length in zip(starts.tolist(), lengths.tolist(), strict=True):
            value = int(episode[start])
            if value == self._current:  # the episode goes on from the previous chunk
                self._run += length
            elif value in self._episodes:
                hint = (
                    "the episodes alternate every row"
                    if self._longest_run <= 1
                    else "each episode must be one block of consecutive rows"
                )
                raise LogError(
                    self.path,
                    f"episode {value} appears again at row "
                    f"{self.rows + start}, after episode {self._current}: "
                    f"{hint}",
                )
            else:
                self._episodes.add(value)
                self._current, self._run = value, length
            self._longest_run = max(self._longest_run, self._run)

    def _fail(self, episode: int, row: int) -> None:
        raise LogError(
            self.path,
            f"timestamps not strictly increasing in episode {episode} (row {self.rows + row})",
        )

    def finish(self) -> None:
        """Raise LogError if no row was seen at all (an empty log)."""
        if self.rows == 0:
            raise LogError(self.path, "empty log (no rows)")
