"""The one place where commands format what they print: tables, JSON lines, CSV and TSV.

Every command that prints rows takes ``--format table|json|csv|tsv`` (and
``--json``, an alias of ``--format json``), as sqlite-utils does
(``--table``, ``--nl``, ``--csv``, ``--tsv``):

- ``table``: rich tables for a person.  A table never cuts a value: its
  columns do not wrap, its headers are short, and a table wider than the
  terminal (80 columns in a pipe) is shown as one record per row instead
  (``header  value`` lines, as ``psql``'s expanded display).  A file name is
  a caption line of its own, which the terminal may wrap but rich never cuts.
- ``json``: one JSON object per line (numpy values as numbers, NaN as null).
- ``csv`` / ``tsv``: one header line, then one line per row; the keys of
  the first rows written are the columns.

Rendering imports rich only when a table is printed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import typer

from ._app import stdout_console

Format = Literal["table", "json", "csv", "tsv"]
FORMATS: tuple[str, ...] = ("table", "json", "csv", "tsv")

FormatOpt = Annotated[
    Format | None,
    typer.Option(
        "--format",
        "-f",
        metavar="[table|json|csv|tsv]",
        help="Output format: table (default), json (one object per line), csv or tsv.",
        show_default=False,
    ),
]
JsonFlag = Annotated[bool, typer.Option("--json", help="Same as --format json.")]


def output_format(fmt: str | None, as_json: bool) -> str:
    """The format asked for by ``--format`` and ``--json`` (a usage error if they disagree)."""
    if as_json and fmt not in (None, "json"):
        raise typer.BadParameter(f"--json and --format {fmt} disagree", param_hint="'--json'")
    return "json" if as_json else (fmt or "table")


def cell(value: Any, digits: int = 4) -> str:
    """A table cell: ``-`` for missing or non-finite, ``digits`` significant digits for floats."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else ""
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


@dataclass(frozen=True)
class Col:
    """One column of a table: the row key, its (short) header, alignment and formatter."""

    key: str
    header: str
    right: bool = True
    fmt: Callable[[Any], str] = cell


def caption(text: str) -> None:
    """Print a caption (a file name, a title) as one line that rich never wraps or cuts."""
    from rich.text import Text

    stdout_console().print(Text(text, style="bold"), soft_wrap=True)


def note(text: str, dim: bool = False) -> None:
    """Print one plain line under a table (never cut; the terminal may wrap it)."""
    from rich.text import Text

    stdout_console().print(Text(text, style="dim" if dim else ""), soft_wrap=True)


def table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[Col],
    *,
    title: str | None = None,
    show_header: bool = True,
    sections: Sequence[int] = (),
) -> None:
    """Print ``rows`` as a table that fits the terminal without cutting a value.

    ``title`` is a caption line above it; ``sections`` are row indices
    before which a separating line is drawn.  When the table is wider than
    the terminal, each row is printed as a record of ``header  value`` lines.
    """
    from rich import box
    from rich.table import Table

    console = stdout_console()
    if title is not None:
        caption(title)
    view = Table(show_header=show_header, box=box.SQUARE if not show_header else box.HEAVY_HEAD)
    for c in columns:
        view.add_column(c.header, justify="right" if c.right else "left", no_wrap=True)
    texts = [[c.fmt(r.get(c.key)) for c in columns] for r in rows]
    starts = set(sections)
    for i, values in enumerate(texts):
        if i in starts and i > 0:
            view.add_section()
        view.add_row(*values)
    if _natural_width(texts, columns) <= console.width:
        console.print(view)
        return
    _records(texts, columns)


def _natural_width(texts: list[list[str]], columns: Sequence[Col]) -> int:
    """The width of the table with no cell wrapped: contents, padding (2) and borders (1)."""
    from rich.cells import cell_len

    widths = [
        max([cell_len(c.header), *(cell_len(row[i]) for row in texts)])
        for i, c in enumerate(columns)
    ]
    return sum(widths) + 3 * len(widths) + 1


def _records(texts: list[list[str]], columns: Sequence[Col]) -> None:
    """The expanded display: each row as ``header  value`` lines, rows separated by a rule."""
    from rich.text import Text

    console = stdout_console()
    width = max(len(c.header) for c in columns)
    for i, values in enumerate(texts):
        console.print(Text(f"-[ row {i + 1} ]" + "-" * 28), soft_wrap=True)
        for c, v in zip(columns, values, strict=True):
            console.print(Text(f"{c.header:<{width}}  {v}"), soft_wrap=True)


