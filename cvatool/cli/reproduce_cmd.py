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
    from ..reproduce.tables import Reproduction

reproduce_app = typer.Typer(
    help="Reproduce the paper's results on simulated data.", no_args_is_help=True,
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
    lines = ["| " + " | ".join(h for _, h in columns) + " |",
             "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(format_cell(r.get(k)) for k, _ in columns) + " |" for r in rows]
    return "\n".join(lines)


TABLE12_COLUMNS = (("log_det_R", "log\\|R\\| (ours)"), ("aic", "AIC (ours)"), ("selected", "*"),
                   ("n_windows", "windows (ours)"),
                   ("paper_log_det_R", "log\\|R\\| (paper)"), ("paper_aic", "AIC (paper)"),
                   ("paper_selected", "* (paper)"))
TABLE3_COLUMNS = (("strategy", "strategy"), ("l", "l"), ("n", "n"), ("n_over_p", "n/p"),
                  ("predictability", "predictability dB"), ("rms_m1x", "m1x RMS error"),
                  ("class", "class"), ("mover", "mover"),
                  ("paper_l", "l (paper)"), ("paper_n", "n (paper)"))


def to_markdown(rep: Reproduction) -> str:
    """The whole reproduction as Markdown (for the README)."""
    from ..reproduce import tables as rt

    s = rep.settings
    parts = [
        f"Simulated `explore` logs, {s.get('steps')} steps each in {s.get('episodes')} episodes, "
        f"seed {s.get('seed')}; Tables 1-2 from the `{s.get('log_tables_from')}` log"
        + (f"; simulator settings `{' '.join(s['set'])}`." if s.get("set") else "."),
        "", "**Table 1** (stationary agents: l = 1, and our selected l when it differs)", "",
        markdown_table(rt.table1_beside_paper(rep),
                       (("agent", "agent"), ("l", "l"), ("n", "n"), *TABLE12_COLUMNS)),
        "", "**Table 2** (ball)", "",
        markdown_table(rt.table2_beside_paper(rep), (("l", "l"), ("n", "n"), *TABLE12_COLUMNS)),
        "", "**Table 3** (opponent)", "",
        markdown_table(rt.table3_beside_paper(rep), TABLE3_COLUMNS),
        "", "**Expectations (docs/notes.md, note 14)**", "",
    ]
    parts += [f"- {'met' if e.met else 'NOT met'}: {e.name}. {e.detail}" for e in rep.expectations]
    if rep.failures:
        parts += ["", "**Not identified**", ""] + [f"- {f}" for f in rep.failures]
    return "\n".join(parts) + "\n"


TERMINAL_TABLE12 = (("log_det_R", "log|R|"), ("aic", "AIC"), ("selected", "*"),
                    ("n_windows", "windows"), ("paper_log_det_R", "p.log|R|"),
                    ("paper_aic", "p.AIC"), ("paper_selected", "p.*"))
"""Tables 1-2 on a terminal: short headers so that they fit 80 columns (p. = the paper's)."""
TERMINAL_TABLE3 = ((("strategy", "strategy"), ("l", "l"), ("n", "n"), ("n_over_p", "n/p"),
                    ("paper_l", "p.l"), ("paper_n", "p.n")),
                   (("strategy", "strategy"), ("predictability", "pred dB"),
                    ("rms_m1x", "m1x RMS"), ("class", "class"), ("mover", "mover")))
"""Table 3 on a terminal, in two parts (identification, classification) to fit 80 columns."""
_TEXT_KEYS = ("agent", "strategy", "class", "mover", "selected", "paper_selected", "policy",
              "task")


def _print_table(title: str, rows: Sequence[Mapping[str, Any]],
                 columns: Sequence[tuple[str, str]]) -> None:
    from ._output import Col, table

    table(rows, [Col(k, h.replace("\\|", "|"), right=k not in _TEXT_KEYS, fmt=format_cell)
                 for k, h in columns], title=title)


@reproduce_app.command("tables")
def tables_command(
    steps: Annotated[int, typer.Option(min=100, help="Steps of each simulated explore log.")]
    = 10_000,
    seed: Annotated[int, typer.Option(help="Seed of every log (sample_data uses 0).")]
    = 0,
    plot_file: Annotated[Path, typer.Option(
        "--plot-file", metavar="FILE",
        help="Where to draw the classification space (.png, .svg or .pdf).",
    )] = Path("reproduce_tables.png"),
    markdown: Annotated[Path | None, typer.Option(
        "--markdown", metavar="FILE", help="Also write the tables and checks as Markdown.",
    )] = None,
    json_out: Annotated[bool, typer.Option(
        "--json", help="Print one JSON document instead of tables.",
    )] = False,
    strict: Annotated[bool, typer.Option(
        "--strict", help="Exit 1 when an expectation (docs/notes.md, note 14) is not met.",
    )] = False,
    overrides: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE",
        help="Simulator setting for every log, as `cvatool sim --set` (repeatable).",
    )] = None,
) -> None:
    """Simulate, identify and classify; show our Tables 1-3 beside the paper's.

    One explore log per opponent strategy (stationary, random, forward-left,
    forward-right); ball, goal, line and opponent identified with the default
    options of `cvatool identify`; each expectation (docs/notes.md, note 14) shown as met
    or not, with the numbers that decide it.
    """
    from ..classify.plot import PLOT_FORMATS

    if plot_file.suffix.lower() not in PLOT_FORMATS:
        raise typer.BadParameter(f"{plot_file}: plot must be .png, .svg or .pdf",
                                 param_hint="'--plot-file'")
    from ..reproduce import tables as rt

    with reported_errors():
        rep = rt.reproduce_tables(steps=steps, seed=seed, plot_path=plot_file,
                                  overrides=overrides or ())
        if markdown is not None:
            from .. import io as cio

            with cio.atomic_output(markdown) as tmp:
                tmp.write_text(to_markdown(rep), encoding="utf-8")
    if json_out:
        doc = {"settings": rep.settings,
               "table1": rt.table1_beside_paper(rep), "table2": rt.table2_beside_paper(rep),
               "table3": rt.table3_beside_paper(rep), "classification": rep.classification,
               "expectations": [vars(e) for e in rep.expectations], "failures": rep.failures,
               "plot": str(plot_file)}
        typer.echo(json.dumps(doc, default=str))
    else:
        cols12 = TERMINAL_TABLE12
        _print_table("Table 1: stationary agents (l = 1, and our selected l when it differs; "
                     "p. = the paper's)", rt.table1_beside_paper(rep),
                     (("agent", "agent"), ("l", "l"), ("n", "n"), *cols12))
        _print_table("Table 2: ball", rt.table2_beside_paper(rep),
                     (("l", "l"), ("n", "n"), *cols12))
        table3 = rt.table3_beside_paper(rep)
        _print_table("Table 3: opponent, identification", table3, TERMINAL_TABLE3[0])
        _print_table("Table 3: opponent, classification", table3, TERMINAL_TABLE3[1])
        console = stdout_console()
        for e in rep.expectations:
            mark = "[green]met[/green]" if e.met else "[red]NOT met[/red]"
            console.print(f"{mark}: {e.name}. {e.detail}")
        for f in rep.failures:
            console.print(f"[yellow]not identified[/yellow]: {f}")
        console.print(f"plot: {plot_file}")
    if strict and not all(e.met for e in rep.expectations):
        raise typer.Exit(1)


