"""The compiled kernels' decorator, `kernel`: numba's njit with the options every kernel uses,
and a machine-code cache that cannot go stale.

numba keys each function's cached machine code by its own file's timestamp, not by the
kernels it calls: after an edit (or a partial upgrade) that changes only refine_jit.py,
global_search_jit's `search_pairs` would keep running the old `refine` compiled into it, and
give other numbers. So the cache lives in a directory named after a hash of the source of
every module that compiles kernels (those importing `kernel` from here): any change to any of
them compiles all of them afresh, once, and unchanged sources reuse the cache across runs.
The directory is `$DFMT_KERNEL_CACHE`, else `$NUMBA_CACHE_DIR/dfmt-<hash>`, else
`~/.cache/dfmt/kernels-<hash>` (`$XDG_CACHE_HOME` is honoured); tests/test_jit.py guards it.

Importing this module imports numba (about 0.2 s); modules with kernels are therefore
imported lazily, where a kernel is first needed, so a command that compiles nothing does not
pay for it.

numba's first dispatch in a process loads its implementation registries, and one of them
imports scipy.linalg only to learn whether np.dot and friends could use its BLAS (0.15–0.2 s
of every command here: scipy.linalg brings its array-API layer, which touches all of numpy).
No kernel here calls BLAS, so importing this module pays that first dispatch (`warm_up`)
with scipy.linalg held out for this thread (`_without_scipy_linalg`; other threads import it
as usual); BLAS-using code compiled later still imports it, when it needs it
(tests/test_jit.py).
"""

from __future__ import annotations

import hashlib
import importlib.abc
import os
import re
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_USES_KERNEL = re.compile(r"^from \.+jit import ", re.MULTILINE)


def kernel_modules() -> list[Path]:
    """The package's modules that compile kernels (this one too), sorted."""
    return sorted(path for path in _PACKAGE.rglob("*.py")
                  if path == _PACKAGE / "jit.py"
                  or _USES_KERNEL.search(path.read_text(encoding="utf-8")))


def sources_hash() -> str:
    """A hash of the kernel modules' sources (names and contents)."""
    digest = hashlib.sha256()
    for path in kernel_modules():
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_directory() -> Path:
    """Where the kernels' machine code is cached (module docstring)."""
    if os.environ.get("DFMT_KERNEL_CACHE"):
        return Path(os.environ["DFMT_KERNEL_CACHE"])
    tag = sources_hash()
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / f"dfmt-{tag}"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "dfmt" / f"kernels-{tag}"


def _use_cache_directory() -> None:
    directory = str(cache_directory())
    # both: numba reads the first; a child process (a bench worker) inherits the second and
    # uses the same directory instead of nesting one inside the other
    os.environ["NUMBA_CACHE_DIR"] = os.environ["DFMT_KERNEL_CACHE"] = directory
    if "numba" in sys.modules:  # imported before us: have it read the variable again
        from numba.core import config

        config.reload_config()


_use_cache_directory()

from numba import njit  # noqa: E402  (after the cache directory is chosen)
from numba.core import event  # noqa: E402

from . import compiling  # noqa: E402


class _Compilations(event.Listener):
    """numba's compilations (not its cache loads), forwarded to compiling.py."""

    def on_start(self, happened: event.Event) -> None:
        compiling.begin()

    def on_end(self, happened: event.Event) -> None:
        compiling.end()


class _CompilerLock(event.Listener):
    """numba's compiler lock, asked for and released (it loads cached kernels inside it),
    forwarded to compiling.py."""

    def on_start(self, happened: event.Event) -> None:
        compiling.lock_wanted()

    def on_end(self, happened: event.Event) -> None:
        compiling.lock_released()


# before any kernel compiles or loads: the seconds a run spends compiling kernels, or loading
# them from the cache, are reported apart
event.register("numba:compile", _Compilations())
event.register("numba:compiler_lock", _CompilerLock())

# cache: compiled once per install (and per change of the kernels); nogil: blocks of pairs run
# on threads (threads.map_blocks); error_model numpy: a division by zero gives inf or nan, as
# in the numpy forms the kernels are tested against, instead of raising.
kernel = njit(cache=True, nogil=True, error_model="numpy")
# a helper its callers use per pair or per term: numba inlines its IR into theirs, so its
# arrays, a dozen words each, are not passed on every call (a third of a helper of a few short
# loops; 4–6 % of a τ* search for its three per-pair steps); counted as its caller counts
inlined = njit(cache=True, nogil=True, error_model="numpy", inline="always")
# a kernel that only borrows the arrays it is given and allocates none (numba refuses to compile
# one that does): compiled without numba's reference counting, which otherwise increments and
# decrements its array arguments, atomically, on every call wherever numba cannot prove the
# pair redundant (a branch or an early return suffices; inlining into a counting caller
# counts again). Helpers called per pair paid 15–20 % of a τ* search on one thread, more on
# two, whose threads contend for the shared tables' counts (`borrowing` for them, then).
borrowing = njit(cache=True, nogil=True, error_model="numpy", _nrt=False)


@kernel
def _one(x: float) -> float:
    return x + 1.0


class _HeldOut(importlib.abc.MetaPathFinder):
    """Finds no scipy.linalg for the thread that installed it (other threads import it as
    usual: the progress display's refresh thread, a caller's own threads)."""

    def __init__(self) -> None:
        self.thread = threading.get_ident()

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        if name == "scipy.linalg" and threading.get_ident() == self.thread:
            raise ModuleNotFoundError("scipy.linalg is held out of numba's start-up", name=name)
        return None


@contextmanager
def _without_scipy_linalg() -> Iterator[None]:
    """Within the block, this thread's `import scipy.linalg` fails as if it were not
    installed, unless it is imported already (module docstring)."""
    finder = _HeldOut()
    sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        sys.meta_path.remove(finder)


def warm_up() -> None:
    """Pay numba's one-time start-up (its typing and target contexts, ~0.2–0.4 s per
    process) now, so that the command can report it apart from the planner's phases."""
    try:
        with _without_scipy_linalg():
            _one(1.0)
    except ImportError:  # a numba whose start-up needs scipy.linalg: it gets it
        _one(1.0)


warm_up()  # here, so that no kernel's first call pays for scipy.linalg (module docstring)
