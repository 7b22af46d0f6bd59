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
