"""`dfmt solve --algorithm bdfmt` end to end, judged by the independent oracle."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ..oracles import check_plan
from .test_cli_solve import WALLED, check_trajectory, run, solve_json

MAZE = Path("problems/maze_di.yaml")
CORRIDOR = Path("problems/corridor_di.yaml")


@pytest.mark.parametrize(("problem", "extra"), [
    (MAZE, []), (CORRIDOR, []), (CORRIDOR, ["--termination", "first"]),
    (MAZE, ["--connection", "fixed"])], ids=["maze", "corridor", "corridor-first", "maze-fixed"])
def test_bdfmt_solves_with_a_verifiable_trajectory(tmp_path, problem, extra):
    doc = solve_json(tmp_path, problem, "--samples", "1000", "--no-plot", "--algorithm",
                     "bdfmt", *extra)
    check_trajectory(doc, problem)
    assert doc["problem"]["planner"]["algorithm"] == "bdfmt"
    assert doc["problem"]["planner"]["termination"] == ("first" if "first" in extra else "best")
    counts = doc["counts"]
    assert counts["collision_checks"] >= len(doc["segments"])
    assert counts["tree_size"] >= len(doc["waypoints"])


def test_best_path_is_never_cheaper_than_dprm_and_first_never_cheaper_than_best(tmp_path):
    for seed in range(2):
        costs = {}
        for name, extra in (("dprm", ["--algorithm", "dprm"]),
                            ("best", ["--algorithm", "bdfmt"]),
                            ("first", ["--algorithm", "bdfmt", "--termination", "first"])):
            doc = solve_json(tmp_path / f"{name}{seed}", MAZE, "--samples", "800", "--seed",
                             str(seed), "--no-plot", *extra)
            check_plan(doc, MAZE)
            costs[name] = doc["cost"]
        assert costs["dprm"] * (1 - 1e-12) <= costs["best"] <= costs["first"] * (1 + 1e-12)


def test_bdfmt_with_a_neighbour_cache(tmp_path):
    cache = tmp_path / "c.npz"
    res = run("cache", "build", MAZE, "--samples", "600", "--out", cache)
    assert res.exit_code == 0, res.output
    docs = {a: solve_json(tmp_path / a, MAZE, "--cache", cache, "--no-plot", "--algorithm", a)
            for a in ("bdfmt", "dprm")}
    check_trajectory(docs["bdfmt"], MAZE)
    assert docs["bdfmt"]["cost_threshold"]["mode"] == "cache"
    assert any("neighbour cache" in note for note in docs["bdfmt"]["notes"])
    # the same cached samples and threshold: never cheaper than the graph's shortest path
    assert docs["bdfmt"]["cost"] >= docs["dprm"]["cost"] * (1 - 1e-12)


@pytest.mark.parametrize(("case", "start"), [
    ("walled-off goal", "[0.1, 0.1, 0, 0]"),
    ("start leaving the state bounds", "[0.0, 0.5, -1.0, 0]"),
])
def test_bdfmt_without_a_path_fails_with_exit_1_and_both_trees(tmp_path, case, start):
    problem = tmp_path / "p.yaml"
    problem.write_text(WALLED.replace("start: [0.1, 0.1, 0, 0]", f"start: {start}"))
    out = tmp_path / "out"
    res = run("solve", problem, "--out", out, "--samples", "600", "--algorithm", "bdfmt")
    assert res.exit_code == 1, res.output
    assert "failed" in res.output and "Traceback" not in res.output
    doc = json.loads((out / "trajectory.json").read_text())
    assert doc["status"] == "failed" and "trees met" in doc["reason"]
    assert doc["cost"] is None and doc["waypoints"] == [] and doc["segments"] == []
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the backward tree grew from the goal region even where the forward one could not start
    assert doc["counts"]["tree_size"] > 1
