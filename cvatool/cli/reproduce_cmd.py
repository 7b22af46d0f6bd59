"""`cvatool reproduce tables|learning`: rerun the paper's results (a sub-app)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ._app import app, reported_errors, stderr_console, stdout_console
from ._help import CvatoolGroup

if TYPE_CHECKING:
    from ..reproduce.seeds import SeedsReproduction

reproduce_app = typer.Typer(
    help="Reproduce the paper's results on simulated data.",
    no_args_is_help=True,
    cls=CvatoolGroup,
)
app.add_typer(reproduce_app, name="reproduce")


# --- rendering (terminal and Markdown) ----------------------------------------------------


def format_cell(v: Any) -> str:
    """A table cell: ``-`` for missing, 3 significant digits, large numbers as integers."""
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def markdown_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str]]) -> str:
    """A GitHub Markdown table of ``rows`` with ``columns`` = ``(key, header)`` pairs."""
    lines = [
        "| " + " | ".join(h for _, h in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    lines += ["| " + " | ".join(format_cell(r.get(k)) for k, _ in columns) + " |" for r in rows]
    return "\n".join(lines)


def _seed_columns(rep: SeedsReproduction) -> tuple[tuple[str, str], ...]:
    return tuple((f"seed {s}", f"seed {s}") for s in rep.seeds)


def _tables(
    rep: SeedsReproduction,
) -> list[tuple[str, list[dict[str, Any]], tuple[tuple[str, str], ...]]]:
    """The three tables: title, rows, columns (key, header)."""
    from ..reproduce import seeds as rs

    seeds = _seed_columns(rep)
    return [
        (
            "Table 1: stationary agents, log|R| (* selected; ours at l = 1 and at our l)",
            rs.table1_seeds(rep),
            (("agent", "agent"), ("l", "l"), ("n", "n"), ("paper", "paper"), *seeds),
        ),
        (
            "Table 2: ball, log|R| (* selected)",
            rs.table2_seeds(rep),
            (("l", "l"), ("n", "n"), ("paper", "paper"), *seeds),
        ),
        (
            "Table 3: opponent, l,n class (s/p/a) predictability",
            rs.table3_seeds(rep),
            (("strategy", "strategy"), ("paper", "paper"), *seeds),
        ),
    ]


def _check_rows(rep: SeedsReproduction, short: bool = False) -> list[dict[str, Any]]:
    from ..reproduce.expectations import SHORT_NAMES
    from ..reproduce.seeds import needed

    out = []
    for i, (name, met, total) in enumerate(rep.counts):
        row: dict[str, Any] = {"check": SHORT_NAMES[i] if short else f"C{i + 1} {name}"}
        for seed, run in zip(rep.seeds, rep.runs, strict=True):
            row[f"seed {seed}"] = "met" if run.expectations[i].met else "NOT"
        row["count"] = f"{met}/{total}" + (" ok" if met >= needed(total) else "")
        out.append(row)
    return out


def _misses(rep: SeedsReproduction) -> list[str]:
    """One line per check missed in a seed, with the numbers that decide it."""
    return [
        f"seed {seed}, C{i + 1}: {e.detail}"
        for seed, run in zip(rep.seeds, rep.runs, strict=True)
        for i, e in enumerate(run.expectations)
        if not e.met
    ]


def to_markdown(rep: SeedsReproduction) -> str:
    """The whole reproduction as Markdown (for the README)."""
    s = rep.settings
    parts = [
        f"Simulated `explore` logs, {s.get('steps')} steps each in {s.get('episodes')} episodes, "
        f"seeds {', '.join(str(x) for x in rep.seeds)}; Tables 1-2 from the "
        f"`{s.get('log_tables_from')}` log"
        + (f"; simulator settings `{' '.join(s['set'])}`." if s.get("set") else "."),
    ]
    for title, rows, cols in _tables(rep):
        parts += ["", f"**{title.replace('|', chr(92) + '|')}**", "", markdown_table(rows, cols)]
    seeds = _seed_columns(rep)
    parts += [
        "",
        "**The checks** (docs/notes.md, note 14; each to hold in 3 of 4 seeds)",
        "",
        markdown_table(_check_rows(rep), (("check", "check"), *seeds, ("count", "count"))),
        "",
        "**Why a check is missed**",
        "",
    ]
    parts += [f"- {m}" for m in _misses(rep)] or ["- (none)"]
    failures = [
        f"seed {seed}: {f}"
        for seed, run in zip(rep.seeds, rep.runs, strict=True)
        for f in run.failures
    ]
    if failures:
        parts += ["", "**Not identified**", ""] + [f"- {f}" for f in failures]
    return "\n".join(parts) + "\n"


_TEXT_KEYS = (
    "agent",
    "strategy",
    "class",
    "mover",
    "selected",
    "paper_selected",
    "policy",
    "task",
    "check",
    "count",
)


def _print_table(
    title: str, rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str]]
) -> None:
    from ._output import Col, table

    table(
        rows,
        [
            Col(k, h.replace("\\|", "|"), right=k not in _TEXT_KEYS, fmt=format_cell)
            for k, h in columns
        ],
        title=title,
    )


def _parse_seeds(text: str) -> list[int]:
    """``0,1,2,3`` or ``0-3`` (or both, comma-separated) as a list of seeds."""
    out: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            out += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    except ValueError:
        raise typer.BadParameter(
            f"{text!r}: expected seeds like 0,1,2,3 or 0-3", param_hint="'--seeds'"
        ) from None
    if not out or min(out) < 0:
        raise typer.BadParameter(f"{text!r}: expected non-negative seeds", param_hint="'--seeds'")
    return out


@reproduce_app.command("tables")
def tables_command(
    steps: Annotated[
        int, typer.Option(min=100, help="Steps of each simulated explore log.")
    ] = 10_000,
    seeds: Annotated[
        str,
        typer.Option(
            "--seeds",
            metavar="LIST",
            help="Seeds, each giving one log per strategy (0,1,2,3 or 0-3; sample_data uses 0).",
        ),
    ] = "0-3",
    plot_file: Annotated[
        Path,
        typer.Option(
            "--plot-file",
            metavar="FILE",
            help="Where to draw the classification space (.png, .svg or .pdf).",
        ),
    ] = Path("reproduce_tables.png"),
    markdown: Annotated[
        Path | None,
        typer.Option(
            "--markdown",
            metavar="FILE",
            help="Also write the tables and checks as Markdown.",
        ),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option(
            "--json",
            help="Print one JSON document instead of tables.",
        ),
    ] = False,
    strict: Annotated[
        bool,
        typer.Option(
            "--strict",
            help="Exit 1 when a check holds in fewer than 3 of 4 seeds.",
        ),
    ] = False,
    overrides: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            metavar="KEY=VALUE",
            help="Simulator setting for every log, as `cvatool sim --set` (repeatable).",
        ),
    ] = None,
) -> None:
    """Simulate, identify and classify; show our Tables 1-3 beside the paper's, per seed.

    For each seed, one explore log per opponent strategy (stationary, random,
    forward-left, forward-right); ball, goal, line and opponent identified with
    the default options of `cvatool identify`.  The four checks of the
    pattern (docs/notes.md, note 14) are shown per seed, met or not, with how many
    seeds meet each (at least 3 of 4 asked) and the numbers behind every miss.
    """
    from ..classify.plot import PLOT_FORMATS

    if plot_file.suffix.lower() not in PLOT_FORMATS:
        raise typer.BadParameter(
            f"{plot_file}: plot must be .png, .svg or .pdf", param_hint="'--plot-file'"
        )
    seed_list = _parse_seeds(seeds)
    from ..reproduce import seeds as rs

    with reported_errors():
        rep = rs.reproduce_seeds(
            seed_list, steps=steps, plot_path=plot_file, overrides=overrides or ()
        )
        if markdown is not None:
            from .. import io as cio

            with cio.atomic_output(markdown) as tmp:
                tmp.write_text(to_markdown(rep), encoding="utf-8")
    if json_out:
        doc = {
            "settings": rep.settings,
            "tables": {
                t: rows
                for t, (_, rows, _) in zip(
                    ("table1", "table2", "table3"), _tables(rep), strict=True
                )
            },
            "checks": [
                {
                    "check": name,
                    "met": met,
                    "seeds": total,
                    "per_seed": {
                        str(seed): {
                            "met": run.expectations[i].met,
                            "detail": run.expectations[i].detail,
                        }
                        for seed, run in zip(rep.seeds, rep.runs, strict=True)
                    },
                }
                for i, (name, met, total) in enumerate(rep.counts)
            ],
            "classification": [
                {"seed": seed, **r}
                for seed, run in zip(rep.seeds, rep.runs, strict=True)
                for r in run.classification
            ],
            "failures": [f for run in rep.runs for f in run.failures],
            "plot": str(plot_file),
        }
        typer.echo(json.dumps(doc, default=str))
    else:
        for title, rows, cols in _tables(rep):
            _print_table(title, rows, cols)
        _print_table(
            "Checks (docs/notes.md, note 14; each to hold in 3 of 4 seeds)",
            _check_rows(rep, short=True),
            (("check", "check"), *_seed_columns(rep), ("count", "count")),
        )
        from rich.markup import escape

        console = stdout_console()
        for m in _misses(rep):
            console.print(f"[red]missed[/red]: {escape(m)}")  # prose: wraps at words
        for run, seed in zip(rep.runs, rep.seeds, strict=True):
            for f in run.failures:
                console.print(f"[yellow]not identified[/yellow] (seed {seed}): {escape(f)}")
        console.print(f"plot: {plot_file}")
    if strict and not all(rep.passed):
        raise typer.Exit(1)


@reproduce_app.command("learning")
def learning_command(
    episodes: Annotated[
        int | None,
        typer.Option(
            min=1, help="Learning episodes per run (default: the library's, LearnConfig)."
        ),
    ] = None,
    eval_episodes: Annotated[int, typer.Option(min=1, help="Evaluation episodes per seed.")] = 1000,
    seeds: Annotated[
        str,
        typer.Option(
            help="Comma-separated seeds (identification, learning; evaluation at seed + 1000)."
        ),
    ] = "1,2,3,4",
    tasks: Annotated[str, typer.Option(help="Comma-separated tasks.")] = "shoot,pass",
    work_dir: Annotated[
        Path | None, typer.Option(metavar="DIR", help="Keep the models and Q-tables here.")
    ] = None,
    paper_rows: Annotated[
        bool,
        typer.Option(
            "--paper-rows", help="Also learn with the paper's literal reading (twice the time)."
        ),
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON rows.")] = False,
) -> None:
    """Table 4: shooting and passing with the current position and the CVA state.

    Per seed: identifies ball, goal, line (shoot) and ball, partner (pass) from an
    explore log, learns online (our defaults; --paper-rows adds the paper's literal
    reading), evaluates the greedy policies (evaluation seed = seed + 1000), and
    pools the seeds beside the simulator's oracle (planner on the true state: the
    ceiling), scripted and random policies and the paper.
    """
    from ..reproduce.learning import DEFAULT_SETUPS, PAPER_SETUPS, reproduce_learning

    err = stderr_console()
    try:
        run_seeds = [int(x) for x in seeds.split(",")]
    except ValueError:
        raise typer.BadParameter(
            f"{seeds!r} is not a comma-separated list of integers", param_hint="'--seeds'"
        ) from None
    with reported_errors():
        rep = reproduce_learning(
            tasks=[t.strip() for t in tasks.split(",")],
            episodes=episodes,
            eval_episodes=eval_episodes,
            seeds=run_seeds,
            work_dir=work_dir,
            setups={t: PAPER_SETUPS[t] + DEFAULT_SETUPS[t] for t in DEFAULT_SETUPS}
            if paper_rows
            else None,
            progress=lambda msg: err.print(msg) if err.is_terminal else None,
        )
    if json_out:
        typer.echo(
            json.dumps(
                {"settings": rep.settings, "rows": rep.rows, "pooled": rep.pooled}, default=str
            )
        )
        return
    rows = [
        {
            "task": r["task"],
            "policy": r["policy"],
            "paper": "" if r["paper"] is None else f"{100 * r['paper']:.1f}",
            "ours": f"{100 * r['success_rate']:.1f}",
            "ci": f"{100 * r['ci_low']:.1f}-{100 * r['ci_high']:.1f}",
            "per_seed": f"{100 * r['seed_min']:.1f}-{100 * r['seed_max']:.1f}",
            "states": f"{min(r['states'])}-{max(r['states'])}" if r["states"] else "",
        }
        for r in rep.pooled
    ]
    _print_table(
        f"Table 4: success rates, seeds {seeds} pooled ({eval_episodes} evaluation episodes each)",
        rows,
        (
            ("task", "task"),
            ("policy", "policy"),
            ("paper", "paper %"),
            ("ours", "ours %"),
            ("ci", "95 % CI"),
            ("per_seed", "per seed %"),
            ("states", "states"),
        ),
    )
