"""`cvatool sim`: simulate the paper's soccer world and write a log in the contract."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, reported_errors, stderr_console
from ._output import ToOpt, log_output, log_summary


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
    output: Annotated[
        str,
        typer.Option(
            "-o",
            "--output",
            metavar="FILE",
            help="Output log: .mcap or .parquet/.pq (by extension, or --to); - or /dev/stdout = "
            "standard output (Parquet unless --to mcap; never a terminal). Both forms carry "
            "the ground truth (truth.*) and truncated.",
        ),
    ],
    task: Annotated[
        str, typer.Option(help="explore, shoot or pass.", autocompletion=_complete_task)
    ] = "explore",
    opponent: Annotated[
        str | None,
        typer.Option(
            help="none, stationary, random, forward-left, forward-right, chaser or policy:PATH "
            "(default: explore random, shoot none, pass chaser).",
            autocompletion=_complete_opponent,
        ),
    ] = None,
    episodes: Annotated[int, typer.Option(min=1, help="Number of episodes.")] = 1,
    steps: Annotated[
        int | None,
        typer.Option(min=1, help="Steps per episode (default: explore 2000, shoot 300, pass 150)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of all randomness.")] = 0,
    policy: Annotated[
        str | None,
        typer.Option(
            help="The learner: explore (random actions held 2-8 steps; default for explore), "
            "random (default otherwise), scripted (drive at the ball), mixed (segments of "
            "scripted and random held actions: logs for offline learning), oracle (shoot, pass: "
            "a planner on the true world state, the task's ceiling), or a Q-table PATH."
        ),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            metavar="KEY=VALUE",
            help="Override a setting, e.g. --set ball.friction=0.2 (repeatable).",
            autocompletion=_complete_setting,
        ),
    ] = None,
    to: ToOpt = None,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print the summary (output, format, rows, episodes, seconds) as JSON."
        ),
    ] = False,
    foxglove: Annotated[
        bool | None,
        typer.Option(
            "--foxglove/--no-foxglove",
            help="MCAP: add Foxglove's topics (camera calibration and feature annotations, "
            "3D scene, /tf poses) to view the log in Foxglove with docs/foxglove-layout.json. "
            "On by default for an .mcap output.",
        ),
    ] = None,
    render: Annotated[
        bool,
        typer.Option(
            "--render",
            help="MCAP: also draw the learner's camera view at every step "
            "(/camera/image, PNG); implies --foxglove.",
        ),
    ] = False,
    render_mode: Annotated[
        list[str] | None,
        typer.Option(
            "--render-mode",
            metavar="MODE",
            help="What --render draws: camera (/camera/image, the default) or top (/top/image, "
            "the field from above with the ball's trail); repeatable; implies --render.",
        ),
    ] = None,
) -> None:
    """Simulate the soccer world (ball, goal, line, opponent) and write the log.

    Ends with a summary: the output, its rows and episodes, and the seconds
    taken (on stderr when the log itself goes to standard output).
    """
    import time

    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    start = time.perf_counter()
    with reported_errors():
        target, fmt = log_output(output, to)  # before the imports: a refusal is immediate
        if as_json and target == "-":
            raise typer.BadParameter(
                "--json needs the log in a file: the summary and the "
                "log would share standard output",
                param_hint="'--json'",
            )
        from .. import io
        from ..rl.policy import sim_policies
        from ..sim import Settings, run
        from ..sim.agents import check_strategy
        from ..sim.foxglove_mcap import check_output, foxglove_channels
        from ..sim.tasks import check_task

        settings = Settings().with_overrides(set_ or [])
        modes = render_mode or (["camera"] if render else [])
        with_foxglove = check_output(fmt, foxglove=foxglove, render=modes)
        check_task(task)
        if opponent is not None:
            check_strategy(opponent)
        learner, rival = sim_policies(opponent, policy)
        console = stderr_console()
        with Progress(
            TextColumn("sim"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeRemainingColumn(),
            console=console,
            disable=not console.is_terminal,
            transient=True,
        ) as bar:
            job = bar.add_task("sim", total=None)

            def progress(done: int, total: int) -> None:
                bar.update(job, completed=done, total=total)

            log = run(
                task,
                opponent,
                episodes=episodes,
                steps=steps,
                seed=seed,
                settings=settings,
                policy=learner,
                progress=progress,
                opponent_policy=rival,
            )
        extra = foxglove_channels(log, render=modes) if with_foxglove else []
        io.write_log(
            log, target if target == "-" else Path(target), format=fmt, extra_channels=extra
        )
    log_summary(target, fmt, len(log.table), episodes, time.perf_counter() - start, as_json)