@reproduce_app.command("learning")
def learning_command(
    episodes: Annotated[int, typer.Option(min=1, help="Learning episodes per run.")]
    = 20_000,
    eval_episodes: Annotated[int, typer.Option(min=1, help="Evaluation episodes.")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of identification and learning.")] = 0,
    tasks: Annotated[str, typer.Option(help="Comma-separated tasks.")] = "shoot,pass",
    work_dir: Annotated[Path | None, typer.Option(
        metavar="DIR", help="Keep the models and Q-tables here.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON rows.")] = False,
) -> None:
    """Table 4: shooting and passing with the current position and the CVA state.

    Identifies ball, goal, line (shoot) and ball, partner (pass) from explore logs,
    learns online, evaluates the greedy policies (evaluation seed = seed + 1000), and
    shows them beside the simulator's random and scripted baselines and the paper.
    """
    from ..reproduce.learning import reproduce_learning

    err = stderr_console()
    with reported_errors():
        rep = reproduce_learning(
            tasks=[t.strip() for t in tasks.split(",")], episodes=episodes,
            eval_episodes=eval_episodes, seed=seed, work_dir=work_dir,
            progress=lambda msg: err.print(msg) if err.is_terminal else None)
    if json_out:
        typer.echo(json.dumps({"settings": rep.settings, "rows": rep.rows}, default=str))
        return
    rows = [{"task": r["task"], "policy": r["policy"],
             "paper": "" if r["paper"] is None else f"{100 * r['paper']:.1f}",
             "ours": f"{100 * r['success_rate']:.1f}",
             "ci": f"{100 * r['ci_low']:.1f}-{100 * r['ci_high']:.1f}",
             "steps": f"{r['mean_steps']:.0f}", "states": str(r.get("states", ""))}
            for r in rep.rows]
    _print_table(f"Table 4: success rates ({eval_episodes} evaluation episodes, "
                 f"{episodes} learning episodes, seed {seed})", rows,
                 (("task", "task"), ("policy", "policy"), ("paper", "paper %"), ("ours", "ours %"),
                  ("ci", "95 % CI"), ("steps", "mean steps"), ("states", "states")))
