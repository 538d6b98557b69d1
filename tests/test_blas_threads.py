"""The `dfmt` command keeps numpy's OpenBLAS to one thread, for itself and the processes it
starts (blas_threads.py): its own blocks keep every core busy, and a spinning BLAS thread took
its time from them. A user's own OPENBLAS_NUM_THREADS is kept."""

from __future__ import annotations

from .helpers import fresh_interpreter

# the console script's first import, then numpy and a product large enough for OpenBLAS to
# split over threads; reports the variable a worker would inherit and this process's threads
_PROBE = """
import os
import dfmt_cli.relay
import numpy as np
a = np.ones((800, 800))
a @ a
print(os.environ.get("OPENBLAS_NUM_THREADS"), len(os.listdir("/proc/self/task")))
"""


def probe(**env: str) -> list[str]:
    return fresh_interpreter(_PROBE, "OPENBLAS_NUM_THREADS", **env)[-2:]


def test_the_command_runs_one_blas_thread_and_its_workers_inherit_it():
    assert probe() == ["1", "1"]


def test_a_users_own_setting_is_kept():
    assert probe(OPENBLAS_NUM_THREADS="2")[0] == "2"
