"""A batch spread over threads: serial compiled loops that release the GIL, each given
contiguous chunks of the batch on plain Python threads made for the call.

Numba's own parallel loops (``parallel=True``, ``prange``) run on its threading layer,
which is GNU OpenMP where that is installed. That layer is not fork-safe: a process forked
after its parent ran a parallel loop (``multiprocessing``'s default on Linux before
Python 3.14) aborts with "fork() called from a process already using GNU OpenMP" and the
pool never returns. Numba's fork-safe layer, ``workqueue``, is not thread-safe, and TBB
is another dependency. Here a batch's compiled loops are serial and ``nogil``, and the
threads are Python's, so that forked children, threads calling at once and the user's own
numba settings are all left alone; each item is computed exactly as alone, so the answers
do not depend on the split.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from functools import cache

# chunks per thread: a slow run of items then does not hold one thread back for long
CHUNKS_PER_THREAD = 4


@cache
def machine_cores() -> int:
    """The cores of this machine: the most threads a batch runs on (counted once)."""
    return os.cpu_count() or 1


def run_chunks(
    function: Callable[[int, int], None], count: int, workers: int, min_per_thread: int = 1
) -> None:
    """Call ``function(lo, hi)`` over contiguous ranges covering ``range(count)``, on up to
    ``workers`` threads, this one among them: no more threads than there are cores, nor
    than ``count / min_per_thread`` (starting a thread costs about 0.1 ms, so a batch too
    small to pay for one runs in this thread alone).

    ``function`` should release the GIL (a ``nogil`` compiled loop) for the threads to run
    at once. The threads take the next chunk as they finish one, so a slow run of items
    does not hold the others back. An exception raised in any chunk is raised here, after
    every thread has stopped.
    """
    workers = max(1, min(int(workers), count // max(1, min_per_thread), machine_cores()))
    if workers == 1:
        if count > 0:
            function(0, count)
        return
    chunks = min(count, CHUNKS_PER_THREAD * workers)
    bounds = [(c * count) // chunks for c in range(chunks + 1)]
    queue = iter(range(chunks))
    lock = threading.Lock()
    errors: list[BaseException] = []

    def work() -> None:
        while True:
            with lock:
                c = next(queue, None)
                if c is None or errors:
                    return
            try:
                function(bounds[c], bounds[c + 1])
            except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
                with lock:
                    errors.append(exc)
                return

    # threads of this call's own (about 0.1 ms to start), so that nothing outlives it: a
    # forked child or another thread calling at once finds no shared state
    helpers = [threading.Thread(target=work, daemon=True) for _ in range(workers - 1)]
    for helper in helpers:
        helper.start()
    work()
    for helper in helpers:
        helper.join()
    if errors:
        raise errors[0]
