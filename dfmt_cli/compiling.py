"""Seconds this process spent compiling kernels, as opposed to loading them from the cache.

The first run after an install or an upgrade compiles every kernel it calls (about 30 s for the
maze); every later run loads them from the machine-code cache (jit.py) in well under a second.
Without this count those 30 s would show up as the planner phases that happened to call the
kernels first ("cost_threshold 11.6s, collision_checks 11.8s"), and the progress line would
spin on "choosing the cost threshold" meanwhile. numba reports each compilation as a
`numba:compile` event; jit.py forwards them here. A kernel compiles the kernels it calls inside
its own compilation, so only the outermost compilation of a thread counts: nothing is counted
twice. Standard library only, so the progress display can listen without importing numba.
tests/test_compiling.py guards it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

_lock = threading.Lock()
_total = [0.0]  # seconds of finished outermost compilations
_local = threading.local()  # .depth: nesting on this thread; .started: its outermost start
_listeners: list[Callable[[bool], None]] = []


def begin() -> None:
    """A compilation starts on this thread (numba's `numba:compile` event)."""
    depth = getattr(_local, "depth", 0)
    _local.depth = depth + 1
    if depth == 0:
        _local.started = time.monotonic()
        _notify(True)


def end() -> None:
    """The compilation this thread began last has finished."""
    _local.depth -= 1
    if _local.depth == 0:
        with _lock:
            _total[0] += time.monotonic() - _local.started
        _notify(False)


def seconds() -> float:
    """Seconds spent compiling kernels in this process so far (finished compilations)."""
    with _lock:
        return _total[0]


@contextmanager
def watching(listener: Callable[[bool], None]) -> Iterator[None]:
    """Within the block, `listener(True)` when an outermost compilation starts and
    `listener(False)` when it ends, on the thread that compiles."""
    _listeners.append(listener)
    try:
        yield
    finally:
        _listeners.remove(listener)


def _notify(started: bool) -> None:
    for listener in list(_listeners):
        listener(started)
