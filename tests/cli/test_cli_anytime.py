"""`dfmt solve --time-limit` (and `planner: {time_limit: …}`): a verifiable trajectory with its
history, a budget too short for any path as exit 1 with the reason, bad budgets refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from dfmt_cli import load_problem
from dfmt_cli.cli import app
from dfmt_cli.planning.anytime import replay

from ..oracles import check_plan
from .test_cli_solve import check_trajectory

runner = CliRunner()
MAZE = Path("problems/maze_di.yaml")


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("problem,limit,extra", [
    (MAZE, 1.0, ()), (MAZE, 1.5, ("--algorithm", "dprm", "--connection", "fixed", "--tau", "0.8")),
    (MAZE, 1.5, ("--algorithm", "bdfmt", "--termination", "first")),
    (Path("problems/cw_rendezvous.yaml"), 6.0, ())])  # its first batch's τ* search takes ~1 s
def test_a_time_limited_solve_is_an_ordinary_verifiable_trajectory_with_its_history(
        tmp_path, problem, limit, extra):
    out = tmp_path / "out"
    res = run("solve", problem, "--time-limit", limit, "--out", out, "--no-plot", *extra)
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "trajectory.json").read_text())
    check_trajectory(doc, problem)  # the oracle, dfmt verify and the steering core agree
    assert doc["problem"]["planner"]["time_limit"] == limit
    history, run_ = doc["history"], doc["anytime"]
    returned = history[run_["returned"]]
    assert returned["status"] == "solved" and returned["cost"] == doc["cost"]
    assert doc["cost"] == min(h["cost"] for h in history if h["cost"] is not None)
    assert returned["N"] == doc["resolved"]["samples"]
    assert returned["r"] == doc["cost_threshold"]["value"]
    assert all(set(h) >= {"N", "r", "cost", "found_at", "status"} for h in history)
    assert run_["time_limit"] == limit and run_["elapsed"] <= limit + run_["overrun"] + 1e-9
    assert "anytime" in res.output and "← returned" in res.output


def test_the_returned_batch_is_reproduced_by_a_one_shot_solve_of_its_n_and_r(tmp_path):
    out = tmp_path / "timed"
    assert run("solve", MAZE, "--time-limit", "1", "--out", out, "--no-plot").exit_code == 0
    doc = json.loads((out / "trajectory.json").read_text())
    returned = doc["history"][doc["anytime"]["returned"]]
    again = tmp_path / "again"
    res = run("solve", MAZE, "--samples", returned["N"], "--cost-threshold", repr(returned["r"]),
              "--out", again, "--no-plot")
    assert res.exit_code == 0, res.output
    alone = json.loads((again / "trajectory.json").read_text())
    assert alone["cost"] == doc["cost"] and alone["waypoints"] == doc["waypoints"]


def test_replaying_the_written_history_reproduces_the_returned_path_bit_for_bit(tmp_path):
    out = tmp_path / "timed"
    res = run("solve", MAZE, "--time-limit", "1", "--out", out, "--no-plot")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "trajectory.json").read_text())
    check_plan(doc, MAZE)
    again = replay(load_problem(MAZE), doc["history"])  # the same batches, no clock
    finished = [h for h in doc["history"] if h["status"] != "abandoned"]
    assert [b.record()["N"] for b in again.history] == [h["N"] for h in finished]
    assert [(b.r, b.cost) for b in again.history] == [(h["r"], h["cost"]) for h in finished]
    assert again.plan.cost == doc["cost"]
    assert np.array_equal(again.trajectory.waypoints, np.array(doc["waypoints"]))
    assert again.anytime.returned == doc["anytime"]["returned"]


def test_a_time_limit_in_the_problem_file_is_the_same_as_the_option(tmp_path):
    data = yaml.safe_load(MAZE.read_text())
    data["planner"] = {**(data.get("planner") or {}), "time_limit": 0.8}
    path = tmp_path / "maze_timed.yaml"
    path.write_text(yaml.safe_dump(data))
    res = run("solve", path, "--out", tmp_path / "out", "--no-plot")
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "out" / "trajectory.json").read_text())
    assert doc["anytime"]["time_limit"] == 0.8 and doc["history"]
    check_plan(doc, path)


def test_a_budget_too_short_for_any_path_is_a_failure_with_the_reason(tmp_path):
    out = tmp_path / "out"
    res = run("solve", MAZE, "--time-limit", "0.001", "--out", out)
    assert res.exit_code == 1
    doc = json.loads((out / "trajectory.json").read_text())
    assert doc["status"] == "failed" and doc["cost"] is None
    assert "time limit of 0.001 s passed before the first batch finished" in doc["reason"]
    assert doc["history"][-1]["status"] == "abandoned"
    assert any("--time-limit" in h for h in doc["failure"]["hints"])
    assert (out / "plot.png").exists() and not (out / "timeseries.png").exists()


@pytest.mark.parametrize("value,words", [("0", "must be positive"), ("-1", "must be positive"),
                                         ("1e9", "outside the supported"),
                                         ("soon", "valid number")])
def test_bad_time_limits_are_refused_naming_the_option(tmp_path, value, words):
    res = run("solve", MAZE, "--time-limit", value, "--out", tmp_path / "out")
    assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output
    if value != "soon":
        assert "--time-limit" in res.output


def test_a_bad_time_limit_in_a_file_names_the_file_and_field(tmp_path):
    data = yaml.safe_load(MAZE.read_text())
    data["planner"] = {"time_limit": "1s"}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    res = run("solve", path, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "planner.time_limit" in res.output and "bad.yaml" in res.output


def test_a_cached_time_limited_solve_grows_on_the_cache_and_says_so(tmp_path):
    cache = tmp_path / "cache.npz"
    built = run("cache", "build", MAZE, "--samples", "800", "--out", cache)
    assert built.exit_code == 0, built.output
    out = tmp_path / "out"
    res = run("solve", MAZE, "--cache", cache, "--time-limit", "5", "--samples", "300",
              "--out", out, "--no-plot")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "trajectory.json").read_text())
    check_plan(doc, MAZE)
    assert doc["anytime"]["stopped"] == "the cache's samples are all used"
    assert any("in cache order, are the growing sample set" in n for n in doc["notes"])
    assert any("--samples is not used with a time limit" in n for n in doc["notes"])
    info = json.loads(run("cache", "info", cache, "--json").output)
    assert all(h["r"] <= info["depends_on"]["r"] for h in doc["history"])
