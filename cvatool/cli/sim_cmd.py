"""`cvatool sim`: simulate the paper's soccer world and write a log in the contract."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, reported_errors, stderr_console


def _complete_task(incomplete: str) -> list[str]:
    from ..sim.tasks import TASKS

    return [t for t in TASKS if t.startswith(incomplete)]


def _complete_opponent(incomplete: str) -> list[str]:
    from ..sim.agents import STRATEGIES

    return [s for s in (*STRATEGIES, "policy:") if s.startswith(incomplete)]


def _complete_setting(incomplete: str) -> list[str]:
    from ..sim.settings import valid_keys

    return [k for k in valid_keys() if k.startswith(incomplete)]


@app.command("sim")
def sim_command(
    output: Annotated[str, typer.Option(
        "-o", "--output",
        help="Output log: .mcap or .parquet/.pq (by extension); '-' = Parquet on stdout. "
             "Both carry the ground truth (truth.*) and truncated.")],
    task: Annotated[str, typer.Option(help="explore, shoot or pass.",
                                      autocompletion=_complete_task)] = "explore",
    opponent: Annotated[str | None, typer.Option(
        help="none, stationary, random, forward-left, forward-right, chaser or policy:PATH "
             "(default: explore random, shoot none, pass chaser).",
        autocompletion=_complete_opponent)] = None,
    episodes: Annotated[int, typer.Option(min=1, help="Number of episodes.")] = 1,
    steps: Annotated[int | None, typer.Option(
        min=1, help="Steps per episode (default: explore 2000, shoot and pass 300).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of all randomness.")] = 0,
    policy: Annotated[str | None, typer.Option(
        help="The learner: explore (random actions held 2-8 steps; default for explore), "
             "random (default otherwise), scripted (drive at the ball), or a Q-table PATH.")
    ] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE",
        help="Override a setting, e.g. --set ball.friction=0.2 (repeatable).",
        autocompletion=_complete_setting)] = None,
) -> None:
    """Simulate the soccer world (ball, goal, line, opponent) and write the log."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with reported_errors():
        from .. import io
        from ..rl.policy import sim_policies
        from ..sim import Settings, run
        from ..sim.agents import check_strategy
        from ..sim.tasks import check_task

        settings = Settings().with_overrides(set_ or [])
        if output != "-":
            io.write_log_format(output)  # a bad extension fails before the simulation
        check_task(task)
        if opponent is not None:
            check_strategy(opponent)
        learner, rival = sim_policies(opponent, policy)
        console = stderr_console()
        with Progress(TextColumn("sim"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), console=console,
                      disable=not console.is_terminal) as bar:
            job = bar.add_task("sim", total=None)

            def progress(done: int, total: int) -> None:
                bar.update(job, completed=done, total=total)

            log = run(task, opponent, episodes=episodes, steps=steps, seed=seed,
                      settings=settings, policy=learner, progress=progress,
                      opponent_policy=rival)
        io.write_log(log, output if output == "-" else Path(output))
