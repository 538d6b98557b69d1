"""`refine: optimize`: a feasible descent that moves the path's waypoints off the samples, then
the shortcut. In free space it reaches the single optimal connection (the lower bound of every
chain); among obstacles the independent oracle judges what it returns."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli import steer, tau_star
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.formats.trajectory_json import result_document
from dfmt_cli.planning.anytime import anytime_solve, replay
from dfmt_cli.planning.collision import VERIFY_FACTOR, CollisionChecker
from dfmt_cli.planning.descent import descend
from dfmt_cli.planning.refinement import CLEARANCE
from dfmt_cli.planning.solver import solve
from dfmt_cli.world.geometry import Ball, Box, Polygon, inflated
from dfmt_cli.world.problem import Problem

from ..oracles import check_plan, integrate_segment, read_problem, system_matrices
from .test_anytime import one_shot
from .test_shortcut import refined_from_the_command_line

MAZE = Path("problems/maze_di.yaml")
LIMITED = Path("problems/maze_di_limited.yaml")
CW = Path("problems/cw_rendezvous.yaml")
SADDLE = Path("problems/unstable_saddle.yaml")


def document(result):
    return json.loads(json.dumps(result_document(result)))


def optimized(path, **planner):
    result = solve(load_problem(path).with_planner(refine="optimize", **planner))
    assert result.solved
    return result


def free_space(path: Path) -> Problem:
    """The problem file's system and bounds without obstacles, and a point goal at its goal's
    centre (so the last waypoint cannot move and c*(start, goal) bounds every chain)."""
    spec = yaml.safe_load(path.read_text(encoding="utf-8"))
    spec["workspace"]["obstacles"] = []
    centre = spec["goal"].get("center", spec["goal"].get("lower"))
    spec["goal"] = {"lower": centre, "upper": centre}
    return Problem.from_dict(spec, source=str(path))


def bent_path(problem: Problem, K: int, seed: int) -> np.ndarray:
    """K + 1 waypoints from the start to the goal, the interior ones pushed off the line."""
    rng = np.random.default_rng(seed)
    lo, hi = problem.bounds.lower, problem.bounds.upper
    x0, x1 = problem.start, problem.goal.lower
    s = np.linspace(0.0, 1.0, K + 1)[:, None]
    X = (1 - s) * x0 + s * x1
    X[1:-1] += rng.uniform(-0.15, 0.15, (K - 1, x0.size)) * (hi - lo)
    return np.clip(X, lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo))


def descended_in_free_space(path: Path, K: int, seed: int):
    """The descent of a bent path of K segments in `free_space(path)`: the descent, the path's
    cost, c*(start, goal) and the problem."""
    problem = free_space(path)
    X = bent_path(problem, K, seed)
    tau, cost = tau_star(problem.system, X[:-1], X[1:], 50.0)
    _, direct = tau_star(problem.system, X[:1], X[-1:], 50.0)
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)
    d = descend(problem, X, tau, cost, checker, max_sweeps=400)
    assert np.array_equal(d.states[0], X[0]) and np.array_equal(d.states[-1], X[-1])
    return d, float(cost.sum()), float(direct[0]), problem


FREE = [Path("problems/free_di2.yaml"), SADDLE]  # the closed form; unstable A with drift


@settings(max_examples=6, deadline=None)
@given(K=st.integers(2, 6), seed=st.integers(0, 10_000), path=st.sampled_from(FREE))
def test_in_free_space_the_descent_stays_between_the_path_and_the_single_connection(K, seed,
                                                                                     path):
    d, before, direct, problem = descended_in_free_space(path, K, seed)
    total = float(d.cost.sum())
    assert direct * (1 - 1e-9) <= total <= before  # the lower bound of every chain; never worse
    # what it reports are the optimal connections of its waypoints
    _, again = tau_star(problem.system, d.states[:-1], d.states[1:], 50.0)
    assert np.allclose(d.cost, again, rtol=1e-9)


@pytest.mark.parametrize("path", FREE, ids=["free_di2", "unstable_saddle"])
def test_in_free_space_the_descent_nearly_always_reaches_the_single_connection(path):
    """On 100 draws per system it came within 1 % of c*(start, goal) in 99, and within 6.2 %
    in all: moving one waypoint at a time, it stalls where two neighbours bunch up (free_di2,
    K = 6, seed 1: 5.3 % above; the shortcut that follows in `optimize` removes such pairs)."""
    gaps = []
    for K in range(2, 7):
        for seed in range(4):
            d, _, direct, _ = descended_in_free_space(path, K, seed)
            gaps.append(float(d.cost.sum()) / direct - 1)
    gaps = np.array(gaps)
    assert np.count_nonzero(gaps <= 0.01) >= 18 and gaps.max() <= 0.1, gaps


def test_on_the_maze_it_beats_the_shortcut_and_the_oracle_accepts_it():
    short = solve(load_problem(MAZE).with_planner(samples=1000, refine="shortcut"))
    opt = optimized(MAZE, samples=1000)
    ref = opt.refinement
    assert ref.method == "optimize" and ref.cost_before == short.refinement.cost_before
    assert opt.trajectory.cost < short.trajectory.cost * 0.95  # it pays, by far, here
    assert ref.moved > 0 and ref.descent.moves >= ref.moved
    off_samples = [not np.any(np.all(opt.roadmap.nodes == w, axis=1))
                   for w in opt.trajectory.waypoints]
    assert ref.moved == sum(off_samples) and not off_samples[0]  # the start stays
    assert 0 < ref.descent.checked <= ref.descent.steered
    # the search itself is the same: tree and its checks
    assert np.array_equal(opt.plan.cost_to_come, short.plan.cost_to_come)
    assert opt.counts["collision_checks"] == short.counts["collision_checks"]
    doc = document(opt)
    assert doc["refinement"]["cost"] == doc["cost"] == opt.trajectory.cost
    assert doc["refinement"]["descent"]["moved_waypoints"] == ref.moved
    assert len(doc["segments"]) == doc["refinement"]["segments"] == ref.keep.size - 1
    check_plan(doc, MAZE)  # dynamics, cost, bounds, walls and the goal by the oracle
    assert clearance(doc, MAZE) >= 0.9 * CLEARANCE * math.sqrt(2)
    _, c_star = tau_star(opt.problem.system, opt.trajectory.waypoints[:-1],
                         opt.trajectory.waypoints[1:], doc["cost"])
    assert np.allclose(opt.trajectory.costs, c_star, rtol=1e-9)  # optimal connections
    again = optimized(MAZE, samples=1000)
    assert np.array_equal(again.trajectory.waypoints, opt.trajectory.waypoints)  # bit for bit


def clearance(doc, path) -> float:
    """The least distance from the integrated trajectory to an obstacle (2-D problems),
    computed by the oracle's own integration and shapely."""
    problem = read_problem(path)
    A, B, c, R = system_matrices(problem)
    pos = problem["workspace"]["position_indices"]
    shapes = [shapely.box(*o["box"]) if "box" in o else shapely.Polygon(o["polygon"])
              for o in problem["workspace"]["obstacles"]]
    wp = np.asarray(doc["waypoints"])
    least = np.inf
    for j, seg in enumerate(doc["segments"]):
        states, _ = integrate_segment(A, B, c, R, wp[j], wp[j + 1], seg["tau"])
        line = shapely.LineString(states(np.linspace(0.0, seg["tau"], 20_001))[:, pos])
        least = min(least, *(line.distance(s) for s in shapes))
    return least


