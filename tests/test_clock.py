"""The command's wall time counts from the process's own start, not from whatever ran before
it was exec'd (dfmt_cli/clock.py)."""

from __future__ import annotations

import subprocess
import sys
import time

SINCE_START = "from dfmt_cli.clock import since_start; print(since_start())"


def _since_start(argv: list[str]) -> float:
    return float(subprocess.run(argv, capture_output=True, text=True, check=True).stdout)


def test_start_up_counts_the_interpreter_and_its_imports():
    # the interpreter's start-up (tens of ms) is counted, and nothing like a second more
    assert 0.005 < _since_start([sys.executable, "-c", SINCE_START]) < 1.0


def test_a_shell_that_waited_before_exec_ing_dfmt_is_not_counted():
    # as in `(pip install . && dfmt solve …)`: the subshell forks, waits, then execs
    seconds = _since_start(["bash", "-c", f"sleep 1.5; exec {sys.executable} -c '{SINCE_START}'"])
    assert seconds < 1.0


def test_it_never_exceeds_what_the_parent_saw_even_after_library_threads_ran():
    # numpy's BLAS threads use CPU before the clock is read; the process's CPU time would
    # count them (0.27 s against 0.15 s of wall here), the main thread's does not
    t0 = time.monotonic()
    seconds = _since_start([sys.executable, "-c", f"import numpy; {SINCE_START}"])
    assert seconds <= time.monotonic() - t0
