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
from ..ident.agents import Columns, Result, identify_chunks, log_chunks, search_agents
from ..ident.model import Model
from ..ident.options import SearchOptions
from .batch import format_trace

if TYPE_CHECKING:
    import numpy as np

    from ..ident.bootstrap import Bootstrap
    from ..io.mapping import Mapping

__all__ = [
    "AgentResult",
    "BootstrapResult",
    "LogResult",
    "bootstrap_path",
    "identify_path",
    "model_path",
]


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
    trace : str or None
        The traceback of the error, as text (shown by ``cvatool --debug``).
    """

    agent: str
    model: Model | None = None
    error: str | None = None
    path: str | None = None
    problem: str | None = None
    trace: str | None = field(default=None, repr=False, compare=False)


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
    source, chunks = _chunks(log, columns, agents, chunk_rows, mapping)
    results = identify_chunks(chunks, agents=agents, options=options)
    return result_of(source, results, out_dir, nested)


def _chunks(
    log: str | Path | Log,
    columns: Sequence[str] | None,
    agents: Sequence[str] | None,
    chunk_rows: int,
    mapping: Mapping | None = None,
) -> tuple[str, Iterable[Columns]]:
    """The log's name and its rows as column chunks, its columns checked on the first."""
    if isinstance(log, Log):
        source = log.source
        chunks: Iterator[Columns] = iter(log_chunks(log, chunk_rows))
    else:
        source = str(log)
        chunks = map(
            io.batch_arrays,
            io.iter_batches(log, columns=columns, chunk_rows=chunk_rows, mapping=mapping),
        )
    first = next(chunks, None)
    if first is None:
        raise LogError(source, "the log has no rows")
    _check_columns(source, list(first), agents)

    def all_chunks() -> Iterable[Columns]:
        yield first
        yield from chunks

    return source, all_chunks()


@dataclass(frozen=True)
class BootstrapResult:
    """One log's full fit and its episode bootstrap (:func:`bootstrap_path`)."""

    log: LogResult
    bootstrap: Bootstrap


def bootstrap_path(
    log: str | Path | Log,
    *,
    replicates: int,
    seed: int | np.random.SeedSequence | None = None,
    columns: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    options: SearchOptions | None = None,
    out_dir: str | Path | None = None,
    nested: bool = False,
    chunk_rows: int = 65536,
    mapping: Mapping | None = None,
) -> BootstrapResult:
    """Identify the agents of one log and bootstrap their search over its episodes.

    One streaming pass accumulates every agent's statistics per episode
    (:func:`cvatool.ident.episodes.accumulate_episodes`); the full fit is
    their sum (equal to :func:`identify_path` to rounding), and each of the
    ``replicates`` resamples is one weighted sum and one search
    (:func:`cvatool.ident.bootstrap.bootstrap`).

    Parameters
    ----------
    log, columns, agents, options, out_dir, nested, chunk_rows, mapping
        As in :func:`identify_path`.
    replicates : int
        B, the number of resamples.
    seed : int or SeedSequence, optional
        The resampling's seed (None: fresh entropy, kept in the result).

    Raises
    ------
    LogError
        The log cannot be read, or has no inputs or no agents to identify.
        Or it has fewer than 2 episodes (the bootstrap's resampling units).
    OptionError
        B < 1.
    """
    from ..ident.bootstrap import bootstrap
    from ..ident.episodes import accumulate_episodes

    opts = options or SearchOptions()
    source, chunks = _chunks(log, columns, agents, chunk_rows, mapping)
    ep = accumulate_episodes(chunks, agents=agents, options=opts)
    if ep.n_episodes < 2:
        raise LogError(
            source,
            f"the bootstrap resamples episodes and the log has "
            f"{ep.n_episodes}; it needs at least 2",
        )
    full = result_of(source, search_agents(ep.total(), opts), out_dir, nested)
    return BootstrapResult(full, bootstrap(ep, opts, replicates=replicates, seed=seed))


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
            out.append(
                AgentResult(
                    agent, error=f"{log}: {res}", problem=res.problem, trace=format_trace(res)
                )
            )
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
