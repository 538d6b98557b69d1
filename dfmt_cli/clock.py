"""Seconds since this process started: what a person at the terminal waits for, start-up and
imports included.

The start is this module's import (the package's first) less the CPU time the main thread
had used by then: the interpreter's own start-up (the thread's, not the process's, whose
library threads may already be spinning). /proc's start time would be the
fork, and a shell running `(pip install . && dfmt solve …)` forks the subshell before pip runs
and then execs dfmt in it: 29 s of pip were reported as dfmt's start-up. Only waits before the
import (a cold disk) go uncounted; for a direct launch the two agree to a clock tick (10 ms)
here. tests/test_clock.py guards it.
"""

from __future__ import annotations

import time

_START = time.monotonic() - time.thread_time()


def start() -> float:
    """This process's start on the system-wide monotonic clock."""
    return _START


def started_at(value: float) -> None:
    """Count from `value` instead (a command run by a server counts from its client's
    start: relay.py)."""
    global _START
    _START = value


def since_start() -> float:
    """Wall seconds since the process started (module docstring)."""
    return time.monotonic() - _START
