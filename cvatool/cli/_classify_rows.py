"""The rows of `cvatool classify` from logs and model files, and the bootstrap's table.

Logs are identified through the batch runner (with ``--bootstrap``, one job
per log resamples its episodes with its own seed); model files are
classified as read.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from ._app import outcome_error, warning_line
from ._output import Col, table

if TYPE_CHECKING:
    from ..jobs.batch import Outcome
    from ..jobs.pipeline import LogResult


def show_bootstrap(rows: list[dict[str, Any]], summaries: dict[int, Any]) -> None:
    """Per agent: the share of resamples in each class and the spread of (l, n)."""
    first = rows[next(iter(summaries))]
    headers = (
        ("agent", "agent"),
        ("eps", "eps"),
        ("stat", "stat."),
        ("pass", "pass."),
        ("act", "act."),
        ("fail", "fail"),
        ("l", "l"),
        ("n", "n"),
        ("mode", "l,n most"),
    )

    def pct(v: float) -> str:
        return f"{100 * v:.0f}%"

    def spread(mean: float, sd: float) -> str:
        if mean != mean:  # NaN: no replicate succeeded
            return "-"
        return f"{mean:.1f}" + ("" if sd != sd else f"±{sd:.1f}")  # NaN sd: one replicate

    shown = []
    for i, sm in summaries.items():
        r = rows[i]
        mode = "-" if sm.mode is None else f"{sm.mode[0]},{sm.mode[1]} {pct(sm.mode_share)}"
        shown.append(
            {
                "agent": r["agent"],
                "eps": str(r["bootstrap.episodes"]),
                "stat": pct(sm.shares["stationary"]),
                "pass": pct(sm.shares["passive"]),
                "act": pct(sm.shares["active"]),
                "fail": pct(sm.failed / sm.replicates),
                "l": spread(sm.l_mean, sm.l_sd),
                "n": spread(sm.n_mean, sm.n_sd),
                "mode": mode,
            }
        )
    table(
        shown,
        [Col(k, h, right=k != "agent") for k, h in headers],
        title=f"Bootstrap: {first['bootstrap.replicates']} resamples of the episodes",
    )


class BootstrapJob:
    """Picklable work for the batch runner: log ``i`` (an item ``"i"``) with its own seed.

    Log ``i`` of the command (from 0) resamples with ``SeedSequence(seed, spawn_key=(i,))``.
    """

    def __init__(self, logs: list[str], replicates: int, seed: int, kw: dict[str, Any]) -> None:
        self.logs, self.replicates, self.seed, self.kw = logs, replicates, seed, kw

    def __call__(self, item: str) -> Any:
        import numpy as np

        from ..jobs.pipeline import bootstrap_path

        i = int(item)
        seq = np.random.SeedSequence(self.seed, spawn_key=(i,))
        return bootstrap_path(self.logs[i], replicates=self.replicates, seed=seq, **self.kw)


def _bootstrap_fields(
    res: Any, agent: str, classify_kw: dict[str, Any]
) -> tuple[dict[str, Any], Any]:
    """The ``bootstrap.*`` fields of one agent of a :class:`BootstrapResult`, and its summary."""
    from ..classify.bootstrap import summarize_bootstrap

    boot = res.bootstrap
    summary = summarize_bootstrap(
        boot.agents[agent],
        classify_kw["prototypes"],
        scale=classify_kw["scale"],
        mover_threshold_db=classify_kw["mover_threshold_db"],
    )
    fields = summary.fields()
    fields.update(
        {
            "bootstrap.episodes": int(boot.episodes.shape[0]),
            "bootstrap.seed_entropy": boot.entropy,
            "bootstrap.seed_spawn_key": ",".join(str(k) for k in boot.spawn_key),
        }
    )
    return fields, summary


def rows_from_inputs(
    inputs: list[str],
    classify_kw: dict[str, Any],
    identify_kw: dict[str, Any],
    batch_kw: dict[str, Any],
    bootstrap: tuple[int, int] | None = None,
    origins: list[str] | None = None,
) -> tuple[list[dict[str, Any]], list[tuple[str, str, str | None]], dict[int, Any]]:
    """Classification rows of model files and logs (in argument order), the failures, the clouds.

    ``origins``, when given, receives for each row the log its agent was
    identified from (a model file's recorded source, or the log itself).

    Logs are identified through the batch runner (``--jobs``, ``--executor``);
    a failure is ``(item, message, traceback text)`` and never stops the other items.  With
    ``bootstrap = (B, seed)`` each log's episodes are also resampled B times:
    the rows get ``bootstrap.*`` fields and the third value maps each row's
    index to its :class:`~cvatool.classify.bootstrap.BootstrapSummary`.
    """
    from .. import classify as cl
    from .. import io
    from ..errors import CvatoolError
    from ..jobs.batch import expand_paths, format_trace, run_ordered
    from ..jobs.pipeline import identify_path

    paths = expand_paths(inputs)
    logs = [p for p in paths if not p.lower().endswith(".json")]
    summaries: dict[int, Any] = {}
    outcomes: Iterator[Outcome[Any]]
    if bootstrap is None:
        outcomes = iter(
            run_ordered(functools.partial(identify_path, **identify_kw), logs, **batch_kw)
        )
    else:
        job = BootstrapJob(logs, bootstrap[0], bootstrap[1], identify_kw)
        outcomes = iter(run_ordered(job, [str(i) for i in range(len(logs))], **batch_kw))
    rows: list[dict[str, Any]] = []
    failed: list[tuple[str, str, str | None]] = []
    for path in paths:
        if path.lower().endswith(".json"):
            try:
                model = io.read_model(path)
            except CvatoolError as err:
                failed.append((path, str(err), format_trace(err)))
                continue
            rows.append({"log": path, **cl.classify_model(model, source=path, **classify_kw)})
            if origins is not None:
                origins.append(model.source or path)
            continue
        outcome = next(outcomes)
        if outcome.value is None:
            failed.append(
                (path, outcome_error(path, outcome.error, outcome.error_type), outcome.trace)
            )
            continue
        log_result: LogResult = outcome.value if bootstrap is None else outcome.value.log
        for res in log_result.agents:
            if res.error is not None or res.model is None:
                failed.append(
                    (path, res.error or f"{path}: {res.agent}: not identified", res.trace)
                )
                continue
            for warning in res.model.warnings:
                warning_line(f"{path}: agent {res.agent!r}: {warning}")
            row = {"log": path, **cl.classify_model(res.model, source=path, **classify_kw)}
            if bootstrap is not None:
                fields, summaries[len(rows)] = _bootstrap_fields(
                    outcome.value, res.agent, classify_kw
                )
                row.update(fields)
            rows.append(row)
            if origins is not None:
                origins.append(path)
    return rows, failed, summaries