@pytest.mark.parametrize("path", [SADDLE, CW], ids=["unstable_saddle", "cw_rendezvous"])
def test_for_general_systems_it_moves_waypoints_and_the_oracle_accepts_it(path):
    raw = solve(load_problem(path))
    opt = optimized(path)
    assert opt.trajectory.cost < raw.trajectory.cost * 0.95
    assert opt.refinement.cost_before == raw.trajectory.cost
    check_plan(document(opt), path)
    if path == SADDLE:  # it ends against an obstacle corner, by the clearance kept
        assert clearance(document(opt), path) >= 0.9 * CLEARANCE * math.sqrt(8)


def test_under_control_bounds_and_fixed_tau_it_keeps_the_rules():
    limited = optimized(LIMITED)
    check_plan(document(limited), LIMITED)  # control bounds included
    fixed = optimized(MAZE, samples=1000, connection="fixed", tau=0.8)
    assert np.all(fixed.trajectory.taus == 0.8)
    assert fixed.trajectory.cost < fixed.refinement.cost_before
    check_plan(document(fixed), MAZE)


def test_an_anytime_solve_returns_its_cheapest_optimized_path_and_replays_it():
    problem = load_problem(MAZE).with_planner(refine="optimize", k0=8.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(250, 1000))
    costs = [b.cost for b in result.history if b.cost is not None]
    assert result.plan.cost == min(costs) == result.trajectory.cost
    one = result.history[result.anytime.returned]
    alone = solve(one_shot(problem, one.N, one.r))
    assert alone.plan.cost == one.cost  # a batch's plan is the one-shot plan, refined too
    again = replay(problem, result.history)
    assert np.array_equal(again.trajectory.waypoints, result.trajectory.waypoints)
    check_plan(document(result), MAZE)


