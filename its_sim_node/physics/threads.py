"""The threads a step may use: experiments side by side in a pool, or one experiment's parallel
kernels (the multigrid's smoother, products and sums) on every core the process may use.

The parallel kernels split their work into parts fixed by the matrix, never by the thread count,
so a step gives the same result on one thread as on many, and `its resim` repeats a run bit for
bit on any machine.
"""

from __future__ import annotations

import os

import numba

# Experiments stepping in threads may launch parallel kernels at the same moment: only the
# OpenMP and TBB layers allow that (numba's own workqueue aborts the process).
numba.config.THREADING_LAYER = "threadsafe"


def cores() -> int:
    """The cores this process may use now (its affinity: 1 under `taskset -c 0`)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def use(count: int | None = None) -> int:
    """Run this thread's parallel kernels on `count` threads (None: one per core the process
    may use), at most as many as numba started with (`NUMBA_NUM_THREADS`, by default the cores
    at start-up). Returns the count taken."""
    wanted = max(1, min(count or cores(), numba.config.NUMBA_NUM_THREADS))
    if numba.get_num_threads() != wanted:
        numba.set_num_threads(wanted)
    return wanted
