"""`refine: shortcut`: the cheapest chain of the path's own waypoints, each step an original
segment or a collision-free direct connection, judged by the independent oracle."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli.formats.plot import title
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.formats.trajectory_json import result_document
from dfmt_cli.planning.anytime import anytime_solve, replay
from dfmt_cli.planning.refinement import refine
from dfmt_cli.planning.shortcut import SPAN, candidate_pairs, cheapest_chain, shortcut
from dfmt_cli.planning.solver import solve

from ..oracles import check_plan
from .test_anytime import one_shot

MAZE = Path("problems/maze_di.yaml")
LIMITED = Path("problems/maze_di_limited.yaml")
CW = Path("problems/cw_rendezvous.yaml")


def brute_chain(K, seg_cost, i, j, cost, free):
    """The cheapest chain by enumeration of every subsequence 0 … K of the waypoints."""
    step = {(a, a + 1): seg_cost[a] for a in range(K)}
    for a, b, c, f in zip(i, j, cost, free, strict=True):
        if f:
            step[(a, b)] = c
    best = np.inf
    for size in range(K):
        for inner in itertools.combinations(range(1, K), size):
            chain = (0, *inner, K)
            pairs = list(itertools.pairwise(chain))
            if all(p in step for p in pairs):
                best = min(best, sum(step[p] for p in pairs))
    return best


@settings(max_examples=200, deadline=None)
@given(K=st.integers(1, 8), seed=st.integers(0, 10_000), p_free=st.floats(0.0, 1.0))
def test_the_chain_is_the_cheapest_of_every_subsequence_of_waypoints(K, seed, p_free):
    rng = np.random.default_rng(seed)
    seg_cost = rng.uniform(0.1, 2.0, K)
    i, j = candidate_pairs(K)
    before = np.concatenate([[0.0], np.cumsum(seg_cost)])
    cost = (before[j] - before[i]) * rng.uniform(0.3, 1.5, i.size)  # some pay, some do not
    free = rng.uniform(size=i.size) < p_free
    chain = cheapest_chain(K, seg_cost, i, j, cost, free)
    assert chain[0] == 0 and chain[-1] == K and np.all(np.diff(chain) > 0)
    by_pair = {(a, b): (c, f) for a, b, c, f in zip(i, j, cost, free, strict=True)}
    steps = [seg_cost[a] if b == a + 1 else by_pair[(a, b)][0]
             for a, b in itertools.pairwise(chain)]
    assert all(b == a + 1 or by_pair[(a, b)][1] for a, b in itertools.pairwise(chain))
    assert sum(steps) == pytest.approx(brute_chain(K, seg_cost, i, j, cost, free), rel=1e-12)


def test_without_a_free_shortcut_the_chain_is_the_path_and_spans_are_bounded():
    K = 40
    i, j = candidate_pairs(K)
    assert (j - i).max() == SPAN and (j - i).min() == 2
    assert i.size == sum(min(K, a + SPAN) - (a + 1) for a in range(K - 1))
    chain = cheapest_chain(K, np.ones(K), i, j, np.full(i.size, 0.5), np.zeros(i.size, bool))
    assert np.array_equal(chain, np.arange(K + 1))


def solved(problem):
    result = solve(problem)
    assert result.solved
    return result


def test_on_the_maze_the_shortcut_is_cheaper_a_subsequence_and_the_oracle_accepts_it():
    raw = solved(load_problem(MAZE).with_planner(samples=1000))
    short = solved(load_problem(MAZE).with_planner(samples=1000, refine="shortcut"))
    sc = short.refinement
    assert raw.refinement is None and sc is not None
    assert sc.cost_before == raw.trajectory.cost
    assert short.trajectory.cost < raw.trajectory.cost  # on this maze shortcuts pay
    assert short.plan.path.size < raw.plan.path.size
    assert np.array_equal(short.plan.path, raw.plan.path[sc.keep])
    # the search itself is the same: tree and its checks
    assert np.array_equal(short.plan.cost_to_come, raw.plan.cost_to_come)
    assert short.counts["collision_checks"] == raw.counts["collision_checks"]
    # some shortcut was refused: the direct start → goal connection crosses the maze's walls
    assert sc.keep.size > 2
    doc = json.loads(json.dumps(result_document(short)))
    assert doc["refinement"]["cost"] == doc["cost"] == short.trajectory.cost
    assert doc["refinement"]["segments"] == len(doc["segments"]) == sc.keep.size - 1
    check_plan(doc, MAZE)  # dynamics, cost, bounds and walls by the independent oracle
    assert f"the planner's path {raw.plan.cost:.4g}" in title(short, 500)
    assert "shortcut" not in title(raw, 500)


def test_under_control_bounds_and_fixed_tau_the_shortcut_keeps_the_rules():
    short = solved(load_problem(LIMITED).with_planner(refine="shortcut"))
    check_plan(json.loads(json.dumps(result_document(short))), LIMITED)  # bounds included
    fixed = solved(load_problem(MAZE).with_planner(samples=1000, connection="fixed", tau=0.8,
                                                   refine="shortcut"))
    assert np.all(fixed.trajectory.taus == 0.8)
    assert fixed.trajectory.cost <= fixed.refinement.cost_before
    check_plan(json.loads(json.dumps(result_document(fixed))), MAZE)


def test_where_no_shortcut_is_free_the_plan_is_returned_bit_for_bit():
    raw = solved(load_problem(CW).with_planner(samples=1000))
    short = solved(load_problem(CW).with_planner(samples=1000, refine="shortcut"))
    assert short.refinement.keep.size == raw.plan.path.size  # the keep-out zone refuses all
    assert refine(short.problem, raw.roadmap.nodes, raw.plan)[0] is raw.plan  # not a re-sum
    assert short.plan.cost == raw.plan.cost
    assert np.array_equal(short.trajectory.waypoints, raw.trajectory.waypoints)


def test_an_anytime_solve_returns_its_cheapest_shortcut_and_replays_it():
    problem = load_problem(MAZE).with_planner(refine="shortcut", k0=8.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(250, 1000, 2000))
    costs = [b.cost for b in result.history if b.cost is not None]
    assert result.plan.cost == min(costs) == result.trajectory.cost
    assert result.refinement is not None and result.refinement.total == result.plan.cost
    one = result.history[result.anytime.returned]
    alone = solve(one_shot(problem, one.N, one.r))
    assert alone.plan.cost == one.cost  # a batch's plan is the one-shot plan, shortcut too
    again = replay(problem, result.history)
    assert np.array_equal(again.trajectory.waypoints, result.trajectory.waypoints)
    check_plan(json.loads(json.dumps(result_document(result))), MAZE)


def test_for_a_general_system_the_shortcut_uses_the_global_tau_star_and_the_oracle_agrees():
    saddle = Path("problems/unstable_saddle.yaml")  # unstable A, drift c: the general τ* search
    raw = solved(load_problem(saddle))
    short = solved(load_problem(saddle).with_planner(refine="shortcut"))
    assert short.trajectory.cost < raw.trajectory.cost
    check_plan(json.loads(json.dumps(result_document(short))), saddle)


def test_a_one_segment_path_has_nothing_to_skip():
    problem = load_problem(MAZE)
    states = np.array([problem.start, problem.start + 0.01])
    sc = shortcut(problem, states, np.array([0.3]), np.array([0.5]))
    assert np.array_equal(sc.keep, [0, 1]) and sc.total == 0.5 and sc.tried == 0


def refined_from_the_command_line(tmp_path, method):
    """`dfmt solve` on the maze with `--refine METHOD`, once shown and once with `--json`: the
    summary's text, the `--json` record and trajectory.json (the record's refinement checked
    against the file's)."""
    from typer.testing import CliRunner

    from dfmt_cli.cli import app

    runner = CliRunner()
    args = ["solve", str(MAZE), "--samples", "1000", "--refine", method, "--no-plot"]
    shown = runner.invoke(app, [*args, "--out", str(tmp_path / "a")], catch_exceptions=False)
    assert shown.exit_code == 0, shown.output
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "b"), "--json"],
                        catch_exceptions=False)
    assert res.exit_code == 0, res.output
    record = json.loads(res.output)
    doc = json.loads((tmp_path / "b" / "trajectory.json").read_text())
    assert record["refinement"] == doc["refinement"]
    return shown.output, record, doc


def test_from_the_command_line_the_shortcut_is_reported_recorded_and_optimal(tmp_path):
    from dfmt_cli import tau_star

    output, record, doc = refined_from_the_command_line(tmp_path, "shortcut")
    line = re.search(r"^shortcut +(\S+) → (\S+) \(", output, re.M)
    assert line, output
    assert record["cost"] == pytest.approx(doc["cost"], rel=1e-12)
    assert doc["refinement"]["cost"] < doc["refinement"]["cost_before"]
    assert line.groups() == (f"{doc['refinement']['cost_before']:.6g}",
                             f"{doc['refinement']['cost']:.6g}")
    assert doc["timing"]["refinement"] >= 0
    check_plan(doc, MAZE)
    # every segment, shortcut or not, is the optimal connection of its two waypoints
    problem = load_problem(MAZE)
    wp = np.array(doc["waypoints"])
    seg_cost = np.array([g["cost"] for g in doc["segments"]])
    _, c_star = tau_star(problem.system, wp[:-1], wp[1:], doc["cost"])
    assert np.allclose(seg_cost, c_star, rtol=1e-9)
