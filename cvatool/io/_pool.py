"""The Arrow memory pool of the log writers' text kernels: the C library's allocator.

The writers build a block's messages with Arrow kernels (casts, joins, takes),
each making buffers of several MB that live for one block.  pyarrow's default
pool, mimalloc, hands such large buffers back to the operating system as soon
as they are freed, so every next block's buffers are fresh pages, each faulted
in by the kernel; glibc's malloc raises its mmap threshold after the first
free (up to 32 MiB) and serves the next blocks from memory it kept.  Measured
on the Foxglove topics of a 200 000-row sim log: encoding 10.1 us/row with
mimalloc, 3.4 with this pool; the whole ``cvatool sim -o x.mcap`` spent 4 s of
system time in page faults, 1.2 s with it (``bench/bench_foxglove.py``).

Only the writers' kernels use it: the process's default pool is left alone.
"""

from __future__ import annotations

import pyarrow as pa

POOL: pa.MemoryPool = pa.system_memory_pool()
"""The pool every writer kernel allocates from (``memory_pool=POOL``)."""

__all__ = ["POOL"]
