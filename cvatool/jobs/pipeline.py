"""The one identify path: a log in, one :class:`~cvatool.ident.model.Model` (or error) per agent.

:func:`identify_path` reads a log file (or takes a log in memory), identifies
every agent in one pass, and returns a :class:`LogResult` of dataclasses; with
``out_dir`` it writes each model with :func:`cvatool.io.write_model`.  The
``identify`` and ``classify`` commands, the row-range split (through
:func:`result_of`) and the reproductions all go through it.  Its results are
picklable, so the batch runner (:mod:`cvatool.jobs.batch`) can send it to
processes or to a Dask cluster.  Files are touched only through
:mod:`cvatool.io`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .. import io
from ..contract import Log, agent_names, input_columns
from ..errors import IdentificationError, LogError
from ..ident.agents import Columns, Result, identify_chunks, log_chunks
from ..ident.model import Model
from ..ident.options import SearchOptions

if TYPE_CHECKING:
    from ..io.mapping import Mapping

__all__ = ["AgentResult", "LogResult", "identify_path", "model_path"]


@dataclass(frozen=True)
class AgentResult:
    """One agent of one log: its model, or why it could not be identified.

    Attributes
    ----------
    agent : str
    model : Model or None
        The identified model (None when it failed).
    error : str or None
        The one-line reason, naming the log and the agent.
    path : str or None
        The model file written (with ``out_dir``).
    problem : str or None
        The reason alone (``error`` without the log and the agent).
    """

    agent: str
    model: Model | None = None
    error: str | None = None
    path: str | None = None
    problem: str | None = None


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
    log: str | Path | Log,
    *,
    columns: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    options: SearchOptions | None = None,
    out_dir: str | Path | None = None,
    nested: bool = False,
    chunk_rows: int = 65536,
    mapping: Mapping | None = None,
) -> LogResult:
    """Identify the agents of one log in one streaming pass.

    Parameters
    ----------
    log : str, Path or Log
        Path of a Parquet or MCAP log (streamed), ``-`` for stdin, or a log in
        memory (its ``source`` names it).
    columns : sequence of str, optional
        Column globs to read (the inputs, agents and outputs selected); not
        used for a log in memory.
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
    mapping : Mapping, optional
        For a foreign log (a ROS bag, another writer's MCAP): the columns
        and the time grid (see :func:`cvatool.io.read_log`).

    Returns
    -------
    LogResult

    Raises
    ------
    LogError
        The log cannot be read, or has no inputs or no agents to identify.
    """
    if isinstance(log, Log):
        source = log.source
        chunks: Iterator[Columns] = iter(log_chunks(log, chunk_rows))
    else:
        source = str(log)
        chunks = map(io.batch_arrays, io.iter_batches(log, columns=columns,
                                                      chunk_rows=chunk_rows, mapping=mapping))
    first = next(chunks, None)
    if first is None:
        raise LogError(source, "the log has no rows")
    _check_columns(source, list(first), agents)

    def all_chunks() -> Iterable[Columns]:
        yield first
        yield from chunks

    results = identify_chunks(all_chunks(), agents=agents, options=options)
    return result_of(source, results, out_dir, nested)


def result_of(
    log: str,
    results: Result,
    out_dir: str | Path | None = None,
    nested: bool = False,
) -> LogResult:
    """The models (written to ``out_dir`` if given) or errors, per agent of one log."""
    out: list[AgentResult] = []
    for agent, res in results.items():
        if isinstance(res, IdentificationError):
            out.append(AgentResult(agent, error=f"{log}: {res}", problem=res.problem))
            continue
        model = Model.of(res, source=log)
        target = None
        if out_dir is not None:
            target = model_path(out_dir, log, agent, nested)
            io.write_model(model, target)
        out.append(AgentResult(agent, model=model, path=None if target is None else str(target)))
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
