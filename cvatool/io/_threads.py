"""One small thread pool for the log layer's work that releases the GIL (zstd, crc32, Arrow).

Fork-safe: a child process (a ``--jobs`` worker) gets a fresh pool, since the
parent's threads do not exist in it.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any, TypeVar

T = TypeVar("T")

WORKERS = min(2, os.cpu_count() or 1)
"""Threads: two at most (the work is a few large calls; more would only contend)."""

_state: dict[str, object] = {}
_lock = threading.Lock()


def _forget() -> None:
    global _lock
    _state.clear()
    _lock = threading.Lock()


os.register_at_fork(after_in_child=_forget)


def pool() -> ThreadPoolExecutor:
    """The shared pool of this process (made on first use)."""
    with _lock:
        found = _state.get("pool")
        if not isinstance(found, ThreadPoolExecutor) or _state.get("pid") != os.getpid():
            found = ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="cvatool-io")
            _state.update(pool=found, pid=os.getpid())
        return found


def map_all(fn: Callable[..., T], *iterables: Iterable[Any]) -> list[T]:
    """``pool().map`` whose tasks have all ended when it returns or raises.

    ``Executor.map`` raises at the first failed task while the others still
    run (in Arrow or zstd, without the GIL); the process may then reach its
    exit with a thread inside native code, which aborts it ("terminate called
    without an active exception").  Here the first error is raised only once
    every task is over.
    """
    executor = pool()
    futures = [executor.submit(fn, *args) for args in zip(*iterables, strict=True)]
    wait(futures)
    return [f.result() for f in futures]


__all__ = ["WORKERS", "map_all", "pool"]
