"""How many threads the compiled kernels may use, and an ordered parallel map over blocks.

The kernels release the GIL (numba nogil) and every block of pairs is computed on its own, so
running blocks on several threads gives the same bits as running them in turn: results never
depend on the thread count, only the time does. `DFMT_THREADS` caps it (dfmt bench sets 1 in
each of its worker processes, which already run in parallel).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

# one pool per process and thread count, kept between calls: a solve makes dozens of
# map_blocks calls, and starting threads for each cost more than many of the blocks
_pool: ThreadPoolExecutor | None = None
_pool_key: tuple[int, int] | None = None  # (pid, threads): a forked child makes its own
_pool_lock = threading.Lock()
_local = threading.local()  # .worker is True on the pool's own threads


def thread_count() -> int:
    """DFMT_THREADS if set (≥ 1), else the CPUs this process may run on."""
    value = os.environ.get("DFMT_THREADS", "")
    if value.isdigit() and int(value) >= 1:
        return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def _mark_worker() -> None:
    _local.worker = True


def _executor(threads: int) -> ThreadPoolExecutor:
    global _pool, _pool_key
    key = (os.getpid(), threads)
    with _pool_lock:
        if _pool is None or _pool_key != key:
            if _pool is not None and _pool_key is not None and _pool_key[0] == key[0]:
                _pool.shutdown(wait=False)  # DFMT_THREADS changed: idle threads just exit
            _pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="dfmt",
                                       initializer=_mark_worker)
            _pool_key = key
        return _pool


def map_blocks(func: Callable[[T], R], blocks: Sequence[T]) -> list[R]:
    """[func(b) for b in blocks], computed on up to `thread_count()` threads, in order.

    Called from a block (a nested call), it runs its blocks in turn on that thread: the pool's
    threads are already busy, and waiting for them from one of them could never end. When a
    block raises, the blocks not yet started are cancelled, the running ones finish, and the
    exception propagates (tests/test_threads.py).
    """
    threads = thread_count()
    if min(threads, len(blocks)) <= 1 or getattr(_local, "worker", False):
        return [func(b) for b in blocks]
    futures = [_executor(threads).submit(func, b) for b in blocks]
    results: list[R] = []
    try:
        for future in futures:
            results.append(future.result())
        return results
    except BaseException:
        for future in futures:
            future.cancel()
        wait(futures)
        raise
    finally:
        # A raising block's exception holds this frame (its traceback) and the frame held its
        # future, which holds the exception: a cycle that kept the finished blocks' results (an
        # abandoned Near search's pairs, gigabytes at N ≈ 10⁵) alive until a full garbage
        # collection, beside the next solve (tests/test_threads.py).
        futures = future = results = None  # type: ignore[assignment]


def pair_blocks(count: int, size: int = 16_384) -> list[slice]:
    """Slices of a batch of `count` pairs, a few per thread, large enough to amortise a call."""
    size = max(256, min(size, -(-count // (4 * thread_count())) if count else size))
    return [slice(s, min(s + size, count)) for s in range(0, count, size)]
