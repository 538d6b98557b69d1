"""A first run says where its seconds went: compiling kernels is counted apart from loading
them from the cache, once per outermost compilation, and shown by `dfmt solve` and `dfmt cache
build` (tests/bench/test_bench.py: `dfmt bench`); a later run's loading of them is counted
too, once however many threads wait for it, and shown by `dfmt solve`."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from numba import njit
from rich.console import Console
from typer.testing import CliRunner

import dfmt_cli.commands
from dfmt_cli import (
    compiling,
    display,
    jit,  # noqa: F401  (registers the numba:compile listener)
)
from dfmt_cli.cli import app

runner = CliRunner()


def fresh_kernels():
    """Two kernels never compiled before, the outer calling the inner."""
    @njit(cache=False)
    def inner(x):
        return x * 2.0

    @njit(cache=False)
    def outer(x):
        return inner(x) + 1.0

    return outer


def test_a_compilation_counts_once_with_the_kernels_it_compiles_inside_it():
    outer = fresh_kernels()
    events = []
    before = compiling.seconds()
    with compiling.watching(events.append):
        assert outer(1.0) == 3.0
        after_first = compiling.seconds()
        outer(2.0)  # compiled already: nothing to count
    assert events == [True, False]  # the inner kernel compiled inside the outer's compilation
    assert after_first > before
    assert compiling.seconds() == after_first


def test_a_kernel_loaded_from_the_cache_is_not_compiling_but_loading(tmp_path):
    module = tmp_path / "cached_kernel.py"
    module.write_text(textwrap.dedent("""
        from dfmt_cli.jit import kernel
        from dfmt_cli import compiling

        @kernel
        def triple(x):
            return 3.0 * x

        compiled, loaded = compiling.seconds(), compiling.loading_seconds()
        triple(1.0)
        print(compiling.seconds() - compiled, compiling.loading_seconds() - loaded)
        loaded = compiling.loading_seconds()
        triple(2.0)  # in this process already: nothing to load
        print(compiling.loading_seconds() - loaded)
    """))
    env = dict(os.environ, DFMT_KERNEL_CACHE=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.getcwd()]))
    first, second = (subprocess.run([sys.executable, str(module)], env=env, check=True,
                                    capture_output=True, text=True).stdout.split()
                     for _ in range(2))
    assert float(first[0]) > 0.0  # compiled, then written to the cache
    assert float(second[0]) == 0.0  # loaded from it,
    assert float(second[1]) > 0.0  # which took time
    assert float(second[2]) == 0.0


class _Clock:
    """A monotonic clock that moves only when told to."""

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now


def test_loading_is_the_time_some_thread_waits_in_the_compiler_lock_less_its_compilations(
        monkeypatch):
    """Two threads waiting on one load count it once; the compilations inside a spell of the
    lock are not loading; a thread's nested requests (the lock is reentrant) count once."""
    import threading

    clock = _Clock()
    monkeypatch.setattr(compiling, "time", clock)
    asked, release = threading.Event(), threading.Event()

    def waiter() -> None:
        compiling.lock_wanted()
        asked.set()
        release.wait()
        compiling.lock_released()

    start = compiling.loading_seconds()
    compiling.lock_wanted()  # this thread asks, holds it 2 s ...
    clock.now += 1.0
    other = threading.Thread(target=waiter, daemon=True)  # ... the other asks after 1 s
    other.start()
    try:
        asked.wait()
        clock.now += 1.0
        compiling.lock_wanted()  # nested: the same spell
        compiling.begin()  # a compilation of 3 s inside it
        clock.now += 3.0
        compiling.end()
        compiling.lock_released()
        compiling.lock_released()  # this thread is done; the other waits: the spell goes on
        assert compiling.loading_seconds() == start
        clock.now += 0.5
    finally:
        release.set()
        other.join()
    assert compiling.loading_seconds() - start == 2.0 + 0.5  # 5.5 s of lock, 3 of compiling
    clock.now += 10.0  # nobody inside: not loading
    compiling.lock_wanted()
    clock.now += 0.25
    compiling.lock_released()
    assert compiling.loading_seconds() - start == 2.75


def test_a_release_whose_request_was_not_heard_neither_counts_nor_unbalances(monkeypatch):
    """A thread already inside numba's lock when the listener was registered ends its spell
    unheard: nothing is counted for it, and the next spell is counted as usual."""
    import threading

    clock = _Clock()
    monkeypatch.setattr(compiling, "time", clock)
    start = compiling.loading_seconds()
    stray = threading.Thread(target=compiling.lock_released)  # no lock_wanted on that thread
    stray.start()
    stray.join()
    compiling.lock_released()  # nor on this one
    assert compiling.loading_seconds() == start
    compiling.lock_wanted()
    clock.now += 0.5
    compiling.lock_released()
    assert compiling.loading_seconds() - start == 0.5


