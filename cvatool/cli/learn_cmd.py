"""`cvatool learn`: Q-learning on the quantized CVA state, online in the simulator or offline."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ..rl.config import LearnConfig
from ._app import app, reported_errors, stderr_console
from ._learn_report import plot_curve, report
from ._options import (
    ClockOpt,
    GapOpt,
    MapFileOpt,
    MapOpt,
    MaxAgeOpt,
    RateOpt,
    StampOpt,
    mapping_from,
)

_D = LearnConfig()
"""The library's defaults, shown by --help (the one place that holds them)."""


OFFLINE_ONLY = ("support", "min_count", "pessimism", "interrupted")
"""Options that only offline learning reads."""
ONLINE_ONLY = ("episodes", "num_envs", "alpha", "alpha_power", "alpha_floor", "epsilon_end",
               "refit", "trace_lambda", "plan_every", "sweep_budget")  # fmt: skip
"""Options that only online learning reads."""


def _ignored(ctx: typer.Context, offline: bool) -> list[str]:
    """The flags given on the command line that the chosen mode does not read."""
    flags = {p.name: p.opts[0] for p in ctx.command.params}
    names = ONLINE_ONLY if offline else OFFLINE_ONLY
    given = [n for n in names if getattr(ctx.get_parameter_source(n), "name", "") == "COMMANDLINE"]
    return [flags[n] for n in given]


def _bins(text: str | None) -> tuple[float, ...]:
    if text is None:
        return _D.bins
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise typer.BadParameter(
            f"{text!r} is not a comma-separated list of numbers", param_hint="'--bins'"
        ) from None


def _dims(text: str | None) -> dict[str, int]:
    if not text:
        return {}
    out: dict[str, int] = {}
    for part in text.split(","):
        name, _, k = part.partition("=")
        if not k.strip().isdigit() or int(k) < 1:
            raise typer.BadParameter(f"{part!r} is not AGENT=K with K >= 1", param_hint="'--dims'")
        out[name.strip()] = int(k)
    return out


