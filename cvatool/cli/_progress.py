"""Progress on stderr, shown on a terminal only (never in pipelines or tests)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from ._app import stderr_console


@contextmanager
def progress_callback(total: int, what: str = "logs") -> Iterator[Callable[[int, int], None]]:
    """Yield ``tick(done, total)`` that advances a bar of ``total`` items on stderr.

    The bar is disabled when stderr is not a terminal or there is one item
    (then rich is not even imported).
    """
    if total <= 1:
        yield lambda done, _total: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    console = stderr_console()
    progress = Progress(
        TextColumn(what),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=not console.is_terminal or total <= 1,
        transient=True,
    )
    with progress:
        task = progress.add_task(what, total=total)

        def tick(done: int, _total: int) -> None:
            progress.update(task, completed=done)

        yield tick


@contextmanager
def reading_bar(enabled: bool = True) -> Iterator[None]:
    """Show a bar on stderr per log read in this block, when stderr is a terminal.

    It follows the library's reading hook (:func:`cvatool.io.reading_progress`):
    rows for Parquet, bytes for MCAP, so that even one long log shows how far
    it is.  Off a terminal (pipes, tests) nothing is installed and rich is not
    imported.
    """
    import sys

    if not enabled or not sys.stderr.isatty():
        yield
        return
    from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

    from ..io import reading_progress

    console = stderr_console()
    if not console.is_terminal:
        yield
        return
    progress = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )
    tasks: dict[str, TaskID] = {}

    def hook(source: str, done: float, total: float | None) -> None:
        if source not in tasks:
            name = source.rsplit("/", 1)[-1]  # the file name: the bar keeps one line
            tasks[source] = progress.add_task(f"reading {name}", total=total)
        progress.update(tasks[source], completed=done, total=total)

    with progress, reading_progress(hook):
        yield


@contextmanager
def count_bar(what: str, total: int) -> Iterator[Callable[[int, int], None]]:
    """Yield ``tick(done, total)`` for a bar of ``total`` units of work (stderr, terminal only)."""
    import sys

    if not sys.stderr.isatty():
        yield lambda done, _total: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    console = stderr_console()
    progress = Progress(
        TextColumn(what),
        BarColumn(),
        MofNCompleteColumn(),
        console=console,
        disable=not console.is_terminal,
        transient=True,
    )
    with progress:
        task = progress.add_task(what, total=total)
        yield lambda done, _total: progress.update(task, completed=done)
