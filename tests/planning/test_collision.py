"""CollisionFree checks the whole connection: resolution, all state bounds, obstacles."""

from __future__ import annotations

import time

import numpy as np
import shapely

from dfmt_cli import presets, steer
from dfmt_cli.planning.collision import CollisionChecker
from dfmt_cli.world.geometry import Box
from dfmt_cli.world.problem import StateBounds, Workspace

DI = presets.double_integrator(dim=2)
BOUNDS = StateBounds(np.array([0, 0, -1, -1.0]), np.array([1, 1, 1, 1.0]))


def checker(obstacles=(), resolution=0.005):
    return CollisionChecker(DI, BOUNDS, Workspace((0, 1), tuple(obstacles)), resolution)


def test_consecutive_samples_are_closer_than_the_resolution():
    ch = checker(resolution=0.002)
    rng = np.random.default_rng(0)
    x0 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (20, 4))
    x1 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (20, 4))
    conns = steer(DI, x0, x1)
    states, steps = ch.sample_edges(conns)
    assert states.shape == (20, steps.max() + 1, 4)  # (P, S + 1, n)
    for i in range(20):
        pos = states[i, : steps[i] + 1, :2]
        assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() < 0.002
        assert np.allclose(states[i, steps[i]], x1[i], atol=1e-9)
        assert np.allclose(states[i, steps[i]:], x1[i], atol=1e-9)  # then x(τ) to the end
    # a finer resolution on request (the end-to-end verification samples ten times finer)
    fine, fine_steps = ch.sample_edges(conns, resolution=0.0005)
    for i in range(20):
        pos = fine[i, : fine_steps[i] + 1, :2]
        assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() < 0.0005
        assert np.allclose(fine[i, fine_steps[i]], x1[i], atol=1e-9)


def test_a_state_is_valid_only_inside_the_bounds_and_outside_every_obstacle():
    box = Box(np.array([0.4, 0.4]), np.array([0.6, 0.6]))
    states = np.array([[0.2, 0.2, 0.0, 0.0],    # free
                       [0.5, 0.5, 0.0, 0.0],    # inside the box
                       [0.6, 0.45, 0.0, 0.0],   # on its face
                       [0.2, 0.2, 1.5, 0.0],    # too fast
                       [1.2, 0.2, 0.0, 0.0],    # outside the workspace
                       [0.5, 0.5, 0.0, -2.0]])  # in the box and too fast
    assert checker([box]).states_valid(states).tolist() == [True] + [False] * 5


def test_an_edges_samples_do_not_depend_on_the_other_edges_it_is_sampled_with():
    """The same bits alone or in any batch (what lets planners check edges speculatively), and
    the resolution holds for every edge, also those that cross an obstacle."""
    wall = Box(np.array([0.45, 0.0]), np.array([0.55, 0.6]))
    rng = np.random.default_rng(5)
    x0 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (30, 4)) * [1, 1, 0.5, 0.5]
    x1 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (30, 4)) * [1, 1, 0.5, 0.5]
    conns = steer(DI, x0, x1)
    ch = checker([wall], resolution=0.01)
    states, steps = ch.sample_edges(conns)
    assert len(set(steps.tolist())) > 5  # edges of many lengths share the batch
    assert 3 < (~ch.edges_free(conns)).sum() < 27  # some of them cross the wall
    for i in range(30):
        alone, alone_steps = ch.sample_edges(conns.subset(slice(i, i + 1)))
        assert alone_steps[0] == steps[i]
        assert np.array_equal(alone[0, : steps[i] + 1], states[i, : steps[i] + 1])
        gaps = np.linalg.norm(np.diff(states[i, : steps[i] + 1, :2], axis=0), axis=1)
        assert gaps.max() < 0.01


def test_an_edge_through_a_wall_collides_although_both_ends_are_free():
    wall = Box(np.array([0.45, 0.0]), np.array([0.55, 1.0]))
    ch = checker([wall])
    conns = steer(DI, [[0.2, 0.5, 0, 0]], [[0.8, 0.5, 0, 0]])
    assert not ch.edges_free(conns)[0]
    assert ch.states_valid(np.array([[0.2, 0.5, 0, 0], [0.8, 0.5, 0, 0]])).all()


def test_a_thin_wall_between_coarse_samples_is_still_found():
    wall = Box(np.array([0.5, 0.0]), np.array([0.5005, 1.0]))  # thinner than the resolution
    conns = steer(DI, [[0.1, 0.5, 0, 0]], [[0.9, 0.5, 0, 0]])
    assert not checker([wall], resolution=0.01).edges_free(conns)[0]


