"""Identify every agent of a log in one pass over its rows.

One :class:`cvatool.ident.cva.Accumulator` per agent is fed from the same chunk of
rows, so a table or a stream of chunks (``cvatool.io.iter_batches``) is read
once whatever the number of agents; the searches then use only small matrices.
A chunk is a mapping of column names to numpy arrays of equal length (NaN =
not observed), so no table library is needed here.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..contract import Log, agent_columns, agent_names, input_columns
from ..errors import IdentificationError
from . import cva
from .model import Identification
from .options import SearchOptions
from .procedure import search
from .windows import AgentStats, Columns

if TYPE_CHECKING:
    from .episodes import EpisodeStats

__all__ = [
    "AgentStats",
    "Columns",
    "Result",
    "accumulate_agents",
    "identify_chunks",
    "identify_log",
    "log_chunks",
    "search_agents",
]

Result = dict[str, Identification | IdentificationError]


def identify_log(
    log: Log,
    agents: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    options: SearchOptions | None = None,
    *,
    chunk_rows: int = 65536,
) -> Result:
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
    return identify_chunks(log_chunks(log, chunk_rows), agents, inputs, options)


def log_chunks(log: Log, chunk_rows: int = 65536) -> Iterable[Columns]:
    """The rows of an in-memory log as consecutive column chunks."""
    table = log.table
    arrays = {str(c): table[c].to_numpy() for c in table.columns}
    for lo in range(0, max(len(table), 1), chunk_rows):
        yield {c: a[lo : lo + chunk_rows] for c, a in arrays.items()}


def identify_chunks(
    chunks: Iterable[Columns],
    agents: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    options: SearchOptions | None = None,
) -> Result:
    """Identify agents from consecutive chunks of column arrays (one streaming pass).

    Parameters
    ----------
    chunks : iterable of mapping of str to ndarray
        Consecutive rows, each chunk with the same columns (``episode``
        optional: absent = episode 0).
    agents, inputs, options
        As in :func:`identify_log`.

    Returns
    -------
    dict of str to Identification or IdentificationError
    """
    opts = options or SearchOptions()
    if opts.l_rule == "cv-1se":  # cross-validation by episodes needs them apart
        from .episodes import accumulate_episodes

        ep = accumulate_episodes(chunks, agents, inputs, opts)
        return search_agents(ep.total(), opts, ep)
    big_l, big_k = opts.horizons()
    return search_agents(accumulate_agents(chunks, agents, inputs, big_l, big_k), opts)


def _rows(chunk: Columns) -> int:
    return len(next(iter(chunk.values()))) if chunk else 0


def _matrix(chunk: Columns, columns: Sequence[str], rows: int) -> NDArray[np.float64]:
    out = np.empty((rows, len(columns)), dtype=np.float64)
    for j, c in enumerate(columns):
        out[:, j] = chunk[c]
    return out


def accumulate_agents(
    chunks: Iterable[Columns],
    agents: Sequence[str] | None,
    inputs: Sequence[str] | None,
    l_max: int,
    k_max: int,
    **accumulator: Any,
) -> AgentStats:
    """Feed every requested agent's accumulator from the same chunks (one pass).

    ``accumulator`` goes to each :class:`cvatool.ident.cva.Accumulator` (``row_offset``,
    ``anchor_start``, ``anchor_stop``; ``shifts`` maps an agent to its ``shift``).
    """
    shifts: dict[str, Any] = accumulator.pop("shifts", None) or {}
    accs: dict[str, cva.Accumulator] = {}
    out = AgentStats()
    started = False
    for chunk in chunks:
        if not started:
            started = True
            cols = list(chunk)
            out.inputs = list(inputs) if inputs is not None else input_columns(cols)
            for a in list(agents) if agents is not None else agent_names(cols):
                out.outputs[a] = agent_columns(cols, a)
                if out.outputs[a]:
                    accs[a] = cva.Accumulator(
                        l_max,
                        k_max,
                        len(out.inputs),
                        len(out.outputs[a]),
                        shift=shifts.get(a),
                        **accumulator,
                    )
        rows = _rows(chunk)
        if rows == 0:
            continue
        ep = (
            np.asarray(chunk["episode"], dtype=np.int64)
            if "episode" in chunk
            else np.zeros(rows, np.int64)
        )
        u = _matrix(chunk, out.inputs, rows)
        for a, acc in accs.items():
            acc.update(ep, u, _matrix(chunk, out.outputs[a], rows))
    out.stats = {a: acc.finish() for a, acc in accs.items()}
    return out


def search_agents(
    acc: AgentStats, options: SearchOptions, episodes: EpisodeStats | None = None
) -> Result:
    """Run the l/n search for every agent of ``acc``; a failed agent holds its error.

    ``episodes`` (the same windows, episode by episode) is needed by ``l_rule="cv-1se"``.
    """
    result: Result = {}
    for a, cols in acc.outputs.items():
        if a not in acc.stats:
            result[a] = IdentificationError(a, f"no columns y.{a}.* in the log")
            continue
        try:
            result[a] = search(
                acc.stats[a],
                options,
                agent=a,
                inputs=acc.inputs,
                outputs=cols,
                episodes=None if episodes is None else episodes.agents[a],
            )
        except IdentificationError as err:
            result[a] = err
    return result