@app.command("learn")
def learn_command(
    ctx: typer.Context,
    logs: Annotated[
        list[Path] | None,
        typer.Argument(metavar="[LOG]...", help="Logs to learn from (with --offline)."),
    ] = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Q-table file (.parquet).")] = Path(
        "q.parquet"
    ),
    offline: Annotated[
        bool,
        typer.Option(
            "--offline", help="Learn from the LOG files' stored transitions instead of the sim."
        ),
    ] = False,
    task: Annotated[
        str, typer.Option(help="shoot (ball, goal, line) or pass (ball, agent).")
    ] = "shoot",
    models: Annotated[
        Path | None,
        typer.Option(
            metavar="DIR", help="Folder of model files <agent>.json from `cvatool identify -o`."
        ),
    ] = None,
    state: Annotated[str, typer.Option(help="cva, current or discrete (offline only).")] = _D.state,
    agents: Annotated[
        str | None, typer.Option(help="Comma-separated subset of the task's agents (e.g. ball).")
    ] = None,
    episodes: Annotated[int, typer.Option(min=1, help="Online: episodes to learn.")] = _D.episodes,
    seed: Annotated[int | None, typer.Option(help="Seed of the sim and of exploration.")] = 0,
    num_envs: Annotated[
        int, typer.Option(min=1, help="Online: environments in the batch.")
    ] = _D.num_envs,
    gamma: Annotated[float, typer.Option(help="Discount per tick, in (0, 1].")] = _D.gamma,
    max_hold: Annotated[
        int, typer.Option(min=1, help="Cap on a held action (ticks).")
    ] = _D.max_hold,
    min_hold: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Ticks before a state change can end a hold (1 = the paper's; offline: "
            "where the logged holds are cut; default: the library's per task, shoot 5, pass 1).",
        ),
    ] = _D.min_hold,
    tol: Annotated[
        float, typer.Option(help="Offline: stop when the largest change < tol.")
    ] = _D.tol,
    bins: Annotated[
        str | None, typer.Option(help="Comma-separated cell edges (default the paper's -2,-1,1,2).")
    ] = None,
    current_frame: Annotated[
        bool,
        typer.Option(
            "--current-frame/--past-frames",
            help="cva: mu(t+1) with u(t) at its mean (uses the newest frame) or the paper's mu(t).",
        ),
    ] = _D.use_current_frame,
    inputs_at_mean: Annotated[
        bool,
        typer.Option(
            "--inputs-at-mean/--inputs-in-state",
            help="cva: set the window's inputs to their mean (mu from observations only), so the "
            "action just taken cannot change the state by itself.",
        ),
    ] = _D.inputs_at_mean,
    remember_lost: Annotated[
        bool,
        typer.Option(
            "--remember-lost/--plain-lost",
            help="A lost agent keeps the cells where it was last seen (else one 'lost' code).",
        ),
    ] = _D.remember_lost,
    dims: Annotated[
        str | None,
        typer.Option(
            help="cva: keep the first k elements of an agent's mu, e.g. ball=4,goal=1 "
            "(default: the library's, ball=2,agent=3)."
        ),
    ] = None,
    alpha: Annotated[
        float | None,
        typer.Option(help="Constant learning rate (default: visits^-alpha-power, floored)."),
    ] = _D.alpha,
    alpha_power: Annotated[
        float, typer.Option(help="Exponent of the decaying rate.")
    ] = _D.alpha_power,
    alpha_floor: Annotated[
        float, typer.Option(help="Floor of the decaying rate.")
    ] = _D.alpha_floor,
    epsilon_end: Annotated[
        float, typer.Option(help="Final exploration probability.")
    ] = _D.epsilon_end,
    refit: Annotated[
        bool,
        typer.Option(
            "--refit/--no-refit",
            help="Online: finish with the offline fixed point of all experienced transitions.",
        ),
    ] = _D.refit,
    fallback: Annotated[
        str, typer.Option(help="Greedy action in an unseen state: nearest, random or scripted.")
    ] = _D.fallback,
    n_step: Annotated[
        int,
        typer.Option(
            min=1, help="Targets of the refit / offline sweeps: n-step returns of the holds taken."
        ),
    ] = _D.n_step,
    trace_lambda: Annotated[
        float,
        typer.Option(
            help="Online: eligibility traces, Watkins's Q(lambda) over the holds "
            "(0-1; 0: the one-step update)."
        ),
    ] = _D.trace_lambda,
    plan_every: Annotated[
        int,
        typer.Option(
            help="Online: every this many episodes, Q becomes the fixed point of the "
            "experience so far (>= 0; 0: never)."
        ),
    ] = _D.plan_every,
    sweep_budget: Annotated[
        int,
        typer.Option(
            help="Online: prioritized sweeping, up to this many model backups after each "
            "tick's holds (>= 0; 0: off).",
        ),
    ] = _D.sweep_budget,
    prior_visits: Annotated[
        float,
        typer.Option(
            help="The refit / offline means count this many pseudo-targets of 0 per "
            "state-action (>= 0; 0: none).",
        ),
    ] = _D.prior_visits,
    support: Annotated[
        float | None,
        typer.Option(
            help="Offline: only actions taken at least this share (0-1) as often as a state's "
            "most taken one enter its value and the policy (discrete BCQ; 0: all seen; "
            "default: the library's per task, shoot 0.5, pass 0.1).",
        ),
    ] = _D.support,
    min_count: Annotated[
        int,
        typer.Option(
            help="Offline: only actions taken at least this many times in a state (or its "
            "most taken one) enter its value and the policy (SPIBB's count; 0: off).",
        ),
    ] = _D.min_count,
    pessimism: Annotated[
        float,
        typer.Option(
            help="Offline: every backup subtracts this / sqrt(visits) (pessimistic value "
            "iteration; >= 0; 0: off).",
        ),
    ] = _D.pessimism,
    interrupted: Annotated[
        str,
        typer.Option(
            help="Offline: a logged hold its behaviour changed before the policy's next "
            "decision point: keep (ends in its own state) or drop.",
        ),
    ] = _D.interrupted,
    paper: Annotated[
        bool,
        typer.Option(
            "--paper",
            help="Start from the paper's literal reading (LearnConfig.paper()) instead "
            "of the tuned defaults; the flags given still apply.",
        ),
    ] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            metavar="KEY=VALUE",
            help="Online: override a simulator setting, as in `cvatool sim` (repeatable).",
        ),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    plot_file: Annotated[
        Path | None,
        typer.Option(
            "--plot-file",
            metavar="PATH",
            help="Also draw the learning curve (.png, .svg or .pdf): online, the success rate "
            "per window of episodes; offline, the logged episodes' success over log time in "
            "seconds (episodes without timestamps).",
        ),
    ] = None,
    maps: MapOpt = None,
    map_file: MapFileOpt = None,
    stamp: StampOpt = None,
    rate: RateOpt = None,
    clock: ClockOpt = None,
    max_age: MaxAgeOpt = None,
    gap: GapOpt = None,
) -> None:
    """Learn a behaviour with 1-step Q-learning on held actions (paper Eq. 9, Fig. 2).

    Online (default): `cvatool learn --task shoot --models DIR --episodes N --seed S -o q.parquet`.
    Offline: `cvatool learn --offline LOG... --models DIR -o q.parquet` (needs `reward`);
    a ROS bag or foreign MCAP through --map (reward, done and the u/y columns).

    The defaults are the library's (cvatool.rl.LearnConfig).  Where they differ from a
    literal reading of the paper, because the literal reading did not learn here (see
    the README): the cva window uses the newest frame and sets its inputs to their
    means, a hold lasts at least 5 ticks when shooting (passing keeps the paper's 1),
    and online learning ends with the offline fixed point of its experience.  The
    paper's reading (LearnConfig.paper()): --paper.
    """
    from ..rl import learn as rl_learn
    from ..rl import offline_logs
    from ..rl.qtable import write_qtable
    from ..rl.task_models import task_agents

    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    if mapping is not None and not offline:
        raise typer.BadParameter("--map reads logs: it goes with --offline", param_hint="'--map'")
    if offline and not logs:
        raise typer.BadParameter("--offline needs at least one LOG", param_hint="LOG")
    if logs and not offline:
        raise typer.BadParameter("LOG files are only read with --offline", param_hint="LOG")
    if not offline and state == "discrete":
        raise typer.BadParameter("the discrete state is offline only", param_hint="'--state'")
    if state != "discrete" and models is None and not (offline and state == "current"):
        raise typer.BadParameter(f"--state {state} needs --models DIR", param_hint="'--models'")
    subset = tuple(a.strip() for a in agents.split(",")) if agents else None
    edges, keep = _bins(bins), _dims(dims)
    from ..classify.plot import PLOT_FORMATS

    if plot_file is not None and plot_file.suffix.lower() not in PLOT_FORMATS:
        raise typer.BadParameter(
            f"{plot_file}: plot must be .png, .svg or .pdf", param_hint="'--plot-file'"
        )
    err = stderr_console()
    ignored = _ignored(ctx, offline)
    if ignored:
        mode = "online" if offline else "--offline"
        names = ", ".join(ignored)
        typer.echo(f"cvatool: warning: {names} only apply to {mode} learning: ignored", err=True)
    with reported_errors():
        from .. import io

        io.check_output_path(output)  # before the learning, not after it
        if plot_file is not None:
            io.check_output_path(plot_file)
        values: dict[str, Any] = dict(
            state=state,
            agents=subset,
            bins=edges,
            use_current_frame=current_frame,
            inputs_at_mean=inputs_at_mean,
            remember_lost=remember_lost,
            dims=tuple(keep.items()) if dims is not None else _D.dims,
            episodes=episodes,
            num_envs=num_envs,
            gamma=gamma,
            max_hold=max_hold,
            min_hold=min_hold,
            alpha=alpha,
            alpha_power=alpha_power,
            alpha_floor=alpha_floor,
            epsilon_end=epsilon_end,
            refit=refit,
            tol=tol,
            fallback=fallback,
            n_step=n_step,
            trace_lambda=trace_lambda,
            plan_every=plan_every,
            sweep_budget=sweep_budget,
            prior_visits=prior_visits,
            support=support,
            min_count=min_count,
            pessimism=pessimism,
            interrupted=interrupted,
        )
        if paper:  # the paper's reading, with the flags given on the command line over it
            from dataclasses import replace

            flag = {
                "use_current_frame": "current_frame",
                "dims": "dims",
                "bins": "bins",
                "agents": "agents",
            }
            sources = {
                k: getattr(ctx.get_parameter_source(flag.get(k, k)), "name", "DEFAULT")
                for k in values
            }
            given = {k: v for k, v in values.items() if sources[k] != "DEFAULT"}
            config = replace(LearnConfig.paper(), **given)
        else:
            config = LearnConfig(**values)
        task_agents(task, subset)
        if offline:
            result, off = offline_logs.learn_offline(
                [str(p) for p in logs or []], models, task=task, config=config, mapping=mapping
            )
            if not off.converged_:
                err.print(
                    f"cvatool: warning: not converged after {off.sweeps_} sweeps "
                    f"(largest change {off.delta_:.3g})"
                )
        else:
            from rich.progress import Progress

            encoder, ests = rl_learn.make_encoder(task, models, config)
            with Progress(console=err, disable=not err.is_terminal, transient=True) as bar:
                job = bar.add_task("learning", total=episodes)
                from ..sim import Settings

                result = rl_learn.learn_online(
                    task,
                    encoder,
                    ests,
                    seed=seed,
                    config=config,
                    settings=Settings().with_overrides(set_ or []),
                    progress=lambda done, total: bar.update(job, completed=done),
                )
        meta = write_qtable(output, result.table, result.encoder, result.info)
        if plot_file is not None:
            plot_curve(plot_file, task, result.history, logs or [], mapping)
    report(meta, output, json_out=json_out, gamma=gamma, max_hold=max_hold, fallback=fallback)
