"""Identify one log too big for one machine: accumulate row ranges apart, merge, search.

The one-pass statistics of :mod:`cvatool.ident.cva` are sums over windows, each
window counted at its anchor row.  A log of ``N`` rows is cut into anchor
ranges ``[a_i, a_{i+1})``; part ``i`` reads the rows its windows touch
(:func:`cvatool.ident.cva.rows_needed`: ``l_max`` rows before its first anchor and
``k_max - 1`` after its last), counts only its own anchors, and the parts'
:class:`~cvatool.ident.cva.WindowStats` merge exactly (episode boundaries and NaN
gaps at a range edge included, since every window sees all of its rows).
The search then runs once on the merged, small matrices.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import io
from ..contract import agent_columns, agent_names, input_columns
from ..errors import CvatoolError, LogError, OptionError
from ..ident import cva
from ..ident.accumulate import finite_means
from ..ident.agents import AgentStats, Columns, accumulate_agents, search_agents
from ..ident.options import SearchOptions
from .batch import Executor, run_ordered
from .pipeline import LogResult, result_of

if TYPE_CHECKING:
    from ..io.mapping import Mapping

__all__ = ["accumulate_range", "anchor_ranges", "identify_split"]

Shifts = dict[str, np.ndarray]


def anchor_ranges(n_rows: int, parts: int) -> list[tuple[int, int]]:
    """Cut anchors ``0 .. n_rows-1`` into ``parts`` contiguous ranges of near-equal size."""
    edges = np.linspace(0, n_rows, max(1, min(parts, n_rows)) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _rows(
    log: str, columns: Sequence[str] | None, lo: int, hi: int, mapping: Mapping | None = None
) -> Iterator[Columns]:
    """The rows ``[lo, hi)`` of a log, streamed in chunks (earlier rows are skipped)."""
    row = 0
    for batch in io.iter_batches(log, columns=columns, chunk_rows=65536, mapping=mapping):
        a, b = max(lo - row, 0), min(hi - row, batch.num_rows)
        row += batch.num_rows
        if b > a:
            yield io.batch_arrays(batch.slice(a, b - a))
        if row >= hi:
            return


def accumulate_range(
    log: str,
    anchors: tuple[int, int],
    *,
    columns: Sequence[str] | None,
    agents: Sequence[str] | None,
    l_max: int,
    k_max: int,
    shifts: Shifts | None = None,
    mapping: Mapping | None = None,
) -> AgentStats:
    """Accumulate every agent's windows anchored in ``anchors`` (one worker's part).

    Parameters
    ----------
    log : str
        Path of the log (every worker reads it; ``-`` is not splittable).
    anchors : (int, int)
        The anchor rows ``[start, stop)`` this part counts.
    columns, agents
        Column globs read and agents identified.
    l_max, k_max : int
        The search's largest horizons.
    shifts : dict, optional
        Per-agent channel shifts shared by all parts (merging re-shifts
        exactly otherwise, at the cost of rounding).
    mapping : Mapping, optional
        For a foreign log: every part aligns the log up to its rows (the
        alignment is deterministic, so the parts see the same rows).
    """
    start, stop = anchors
    lo, hi = cva.rows_needed(start, stop, l_max, k_max, 2**62)
    return accumulate_agents(
        _rows(log, columns, lo, hi, mapping), agents, None, l_max, k_max, shifts=shifts,
        row_offset=lo, anchor_start=start, anchor_stop=stop,
    )  # fmt: skip


def _shifts(
    log: str,
    columns: Sequence[str] | None,
    agents: Sequence[str] | None,
    mapping: Mapping | None = None,
) -> Shifts:
    """Channel shifts shared by every part: the first chunk's finite means, as one pass uses."""
    batches = io.iter_batches(log, columns=columns, chunk_rows=65536, mapping=mapping)
    batch = next(iter(batches), None)
    if batch is None:
        raise LogError(log, "the log has no rows")
    names = list(batch.schema.names)
    ins = input_columns(names)
    shifts: Shifts = {}
    for a in agents or agent_names(names):
        shifts[a] = finite_means(io.batch_matrix(batch, ins + agent_columns(names, a)))
    return shifts


def _count_rows(log: str, columns: Sequence[str] | None, mapping: Mapping | None = None) -> int:
    batches = io.iter_batches(log, columns=columns, chunk_rows=262144, mapping=mapping)
    return sum(b.num_rows for b in batches)


def identify_split(
    log: str,
    parts: int,
    *,
    columns: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    options: SearchOptions | None = None,
    executor: Executor = "process",
    scheduler: str | None = None,
    jobs: int = 1,
    out_dir: Any = None,
    mapping: Mapping | None = None,
) -> LogResult:
    """Identify the agents of one log from ``parts`` row ranges reduced on workers.

    Results equal :func:`cvatool.jobs.pipeline.identify_path` on the same log
    (to rounding, ~1e-12 relative).  With a ``mapping`` (a foreign log), each
    part aligns the log from its start up to its rows: correct, but a bag is
    better converted once and the Parquet log split.

    Raises
    ------
    LogError
        The log cannot be read, or is standard input.
    CvatoolError
        A part failed (its message says which).
    """
    if log == "-":
        raise LogError(log, "standard input cannot be split by row ranges; use a file")
    opts = options or SearchOptions()
    if opts.l_rule == "cv-1se":
        raise OptionError(
            "l_rule",
            opts.l_rule,
            "a rule other than cv-1se",
            "l_rule cv-1se cross-validates whole episodes: identify the log "
            "without splitting it by rows",
        )
    l_max, k_max = opts.horizons()
    shifts = _shifts(log, columns, agents, mapping)
    ranges = anchor_ranges(_count_rows(log, columns, mapping), parts)
    job = functools.partial(
        _accumulate_part, log, columns=columns, agents=agents, l_max=l_max, k_max=k_max,
        shifts=shifts, mapping=mapping,
    )  # fmt: skip
    keys = [f"{a}:{b}" for a, b in ranges]
    merged: AgentStats | None = None
    for outcome in run_ordered(job, keys, jobs=jobs, executor=executor, scheduler=scheduler):
        if outcome.error is not None or outcome.value is None:
            raise CvatoolError(outcome.error or f"{log}: rows {outcome.item} failed")
        merged = outcome.value if merged is None else merged.merge(outcome.value)
    assert merged is not None
    return result_of(log, search_agents(merged, opts), out_dir)


def _accumulate_part(log: str, key: str, **kw: Any) -> AgentStats:
    start, stop = (int(v) for v in key.split(":"))
    return accumulate_range(log, (start, stop), **kw)
