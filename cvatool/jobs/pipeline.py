"""Per-log jobs: read one log, identify its agents, write the model files.

These are the units of work that the batch runner (:mod:`cvatool.jobs.batch`)
sends to processes or to a Dask cluster, so they take and return only
picklable, JSON-ready values.  They touch files only through :mod:`cvatool.io`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import io
from ..contract import agent_names, input_columns
from ..errors import IdentificationError, LogError
from ..ident.agents import Result, identify_chunks
from ..ident.model import Model
from ..ident.options import SearchOptions

__all__ = ["AgentResult", "LogResult", "identify_path", "model_path"]


@dataclass(frozen=True)
class AgentResult:
    """One agent of one log: its model document, or why it could not be identified."""

    agent: str
    model: dict[str, Any] | None = None
    error: str | None = None
    path: str | None = None


@dataclass(frozen=True)
class LogResult:
    """Every requested agent of one log, in the log's agent order."""

    log: str
    agents: list[AgentResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether every agent was identified."""
        return all(a.error is None for a in self.agents)


def model_path(out_dir: str | Path, log: str, agent: str, nested: bool) -> Path:
    """Where a model file goes: ``DIR/<agent>.json``, or ``DIR/<log stem>/<agent>.json``.

    The nested form is used when one command identifies several logs, so that
    the same agent of two logs never overwrites one file.
    """
    base = Path(out_dir)
    if nested:
        stem = "stdin" if log == "-" else Path(log).name.split(".")[0]
        base = base / stem
    return base / f"{agent}.json"


def identify_path(
    log: str,
    *,
    columns: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    options: SearchOptions | None = None,
    out_dir: str | Path | None = None,
    nested: bool = False,
    chunk_rows: int = 65536,
) -> LogResult:
    """Identify the agents of one log in one streaming pass (issue 4).

    Parameters
    ----------
    log : str
        Path of a Parquet or MCAP log, or ``-`` for stdin.
    columns : sequence of str, optional
        Column globs to read (``--inputs``/``--agent``/``--outputs``).
    agents : sequence of str, optional
        The agents to identify (default: every agent among the columns read).
    options : SearchOptions, optional
        The l/n search.
    out_dir : path, optional
        Write each identified model to :func:`model_path` (atomically).
    nested : bool
        Use one sub-folder per log (several logs in one command).
    chunk_rows : int
        Rows per streamed chunk.

    Returns
    -------
    LogResult

    Raises
    ------
    LogError
        The log cannot be read, or has no inputs or no agents to identify.
    """
    chunks = map(io.batch_arrays, io.iter_batches(log, columns=columns, chunk_rows=chunk_rows))
    first = next(chunks, None)
    if first is None:
        raise LogError(log, "the log has no rows")
    names = list(first)
    _check_columns(log, names, agents)

    def all_chunks() -> Any:
        yield first
        yield from chunks

    results = identify_chunks(all_chunks(), agents=agents, options=options)
    outputs = {a: [c for c in names if c.startswith(f"y.{a}.")] for a in results}
    return result_of(log, input_columns(names), outputs, results, out_dir, nested)


def result_of(
    log: str,
    inputs: Sequence[str],
    outputs: dict[str, list[str]],
    results: Result,
    out_dir: str | Path | None = None,
    nested: bool = False,
) -> LogResult:
    """Model documents (written to ``out_dir`` if given) or errors, per agent of one log."""
    out: list[AgentResult] = []
    for agent, res in results.items():
        if isinstance(res, IdentificationError):
            out.append(AgentResult(agent, error=f"{log}: {res}"))
            continue
        model = Model.from_identification(res, agent, inputs, outputs[agent], source=log)
        doc = model.to_dict()
        target = None
        if out_dir is not None:
            target = model_path(out_dir, log, agent, nested)
            target.parent.mkdir(parents=True, exist_ok=True)
            io.write_json_atomic(target, doc)
        out.append(AgentResult(agent, model=doc, path=None if target is None else str(target)))
    return LogResult(log, out)


def _check_columns(log: str, names: Sequence[str], agents: Sequence[str] | None) -> None:
    """A log needs input columns and, for each requested agent, its output columns."""
    if not input_columns(names):
        raise LogError(log, "no input columns u.* to identify with")
    present = agent_names(names)
    if not present:
        raise LogError(log, "no output columns y.<agent>.* to identify")
    for a in agents or []:
        if a not in present:
            raise LogError(log, f"no columns y.{a}.* (agents: {', '.join(present)})")
