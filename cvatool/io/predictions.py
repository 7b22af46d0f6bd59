"""Prediction tables in files: columns by extension, or MCAP topics a Plot panel graphs.

A prediction table (:func:`cvatool.ident.predict.prediction_table`) has
``episode``, maybe ``timestamp``, and for each output ``y.A.f`` the columns
``y.A.f``, ``pred.A.f`` and ``err.A.f``.  As MCAP (docs/contract.md, section 2)
the observed values are the log's own topic ``/obs/<agent>`` (so the file
reads back as a log of those features), the one-step predictions
``/pred/<agent>`` (schema ``cvatool.Prediction.<agent>``) and the errors
``/err/<agent>`` (schema ``cvatool.PredictionError.<agent>``), with the same
field names; a step gets a message on a topic when one of its values is
defined, at the step's log time.  In Foxglove's Plot panel the paths are
``/obs/ball.xc``, ``/pred/ball.xc`` and ``/err/ball.xc``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..contract import Log
from ..errors import LogError

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

    from .mcap import ExtraChannel

__all__ = ["PREDICTION_TOPICS", "prediction_log", "prediction_topics"]

PREDICTION_TOPICS: dict[str, tuple[str, str]] = {
    "pred": ("/pred/", "cvatool.Prediction."),
    "err": ("/err/", "cvatool.PredictionError."),
}
"""Column prefix -> (topic prefix, schema name prefix) of the predictions and their errors."""


def prediction_topics(outputs: list[str]) -> dict[str, list[str]]:
    """The MCAP topics of a prediction table of ``outputs`` (``y.A.f``), with their fields.

    Examples
    --------
    >>> prediction_topics(["y.ball.xc", "y.ball.yc"])["/pred/ball"]
    ['xc', 'yc']
    """
    agents = _by_agent(outputs)
    return {
        f"{head}{agent}": fields
        for head in ("/obs/", *(t for t, _ in PREDICTION_TOPICS.values()))
        for agent, fields in agents.items()
    }


def prediction_log(
    table: pd.DataFrame, path: str | Path, metadata: Mapping[str, str] | None = None
) -> tuple[Log, list[ExtraChannel]]:
    """A prediction table as a log and its extra channels, for an MCAP file (module docstring).

    Write them with ``cvatool.io.write_log(log, path, extra_channels=channels)``.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`cvatool.ident.predict.prediction_table`'s.
    path : str or pathlib.Path
        The ``.mcap`` file it goes to (named in errors).
    metadata : mapping of str to str, optional
        File metadata, e.g. the model and the log.

    Returns
    -------
    log : Log
        The observed features (``/obs/<agent>``), with ``timestamp`` and ``episode``.
    channels : list of ExtraChannel
        ``/pred/<agent>`` and ``/err/<agent>`` for every agent.

    Raises
    ------
    LogError
        A table without its ``y.*``/``pred.*``/``err.*`` triples.
    """
    outputs = [c for c in table.columns if str(c).startswith("y.") and str(c).count(".") == 2]
    for col in outputs:
        for kind in PREDICTION_TOPICS:
            if f"{kind}.{col[2:]}" not in table.columns:
                raise LogError(path, f"not a prediction table: no {kind}.{col[2:]} beside {col}")
    if not outputs:
        raise LogError(path, "not a prediction table: no y.<agent>.<feature> columns")
    keep = [c for c in ("timestamp", "episode") if c in table.columns] + outputs
    log = Log(table=table[keep], metadata=dict(metadata or {}), source=str(path))
    extra = [
        _channel(table, str(path), kind, agent, fields)
        for kind in PREDICTION_TOPICS
        for agent, fields in _by_agent(outputs).items()
    ]
    return log, extra


def _by_agent(outputs: list[str]) -> dict[str, list[str]]:
    agents: dict[str, list[str]] = {}
    for col in outputs:
        _, agent, field = col.split(".", 2)
        agents.setdefault(agent, []).append(field)
    return agents


def _channel(
    table: pd.DataFrame, path: str, kind: str, agent: str, fields: list[str]
) -> ExtraChannel:
    """The ``/pred/<agent>`` or ``/err/<agent>`` channel, its messages built with Arrow."""
    import json

    from ._mcap_build import Plan, payloads
    from .mcap import ExtraChannel, channel_schema

    head, schema_head = PREDICTION_TOPICS[kind]
    topic = f"{head}{agent}"
    columns = [f"{kind}.{agent}.{f}" for f in fields]
    plan = Plan(-1, list(zip(fields, columns, strict=True)))
    arrays = {c: table[c].to_numpy(np.float64) for c in columns}
    episode = table["episode"].to_numpy(np.int64)

    def messages(start: int, stop: int) -> pa.Array:
        import pyarrow as pa

        block = {c: a[start:stop] for c, a in arrays.items()}
        seen = ~np.logical_and.reduce([np.isnan(v) for v in block.values()])
        built = payloads(path, plan, seen, block=block, episode=episode[start:stop])
        # one entry per row: the built message, or null where nothing is defined
        where = pa.array(np.cumsum(seen) - 1, mask=~seen)
        return built.take(where)

    schema = json.dumps(channel_schema(topic, fields)).encode()
    return ExtraChannel(topic, f"{schema_head}{agent}", schema, messages=messages)
