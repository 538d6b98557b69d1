"""What a command line owes its users: --version, shell completion, enumerated options as
choices, every default in the help and an example at its end, -q/--quiet, --json for scripts,
no padding when piped, and counts with an ETA in the long phases of `cache build`."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dfmt_cli import __version__
from dfmt_cli.cli import app
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.planning.cache import build_cache
from dfmt_cli.world.settings import SETTINGS

runner = CliRunner()
COMMANDS = ["solve", "verify", "export", "cache build", "cache info", "bench", "bench-cache",
            "bench-steering", "server start", "server stop", "server status", "server run"]
WIDE = {"COLUMNS": "250"}


def helptext(command: str) -> str:
    res = runner.invoke(app, [*command.split(), "--help"], env=WIDE)
    assert res.exit_code == 0, res.output
    return res.output


def test_version_and_shell_completion():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"dfmt {__version__}"
    top = helptext("")
    assert "--install-completion" in top and "--show-completion" in top


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_help_shows_its_defaults_and_ends_with_an_example(command):
    text = helptext(command)
    assert re.search(rf"Example: dfmt {command}\b", text.strip().splitlines()[-1]), text[-300:]
    # every option that takes a value shows its default (flags and required arguments aside)
    rows = re.findall(r"│ (--[a-z-]+)[^│]*│", text)
    assert rows
    blocks = re.split(r"\n│ (?=--)", text)
    for block in blocks[1:]:
        name = block.split()[0]
        if name in ("--help", "--force", "--quiet", "--json", "--quick", "--version", "--all"):
            continue
        assert "[default:" in block, f"{command} {name} shows no default"


def test_help_shows_what_a_default_is_not_swallowed_as_markup():
    solve = helptext("solve")
    assert "[default: (outputs/<problem name>)]" in solve
    for s in SETTINGS:
        if "solve" in s.commands:
            assert s.shown_default in solve, s.name
    assert "the problem file's, else 2000" in solve
    bench = helptext("bench")
    assert "[default: 500,1000,2000,4000]" in bench and "the number of cores" in bench


def test_enumerated_options_are_choices_from_the_declaration(tmp_path):
    text = helptext("solve")
    for s in SETTINGS:
        if s.choices and "solve" in s.commands:
            assert f"<{'|'.join(s.choices)}>" in text
    res = runner.invoke(app, ["solve", "problems/maze_di.yaml", "--sampler", "sobol", "--out",
                              str(tmp_path)])
    assert res.exit_code == 2 and "--sampler" in res.output and "'uniform'" in res.output
    assert "<local|dask>" in helptext("bench") and "<csv|npz>" in helptext("export")


def test_json_prints_one_object_and_quiet_prints_nothing(tmp_path):
    res = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "300", "--no-plot",
                              "--out", str(tmp_path / "a"), "--json"])
    assert res.exit_code == 0
    record = json.loads(res.stdout)
    assert record["status"] == "solved" and record["cost"] > 3.47
    assert record["outputs"] == [str(tmp_path / "a" / "trajectory.json")]
    assert record["counts"]["samples"] == 300
    quiet = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "300",
                                "--no-plot", "--out", str(tmp_path / "b"), "-q"])
    assert quiet.exit_code == 0 and quiet.stdout == ""
    bad = runner.invoke(app, ["solve", "problems/free_di2.yaml", "--samples", "1", "--out",
                              str(tmp_path / "c"), "--json"])
    assert bad.exit_code == 2
    assert json.loads(bad.stdout) == {"status": "error",
                                      "error": "--samples must be at least 2, got 1"}


def test_a_setting_refused_late_names_the_option_it_came_from(tmp_path, monkeypatch):
    """The collision resolution is checked against the workspace only once the problem is
    known: given on the command line, the error still names the option, not the file key."""
    res = runner.invoke(app, ["solve", "problems/maze_di.yaml", "--collision-resolution",
                              "1e-12", "--out", str(tmp_path / "a")])
    assert res.exit_code == 2
    assert res.output.strip().startswith("error: --collision-resolution is 1e-12, finer than")
    text = Path("problems/maze_di.yaml").read_text() + "  collision_resolution: 1.0e-12\n"
    (tmp_path / "p.yaml").write_text(text)
    res = runner.invoke(app, ["solve", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "b")])
    assert res.exit_code == 2
    assert f"{tmp_path / 'p.yaml'}: planner.collision_resolution is 1e-12" in res.output


def test_the_process_ends_with_the_commands_exit_code_and_all_its_output(tmp_path):
    """`main` skips the interpreter's teardown (cli_support.run_and_exit): the exit code and
    every printed line must still reach the caller."""
    def dfmt(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "dfmt_cli.cli", *args],
                              capture_output=True, text=True)

    assert dfmt("--version").stdout == f"dfmt {__version__}\n"
    bad = dfmt("solve", "problems/free_di2.yaml", "--samples", "1")
    assert bad.returncode == 2
    assert bad.stderr.strip() == "error: --samples must be at least 2, got 1"
    done = dfmt("solve", "problems/free_di2.yaml", "--samples", "300", "--no-plot", "--out",
                str(tmp_path), "--json")
    assert done.returncode == 0 and json.loads(done.stdout)["status"] == "solved"
    assert dfmt("verify", str(tmp_path / "trajectory.json")).returncode == 0


def test_piped_output_carries_no_padding(tmp_path):
    res = subprocess.run([sys.executable, "-m", "dfmt_cli.cli", "solve",
                          "problems/free_di2.yaml", "--samples", "300", "--no-plot", "--out",
                          str(tmp_path)], capture_output=True, text=True, check=True)
    lines = res.stdout.splitlines()
    assert len(lines) > 5 and all(line == line.rstrip() for line in lines)
    assert any(line.startswith("cost ") for line in lines)


@pytest.mark.parametrize("heavy", ["matplotlib", "numba", "scipy.integrate", "scipy.stats",
                                   "scipy.optimize"])
def test_the_command_line_and_import_do_not_load_heavy_modules(heavy):
    """Each costs every command a few tenths of a second at start-up: they are imported where
    they are used (plotting, the compiled kernels, verify, Halton sampling)."""
    code = ("import sys, dfmt_cli, dfmt_cli.cli; "
            f"sys.exit(any(m == {heavy!r} or m.startswith({heavy + '.'!r}) for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_cache_build_reports_counts_in_every_long_phase():
    calls = []
    problem = load_problem(Path("problems/maze_di.yaml")).with_planner(samples=1500)
    build_cache(problem, lambda message, done=None, total=None: calls.append(
        (message, done, total)))
    counted = [(m, d, t) for m, d, t in calls if d is not None and t is not None]
    # the threshold's calibration, then the Near⁺ search (candidates and exact costs, block by
    # block): each counted from 0 to its total, in several steps, so the bar shows an ETA
    for phase in ("calibrating the cost threshold: neighbours of", "neighbours of 1,500"):
        steps = [(d, t) for m, d, t in counted if m.startswith(phase)]
        assert len(steps) >= 3, phase
        assert steps[0][0] == 0 and steps[-1][0] == steps[-1][1], phase
        assert all(0 <= d <= t for d, t in steps), phase
