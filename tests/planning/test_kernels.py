"""The compiled Near candidates, collision checks and obstacle tests equal their numpy forms."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from dfmt_cli import presets, steer
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.planning.collision import CollisionChecker
from dfmt_cli.planning.neighbours import all_pairs, near_forward
from dfmt_cli.planning.neighbours_numpy import candidates_fixed_numpy, candidates_optimal_numpy
from dfmt_cli.planning.threshold import _fixed_tau_bound
from dfmt_cli.world.geometry import Ball, Box, ObstacleSet, Polygon

from ..helpers import random_controllable, unstable_system

SYSTEMS = {
    "di2": (presets.double_integrator(dim=2), 1.2),
    "cw2": (presets.clohessy_wiltshire(dim=2), 2.0),
    "unstable": (unstable_system(), 1.5),
    "random": (random_controllable(3, n=4, m=2), 3.0),
    "quadrotor": (presets.quadrotor(r=np.diag([0.01, 100.0, 100.0])), 3.5),
}


def states(system, count, seed):
    rng = np.random.default_rng(seed)
    lo = np.full(system.n, -1.0)
    lo[: system.n // 2] = 0.0
    return rng.uniform(lo, 1.0, (count, system.n))


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_compiled_candidates_hold_the_numpy_candidates_and_every_neighbour(name):
    system, r = SYSTEMS[name]
    X = states(system, 250, seed=4)
    near = near_forward(system, X, X, r, same_set=True)
    src, dst = candidates_optimal_numpy(system, X, X, r)
    keep = src != dst
    numpy_pairs = set(zip(src[keep].tolist(), dst[keep].tolist(), strict=True))
    # the same slices and balls: the same candidates (both inflate their radii by the same
    # slack against rounding)
    assert near.evaluated == len(numpy_pairs)
    brute = all_pairs(system, X, X, r, same_set=True)
    assert set(zip(near.src.tolist(), near.dst.tolist(), strict=True)) == set(
        zip(brute.src.tolist(), brute.dst.tolist(), strict=True))
    assert set(zip(near.src.tolist(), near.dst.tolist(), strict=True)) <= numpy_pairs


@pytest.mark.parametrize("connection", ["optimal", "fixed"])
def test_near_pairs_come_sorted_by_source_then_target_as_brute_force_lists_them(connection):
    system, r = SYSTEMS["di2"]
    X = states(system, 300, seed=6)
    near = near_forward(system, X, X, r, connection=connection, tau=0.5, same_set=True)
    brute = all_pairs(system, X, X, r, connection=connection, tau=0.5, same_set=True)
    for field in ("src", "dst", "cost", "tau"):
        assert np.array_equal(getattr(near, field), getattr(brute, field))


@pytest.mark.parametrize("m", [1, 2, 200, 256, 257, 6000, 2**11 + 1, 2**22 + 5, 2**23])
def test_candidate_indices_sort_as_numpy_sorts_them(m):
    """The radix sort of a source's candidates, for index ranges of one, two and three
    counting passes (and the edges between them)."""
    from dfmt_cli.planning.neighbours_jit import _digits, sorted_indices

    digit, passes = _digits(m)
    assert (1 << (digit * passes)) >= m and digit <= 11
    rng = np.random.default_rng(m)
    hist = np.empty(1 << digit, dtype=np.int64)
    for n in (0, 1, 2, 17, 300):
        a = rng.integers(0, m, n)
        a[: min(n, 2)] = m - 1  # the largest index, and a duplicate
        tmp = np.empty(max(n, 1), dtype=np.int64)
        out = sorted_indices(a.copy(), n, tmp, hist, digit, passes)
        assert np.array_equal(out[:n], np.sort(a))


@pytest.mark.parametrize("n", [0, 1, 2, 1000])
def test_the_pairs_below_the_threshold_are_boolean_indexings(n):
    """A Near block keeps its pairs with cost < r, in order, as `cost < r` would select them:
    NaN (a numerically singular pair) and costs equal to r are left out, the first and the
    last pair are kept or left like any other."""
    from dfmt_cli.planning.neighbours_jit import below_threshold

    rng = np.random.default_rng(n)
    src, dst = np.sort(rng.integers(0, 50, n)), rng.integers(0, 6000, n)
    cost, tau = rng.random(n), rng.random(n)
    r = 0.5
    special = np.array([np.nan, r, np.nextafter(r, 0.0), np.inf, 0.0])
    cost[rng.integers(0, n, 30) if n else []] = rng.choice(special, 30 if n else 0)
    keep = cost < r
    expected = [a[keep] for a in (src, dst, cost, tau)]
    got = below_threshold(src.copy(), dst.copy(), cost.copy(), tau.copy(), r)
    for e, g in zip(expected, got, strict=True):
        assert g.dtype == e.dtype and np.array_equal(g, e, equal_nan=False)


@pytest.mark.parametrize("seed", [0, 1])
def test_each_sub_centres_ball_is_its_centre_map_and_free_motion_bound(seed):
    """The balls `candidates` queries, sub-centres innermost (`_balls`), against the formula
    per sub-centre s in numpy: centre WPhi_s x + Wk_s, radius base(slice) + tail_s‖z‖ +
    Σ_p ‖reach_{s,p} z‖, inflated by the slack, on arrays with every term of weight (the
    shipped systems' remainder terms are far below rounding)."""
    from dfmt_cli.planning.neighbours_jit import _balls, by_sub_centre

    rng = np.random.default_rng(seed)
    n, P, slice_of = 5, 3, np.array([0, 0, 1, 1, 1, 2, 3], dtype=np.int64)
    S = slice_of.size
    WPhi, Wk = rng.normal(size=(S, n, n)), rng.normal(size=(S, n))
    reach, tail = rng.normal(size=(S, P, n, n)), rng.uniform(0.5, 2.0, S)
    base = rng.uniform(0.5, 2.0, 4)
    x = rng.normal(size=n)
    z = rng.normal(size=n)
    slack = 1e-9
    centres, r2 = np.empty((S, n)), np.empty(S)
    scratch = [np.empty(S) for _ in range(3)]
    WPhi_s, Wk_s, reach_s = by_sub_centre(WPhi, Wk, reach)
    _balls(x, z, float(z @ z), WPhi_s, Wk_s, base, reach_s, tail, slice_of, slack, centres, r2,
           *scratch)
    radius = (base[slice_of] + tail * np.linalg.norm(z)
              + np.linalg.norm(np.einsum("spij,j->spi", reach, z), axis=2).sum(axis=1))
    assert np.allclose(centres, np.einsum("sij,j->si", WPhi, x) + Wk, rtol=1e-13, atol=1e-13)
    assert np.allclose(np.sqrt(r2), radius * (1 + slack) + slack, rtol=1e-13, atol=0.0)


def test_compiled_fixed_tau_candidates_are_the_numpy_ball_pairs():
    system, _ = SYSTEMS["cw2"]
    X = states(system, 400, seed=5)
    near = near_forward(system, X, X, 3.0, connection="fixed", tau=0.8, same_set=True)
    src, dst = candidates_fixed_numpy(system, X, X, 3.0, 0.8)
    keep = src != dst
    assert near.evaluated == int(keep.sum())


def test_the_fixed_tau_upper_costs_are_the_least_fixed_tau_cost_of_each_pair():
    """fixed_tau_upper (targets innermost) against numpy: min_j τ_j + ‖W_j y − (M_j x + b_j)‖²
    over the J fixed-τ maps, for every source × target."""
    from dfmt_cli.planning.neighbours_jit import fixed_tau_upper

    rng = np.random.default_rng(3)
    J, S, T, n = 5, 7, 37, 6
    sources, targets = rng.normal(size=(J, S, n)), rng.normal(size=(J, T, n))
    taus = rng.uniform(0.1, 2.0, J)
    out = np.empty((S, T))
    fixed_tau_upper(sources, np.ascontiguousarray(targets.transpose(0, 2, 1)), taus, out)
    costs = taus[:, None, None] + np.sum(
        (targets[:, None, :, :] - sources[:, :, None, :]) ** 2, axis=3)  # (J, S, T)
    assert np.allclose(out, costs.min(axis=0), rtol=1e-13, atol=0.0)


def test_the_fixed_tau_bound_holds_enough_pairs():
    """The calibration's upper bound r: at least rank + 1 pairs have c* below it."""
    system, _ = SYSTEMS["cw2"]
    X = states(system, 300, seed=6)
    pick = np.arange(0, 300, 10)
    for rank in (10, 200, 2000):
        r = _fixed_tau_bound(system, X, pick, rank, 2.0)
        pairs = near_forward(system, X[pick], X, r)
        own = pairs.dst == pick[pairs.src]
        assert np.count_nonzero(~own) > rank


@pytest.mark.parametrize("problem", ["maze_di", "unstable_saddle", "cw_rendezvous",
                                     "di3_gravity"])
def test_compiled_collision_verdicts_equal_the_numpy_checker(problem):
    p = load_problem(f"problems/{problem}.yaml")
    checker = CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution)
    rng = np.random.default_rng(7)
    x0 = rng.uniform(p.bounds.lower, p.bounds.upper, (600, p.system.n))
    x1 = rng.uniform(p.bounds.lower, p.bounds.upper, (600, p.system.n))
    x0[:, p.system.n // 2:] *= 0.2  # slower states: a mix of free and blocked edges
    x1[:, p.system.n // 2:] *= 0.2
    conns = steer(p.system, x0, x1, tau_max=8.0)
    compiled = checker.edges_free(conns)
    segments = checker.stats.segments_checked
    assert np.array_equal(compiled, checker.edges_free_numpy(conns))
    assert checker.stats.segments_checked == 2 * segments  # the same sampling, counted alike
    assert 30 < compiled.sum() < 570


@pytest.mark.parametrize("problem", ["maze_di", "cw_rendezvous", "maze_di_limited"])
def test_a_graphs_edges_checked_by_id_get_the_numpy_checkers_verdicts_and_counts(problem):
    """The planners' lazy checks name edges of a graph (states[src[e]] → states[dst[e]] in
    tau[e]): gathered in the compiled call, or as connections under control bounds, they get
    the numpy checker's verdicts, and the same counts as edges_free, whatever their order
    and repetitions."""
    p = load_problem(f"problems/{problem}.yaml")
    rng = np.random.default_rng(8)
    states = rng.uniform(p.bounds.lower, p.bounds.upper, (300, p.system.n))
    states[:, p.system.n // 2:] *= 0.2
    src, dst = rng.integers(0, 300, (2, 900))
    src, dst = src[src != dst], dst[src != dst]
    conns = steer(p.system, states[src], states[dst], tau_max=8.0)
    edges = rng.permutation(np.concatenate([np.arange(src.size), np.arange(0, src.size, 7)]))

    def checker() -> CollisionChecker:
        return CollisionChecker(p.system, p.bounds, p.workspace, p.collision_resolution,
                                controls=p.control_bounds)

    by_id, oracle, connections = checker(), checker(), checker()
    t0 = time.perf_counter()
    free = by_id.graph_edges_free(states, src, dst, conns.tau, conns.cost, edges)
    wall = time.perf_counter() - t0
    assert free.dtype == bool
    assert 0 < by_id.stats.seconds <= wall  # its own time, the solver's collision-check phase
    assert np.array_equal(free, oracle.edges_free_numpy(conns.subset(edges)))
    connections.edges_free(conns.subset(edges))
    assert dataclasses.replace(by_id.stats, seconds=0.0) == dataclasses.replace(
        connections.stats, seconds=0.0)
    assert 30 < free.sum() < edges.size - 30
    assert by_id.graph_edges_free(states, src, dst, conns.tau, conns.cost,
                                  edges[:0]).shape == (0,)



@pytest.mark.parametrize("system", [presets.clohessy_wiltshire(dim=3), unstable_system(),
                                    presets.quadrotor(), presets.double_integrator(dim=2)],
                         ids=["cw3", "unstable", "quadrotor", "di2"])
def test_the_compiled_rollout_gives_the_numpy_rollouts_states(system):
    """The collision checker's samples of an edge: e^{H kτ/S} z(0) by one step matrix and its
    doublings (or the nilpotent polynomial), the states of trajectory.rollout to 1e-12."""
    from dfmt_cli.dynamics.trajectory import _hamiltonian, initial_costates, rollout
    from dfmt_cli.planning.collision_jit import _rollout

    rng = np.random.default_rng(5)
    n = system.n
    x0, x1 = rng.uniform(-1, 1, (2, 40, n))
    conns = steer(system, x0, x1, tau_max=4.0)
    lam0 = initial_costates(system, conns)
    H, taylor = _hamiltonian(system)
    for steps in (16, 37, 112):
        ref = rollout(system, conns, steps, lam0)
        for e in range(40):
            z0 = np.concatenate([x0[e], lam0[e], [1.0]])
            got = _rollout(z0, conns.tau[e], steps, n,
                           taylor if taylor is not None else np.zeros((0, 2 * n + 1)), H,
                           taylor is not None)
            scale = np.abs(ref[e]).max()
            assert np.abs(got - ref[e]).max() <= 1e-12 * scale
            assert np.array_equal(got[0], x0[e])

def test_compiled_point_tests_equal_numpy_with_many_boxes_balls_and_polygons():
    rng = np.random.default_rng(0)
    obstacles = []
    for k in range(150):  # enough for the grid index
        c = rng.uniform(0, 1, 2)
        if k % 3 == 0:
            obstacles.append(Box(c, c + rng.uniform(0.01, 0.05, 2)))
        elif k % 3 == 1:
            obstacles.append(Ball(c, float(rng.uniform(0.01, 0.04))))
        else:
            angle = np.sort(rng.uniform(0, 2 * np.pi, 5))
            radius = rng.uniform(0.01, 0.04)
            obstacles.append(Polygon(c + radius * np.stack([np.cos(angle), np.sin(angle)], 1)))
    obstacle_set = ObstacleSet(tuple(obstacles))
    points = rng.uniform(-0.1, 1.1, (40_000, 2))
    compiled = obstacle_set.points_hit(points)
    assert np.array_equal(compiled, obstacle_set._points_hit(points))
    assert 1000 < compiled.sum() < 39_000
