"""A planning deadline, checked between blocks of work: a batch that cannot finish in time is
abandoned, not waited for.

The clock is read where the work is already cut into pieces: after every block of the Near
search (the `progress` callback `near_forward` calls once per block of sources; `DeadlineError`
raised there stops the search at that block: `threads.map_blocks` cancels the queued blocks
once it reaches that one, and blocks running on other threads finish), before every
collision-check call of a planner (its `EdgeChecker`), and between the phases of a batch.
Between readings a batch may still run for a while (a compiled copy of millions of edges
holds no clock), so the batch runs on a thread of its own and the caller waits for it until
the deadline at most (`Deadline.within`): then the deadline closes, the caller returns with
what was published before, and the abandoned batch stops at its next clock reading, publishing
nothing more (`Deadline.lock`); the next solve first waits for it (`settle`), outside its own
budget.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from numpy.typing import NDArray

from ..progress import Progress

T = TypeVar("T")
_winding_down: list[threading.Thread] = []  # abandoned batches, each up to its next reading


def settle() -> None:
    """Wait for the batches earlier deadlines abandoned to reach their next clock reading and
    end, so that they do not share the CPU with new work."""
    while _winding_down:
        _winding_down.pop().join()


class DeadlineError(Exception):
    """The deadline passed: the batch under way is abandoned (never reaches the user)."""


@dataclass(frozen=True)
class Deadline:
    """The moment (time.perf_counter) planning must end; once closed (`within`), it has passed
    whatever the clock says. Results are published under `lock`, after a `check`."""

    at: float
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)
    _closed: threading.Event = field(default_factory=threading.Event, repr=False,
                                     compare=False)

    @classmethod
    def after(cls, seconds: float, start: float | None = None) -> Deadline:
        return cls((time.perf_counter() if start is None else start) + seconds)

    def remaining(self) -> float:
        return self.at - time.perf_counter()

    def check(self, now: float | None = None) -> None:
        """Raise `DeadlineError` once the deadline has passed (at `now`, a time.perf_counter
        reading, if given)."""
        if self._closed.is_set() or (time.perf_counter() if now is None else now) > self.at:
            raise DeadlineError

    def within(self, func: Callable[..., T], *args: Any) -> T:
        """func(*args), run on a thread of its own and waited for until the deadline at most.
        If it is still running then, the deadline closes and DeadlineError is raised at once
        (module docstring); what func published under `lock` before stays published."""
        outcome: list[tuple[bool, Any]] = []

        def target() -> None:
            try:
                result = (True, func(*args))
            except BaseException as exc:
                result = (False, exc)
            with self.lock:
                if not self._closed.is_set():
                    outcome.append(result)
            # an exception's traceback holds this frame and the batch's below it: without this
            # the cycle kept an abandoned batch's arrays (gigabytes at N ≈ 10⁵) until the next
            # full garbage collection, so the next solve of the process ran beside them
            del result

        thread = threading.Thread(target=target, name="dfmt-batch", daemon=True)
        thread.start()
        thread.join(max(0.0, self.remaining()))
        with self.lock:
            if not outcome:
                self._closed.set()
        if not outcome:
            _winding_down.append(thread)
            raise DeadlineError
        finished, value = outcome[0]
        if not finished:
            raise value
        return value

    def progress(self, inner: Progress) -> Progress:
        """`inner`, with the clock read at every report (once per block of Near search)."""

        def report(message: str, done: int | None = None, total: int | None = None) -> None:
            inner(message, done, total)
            self.check()

        return report

    def edges(self, check: Callable[[NDArray], NDArray]) -> Callable[[NDArray], NDArray]:
        """A planner's edge checker that reads the clock before each call."""

        def checked(edges: NDArray) -> NDArray:
            self.check()
            return check(edges)

        return checked
