"""`cvatool evaluate`: the greedy policy of a Q-table in the simulator."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from ._app import app, reported_errors
from ._output import FormatOpt, JsonFlag, output_format, write_rows
from ._progress import count_bar


@app.command("evaluate")
def evaluate_command(
    policy: Annotated[
        Path,
        typer.Option(
            metavar="FILE",
            help="Q-table from `cvatool learn`, or 'scripted', 'random' or "
            "'oracle' (the planner on the true world state: the ceiling).",
        ),
    ],
    task: Annotated[
        str | None, typer.Option(help="shoot or pass (default: the Q-table's task).")
    ] = None,
    episodes: Annotated[int, typer.Option(min=1, help="Episodes to run.")] = 1000,
    seed: Annotated[int | None, typer.Option(help="Seed of the simulator.")] = 0,
    num_envs: Annotated[int, typer.Option(min=1, help="Environments in the batch.")] = 100,
    fallback: Annotated[
        str | None,
        typer.Option(help="Unseen state: nearest, random or scripted (default: the table's)."),
    ] = None,
    max_hold: Annotated[
        int | None, typer.Option(min=1, help="Cap on a held action (default: the table's).")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            metavar="KEY=VALUE",
            help="Override a simulator setting, as in `cvatool sim` (repeatable).",
        ),
    ] = None,
    fmt: FormatOpt = None,
    json_out: JsonFlag = False,
) -> None:
    """Success rate (95 % Wilson interval) and mean steps of a greedy policy.

    The policy holds each action until its quantized state changes (or the cap),
    as in learning.  In a state the table never saw, it uses the fallback
    (reported as fallback decisions).
    """
    from ..rl.config import FALLBACKS

    form = output_format(fmt, json_out)
    if fallback is not None and fallback not in FALLBACKS:
        raise typer.BadParameter(
            f"{fallback!r} is not one of {', '.join(FALLBACKS)}", param_hint="'--fallback'"
        )
    with reported_errors():
        from ..rl.evaluate import evaluate_named_policy
        from ..sim import Settings

        settings = Settings().with_overrides(set_ or [])
        with count_bar("evaluating (episodes)", episodes) as tick:
            result, used_task = evaluate_named_policy(
                str(policy),
                task=task,
                episodes=episodes,
                seed=seed,
                num_envs=num_envs,
                fallback=fallback,
                max_hold=max_hold,
                settings=settings,
                progress=tick,
            )
    doc = {"policy": str(policy), "task": used_task, "seed": seed, **asdict(result)}
    if form != "table":
        write_rows(form, [doc])
        return
    typer.echo(f"{policy} on {used_task}, {result.episodes} episodes (seed {seed}):")
    typer.echo(
        f"success rate {100 * result.success_rate:.1f} % "
        f"(95 % CI {100 * result.ci_low:.1f}-{100 * result.ci_high:.1f} %), "
        f"mean steps {result.mean_steps:.1f}, mean return {result.mean_return:.3f}"
    )
    if result.decisions:
        typer.echo(f"fallback in {result.fallback_decisions} of {result.decisions} decisions")