def test_velocity_limits_are_checked_along_the_edge_not_only_at_its_ends():
    # Both ends at rest, far apart and quick: the middle of the edge is faster than |v| ≤ 1.
    conns = steer(DI, [[0.0, 0.5, 0, 0]], [[1.0, 0.5, 0, 0]], tau=0.8)
    ch = checker()
    assert not ch.edges_free(conns)[0]
    slow = steer(DI, [[0.0, 0.5, 0, 0]], [[1.0, 0.5, 0, 0]], tau=3.0)
    assert ch.edges_free(slow)[0]


def test_position_bounds_are_checked_along_the_edge():
    # Start moving out of the box fast: the trajectory leaves [0, 1] before coming back.
    conns = steer(DI, [[0.05, 0.5, -1.0, 0]], [[0.3, 0.5, 0, 0]], tau=1.0)
    assert not checker().edges_free(conns)[0]


def test_touching_an_obstacle_counts_as_collision():
    box = Box(np.array([0.4, 0.6]), np.array([0.6, 0.8]))
    # a straight constant-velocity edge along y = 0.6 touches the box's bottom face
    conns = steer(DI, [[0.1, 0.6, 0.5, 0]], [[0.9, 0.6, 0.5, 0]], tau=1.6)
    assert not checker([box]).edges_free(conns)[0]
    below = steer(DI, [[0.1, 0.59, 0.5, 0]], [[0.9, 0.59, 0.5, 0]], tau=1.6)
    assert checker([box]).edges_free(below)[0]


def test_an_empty_batch_of_connections_is_checked_and_sampled_as_empty():
    wall = Box(np.array([0.45, 0.0]), np.array([0.55, 1.0]))
    none = steer(DI, np.zeros((0, 4)), np.zeros((0, 4)))
    ch = checker([wall])
    assert ch.edges_free(none).shape == (0,)
    states, steps = ch.sample_edges(none)
    assert states.shape == (0, 1, 4) and steps.shape == (0,)  # (P, S + 1, n), S = 0 steps


def test_without_control_bounds_every_edge_is_within_them_in_both_forms():
    conns = steer(DI, np.full((5, 4), 0.2), np.full((5, 4), 0.6))
    ch = checker()
    lam0 = np.zeros((5, 4))  # no bounds: the costates are not even looked at
    for within in (ch.control_verdicts(lam0, conns.tau),
                   ch.control_verdicts_numpy(lam0, conns.tau)):
        assert within.dtype == bool and within.tolist() == [True] * 5  # a mask, ~ applies
    assert ch.stats.control_rejected == 0


def test_counts_are_kept():
    ch = checker([Box(np.array([0.0, 0.0]), np.array([0.1, 0.1]))])
    conns = steer(DI, np.full((3, 4), 0.5), np.full((3, 4), 0.55) * [1, 1, 0, 0])
    _, steps = ch.sample_edges(conns)
    t0 = time.perf_counter()
    ch.edges_free(conns)
    wall = time.perf_counter() - t0
    assert 0 < ch.stats.seconds <= wall  # the time spent inside the checker
    first = ch.stats.seconds
    ch.edges_free(conns.subset(slice(0, 0)))
    assert first <= ch.stats.seconds <= time.perf_counter() - t0
    # three identical free edges: each one's segments at the collision sampling are tested once
    assert steps[0] == steps[1] == steps[2] > 16
    assert ch.stats.edges_checked == 3 and ch.stats.segments_checked == 3 * steps[0]
    # the counts add up over calls (a solve's counts are the sum over its check calls)
    ch.edges_free(conns.subset(slice(0, 2)))
    assert ch.stats.edges_checked == 5 and ch.stats.segments_checked == 5 * steps[0]
    # and so do the rejections: an edge through the box, twice
    through = steer(DI, [[0.05, 0.3, 0.0, 0.0]], [[0.05, 0.0, 0.0, 0.0]], tau=1.0)
    assert not ch.edges_free(through)[0] and not ch.edges_free(through)[0]
    assert ch.stats.collision_rejected == 2 and ch.stats.control_rejected == 0


