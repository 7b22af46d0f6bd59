"""The log contract (``docs/contract.md`` section 1) in code.

A log is one table, one row per time step, in time order::

    timestamp  int64 ns (optional)   episode  int64 (optional, absent = 0)
    u.<name>   float64 inputs         y.<agent>.<name>  float64 outputs, NaN = unobserved
    reward     float64 (optional)     done     bool (optional)
    truncated  bool (optional: with done, the episode was cut by a limit)
    truth.<object>.<name>  float64 (optional: a simulator's ground truth, world units;
                           analysis ignores it)

Arrays handed to the numerical core are ``(n_samples, n_channels)``: time on
axis 0, like the table's rows.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

CONTRACT_VERSION = "1"
"""Value of the ``cvatool.contract`` metadata key and of ``contract`` in model files."""

CONTRACT_KEY = "cvatool.contract"
"""The log metadata key that holds :data:`CONTRACT_VERSION`."""

NAME_RE = re.compile(r"^[A-Za-z0-9_]+$")
INPUT_RE = re.compile(r"^u\.([A-Za-z0-9_]+)$")
OUTPUT_RE = re.compile(r"^y\.([A-Za-z0-9_]+)\.([A-Za-z0-9_]+)$")
TRUTH_RE = re.compile(r"^truth\.([A-Za-z0-9_]+)\.([A-Za-z0-9_]+)$")
SPECIAL_COLUMNS = ("timestamp", "episode", "reward", "done", "truncated")
FLAG_COLUMNS = ("done", "truncated")
"""The bool columns."""


@dataclass(frozen=True)
class Log:
    """One validated log: the contract's table plus its file metadata.

    Attributes
    ----------
    table : pandas.DataFrame
        Columns as in the contract; ``episode`` is always present (int64)
        after reading, ``timestamp`` only if the source had it.
    metadata : dict of str to str
        File key-value metadata (``cvatool.contract``, units, sim settings).
    source : str
        Where the log came from (a path, or ``-`` for stdin), for messages.
    """

    table: pd.DataFrame
    metadata: dict[str, str] = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def inputs(self) -> list[str]:
        """The ``u.*`` columns, in table order."""
        return input_columns(self.table.columns)

    @property
    def agents(self) -> list[str]:
        """The agent names with ``y.<agent>.*`` columns, in table order."""
        return agent_names(self.table.columns)

    def outputs(self, agent: str) -> list[str]:
        """The ``y.<agent>.*`` columns of one agent, in table order."""
        return agent_columns(self.table.columns, agent)


def truth_columns(columns: Iterable[str]) -> list[str]:
    """The ``truth.<object>.<name>`` columns (ground truth; analysis ignores them), in order."""
    return [c for c in columns if TRUTH_RE.match(c)]


def input_columns(columns: Iterable[str]) -> list[str]:
    """Return the input (``u.*``) columns, in order."""
    return [c for c in columns if INPUT_RE.match(c)]


def output_columns(columns: Iterable[str]) -> list[str]:
    """Return every output (``y.*.*``) column, in order."""
    return [c for c in columns if OUTPUT_RE.match(c)]


def agent_names(columns: Iterable[str]) -> list[str]:
    """Return the distinct agent names of the output columns, in first-seen order."""
    seen: dict[str, None] = {}
    for c in columns:
        m = OUTPUT_RE.match(c)
        if m:
            seen.setdefault(m.group(1), None)
    return list(seen)


def agent_columns(columns: Iterable[str], agent: str) -> list[str]:
    """Return the columns ``y.<agent>.*``, in order."""
    prefix = f"y.{agent}."
    return [c for c in columns if c.startswith(prefix) and OUTPUT_RE.match(c)]


def select_columns(columns: Sequence[str], patterns: Sequence[str]) -> list[str]:
    """Return the columns matching any of the shell-style glob ``patterns``.

    Order follows ``columns``; a column matched twice appears once.
    """
    return [c for c in columns if any(fnmatch.fnmatchcase(c, p) for p in patterns)]


def agent_glob(agent: str) -> str:
    """The column glob that ``--agent NAME`` stands for: ``y.NAME.*``."""
    return f"y.{agent}.*"
