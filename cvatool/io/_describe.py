"""What ``inspect`` shows of one log: its summary, or a foreign log's topics without a mapping."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ._routes import describe_topics, route
from ._summary import LogSummary, summarize

if TYPE_CHECKING:
    from .foreign import LogTopics
    from .mapping import Mapping


def describe(
    path: str | Path,
    columns: Sequence[str] | None = None,
    *,
    salvage: bool = False,
    mapping: Mapping | None = None,
    fields: bool = False,
    stamp: str = "header",
) -> LogSummary | LogTopics:
    """What ``inspect`` shows: a log's summary, or the topics of a foreign log without a mapping.

    Parameters
    ----------
    path, columns, salvage, mapping
        As for :func:`summarize`.
    fields : bool
        For a foreign log without a mapping: list each topic's numeric fields too.
    stamp : {"header", "log"}
        For a foreign log without a mapping: which times the topic figures are of.

    Raises
    ------
    LogError
        As for :func:`read_log`.
    """
    if route(path, mapping)[0] == "unmapped":
        return describe_topics(path, fields=fields, stamp=stamp)
    return summarize(path, columns, salvage=salvage, mapping=mapping)