def test_a_coarse_resolution_still_rejects_an_edge_through_a_small_obstacle():
    # At resolution 1 the 16-step sampling already suffices; the edge's closed segments still
    # find the small box around its midpoint.
    box = Box(np.array([0.495, 0.495]), np.array([0.505, 0.505]))
    conns = steer(DI, [[0.1, 0.5, 0.5, 0]], [[0.9, 0.5, 0.5, 0]], tau=1.6)
    assert not checker([box], resolution=1.0).edges_free(conns)[0]
    assert checker(resolution=1.0).edges_free(conns)[0]


def test_verdicts_do_not_depend_on_the_other_edges_of_a_call():
    boxes = [Box(np.array([0.3, 0.0]), np.array([0.35, 0.7])),
             Box(np.array([0.6, 0.3]), np.array([0.65, 1.0]))]
    rng = np.random.default_rng(3)
    x0 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (80, 4)) * [1, 1, 0.3, 0.3]
    x1 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (80, 4)) * [1, 1, 0.3, 0.3]
    conns = steer(DI, x0, x1)
    ch = checker(boxes, resolution=0.01)
    together = ch.edges_free(conns)
    assert together.dtype == bool  # a mask: conns.subset(together) are the free edges
    assert 5 < together.sum() < 75  # a mix of free and colliding edges
    alone = [ch.edges_free(conns.subset(slice(i, i + 1)))[0] for i in range(80)]
    assert together.tolist() == alone


def test_an_obstacle_only_the_last_segment_of_an_edge_crosses_is_found():
    """A thin wall across the final polyline segment, between the last two samples: no sample
    lies in it, only the segment test of the edge's end can see it."""
    conns = steer(DI, [[0.1, 0.5, 0.5, 0]], [[0.9, 0.5, 0.5, 0]], tau=1.6)  # x = 0.1 + 0.5 t
    free_checker = checker(resolution=0.06)
    states, steps = free_checker.sample_edges(conns)
    last, before = states[0, steps[0], :2], states[0, steps[0] - 1, :2]
    mid = 0.5 * (last + before)
    gap = float(np.linalg.norm(last - before))
    wall = Box(np.array([mid[0] - 0.05 * gap, 0.0]), np.array([mid[0] + 0.05 * gap, 1.0]))
    assert not checker([wall]).workspace.in_collision(states[0, : steps[0] + 1]).any()
    assert free_checker.edges_free(conns)[0]
    assert not checker([wall], resolution=0.06).edges_free(conns)[0]
    # and the first segment likewise
    first = 0.5 * (states[0, 0, :2] + states[0, 1, :2])
    wall0 = Box(np.array([first[0] - 0.05 * gap, 0.0]), np.array([first[0] + 0.05 * gap, 1.0]))
    assert not checker([wall0], resolution=0.06).edges_free(conns)[0]


def test_verdicts_agree_with_a_dense_independent_check_of_the_true_trajectory():
    """Random edges against random thin walls: whenever the true trajectory (integrated by
    solve_ivp, tested with shapely) meets a wall, the checker rejects the edge; whenever it
    clears every wall and M by a margin, the checker accepts it."""
    from ..oracles import integrate_segment

    rng = np.random.default_rng(11)
    walls = [Box(np.array([x, y]), np.array([x + 0.004, y + 0.4]))
             for x, y in rng.uniform(0.1, 0.55, (6, 2))]
    shapes = [shapely.box(w.lower[0], w.lower[1], w.upper[0], w.upper[1]) for w in walls]
    ch = checker(walls, resolution=0.02)
    x0 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (150, 4)) * [1, 1, 0.4, 0.4]
    x1 = rng.uniform(BOUNDS.lower, BOUNDS.upper, (150, 4)) * [1, 1, 0.4, 0.4]
    conns = steer(DI, x0, x1)
    verdict = ch.edges_free(conns)
    decided = {True: 0, False: 0}
    for i in range(150):
        states, _ = integrate_segment(DI.A, DI.B, DI.c, DI.R, x0[i], x1[i], conns.tau[i])
        x = states(np.linspace(0, conns.tau[i], 4000))
        line = shapely.LineString(x[:, :2])
        clearance = min(line.distance(s) for s in shapes)
        margin = min((x - BOUNDS.lower).min(), (BOUNDS.upper - x).min())
        if clearance == 0.0 or margin < 0:
            assert not verdict[i], i
            decided[False] += 1
        elif clearance > 1e-3 and margin > 1e-3:
            assert verdict[i], i
            decided[True] += 1
    assert decided[True] > 20 and decided[False] > 20
