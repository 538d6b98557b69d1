"""A planning deadline, checked between blocks of work: a batch that cannot finish in time is
abandoned, not waited for.

The clock is read where the work is already cut into pieces: after every block of the Near
search (the `progress` callback `near_forward` calls once per block of sources; `DeadlineError`
raised there stops the search at that block: `threads.map_blocks` cancels the queued blocks
once it reaches that one, and blocks running on other threads finish), before every
collision-check call of a planner (its `EdgeChecker`), and between the phases of a batch.
The longest stretch without a clock reading is one such block: on the maze at N = 16 000
about 0.1 s (README, "Anytime").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from numpy.typing import NDArray

from ..progress import Progress


class DeadlineError(Exception):
    """The deadline passed: the batch under way is abandoned (never reaches the user)."""


@dataclass(frozen=True)
class Deadline:
    """The moment (time.perf_counter) planning must end."""

    at: float

    @classmethod
    def after(cls, seconds: float, start: float | None = None) -> Deadline:
        return cls((time.perf_counter() if start is None else start) + seconds)

    def remaining(self) -> float:
        return self.at - time.perf_counter()

    def check(self, now: float | None = None) -> None:
        """Raise `DeadlineError` once the deadline has passed (at `now`, a time.perf_counter
        reading, if given)."""
        if (time.perf_counter() if now is None else now) > self.at:
            raise DeadlineError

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
