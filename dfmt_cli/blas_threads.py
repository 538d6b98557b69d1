"""OpenBLAS's threads, which the `dfmt` command keeps to one.

numpy's OpenBLAS splits a larger matrix product over a thread per core, and those threads then
spin for a while, waiting for the next product. dfmt's own blocks already keep every core busy
(threads.py), so a spinning BLAS thread takes its time from them: a perf profile of
`quadrotor_room`'s warm solve found 25 % of all samples in OpenBLAS's `blas_thread_server`,
and with one BLAS thread the solve took 0.41–0.42 s instead of 0.46–0.48 s (README,
"Performance"). The products dfmt calls are small (a few thousand states times a 10 × 10
metric), the plans are the same bits either way (all nine shipped problems), and with one
thread they cannot depend on the machine's core count.

OpenBLAS reads `OPENBLAS_NUM_THREADS` when numpy loads it, so the command sets it before
anything imports numpy (relay.py, the entry point), for itself and every process it starts
(its server and the server's forks, bench and Dask workers). A user who sets the variable
keeps the value, and a program that imports dfmt as a library keeps its own choice.
"""

from __future__ import annotations

import os

VARIABLE = "OPENBLAS_NUM_THREADS"


def one_blas_thread() -> None:
    """`OPENBLAS_NUM_THREADS=1` in this process's environment, unless it is set."""
    os.environ.setdefault(VARIABLE, "1")
