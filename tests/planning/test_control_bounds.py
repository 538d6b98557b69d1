"""Control bounds inside CollisionFree (Algorithm 1, line 9): the compiled checker equals its
numpy oracle, rejections are counted apart from collisions, verdicts do not depend on the batch,
a neighbour cache built without bounds serves a problem with them, and the returned plans
respect the bounds as judged by the independent oracle."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from dfmt_cli import steer
from dfmt_cli.cli import app
from dfmt_cli.dynamics.control_range import control_range
from dfmt_cli.dynamics.trajectory import initial_costates
from dfmt_cli.formats.cache_file import load_cache, save_cache
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.formats.trajectory_json import result_document
from dfmt_cli.planning.cache import build_cache
from dfmt_cli.planning.collision import CollisionChecker
from dfmt_cli.planning.roadmap import roadmap_from_cache
from dfmt_cli.planning.solver import solve
from dfmt_cli.world.problem import ControlBounds

from ..oracles import check_plan

LIMITED = Path("problems/maze_di_limited.yaml")
runner = CliRunner()


def with_bounds(name: str, lower, upper):
    p = load_problem(f"problems/{name}.yaml")
    return dataclasses.replace(p, control_bounds=ControlBounds(lower, upper))


def random_edges(problem, count=500, seed=5):
    rng = np.random.default_rng(seed)
    n = problem.system.n
    x0 = rng.uniform(problem.bounds.lower, problem.bounds.upper, (count, n))
    x1 = rng.uniform(problem.bounds.lower, problem.bounds.upper, (count, n))
    x0[:, n // 2:] *= 0.3
    x1[:, n // 2:] *= 0.3
    return steer(problem.system, x0, x1, tau_max=6.0)


PROBLEMS = {  # nilpotent (affine u), general A (Clohessy–Wiltshire), unstable A with drift
    "maze_di_limited": lambda: load_problem(LIMITED),
    "cw_rendezvous": lambda: with_bounds("cw_rendezvous", [-2.0, -2.0], [2.0, 2.0]),
    "unstable_saddle": lambda: with_bounds("unstable_saddle", [-3.0, -2.0], [3.0, 4.0]),
}


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_the_compiled_checker_equals_the_numpy_checker_and_counts_apart(name):
    p = PROBLEMS[name]()
    assert p.system.m == p.control_bounds.lower.size
    conns = random_edges(p)
    a = CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution,
                         controls=p.control_bounds)
    b = CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution,
                         controls=p.control_bounds)
    free = a.edges_free(conns)
    t0 = time.perf_counter()
    numpy_free = b.edges_free_numpy(conns)
    wall = time.perf_counter() - t0
    assert numpy_free.dtype == free.dtype == bool and np.array_equal(free, numpy_free)
    assert 0 < b.stats.seconds <= wall  # the time spent inside the numpy checker
    assert a.stats.control_rejected == b.stats.control_rejected > 20
    assert a.stats.collision_rejected == b.stats.collision_rejected > 20
    assert a.stats.segments_checked == b.stats.segments_checked
    assert a.stats.control_rejected + a.stats.collision_rejected + free.sum() == len(conns)
    # both forms add their counts up over calls (a solve's counts are the sum of its calls)
    first = b.stats.seconds
    half, none = conns.subset(slice(0, len(conns) // 2)), conns.subset(slice(0, 0))
    for check in (a.edges_free, b.edges_free_numpy):
        more = check(half)
        assert check(none).shape == (0,)
    assert b.stats.seconds >= first
    assert a.stats == dataclasses.replace(b.stats, seconds=a.stats.seconds)
    assert a.stats.edges_checked == len(conns) + len(half)
    assert a.stats.control_rejected + a.stats.collision_rejected == (
        len(conns) + len(half) - free.sum() - more.sum())
    # the control verdict alone: an edge that breaks the bounds is never free
    lam0 = initial_costates(p.system, conns)
    within = a.control_verdicts(lam0, conns.tau)
    assert not free[~within].any()
    unbounded = CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution)
    assert np.array_equal(free, unbounded.edges_free(conns) & within)
    assert unbounded.stats.control_rejected == 0


def test_a_verdict_does_not_depend_on_the_batch():
    p = PROBLEMS["cw_rendezvous"]()
    conns = random_edges(p, count=60)
    ch = CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution,
                          controls=p.control_bounds)
    together = ch.edges_free(conns)
    alone = [ch.edges_free(conns.subset(slice(i, i + 1)))[0] for i in range(60)]
    assert np.array_equal(together, alone)


def test_the_limited_maze_plan_respects_the_bounds_and_differs_from_the_maze(tmp_path):
    limited = solve(load_problem(LIMITED))
    free = solve(load_problem("problems/maze_di.yaml").with_planner(samples=4000))
    assert limited.solved and free.solved
    assert limited.trajectory.cost > 1.1 * free.trajectory.cost  # the limits change the plan
    doc = json.loads(json.dumps(result_document(limited)))
    seen = check_plan(doc, LIMITED)  # the independent oracle, densely
    assert np.all(seen["control_max"] <= 0.85 + 1e-9) and np.all(seen["control_min"] >= -0.85)
    free_doc = json.loads(json.dumps(result_document(free)))
    assert max(free_doc["controls"]["peak_abs"]) > 0.85  # ... which the free plan breaks
    assert doc["controls"]["bounds"] == {"lower": [-0.85, -0.85], "upper": [0.85, 0.85]}
    assert doc["controls"]["within_bounds"] is True and doc["controls"]["exact"] is True
    assert doc["counts"]["control_rejected_edges"] > doc["counts"]["collision_rejected_edges"] > 0
    assert free_doc["counts"]["control_rejected_edges"] == 0
    assert free_doc["controls"]["bounds"] is None and free_doc["controls"]["within_bounds"] is None


def test_a_cache_built_without_control_bounds_serves_a_problem_with_them(tmp_path):
    """The Near sets do not depend on the bounds: the maze's cache, loaded for the limited
    maze, plans exactly what an uncached solve on the same samples and threshold plans."""
    maze = load_problem("problems/maze_di.yaml").with_planner(samples=3000, seed=2)
    path = tmp_path / "maze.npz"
    save_cache(build_cache(maze), path)
    limited = dataclasses.replace(load_problem(LIMITED), planner=maze.planner)
    roadmap = roadmap_from_cache(limited, load_cache(path))
    cached = solve(limited, roadmap=roadmap)
    direct = solve(limited.with_planner(samples=roadmap.samples.states.shape[0],
                                        cost_threshold=roadmap.threshold.value))
    assert cached.plan.status == direct.plan.status
    assert np.array_equal(cached.plan.path, direct.plan.path)
    assert cached.plan.cost == direct.plan.cost
    assert cached.counts["control_rejected_edges"] == direct.counts["control_rejected_edges"] > 0
    if cached.solved:
        check_plan(json.loads(json.dumps(result_document(cached))), LIMITED)


def test_a_start_whose_every_edge_breaks_the_bounds_fails_with_that_reason(tmp_path):
    """The start is at rest and, with R = I, its optimal connections are brisk (a rest-to-rest
    one peaks at ‖u‖ = 1 whatever its length): at |a| ≤ 0.3 none of them is within bounds."""
    data = yaml.safe_load(LIMITED.read_text())
    data["control_bounds"] = {"lower": [-0.3, -0.3], "upper": [0.3, 0.3]}
    path = tmp_path / "tight.yaml"
    path.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["solve", str(path), "--samples", "800", "--no-plot", "--out",
                              str(tmp_path / "out")], catch_exceptions=False)
    assert res.exit_code == 1, res.output
    doc = json.loads((tmp_path / "out" / "trajectory.json").read_text())
    assert doc["status"] == "failed"
    assert doc["reason"].startswith("every one of the ")
    assert "edges out of the start breaks control_bounds" in doc["reason"]
    assert "(upper bound 0.3)" in doc["reason"] or "(lower bound -0.3)" in doc["reason"]
    assert any("raise R" in hint for hint in doc["failure"]["hints"])
    assert not any("about to leave the state bounds" in h for h in doc["failure"]["hints"])
    # the start's edges were all the search checked, and the bounds rejected every one
    assert doc["counts"]["control_rejected_edges"] == doc["counts"]["collision_edges_checked"]
    assert doc["counts"]["tree_size"] == 1


def test_general_a_peaks_in_the_document_are_sampled_values_of_the_control():
    p = PROBLEMS["cw_rendezvous"]()
    result = solve(p.with_planner(samples=1000))
    assert result.solved and result.counts["control_rejected_edges"] > 0
    doc = json.loads(json.dumps(result_document(result)))
    assert doc["controls"]["exact"] is False
    lam0 = initial_costates(p.system, result.trajectory.connections())
    lo, hi, _ = control_range(p.system, lam0, result.trajectory.taus, steps=np.full(
        lam0.shape[0], 50_000))
    assert np.allclose(doc["controls"]["max"], hi.max(axis=0), rtol=1e-6)
    assert np.allclose(doc["controls"]["min"], lo.min(axis=0), rtol=1e-6)


def test_dprm_plans_within_the_bounds_and_dfmt_never_beats_it_on_the_same_samples():
    """DPRM* is the shortest path of the checked graph, control bounds included."""
    problem = load_problem(LIMITED).with_planner(samples=2000)
    prm = solve(problem.with_planner(algorithm="dprm"))
    fmt = solve(problem)
    assert prm.solved and fmt.solved
    assert fmt.trajectory.cost >= prm.trajectory.cost * (1 - 1e-12)
    assert prm.counts["control_rejected_edges"] > 0
    check_plan(json.loads(json.dumps(result_document(prm))), LIMITED)
