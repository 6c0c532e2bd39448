"""The threads a step may use: experiments side by side in a pool, or one experiment's parallel
kernels (the multigrid's smoother, products and sums) on every core the process may use.

The parallel kernels split their work into parts fixed by the matrix, never by the thread count,
so a step gives the same result on one thread as on many, and `its resim` repeats a run bit for
bit on any machine.

Importing this changes nothing in the process. `configure()`, which every ITS entry point that
steps calls (the simulation node, `its resim`, the warm-up, the benchmarks) and a library
user may call, sets two things for the whole process, once:
- numba's threading layer to one that allows parallel kernels launched from several threads at
  once (OpenMP or TBB; numba's own workqueue aborts the process). Without it experiments step
  one after another, never side by side.
- BLAS to one thread. The step's only BLAS calls are the multigrid's coarsest Cholesky factor
  and block Jacobi CG's dot products (numba's np.dot); on more threads OpenBLAS splits a long
  dot product by the thread count, so the sum would depend on the machine, and its idle threads
  spin for a while after every call, taking the core the kernels' second thread and the other
  nodes need (61 x 61 at 1/60 s on two cores: 47-56 ms a step with them, 11-12 without).
"""

from __future__ import annotations

import functools
import os

THREADSAFE = ("omp", "tbb")  # numba's layers that take launches from several threads at once


def cores() -> int:
    """The cores this process may use now (its affinity: 1 under `taskset -c 0`)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@functools.cache
def configure() -> bool:
    """Set numba's threading layer and BLAS's threads for the process (above), once; whether
    experiments may step side by side (False when a parallel kernel ran before this call on a
    layer that does not allow it)."""
    import numba
    import numpy.linalg  # noqa: F401  numpy's OpenBLAS, loaded before the limit below
    import scipy.linalg  # noqa: F401  scipy's own OpenBLAS, which numba's np.dot calls
    import threadpoolctl

    threadpoolctl.threadpool_limits(1, user_api="blas")
    try:
        return numba.threading_layer() in THREADSAFE  # chosen already, by a parallel kernel
    except ValueError:  # none chosen yet: the first parallel kernel will take this one
        numba.config.THREADING_LAYER = "threadsafe"
        return True


def side_by_side() -> bool:
    """Whether experiments may step in threads: configure() was called and allowed it."""
    return configure.cache_info().currsize > 0 and configure()


def use(count: int | None = None) -> int:
    """Run this thread's parallel kernels on `count` threads (None: one per core the process
    may use), at most as many as numba started with (`NUMBA_NUM_THREADS`, by default the cores
    at start-up). Returns the count taken."""
    import numba

    wanted = max(1, min(count or cores(), numba.config.NUMBA_NUM_THREADS))
    if numba.get_num_threads() != wanted:
        numba.set_num_threads(wanted)
    return wanted


class Pool:
    """Threads for stepping experiments side by side, made on first use: one per core the
    process may use, each running its experiment's kernels on one thread. None are made on
    one core (under `taskset -c 0`, say) or in a process not set up for it (configure), where
    experiments step one after another; the pool's threads end with the pool."""

    def __init__(self):
        self._threads = None  # a concurrent.futures.ThreadPoolExecutor once made

    def each(self, work, indices, count: int | None = None) -> list:
        """work(index) for each index, in order: side by side when there are several and more
        than one core, else one after another on this thread, whose parallel kernels then run
        on `count` threads (use)."""
        pool = self._side_by_side() if len(indices) > 1 else None
        if pool is None:
            use(count)
            return [work(index) for index in indices]
        return list(pool.map(work, indices))

    def _side_by_side(self):
        if self._threads is None and side_by_side() and (n := cores()) > 1:
            import concurrent.futures  # here: the command line reads cores() alone
            import weakref

            self._threads = concurrent.futures.ThreadPoolExecutor(
                n, thread_name_prefix="its-experiment", initializer=use, initargs=(1,)
            )
            weakref.finalize(self, self._threads.shutdown, wait=False)
        return self._threads
