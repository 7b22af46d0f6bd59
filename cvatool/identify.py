"""Identify every agent of a log in one pass over its rows (issue 4, library side).

One :class:`cvatool.cva.Accumulator` per agent is fed from the same chunk of
rows, so a table or a stream of chunks (``cvatool.io.iter_chunks``) is read
once whatever the number of agents; the searches then use only small matrices.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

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
    accs: dict[str, cva.Accumulator] = {}
    outs: dict[str, list[str]] = {}
    ins: list[str] = []
    names: list[str] = []
    for chunk in chunks:
        if not names and not accs:
            cols = list(chunk.columns)
            ins = list(inputs) if inputs is not None else input_columns(cols)
            names = list(agents) if agents is not None else agent_names(cols)
            for a in names:
                outs[a] = agent_columns(cols, a)
                if outs[a]:
                    accs[a] = cva.Accumulator(big_l, big_k, len(ins), len(outs[a]))
        if len(chunk) == 0:
            continue
        ep = (chunk["episode"].to_numpy(np.int64) if "episode" in chunk.columns
              else np.zeros(len(chunk), np.int64))
        u = chunk[ins].to_numpy(np.float64) if ins else np.zeros((len(chunk), 0))
        for a, acc in accs.items():
            acc.update(ep, u, chunk[outs[a]].to_numpy(np.float64))
    result: Result = {}
    for a in names:
        if a not in accs:
            result[a] = IdentificationError(a, f"no columns y.{a}.* in the log")
            continue
        try:
            result[a] = order.search(accs[a].finish(), opts, agent=a, inputs=ins,
                                     outputs=outs[a])
        except IdentificationError as err:
            result[a] = err
    return result