def test_a_descent_with_nothing_to_move_returns_the_path():
    problem = load_problem(Path("problems/free_di2.yaml"))  # a point goal: x_K cannot move
    X = np.array([problem.start, problem.goal.lower])
    conn = steer(problem.system, X[:1], X[1:])
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)
    d = descend(problem, X, conn.tau, conn.cost, checker)
    assert np.array_equal(d.states, X) and d.moves == 0 and np.array_equal(d.cost, conn.cost)


def test_the_descent_polls_before_every_sweep_so_a_deadline_can_stop_it():
    problem = free_space(Path("problems/free_di2.yaml"))
    X = bent_path(problem, 4, 0)
    tau, cost = tau_star(problem.system, X[:-1], X[1:], 50.0)
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)
    calls = []
    d = descend(problem, X, tau, cost, checker, max_sweeps=7, poll=lambda: calls.append(1))
    assert d.sweeps == len(calls) == 7

    class StopError(Exception):
        pass

    def stop():
        raise StopError

    with pytest.raises(StopError):
        descend(problem, X, tau, cost, checker, poll=stop)


def test_the_descent_checks_at_the_verification_resolution_with_the_clearance():
    opt = optimized(MAZE, samples=1000)
    res = opt.problem.collision_resolution / VERIFY_FACTOR
    assert opt.verification.resolution == res and opt.verification.collision_free


@pytest.mark.parametrize("obstacle", [
    Box(np.array([0.2, 0.3]), np.array([0.5, 0.4])),
    Ball(np.array([0.5, 0.5]), 0.1),
    Polygon(np.array([[0.4, 0.4], [0.8, 0.5], [0.5, 0.8]])),
    Polygon(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.02]])),  # a sharp tip: the mitre clip
], ids=["box", "ball", "triangle", "sliver"])
def test_an_inflated_obstacle_holds_every_point_within_the_margin(obstacle):
    margin = 1e-3
    shape = (shapely.Point(obstacle.center).buffer(obstacle.radius, quad_segs=256)
             if isinstance(obstacle, Ball) else obstacle.shape if isinstance(obstacle, Polygon)
             else shapely.box(*obstacle.lower, *obstacle.upper))
    ring = shape.buffer(margin * 0.999, quad_segs=64).exterior
    points = np.array([ring.interpolate(t, normalized=True).coords[0]
                       for t in np.linspace(0, 1, 2000)])
    grown = inflated(obstacle, margin)
    from dfmt_cli.world.geometry import ObstacleSet

    assert ObstacleSet((grown,)).points_hit(points).all()
    far = shape.buffer(margin * 8, quad_segs=64).exterior  # and no more than a few margins
    points = np.array([far.interpolate(t, normalized=True).coords[0]
                       for t in np.linspace(0, 1, 2000)])
    assert not ObstacleSet((grown,)).points_hit(points).any()


def test_from_the_command_line_it_is_reported_and_recorded(tmp_path):
    output, _, doc = refined_from_the_command_line(tmp_path, "optimize")
    line = re.search(r"^optimize +(\S+) → (\S+) \(\S+\): (\d+) waypoints moved in (\d+) sweeps",
                     output, re.M)
    assert line, output
    ref = doc["refinement"]
    assert line.groups() == (f"{ref['cost_before']:.6g}", f"{ref['cost']:.6g}",
                             str(ref["descent"]["moved_waypoints"]), str(ref["descent"]["sweeps"]))
    check_plan(doc, MAZE)