def test_solve_reports_the_seconds_it_spent_compiling(tmp_path, monkeypatch):
    """A solve that compiles (here: a kernel compiled inside the command, as on a first run)
    records it in trajectory.json and says so on its wall line; one that only loads kernels
    records zero and does not."""
    def run(out: Path) -> tuple[str, dict]:
        res = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "150",
                                  "--no-plot", "--out", str(out)], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return res.output, json.loads((out / "trajectory.json").read_text())["wall"]

    run(tmp_path / "warm")  # every kernel the solve needs is loaded (or compiled) by now
    fresh_kernels()(1.0)  # the process has compiled before: only the command's own counts
    text, wall = run(tmp_path / "loaded")
    assert wall["compiling"] == 0.0 and "compiling kernels" not in text
    real_solve = dfmt_cli.commands.solve

    def solve_after_compiling(*args, **kwargs):
        fresh_kernels()(1.0)
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(dfmt_cli.commands, "solve", solve_after_compiling)
    text, wall = run(tmp_path / "compiled")
    assert wall["compiling"] > 0.0
    assert "compiling kernels" in " ".join(text.split())
    assert wall["compiling"] <= wall["before_writing"]
    res = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "150",
                              "--no-plot", "--out", str(tmp_path / "json"), "--json"],
                        catch_exceptions=False)
    assert res.exit_code == 0 and json.loads(res.output)["compiling_seconds"] > 0.0


def test_solve_reports_the_seconds_its_phases_spent_loading_kernels(tmp_path, monkeypatch):
    """A solve whose kernels were all loaded before (a server's fork, a second solve) records
    no loading and its wall line says none; one that loads kernels inside its phases (a fresh
    process) records the seconds, and its wall line and --json say them."""
    def run(out: Path, *options: str) -> tuple[str, dict]:
        res = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "150",
                                  "--no-plot", "--out", str(out), *options],
                            catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return " ".join(res.output.split()), json.loads((out / "trajectory.json").read_text())

    run(tmp_path / "warm")  # every kernel the solve needs is loaded (or compiled) by now
    text, record = run(tmp_path / "loaded")
    assert record["wall"]["loading"] == 0.0 and "loading compiled kernels" not in text
    assert "numba's start-up" in text
    real_solve = dfmt_cli.commands.solve

    def solve_loading_a_kernel(*args, **kwargs):  # what numba's compiler lock event does
        compiling.lock_wanted()
        time.sleep(0.05)
        compiling.lock_released()
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(dfmt_cli.commands, "solve", solve_loading_a_kernel)
    text, record = run(tmp_path / "loading")
    loading = record["wall"]["loading"]
    assert 0.05 <= loading <= record["wall"]["before_writing"]
    assert f"then the solve ({loading:.2f}s of it loading compiled kernels" in text
    res = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "150",
                              "--no-plot", "--out", str(tmp_path / "json"), "--json"],
                        catch_exceptions=False)
    assert res.exit_code == 0 and json.loads(res.output)["loading_seconds"] >= 0.05

    def solve_compiling_a_kernel(*args, **kwargs):  # a first run: numba writes the kernel
        compiling.lock_wanted()                     # to the cache under the lock, after its
        fresh_kernels()(1.0)                        # compilation
        time.sleep(0.05)
        compiling.lock_released()
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(dfmt_cli.commands, "solve", solve_compiling_a_kernel)
    text, record = run(tmp_path / "first")
    assert record["wall"]["compiling"] > 0.0 and record["wall"]["loading"] >= 0.05
    assert "of it loading and caching compiled kernels" in text


def _frames(screen: io.StringIO, since: int = 0) -> list[str]:
    """The progress line's redrawings written after offset `since`, without styling."""
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", screen.getvalue()[since:])
    return [frame for frame in text.split("\r") if frame.strip()]


def _redrawn(screen: io.StringIO, shows, since: int = 0, timeout: float = 10.0) -> bool:
    """Whether a redrawing after `since` satisfies `shows` within `timeout` seconds: the line
    refreshes ten times a second, but a busy machine may delay its thread."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(shows(frame) for frame in _frames(screen, since)):
            return True
        time.sleep(0.05)
    return False


def test_the_progress_line_says_when_it_waits_for_a_compilation(monkeypatch):
    screen = io.StringIO()
    monkeypatch.setitem(display._mode, "quiet", False)
    monkeypatch.setattr(display, "err_console", Console(file=screen, force_terminal=True,
                                                        width=160))
    with display.progress_display() as progress:
        progress("choosing the cost threshold")
        compiling.begin()  # what numba's numba:compile event does (first test)
        assert _redrawn(screen, lambda f: "choosing the cost threshold · compiling kernels" in f)
        compiling.end()
        time.sleep(0.2)  # a redrawing begun before end() may still finish
        since = len(screen.getvalue())
        assert _redrawn(screen, lambda f: "choosing the cost threshold" in f, since)
    assert not any("compiling kernels" in f for f in _frames(screen, since))


def test_cache_build_says_how_much_of_its_time_compiled_kernels(tmp_path, monkeypatch):
    def build(out: Path) -> dict:
        res = runner.invoke(app, ["cache", "build", "problems/free_di2.yaml", "--samples", "150",
                                  "--out", str(out), "--json"], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return json.loads(res.output)

    build(tmp_path / "warm.npz")
    fresh_kernels()(1.0)  # the process has compiled before: only the command's own counts
    assert build(tmp_path / "loaded.npz")["compiling_seconds"] == 0.0
    real_build = dfmt_cli.commands.build_cache

    def build_after_compiling(*args, **kwargs):
        fresh_kernels()(1.0)
        return real_build(*args, **kwargs)

    monkeypatch.setattr(dfmt_cli.commands, "build_cache", build_after_compiling)
    record = build(tmp_path / "compiled.npz")
    assert record["compiling_seconds"] > 0.0
    res = runner.invoke(app, ["cache", "build", "problems/free_di2.yaml", "--samples", "150",
                              "--out", str(tmp_path / "text.npz")], catch_exceptions=False)
    assert res.exit_code == 0 and "s of it compiling kernels" in " ".join(res.output.split())
