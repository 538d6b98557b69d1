"""`dfmt solve --algorithm bdfmt` end to end, judged by the independent oracle."""

from __future__ import annotations

from pathlib import Path

import pytest

from ..oracles import check_plan
from .test_cli_solve import check_trajectory, run, solve_json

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
