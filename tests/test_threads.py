"""threads.map_blocks: ordered results on any thread count, one pool kept per process, nested
calls run in turn, a raising block cancels the blocks not yet started, a forked child works."""

from __future__ import annotations

import gc
import multiprocessing
import threading
import time
import weakref

import pytest

from dfmt_cli import threads


@pytest.fixture
def two_threads(monkeypatch):
    monkeypatch.setenv("DFMT_THREADS", "2")


def test_results_come_back_in_block_order_on_the_pool(two_threads):
    names = set()

    def block(i: int) -> int:
        names.add(threading.current_thread().name)
        time.sleep(0.001 * (i % 3))
        return i * i

    assert threads.map_blocks(block, range(40)) == [i * i for i in range(40)]
    assert names and all(n.startswith("dfmt") for n in names)


def test_the_pool_is_kept_between_calls_and_renewed_when_the_thread_count_changes(
        two_threads, monkeypatch):
    threads.map_blocks(abs, [-1, -2, -3])
    pool = threads._pool
    threads.map_blocks(abs, [-1, -2, -3])
    assert threads._pool is pool
    monkeypatch.setenv("DFMT_THREADS", "3")
    threads.map_blocks(abs, [-1, -2, -3])
    assert threads._pool is not pool and threads._pool._max_workers == 3


def test_a_nested_call_runs_on_the_calling_thread_instead_of_waiting_for_the_busy_pool(
        two_threads):
    def outer(i: int) -> list[int]:
        here = threading.current_thread().name
        return threads.map_blocks(lambda j: (threading.current_thread().name == here) * j,
                                  range(5))

    # each outer block occupies one of the two threads; waiting for the pool would never end
    assert threads.map_blocks(outer, range(4)) == [[0, 1, 2, 3, 4]] * 4


def test_a_raising_block_cancels_the_blocks_not_yet_started(two_threads):
    started = []

    def block(i: int) -> int:
        started.append(i)
        if i == 0:
            raise KeyError("stop")
        time.sleep(0.01)
        return i

    with pytest.raises(KeyError):
        threads.map_blocks(block, range(200))
    count = len(started)
    time.sleep(0.05)
    assert len(started) == count < 200  # nothing runs on after the exception propagated


class _Result:
    """A block's result that can be watched for being freed (weakref)."""


def test_a_raising_block_leaves_no_cycle_that_keeps_the_finished_blocks_results(two_threads):
    # an abandoned Near search's finished blocks hold its pairs: they must be freed when the
    # exception is, not at the next full garbage collection
    made, freed = [], []

    def block(i: int) -> _Result:
        if i == 6:
            time.sleep(0.02)  # the blocks before it finish first
            raise KeyError("stop")
        result = _Result()
        made.append(i)
        weakref.finalize(result, freed.append, i)
        return result

    gc.disable()
    try:
        with pytest.raises(KeyError):
            threads.map_blocks(block, range(8))
        # every block that ran (a block after it may have been cancelled before it started)
        assert set(range(6)) <= set(made) and sorted(freed) == sorted(made)
    finally:
        gc.enable()


def _child(queue) -> None:
    queue.put(threads.map_blocks(abs, [-4, -5, -6]))


def test_a_forked_child_gets_a_pool_of_its_own(two_threads):
    threads.map_blocks(abs, [-1, -2])  # the parent's pool exists before the fork
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child, args=(queue,))
    child.start()
    child.join(30)
    assert child.exitcode == 0
    assert queue.get(timeout=5) == [4, 5, 6]
