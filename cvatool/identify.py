"""Identify every agent of a log in one pass over its rows (issue 4, library side).

One :class:`cvatool.cva.Accumulator` per agent is fed from the same chunk of
rows, so a table or a stream of chunks (``cvatool.io.iter_chunks``) is read
once whatever the number of agents; the searches then use only small matrices.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from . import cva, order
from .contract import Log, agent_columns, agent_names, input_columns
from .errors import IdentificationError

Result = dict[str, order.Identification | IdentificationError]


def identify_log(log: Log, agents: Sequence[str] | None = None,
                 inputs: Sequence[str] | None = None,
                 options: order.SearchOptions | None = None, *,
                 chunk_rows: int = 65536) -> Result:
    """Identify agents of an in-memory log.

    Parameters
    ----------
    log : Log
        Table with ``episode``, ``u.*`` and ``y.<agent>.*`` columns.
    agents : sequence of str, optional
        Agent names (default: every agent in the table).
    inputs : sequence of str, optional
        Input columns (default: every ``u.*`` column).
    options : SearchOptions, optional
    chunk_rows : int
        Rows handed to the accumulators at a time.

    Returns
    -------
    dict of str to Identification or IdentificationError
        One entry per agent, in order; a failed agent holds its error.
    """
    table = log.table
    chunks = (table.iloc[lo:lo + chunk_rows] for lo in range(0, max(len(table), 1), chunk_rows))
    return identify_chunks(chunks, agents, inputs, options)


def identify_chunks(chunks: Iterable[pd.DataFrame], agents: Sequence[str] | None = None,
                    inputs: Sequence[str] | None = None,
                    options: order.SearchOptions | None = None) -> Result:
    """Identify agents from consecutive DataFrame chunks (one streaming pass).

    Parameters
    ----------
    chunks : iterable of pandas.DataFrame
        Consecutive rows, each chunk with the same columns (``episode``
        optional: absent = episode 0).
    agents, inputs, options
        As in :func:`identify_log`.

    Returns
    -------
    dict of str to Identification or IdentificationError
    """
    opts = options or order.SearchOptions()
    big_l, big_k = opts.horizons()
    return search_agents(accumulate_agents(chunks, agents, inputs, big_l, big_k), opts)


@dataclass
class AgentStats:
    """Per-agent window statistics of one pass (or one row range) over a log.

    Attributes
    ----------
    inputs : list of str
        The input columns (shared by every agent).
    outputs : dict of str to list of str
        Each requested agent's output columns (empty: not in the log).
    stats : dict of str to WindowStats
        The accumulated statistics of each agent that has columns.
    """

    inputs: list[str] = field(default_factory=list)
    outputs: dict[str, list[str]] = field(default_factory=dict)
    stats: dict[str, cva.WindowStats] = field(default_factory=dict)

    def merge(self, other: AgentStats) -> AgentStats:
        """Combine two row ranges' statistics (exact; see :meth:`WindowStats.merge`)."""
        merged = {a: st.merge(other.stats[a]) for a, st in self.stats.items()}
        return AgentStats(self.inputs, self.outputs, merged)


def accumulate_agents(chunks: Iterable[pd.DataFrame], agents: Sequence[str] | None,
                      inputs: Sequence[str] | None, l_max: int, k_max: int,
                      **accumulator: Any) -> AgentStats:
    """Feed every requested agent's accumulator from the same chunks (one pass).

    ``accumulator`` goes to each :class:`cvatool.cva.Accumulator` (``row_offset``,
    ``anchor_start``, ``anchor_stop``; ``shifts`` maps an agent to its ``shift``).
    """
    shifts: dict[str, Any] = accumulator.pop("shifts", None) or {}
    accs: dict[str, cva.Accumulator] = {}
    out = AgentStats()
    started = False
    for chunk in chunks:
        if not started:
            started = True
            cols = list(chunk.columns)
            out.inputs = list(inputs) if inputs is not None else input_columns(cols)
            for a in list(agents) if agents is not None else agent_names(cols):
                out.outputs[a] = agent_columns(cols, a)
                if out.outputs[a]:
                    accs[a] = cva.Accumulator(l_max, k_max, len(out.inputs), len(out.outputs[a]),
                                              shift=shifts.get(a), **accumulator)
        if len(chunk) == 0:
            continue
        ep = (chunk["episode"].to_numpy(np.int64) if "episode" in chunk.columns
              else np.zeros(len(chunk), np.int64))
        u = chunk[out.inputs].to_numpy(np.float64) if out.inputs else np.zeros((len(chunk), 0))
        for a, acc in accs.items():
            acc.update(ep, u, chunk[out.outputs[a]].to_numpy(np.float64))
    out.stats = {a: acc.finish() for a, acc in accs.items()}
    return out


def search_agents(acc: AgentStats, options: order.SearchOptions) -> Result:
    """Run the l/n search for every agent of ``acc``; a failed agent holds its error."""
    result: Result = {}
    for a, cols in acc.outputs.items():
        if a not in acc.stats:
            result[a] = IdentificationError(a, f"no columns y.{a}.* in the log")
            continue
        try:
            result[a] = order.search(acc.stats[a], options, agent=a, inputs=acc.inputs,
                                     outputs=cols)
        except IdentificationError as err:
            result[a] = err
    return result
