"""What `cvatool learn` prints (a JSON line or the coverage report) and plots (its curve)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer


def report(
    meta: dict[str, Any],
    output: Path,
    *,
    json_out: bool,
    gamma: float,
    max_hold: int,
    fallback: str,
) -> None:
    """The summary of a written Q-table: one JSON line, or the coverage report."""
    summary = {
        k: meta.get(k)
        for k in (
            "mode",
            "task",
            "state_kind",
            "agents",
            "gamma",
            "max_hold",
            "episodes",
            "coverage",
            "sweeps",
            "converged",
            "fallback",
        )
    }
    summary["output"] = str(output)
    if json_out:
        typer.echo(json.dumps(summary))
        return
    cov = meta.get("coverage", {})
    typer.echo(
        f"{meta['mode']} Q-learning, state {meta['state_kind']} "
        f"({', '.join(meta['agents'])}), gamma {gamma}, max hold {max_hold}"
    )
    typer.echo(
        f"coverage: {cov.get('states', 0)} states, {cov.get('state_actions', 0)} "
        f"state-actions, {cov.get('transitions', 0)} transitions"
        + (f", {cov['dead_ends']} dead-end states (V = 0)" if "dead_ends" in cov else "")
    )
    if meta["mode"] == "offline":
        typer.echo(
            f"sweeps: {meta['sweeps']} (converged: {meta['converged']}); the max runs "
            f"over seen actions only; unseen state at run time: {fallback}"
        )
        cfg = meta.get("config", {})
        rules = [f"support {meta['support']:g}"] if meta.get("support", 0) > 0 else []
        if cfg.get("min_count", 0) > 0:
            rules.append(f"at least {cfg['min_count']} visits")
        if rules:
            typer.echo(
                f"{', '.join(rules)}: {cov.get('eligible_state_actions', 0)} of "
                f"{cov.get('state_actions', 0)} state-actions eligible"
            )
        if cfg.get("pessimism", 0) > 0:
            typer.echo(f"pessimism {cfg['pessimism']:g} / sqrt(visits) in every backup")
    typer.echo(f"written: {output}")


def plot_curve(path: Path, task: str, history: Any, logs: list[Path], mapping: Any) -> None:
    """The learning curve: online from the run's history, offline from the logs' episodes."""
    from .. import io
    from ..rl.curve import curve_figure, logs_outcomes, success_curve

    if history is not None:
        curve = success_curve(history)
        title = f"{task}: online learning, success per window of episodes (exploring)"
    else:
        # only timestamp, episode, reward and done: the data columns were read by the learning
        success, ends = logs_outcomes(
            io.read_log(str(log), columns=[], mapping=mapping).table for log in logs
        )
        xlabel = "logged episode" if ends is None else "log time (s)"
        curve = success_curve(success, ends, xlabel=xlabel)
        title = f"{task}: the logged episodes learned from (offline)"
    io.save_figure(curve_figure(curve, title), path)