class RowWriter:
    """Write rows as JSON lines, CSV or TSV on stdout, the header once per command.

    Parameters
    ----------
    fmt : {"json", "csv", "tsv"}
    columns : sequence of str, optional
        The CSV/TSV columns, in order; default the keys of the first rows written.
    """

    def __init__(self, fmt: str, columns: Sequence[str] | None = None) -> None:
        if fmt not in ("json", "csv", "tsv"):
            raise ValueError(f"RowWriter writes json, csv or tsv, not {fmt!r}")
        self.fmt = fmt
        self.columns: list[str] | None = list(columns) if columns is not None else None
        self._writer: Any = None

    def write(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Write rows (flushed, so that a pipeline sees each log as it finishes)."""
        from ..io._json import json_safe

        rows = list(rows)
        if self.fmt == "json":
            for r in rows:
                sys.stdout.write(json.dumps(json_safe(dict(r))) + "\n")
        else:
            if self._writer is None:
                if self.columns is None:
                    self.columns = list(dict.fromkeys(k for r in rows for k in r))
                self._writer = csv.writer(
                    sys.stdout, lineterminator="\n", delimiter="\t" if self.fmt == "tsv" else ","
                )
                self._writer.writerow(self.columns)
            for r in rows:
                self._writer.writerow([_plain(r.get(k)) for k in self.columns or ()])
        sys.stdout.flush()


def _plain(value: Any) -> Any:
    """A CSV/TSV field: empty for missing, numbers in full precision, lists as JSON."""
    from ..io._json import json_safe

    v = json_safe(value)
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list | dict):
        return json.dumps(v)
    return v


def write_rows(
    fmt: str, rows: Iterable[Mapping[str, Any]], columns: Sequence[str] | None = None
) -> None:
    """Write all ``rows`` at once in a machine format (``json``, ``csv``, ``tsv``)."""
    RowWriter(fmt, columns).write(rows)


# --- binary outputs (logs) and the summary of a command that writes one ----------------

LogFormat = Literal["parquet", "mcap"]
ToOpt = Annotated[
    LogFormat | None,
    typer.Option(
        "--to",
        help="The log's format, whatever the name (default: by extension; "
        "Parquet for - or /dev/stdout).",
        show_default=False,
    ),
]
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")


def stdout_is_terminal() -> bool:
    """Whether standard output is a terminal (where binary data must not go)."""
    try:
        return os.isatty(sys.stdout.fileno())
    except (AttributeError, OSError, ValueError):  # replaced by a test runner, or closed
        return False


def log_output(output: str, to: str | None, param_hint: str = "'-o'") -> tuple[str, str]:
    """Where and in which form a log goes: ``("-", fmt)`` for standard output.

    ``-o -`` and ``-o /dev/stdout`` (or ``/dev/fd/1``) both mean standard
    output, Parquet unless ``--to mcap``.  Binary data is never written to a
    terminal (the mcap CLI's rule): a usage error says how to redirect it.

    Raises
    ------
    LogError
        An unknown extension without ``--to``.
    """
    from .. import io

    if output in STDOUT_NAMES:
        if stdout_is_terminal():
            raise typer.BadParameter(
                "binary output would go to the terminal; redirect it (> log.parquet), "
                "pipe it (| cvatool inspect -), or give a file name",
                param_hint=param_hint,
            )
        return "-", to or "parquet"
    if to is not None:
        return output, to
    return output, io.write_log_format(output)  # a LogError for an unknown extension


def summary(doc: Mapping[str, Any], as_json: bool, to_stderr: bool, text: str) -> None:
    """Print a command's summary: one JSON line, or ``text`` (on stderr when stdout has data)."""
    if as_json:
        from ..io._json import json_safe

        sys.stdout.write(json.dumps(json_safe(dict(doc))) + "\n")
        sys.stdout.flush()
        return
    stream = sys.stderr if to_stderr else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def log_summary(
    target: str,
    fmt: str,
    rows: int,
    episodes: int,
    seconds: float,
    as_json: bool,
    **first: Any,
) -> None:
    """The summary of a command that wrote a log (``first``: fields before the standard ones).

    ``target`` ``-`` is standard output: the text then goes to stderr.
    """
    where = "standard output" if target == "-" else target
    summary(
        {
            **first,
            "output": target,
            "format": fmt,
            "rows": rows,
            "episodes": episodes,
            "seconds": round(seconds, 3),
        },
        as_json,
        to_stderr=target == "-",
        text=f"{where}: {rows} rows, {episodes} episode{'s' * (episodes != 1)} "
        f"({fmt}) in {seconds:.2f} s",
    )
