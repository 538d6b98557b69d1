"""numpy's transparent-huge-page advice, which the command line turns off for its process.

numpy asks Linux for transparent huge pages for every array of 4 MB or more (madvise). Where
the kernel's THP `defrag` setting is `madvise` (a common default), the first touch of such
memory stalls on a synchronous compaction whenever no free huge page is at hand (numpy issue
#31590). On the reference machine the first write of a fresh 100 MB array took 0.5–1.0 s
instead of 0.03 s; an uncached maze solve at N = 100 000 took 14.9 s instead of 11.6 s, and
the anytime maze's last batch (16 000 → 23 216 samples) 2.5 s instead of 1.6 s, while no
workload measured ran slower without the advice (README, "Performance"). It is numpy's own
global option (`NUMPY_MADVISE_HUGEPAGE`, read at numpy's import), so a program that imports
dfmt as a library keeps its choice, and so does a user who sets the variable.
"""

from __future__ import annotations

import importlib
import os

VARIABLE = "NUMPY_MADVISE_HUGEPAGE"
# where numpy keeps the run-time form of the variable (numpy 2, then 1.x)
_SETTER_MODULES = ("numpy._core.multiarray", "numpy.core.multiarray")


def small_pages() -> None:
    """Turn numpy's huge-page advice off in this process and in the processes it starts
    (bench and Dask workers read the variable), unless `NUMPY_MADVISE_HUGEPAGE` is set."""
    if VARIABLE in os.environ:
        return
    os.environ[VARIABLE] = "0"
    for name in _SETTER_MODULES:
        try:
            setter = importlib.import_module(name)._set_madvise_hugepage
        except (ImportError, AttributeError):
            continue
        setter(False)
        break
