"""Runaway sizes and numerical extremes: a run that cannot fit is refused before it allocates,
with the estimate and the option to change; every finite input either plans or is refused with
exit code 2 naming the field; bench checks its arguments before it runs or writes anything."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dfmt_cli.cli import app
from dfmt_cli.limits import parse_size

from ..oracles import check_plan

runner = CliRunner()
MAZE = Path("problems/maze_di.yaml")


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def refused(res, *words: str) -> None:
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    for word in words:
        assert word in text, text
    assert "Traceback" not in res.output


@pytest.mark.parametrize("command", [
    ["solve", MAZE, "--samples", "1000000000"],
    ["cache", "build", MAZE, "--samples", "1000000000"],
    ["bench", MAZE, "--samples", "1000000000", "--runs", "1"],
    ["bench-cache", MAZE, "--samples", "1000000000"],
    ["bench-steering", "--pairs", "1000000000"],
], ids=["solve", "cache-build", "bench", "bench-cache", "bench-steering"])
def test_a_billion_samples_is_refused_at_once_with_the_estimate(tmp_path, command):
    t0 = time.perf_counter()
    res = run(*command, *(["--out", tmp_path / "o"] if command[0] in ("solve", "bench") else []))
    refused(res, "needs about", "GiB of memory", "--max-memory")
    assert time.perf_counter() - t0 < 10
    assert not (tmp_path / "o").exists()


def test_max_memory_decides_and_is_parsed_strictly(tmp_path):
    refused(run("solve", MAZE, "--samples", "20000", "--max-memory", "100M", "--out",
                tmp_path / "o"), "N = 20,000", "more than the 100 MiB allowed", "--samples")
    refused(run("solve", MAZE, "--max-memory", "lots", "--out", tmp_path / "o"),
            "--max-memory must be a size")
    assert parse_size("1.5G") == 3 * 2**29 and parse_size("800MiB") == 800 * 2**20
    res = run("solve", MAZE, "--samples", "300", "--no-plot", "--max-memory", "1G", "--out",
              tmp_path / "ok")
    assert res.exit_code == 0, res.output


def test_a_collision_resolution_finer_than_the_workspace_allows_is_refused(tmp_path):
    refused(run("solve", MAZE, "--collision-resolution", "1e-12", "--out", tmp_path / "o"),
            "--collision-resolution is 1e-12", "at least 0.000141")


def edited(tmp_path: Path, change) -> Path:
    doc = yaml.safe_load(MAZE.read_text())
    change(doc)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


UNSTABLE = [[10, 0, 1, 0], [0, 10, 0, 1], [0, 0, 10, 0], [0, 0, 0, 10]]


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["state_bounds"].update(lower=[0, 0, -1e308, -1e308], upper=[1, 1, 1e308, 1e308]),
     "state_bounds coordinate 2"),
    (lambda d: d["state_bounds"].update(upper=[1e-200, 1, 1, 1]), "state_bounds coordinate 0"),
    (lambda d: d["planner"].update(connection="fixed", tau=1e300), "planner.tau is 1e+300"),
    (lambda d: d["planner"].update(connection="fixed", tau=1e-300), "planner.tau is 1e-300"),
    (lambda d: d["system"].update(R=[[1e300, 0], [0, 1e300]]), "system.R"),
    (lambda d: d["system"].update(R=[[1e12, 0], [0, 1e-6]]), "system.R is too ill-conditioned"),
    (lambda d: d["system"].update(c=[0, 0, 1e300, 0]), "system.c has an entry"),
    (lambda d: d["planner"].update(k0=1e-300), "planner.k0"),
    (lambda d: d["planner"].update(radius=1e300), "planner.radius is 1e+300"),
    (lambda d: d.update(system={"preset": "clohessy_wiltshire", "dim": 2, "mean_motion": 1e150}),
     "system.mean_motion is 1e+150"),
], ids=["velocity-1e308", "span-1e-200", "tau-1e300", "tau-1e-300", "R-1e300", "R-condition",
        "c-1e300", "k0-tiny", "r-1e300", "cw-mean-motion-1e150"])
def test_extreme_magnitudes_are_refused_naming_the_field(tmp_path, change, field):
    path = edited(tmp_path, change)
    res = run("solve", path, "--samples", "300", "--no-plot", "--out", tmp_path / "o")
    refused(res, field, str(path))
    assert "Warning" not in res.output


@pytest.mark.parametrize(("change", "words"), [
    # growth e^{10 τ}: c(τ) keeps about 7 digits up to τ = 1 (threshold.PRECISION_GROWTH)
    (lambda d: (d["system"].update(A=UNSTABLE), d["planner"].update(radius=50.0)),
     ("max Re λ = 10", "limits r to 1,", "e^(2 max Re λ r) = e^20")),
    (lambda d: (d["system"].update(A=UNSTABLE), d["planner"].update(radius=1.5)),
     ("max Re λ = 10", "limits r to 1,")),
    # an oscillator does not lose precision, but e^{Aτ}'s range runs out (MAX_GROWTH)
    (lambda d: (d.update(system={"preset": "clohessy_wiltshire", "dim": 2, "mean_motion": 10}),
                d["planner"].update(radius=50.0)),
     ("ρ(A) = 10", "limits r to 10,", "e^(ρ(A) r) = e^100")),
], ids=["unstable-r50", "unstable-r1.5", "oscillator-r50"])
def test_a_strongly_growing_drift_is_refused_naming_its_growth(tmp_path, change, words):
    path = edited(tmp_path, change)
    refused(run("solve", path, "--samples", "300", "--no-plot", "--out", tmp_path / "o"),
            "planner.cost_threshold", *words)


@pytest.mark.parametrize("change", [
    lambda d: (d["state_bounds"].update(lower=[0, 0, -1, -1], upper=[1e-6, 1e-6, 1, 1]),
               d.update(start=[1e-7, 1e-7, 0, 0]), d["goal"].update(center=[9e-7, 9e-7, 0, 0],
                                                                   radius=1e-7),
               d["workspace"].update(obstacles=[])),
    lambda d: d["planner"].update(radius=1e6),
], ids=["span-1e-6", "r-1e6"])
def test_the_edges_of_the_domain_still_plan(tmp_path, change):
    path = edited(tmp_path, change)
    res = run("solve", path, "--samples", "300", "--no-plot", "--out", tmp_path / "o")
    assert res.exit_code == 0, res.output
    check_plan(json.loads((tmp_path / "o" / "trajectory.json").read_text()), path)


@pytest.mark.parametrize(("args", "words"), [
    (["bench", MAZE, "--seed", "-1", "--quick"], "--seed must be at least 0"),
    (["bench", MAZE, "--workers", "1000", "--samples", "300", "--runs", "1", "--variants",
      "dfmt-opt,dprm-opt"], "--workers is 1000, but the bench has only 2 solves"),
    (["bench", MAZE, "--samples", "1e9"], "--samples must be a comma-separated list"),
    (["bench-cache", MAZE, "--repeats", "0"], "--repeats must be at least 1"),
    (["bench-cache", MAZE, "--samples", "1"], "--samples must be at least 2"),
    (["bench-steering", "--pairs", "0"], "--pairs must be at least 1"),
], ids=["seed", "workers", "samples-float", "repeats", "cache-samples", "pairs"])
def test_bench_arguments_are_checked_before_anything_runs_or_is_written(tmp_path, args, words):
    out = ["--out", tmp_path / "b"] if args[0] == "bench" else []
    t0 = time.perf_counter()
    refused(run(*args, *out), words)
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "b").exists()


def test_bench_keeps_its_caches_inside_its_folder_and_removes_them(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", None)
    out = tmp_path / "b"
    stale = out / ".bench-caches-k1ll3d"  # left by a run killed with SIGKILL
    stale.mkdir(parents=True)
    (stale / "cache-optimal-N300-seed0.npz").write_bytes(b"half")
    res = run("bench", MAZE, "--samples", "300", "--runs", "1", "--variants", "dfmt-opt",
              "--cache", "--workers", "1", "--out", out)
    assert res.exit_code == 0, res.output
    assert not stale.exists() and not list(out.glob(".bench-caches-*"))
    assert not list((tmp_path / "tmp").iterdir())
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and "crashed" not in (out / "runs.csv").read_text()
