"""The batch's threads: every item solved once, the serial answers from threads calling at
once, and a forked child that works after its parent ran a batch."""

import multiprocessing
import threading

import numpy as np
import pytest

from hretr_bench import Robot, Target, solve, solve_batch
from hretr_bench.targets import random_targets
from hretr_bench.threads import run_chunks

ROBOT = Robot.paper()
_, POSITIONS, NORMALS = random_targets(ROBOT, 600, seed=21)  # the judge splits >= 512


@pytest.mark.parametrize("count", [0, 1, 7, 100, 1001])
@pytest.mark.parametrize(("workers", "min_per_thread"), [(1, 1), (2, 1), (8, 1), (2, 400)])
def test_the_chunks_cover_every_item_once(count, workers, min_per_thread):
    seen = np.zeros(count, dtype=int)
    callers = set()

    def mark(lo, hi):
        assert 0 <= lo < hi <= count
        seen[lo:hi] += 1
        callers.add(threading.get_ident())

    run_chunks(mark, count, workers, min_per_thread)
    assert (seen == 1).all()
    if count < 2 * min_per_thread or workers == 1:
        assert callers <= {threading.get_ident()}  # too small to split: this thread alone


def test_an_error_in_a_chunk_is_raised_here():
    def fail(lo, hi):
        if lo <= 500 < hi:
            raise RuntimeError("chunk with item 500")

    with pytest.raises(RuntimeError, match="item 500"):
        run_chunks(fail, 1000, 2)


def _serial():
    batch = solve_batch(ROBOT, POSITIONS, NORMALS, tol=1e-7, workers=1)
    singles = [
        solve(ROBOT, Target(p, n), solver="dls", tol=1e-7).q
        for p, n in zip(POSITIONS[:6], NORMALS[:6], strict=True)
    ]
    return batch, np.array(singles)


def test_threads_calling_at_once_get_the_serial_answers():
    serial_batch, serial_singles = _serial()
    results = {}

    def batch(key):
        results[key] = solve_batch(ROBOT, POSITIONS, NORMALS, tol=1e-7, workers=2)

    def singles(key):
        results[key] = np.array(
            [
                solve(ROBOT, Target(p, n), solver="dls", tol=1e-7).q
                for p, n in zip(POSITIONS[:6], NORMALS[:6], strict=True)
            ]
        )

    calls = (batch, singles, batch, singles)
    threads = [threading.Thread(target=f, args=(i,)) for i, f in enumerate(calls)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert sorted(results) == [0, 1, 2, 3]
    for key in (0, 2):
        np.testing.assert_array_equal(results[key].q, serial_batch.q)
        np.testing.assert_array_equal(results[key].status, serial_batch.status)
        np.testing.assert_array_equal(results[key].worst_margin, serial_batch.worst_margin)
    for key in (1, 3):
        np.testing.assert_array_equal(results[key], serial_singles)


def _child_batch(_):
    return solve_batch(ROBOT, POSITIONS, NORMALS, tol=1e-7).q


def test_a_forked_pool_after_a_parent_batch_gets_the_parents_answers():
    parent = solve_batch(ROBOT, POSITIONS, NORMALS, tol=1e-7)  # on threads, judged on threads
    with multiprocessing.get_context("fork").Pool(2) as pool:
        children = pool.map_async(_child_batch, range(2)).get(timeout=300)  # a hang fails
    for q in children:
        np.testing.assert_array_equal(q, parent.q)
