"""Independent blocks of one computation on fk's own threads, with the BLAS
held to one thread meanwhile.

numpy releases the GIL in its loops and in BLAS calls, so blocks that write
disjoint parts of one result run in parallel on a thread pool, and a pool
hands the next block to whichever thread is free: on a busy machine a
thread kept off its core delays one block, not the whole computation.
OpenBLAS's own threads do the opposite: each product is split in fixed
halves and the finished thread spins (``sched_yield``) until the other is
done (skinning a stage beside one other busy process on 2 cores took
0.55-0.58 s that way, 0.42-0.58 s on the pool). Inside the pool a
multi-threaded BLAS would also oversubscribe the cores. So the
BLAS runs on one thread while the pool runs (threadpoolctl, which knows
OpenBLAS, MKL and BLIS builds; imported only here, on paths big enough to
split).
"""

from __future__ import annotations

import os


def cpu_count() -> int:
    """CPUs this process may run on (its affinity, as a container sets it)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def run_blocks(work, blocks: list, threads: int | None = None) -> None:
    """``work(block)`` for every block, on up to ``threads`` (default: every
    CPU) threads, the BLAS on one thread meanwhile; in this thread when
    one suffices; numpy's error handling in each block is the caller's.
    The first exception a block raises (or a signal's, while this thread
    waits) is raised here once the blocks already running have finished;
    the rest never start (``Executor.map`` cancels them)."""
    workers = min(len(blocks), threads or cpu_count())
    if workers <= 1:
        for block in blocks:
            work(block)
        return
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    caller_errors = np.geterr()       # a new thread starts with numpy's default error handling

    def run(block):
        with np.errstate(**caller_errors):
            work(block)

    with _blas_on_one_thread(), ThreadPoolExecutor(workers, thread_name_prefix="fk-block") as pool:
        for _ in pool.map(run, blocks):
            pass


_controller = None


def _blas_on_one_thread():
    global _controller
    if _controller is None:       # (it looks through the loaded libraries: once, not at every call)
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
