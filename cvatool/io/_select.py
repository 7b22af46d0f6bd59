"""Column selection by glob: ``--inputs 'u.*'``, ``--agent ball``, ``--outputs GLOB``."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from ..contract import (
    SPECIAL_COLUMNS,
    agent_glob,
    agent_names,
    input_columns,
    output_columns,
    select_columns,
)
from ..errors import LogError

DEFAULT_GLOBS = ("u.*", "y.*")
AGENT_GLOB_RE = re.compile(r"^y\.([A-Za-z0-9_]+)\.\*$")


def split_globs(text: str | None) -> list[str]:
    """Split a comma-separated option value into globs (``None`` or blank -> [])."""
    if not text:
        return []
    return [p.strip() for p in text.split(",") if p.strip()]


def column_globs(
    *,
    inputs: str | None = None,
    agent: str | Sequence[str] | None = None,
    outputs: str | None = None,
) -> list[str] | None:
    """The globs that the command-line options select, for ``read_log(columns=...)``.

    Parameters
    ----------
    inputs : str, optional
        Comma-separated globs of input columns; default ``u.*``.
    agent : str or sequence of str, optional
        Agent names, each standing for ``y.<agent>.*``.
    outputs : str, optional
        Comma-separated globs of output columns.

    Returns
    -------
    list of str or None
        None when no option narrows the choice (read every column).
    """
    agents = [agent] if isinstance(agent, str) else list(agent or [])
    out = split_globs(outputs) + [agent_glob(a) for a in agents]
    ins = split_globs(inputs)
    if not ins and not out:
        return None
    return (ins or ["u.*"]) + (out or ["y.*"])


def resolve_globs(path: str, columns: Sequence[str], globs: Sequence[str] | None) -> list[str]:
    """Return the columns to read: the special ones present plus the data columns matched.

    The defaults ``u.*`` and ``y.*`` may match nothing (a log without inputs);
    any other glob must match a column.

    Raises
    ------
    LogError
        A glob that matches no column.
    """
    if globs is None:
        return list(columns)
    data = [c for c in columns if c not in SPECIAL_COLUMNS]
    for g in globs:
        if g not in DEFAULT_GLOBS and not select_columns(data, [g]):
            agent = AGENT_GLOB_RE.match(g)
            if agent:
                known = ", ".join(agent_names(data)) or "none"
                raise LogError(path, f"no agent {agent.group(1)!r} (agents: {known})")
            raise LogError(path, f"no column matches {g!r}")
    chosen = set(select_columns(data, list(globs)))
    return [c for c in columns if c in SPECIAL_COLUMNS or c in chosen]


@dataclass(frozen=True)
class Selection:
    """The input and output columns a command works on.

    Attributes
    ----------
    inputs : list of str
        ``u.*`` columns, in table order.
    outputs : list of str
        ``y.<agent>.*`` columns, in table order.
    """

    inputs: list[str]
    outputs: list[str]

    @property
    def columns(self) -> list[str]:
        """Inputs then outputs."""
        return self.inputs + self.outputs

    @property
    def agents(self) -> list[str]:
        """The agents of the selected outputs, in first-seen order."""
        return agent_names(self.outputs)


def select(
    path: str,
    columns: Sequence[str],
    *,
    inputs: str | None = None,
    agent: str | None = None,
    outputs: str | None = None,
) -> Selection:
    """Choose input and output columns among ``columns`` from the command-line options.

    Parameters
    ----------
    path : str
        The log, for messages.
    columns : sequence of str
        The log's columns.
    inputs : str, optional
        Comma-separated globs matched against the ``u.*`` columns; default all.
    agent : str, optional
        An agent name: its ``y.<agent>.*`` columns.
    outputs : str, optional
        Comma-separated globs matched against the ``y.*.*`` columns.  With
        ``agent`` too, the union.  Default (neither): every output column.

    Returns
    -------
    Selection

    Raises
    ------
    LogError
        An unknown agent, or a glob that matches no column of its kind.
    """
    ins, outs = input_columns(columns), output_columns(columns)
    in_globs = split_globs(inputs) or ["u.*"]
    for g in split_globs(inputs):
        if not select_columns(ins, [g]):
            raise LogError(path, f"no input column matches {g!r}")
    out_globs = split_globs(outputs)
    for g in out_globs:
        if not select_columns(outs, [g]):
            raise LogError(path, f"no output column matches {g!r}")
    if agent is not None:
        known = agent_names(outs)
        if agent not in known:
            raise LogError(path, f"no agent {agent!r} (agents: {', '.join(known) or 'none'})")
        out_globs.append(agent_glob(agent))
    return Selection(
        inputs=select_columns(ins, in_globs),
        outputs=select_columns(outs, out_globs or ["y.*"]),
    )
