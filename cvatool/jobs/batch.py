"""Run one function over many logs: in order, in parallel, one failure never stops the rest.

Every command that reads logs takes several paths and globs.  The per-log work
is a picklable function ``func(path) -> T``; :func:`run_ordered` runs it in this
process (``jobs=1``), in a pool of processes, or on a Dask cluster, and yields
the outcomes **in the order of the arguments**, whatever finishes first.
A :class:`~cvatool.errors.CvatoolError` raised by one item becomes that item's
error outcome; the other items still run.
"""

from __future__ import annotations

import glob
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, Literal, TypeVar

from ..errors import CvatoolError

T = TypeVar("T")
Executor = Literal["process", "dask"]

__all__ = ["Outcome", "default_jobs", "expand_paths", "format_trace", "run_ordered"]


@dataclass(frozen=True)
class Outcome(Generic[T]):
    """The result of one item: its value, or the one-line reason it failed.

    Attributes
    ----------
    item : str
        The argument the work was run on (a path, or ``-``).
    value : T or None
        The function's return value when it succeeded.
    error : str or None
        The error message (already naming the file) when it failed.
    error_type : str or None
        The name of the error's class (``"UnmappedLogError"``...), for callers
        that add advice to some kinds.
    trace : str or None
        The traceback of that error, as text (shown by ``cvatool --debug``).
    """

    item: str
    value: T | None = None
    error: str | None = None
    error_type: str | None = None
    trace: str | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """Whether the item succeeded."""
        return self.error is None


def default_jobs() -> int:
    """The default ``--jobs``: the number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def expand_paths(args: Sequence[str]) -> list[str]:
    """Expand shell-style globs in ``args``, keeping the order of the arguments.

    A glob's matches are sorted; ``-`` (stdin) and arguments that match
    nothing are kept as they are, so that reading them reports the missing
    file by name.  A path named twice is run twice (the user asked for it).

    Examples
    --------
    >>> expand_paths(["-"])
    ['-']
    """
    out: list[str] = []
    for arg in args:
        if arg != "-" and glob.has_magic(arg):
            matches = sorted(glob.glob(arg))
            out.extend(matches if matches else [arg])
        else:
            out.append(arg)
    return out


_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _worker_signals() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (workers finish their item).

    SIGTERM gets its default action back (the parent's handler raises), and
    the signals the parent blocked while it started the pool are unblocked.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def _guarded(func: Callable[[str], T], item: str) -> Outcome[T]:
    """Run ``func(item)`` and turn a ``CvatoolError`` into an error outcome."""
    try:
        return Outcome(item, value=func(item))
    except CvatoolError as err:
        return Outcome(item, error=str(err), error_type=type(err).__name__, trace=format_trace(err))
    except MemoryError as err:
        return Outcome(item, error=f"{item}: out of memory", trace=format_trace(err))


def format_trace(err: BaseException) -> str:
    """The traceback of ``err`` as text (kept with an error outcome, for ``--debug``)."""
    import traceback

    return "".join(traceback.format_exception(err))


def run_ordered(
    func: Callable[[str], T],
    items: Sequence[str],
    *,
    jobs: int = 1,
    executor: Executor = "process",
    scheduler: str | None = None,
    on_done: Callable[[int, int], None] | None = None,
) -> Iterator[Outcome[T]]:
    """Run ``func`` on every item and yield the outcomes in the order of ``items``.

    Parameters
    ----------
    func : callable
        Picklable function of one item (module-level function or
        ``functools.partial`` of one) when ``jobs > 1`` or on Dask.
    items : sequence of str
        The work items, usually log paths.
    jobs : int
        Worker processes; 1 runs in this process (and is used for ``-``).
    executor : {"process", "dask"}
        ``dask`` sends each item to a Dask distributed cluster: the one at
        ``scheduler``, or a local cluster started for this call.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    on_done : callable, optional
        Called as ``on_done(done, total)`` each time an item finishes.

    Yields
    ------
    Outcome
        One per item, in the order of ``items``, as soon as it and every
        item before it are finished.
    """
    total = len(items)
    done = 0

    def tick(_: object = None) -> None:
        nonlocal done
        done += 1
        if on_done is not None:
            on_done(done, total)

    if executor == "dask":
        yield from _run_dask(func, items, scheduler, jobs, tick)
        return
    if jobs <= 1 or total <= 1 or "-" in items:
        for item in items:
            outcome = _guarded(func, item)
            tick()
            yield outcome
        return
    # On Ctrl-C the parent cancels what has not started and waits for the items
    # in progress, whose outputs are written atomically: nothing partial is left.
    # While the workers are forked, SIGINT and SIGTERM are blocked: a worker must
    # not run the parent's handler before its initializer, and the parent gets a
    # signal that came meanwhile when they are unblocked, inside the try.
    from concurrent.futures import Future, ProcessPoolExecutor

    pool: ProcessPoolExecutor | None = None
    try:
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            pool = ProcessPoolExecutor(max_workers=min(jobs, total), initializer=_worker_signals)
            futures: list[Future[Outcome[T]]] = []
            for item in items:
                fut = pool.submit(_guarded, func, item)
                fut.add_done_callback(tick)
                futures.append(fut)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        for fut in futures:
            yield fut.result()
    except BaseException:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


def _run_dask(
    func: Callable[[str], T],
    items: Sequence[str],
    scheduler: str | None,
    jobs: int,
    tick: Callable[[object], None],
) -> Iterator[Outcome[T]]:
    """Run the items on a Dask distributed cluster (optional ``dask`` extra)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:  # pragma: no cover - depends on the extra
        raise CvatoolError(
            "the dask executor needs dask.distributed: pip install 'cvatool[dask]'"
        ) from err
    cluster: Any = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as err:
            raise CvatoolError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from err
    try:
        futures = [client.submit(_guarded, func, item, pure=False) for item in items]
        for fut in futures:
            fut.add_done_callback(tick)
        for fut in futures:
            yield fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
