"""The kernels' machine-code cache cannot go stale: its directory is named after the source of
every module that compiles kernels (dfmt_cli/jit.py), so editing any of them, even one whose
kernels are only called from another module's, compiles them all afresh."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from dfmt_cli import jit

PACKAGE = Path(jit.__file__).parent


def test_every_module_that_compiles_kernels_is_hashed_and_only_jit_imports_numba():
    kernels = {p.relative_to(PACKAGE).as_posix() for p in jit.kernel_modules()}
    assert {"dynamics/refine_jit.py", "dynamics/global_search_jit.py", "planning/kdtree.py",
            "planning/neighbours_jit.py", "world/obstacles_jit.py"} <= kernels
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        uses_numba = "from numba" in text or "import numba" in text
        assert not uses_numba or path.name == "jit.py", path
        compiles = "@kernel" in text or "@borrowing" in text or "@inlined" in text
        assert compiles == (path.relative_to(PACKAGE).as_posix() in kernels), path


def test_the_cache_directory_follows_the_kernels_sources_and_nothing_else(tmp_path,
                                                                          monkeypatch):
    copy = tmp_path / "dfmt_cli"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(jit, "_PACKAGE", copy)
    before = jit.sources_hash()
    assert before == jit.sources_hash()
    (copy / "cli.py").write_text((copy / "cli.py").read_text() + "\n# no kernel here\n")
    assert jit.sources_hash() == before
    # a callee's module changes, not its callers': the whole cache moves
    refine = copy / "dynamics" / "refine_jit.py"
    refine.write_text(refine.read_text().replace("_MAX_ITER = 100", "_MAX_ITER = 101"))
    assert jit.sources_hash() != before


def test_the_cache_directory_honours_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("DFMT_KERNEL_CACHE", raising=False)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    tag = jit.sources_hash()
    assert jit.cache_directory() == tmp_path / "xdg" / "dfmt" / f"kernels-{tag}"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert jit.cache_directory() == tmp_path / "numba" / f"dfmt-{tag}"
    monkeypatch.setenv("DFMT_KERNEL_CACHE", str(tmp_path / "mine"))
    assert jit.cache_directory() == tmp_path / "mine"


def test_compiled_kernels_are_cached_there_and_child_processes_share_it(tmp_path):
    code = ("import json, os, numba; from dfmt_cli.planning.kdtree import node_count; "
            "node_count(100); "
            "print(json.dumps([numba.config.CACHE_DIR, os.environ['DFMT_KERNEL_CACHE']]))")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "XDG_CACHE_HOME": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True)
    numba_dir, inherited = json.loads(first.stdout)
    expected = tmp_path / "dfmt" / f"kernels-{jit.sources_hash()}"
    assert Path(numba_dir) == expected and Path(inherited) == expected
    assert list(expected.rglob("*kdtree*.nbi"))  # the index of node_count's machine code
    # a child (a bench worker) inherits both variables and must not nest a directory
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env={**env, "NUMBA_CACHE_DIR": numba_dir,
                                            "DFMT_KERNEL_CACHE": inherited})
    assert Path(json.loads(child.stdout)[0]) == expected


def _run(code: str) -> list[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.split()


def test_numbas_start_up_leaves_scipy_linalg_out_and_blas_still_compiles_later():
    # importing dfmt_cli.jit pays numba's first dispatch without scipy.linalg (0.15-0.2 s),
    # also while another thread runs (the progress display's)
    assert _run("import sys, threading\n"
                "done = threading.Event()\n"
                "threading.Thread(target=done.wait).start()\n"
                "import dfmt_cli.jit\n"
                "print('scipy.linalg' in sys.modules)\n"
                "done.set()") == ["False"]
    # ... and nothing is lost: a BLAS kernel compiled afterwards imports it and is right, and
    # scipy.linalg itself imports and works
    assert _run("import numpy as np, numba, dfmt_cli.jit\n"
                "dot = numba.njit(lambda a, b: np.dot(a, b))\n"
                "a, b = np.arange(6.0).reshape(2, 3), np.arange(3.0)\n"
                "print(np.array_equal(dot(a, b), a @ b))\n"
                "from scipy.linalg import expm\n"
                "print(expm(np.zeros((2, 2)))[1, 1])") == ["True", "1.0"]


def test_scipy_linalg_is_held_out_only_for_the_thread_that_starts_numba():
    # another thread alive (the progress display's refresh thread) keeps nothing from it, and
    # one that imports scipy.linalg meanwhile gets it
    assert _run("import sys, threading\n"
                "from dfmt_cli import jit\n"
                "print('scipy.linalg' in sys.modules)\n"
                "got = []\n"
                "with jit._without_scipy_linalg():\n"
                "    try:\n"
                "        import scipy.linalg\n"
                "    except ImportError:\n"
                "        got.append('held-out')\n"
                "    other = threading.Thread(target=lambda: got.append(\n"
                "        __import__('scipy.linalg', fromlist=['expm']).expm.__name__))\n"
                "    other.start()\n"
                "    other.join()\n"
                "print(*got)\n"
                "import scipy.linalg\n"
                "print(scipy.linalg.expm.__name__)") == ["False", "held-out", "expm", "expm"]


def test_a_numba_whose_start_up_needs_scipy_linalg_still_starts():
    # should a numba import it unguarded while loading its registries, the hold-out steps
    # aside instead of failing every command
    assert _run("import sys\n"
                "from numba.core import base\n"
                "refresh = base.BaseContext.refresh\n"
                "def needs_linalg(self):\n"
                "    import scipy.linalg\n"
                "    refresh(self)\n"
                "base.BaseContext.refresh = needs_linalg\n"
                "from dfmt_cli import jit\n"
                "print(jit._one(1.0), 'scipy.linalg' in sys.modules)") == ["2.0", "True"]
