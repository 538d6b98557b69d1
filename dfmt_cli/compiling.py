"""Seconds this process spent compiling kernels, as opposed to loading them from the cache.

The first run after an install or an upgrade compiles every kernel it calls (about 30 s for the
maze); every later run loads them from the machine-code cache (jit.py) in well under a second.
Without this count those 30 s would show up as the planner phases that happened to call the
kernels first ("cost_threshold 11.6s, collision_checks 11.8s"), and the progress line would
spin on "choosing the cost threshold" meanwhile. numba reports each compilation as a
`numba:compile` event; jit.py forwards them here. A kernel compiles the kernels it calls inside
its own compilation, so only the outermost compilation of a thread counts: nothing is counted
twice. Standard library only, so the progress display can listen without importing numba.

Loading is counted too: a later run's first call of each kernel loads its machine code from
the cache (0.1–0.2 s in all for a solve), in whichever phase calls it first, so a fresh
process's first phase (the cost threshold's calibration) looks that much dearer than a served
one's. numba emits no event for a cache load, but it loads, like it compiles, while holding
its compiler lock, whose `numba:compiler_lock` event jit.py also forwards here: the seconds
during which some thread was inside that lock (waiting for it or holding it; the union over
threads, so two threads waiting on one load count it once) less the compilations inside them
are the loading. tests/test_compiling.py guards it.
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
# the compiler lock (module docstring): threads inside it now, since when one was and the
# compilations' total then, and the seconds of the finished spells less their compilations
_locked = {"inside": 0, "since": 0.0, "compiled_before": 0.0, "loading": 0.0}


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


def lock_wanted() -> None:
    """This thread asks for numba's compiler lock (its `numba:compiler_lock` event starts;
    reentrant: only the thread's outermost request counts)."""
    depth = getattr(_local, "lock_depth", 0)
    _local.lock_depth = depth + 1
    if depth == 0:
        with _lock:
            if _locked["inside"] == 0:
                _locked["since"], _locked["compiled_before"] = time.monotonic(), _total[0]
            _locked["inside"] += 1


def lock_released() -> None:
    """This thread has released the compiler lock it asked for last. A release without its
    request (a thread already inside the lock when jit.py began listening: numba imported and
    compiling elsewhere first) is not counted, nor let unbalance the spells."""
    depth = getattr(_local, "lock_depth", 0)
    if depth == 0:
        return
    _local.lock_depth = depth - 1
    if depth == 1:
        with _lock:
            _locked["inside"] -= 1
            if _locked["inside"] == 0:  # a spell ends: what did not compile in it loaded
                spell = time.monotonic() - _locked["since"]
                compiled = _total[0] - _locked["compiled_before"]
                _locked["loading"] += max(spell - compiled, 0.0)


def seconds() -> float:
    """Seconds spent compiling kernels in this process so far (finished compilations)."""
    with _lock:
        return _total[0]


def loading_seconds() -> float:
    """Seconds this process spent loading kernels from the cache so far (finished spells of
    the compiler lock, less their compilations: module docstring)."""
    with _lock:
        return _locked["loading"]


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
