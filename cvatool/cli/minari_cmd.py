"""`cvatool minari export|import`: logs as Minari datasets (offline RL) and back (a sub-app)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, reported_errors, warning_line
from ._help import CvatoolGroup
from ._options import LogsArg
from ._output import ToOpt, log_output, summary

minari_app = typer.Typer(
    help="Minari datasets (offline RL, the optional extra cvatool[minari]): export logs, "
    "import a dataset as a log.",
    no_args_is_help=True,
    cls=CvatoolGroup,
)
app.add_typer(minari_app, name="minari")

RootOpt = Annotated[
    Path | None,
    typer.Option(
        "--root",
        metavar="DIR",
        help="Minari's datasets folder (default: $MINARI_DATASETS_PATH, else ~/.minari/datasets).",
    ),
]


@minari_app.command("export")
def export_command(
    logs: LogsArg,
    dataset_id: Annotated[
        str,
        typer.Option(
            "--id", metavar="NAMESPACE/NAME-vN", help="The dataset's id, in Minari's naming."
        ),
    ],
    root: RootOpt = None,
    author: Annotated[str | None, typer.Option(help="The dataset's author.")] = None,
    author_email: Annotated[str | None, typer.Option(help="The author's e-mail.")] = None,
    code_permalink: Annotated[
        str | None, typer.Option(help="A link to the code that made the data.")
    ] = None,
    description: Annotated[str | None, typer.Option(help="What the dataset holds.")] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the summary (id, episodes, steps, path) as JSON.")
    ] = False,
) -> None:
    """Write the episodes of LOG... as one Minari dataset.

    Each episode's rows become transitions: observations the y.* columns (NaN =
    not observed) plus the observation after the last step (recorded by
    `cvatool sim`; a log without it gives its last row as the final
    observation and ends that episode truncated), actions the simulator's
    action ids (or the u.* values), terminations done and not truncated,
    truncations truncated.  A simulated log's dataset records its world, so
    that Minari's recover_environment() builds it.
    """
    from ..jobs.batch import expand_paths

    with reported_errors():
        from ..rl.minari import export_logs

        paths = expand_paths(logs)
        done = export_logs(
            paths,
            dataset_id,
            root=root,
            author=author,
            author_email=author_email,
            code_permalink=code_permalink,
            description=description,
        )
    for item in done.cut_episodes:
        warning_line(
            f"{item}: no final observation recorded; its last row is the final "
            "observation and the episode ends truncated there"
        )
    summary(
        {
            "id": done.dataset_id,
            "episodes": done.episodes,
            "steps": done.steps,
            "path": done.path,
            "cut_episodes": len(done.cut_episodes),
        },
        as_json,
        False,
        text=f"{done.dataset_id}: {done.episodes} episodes, {done.steps} steps in {done.path}",
    )


@minari_app.command("import")
def import_command(
    dataset_id: Annotated[str, typer.Argument(metavar="ID", help="A local Minari dataset.")],
    output: Annotated[
        str,
        typer.Option(
            "-o",
            "--output",
            metavar="FILE",
            help="The log to write: .parquet or .mcap (or --to); - = standard output.",
        ),
    ],
    root: RootOpt = None,
    to: ToOpt = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the summary (output, rows, episodes) as JSON.")
    ] = False,
) -> None:
    """Read a Minari dataset back as a log (its episodes in order).

    A dataset that cvatool exported gives its columns back; another's
    observations become y.obs.o<i> and its actions u.a<i> (u.action if discrete).
    """
    with reported_errors():
        target, fmt = log_output(output, to)
        from .. import io
        from ..rl.minari import import_dataset

        log = import_dataset(dataset_id, root=root)
        io.write_log(log, target, format=fmt)
    rows, episodes = len(log.table), int(log.table["episode"].nunique())
    summary(
        {"id": dataset_id, "output": target, "format": fmt, "rows": rows, "episodes": episodes},
        as_json,
        target == "-",
        text=f"{target if target != '-' else 'standard output'}: {rows} rows, "
        f"{episodes} episodes ({fmt}) from {dataset_id}",
    )
