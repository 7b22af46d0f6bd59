"""One small thread pool for the log layer's work that releases the GIL (zstd, crc32, Arrow).

Fork-safe: a child process (a ``--jobs`` worker) gets a fresh pool, since the
parent's threads do not exist in it.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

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


__all__ = ["WORKERS", "pool"]
