"""M_goal membership: the Euclidean ball (norm, not its square) and the closed box, every
coordinate, boundaries included."""

from __future__ import annotations

import numpy as np
import pytest

from dfmt_cli.world.problem import BallGoal, BoxGoal

from ..oracles import in_goal


def ball(center, radius):
    return BallGoal(np.asarray(center, float), float(radius))


@pytest.mark.parametrize("radius", [0.05, 0.5, 1.0, 3.0])
def test_a_ball_goal_holds_exactly_the_points_within_its_radius(radius):
    goal = ball([0.9, 0.9, 0.0, 0.0], radius)
    rng = np.random.default_rng(0)
    directions = rng.standard_normal((200, 4))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for factor, inside in ((0.0, True), (0.5, True), (0.999, True), (1.001, False),
                           (1.5, False), (np.sqrt(1 / radius) if radius < 1 else 2.0, False)):
        pts = goal.center + factor * radius * directions
        assert goal.contains(pts).tolist() == [inside] * 200, (factor, radius)


def test_a_squared_norm_would_accept_points_the_ball_does_not_hold():
    """The classic slip, ‖x − c‖² ≤ r: for r < 1 it accepts points up to √r away."""
    goal = ball([0.9, 0.9, 0.0, 0.0], 0.05)
    far = goal.center + np.array([0.15, 0.0, 0.0, 0.0])  # ‖·‖ = 0.15 > 0.05, ‖·‖² = 0.0225
    assert not goal.contains(far)[0]
    assert not in_goal({"center": goal.center.tolist(), "radius": 0.05}, far)


def test_the_ball_boundary_belongs_to_the_goal():
    goal = ball([0.0, 0.0], 0.5)
    assert goal.contains(np.array([[0.5, 0.0], [0.0, -0.5], [0.3, 0.4]])).all()
    assert not goal.contains(np.array([[np.nextafter(0.5, 1.0), 0.0]]))[0]


def test_a_box_goal_is_closed_and_checks_every_coordinate():
    lower, upper = np.array([0.1, 0.2, -0.3, 0.4]), np.array([0.5, 0.6, 0.3, 0.4])
    goal = BoxGoal(lower, upper)
    assert goal.contains(np.stack([lower, upper, 0.5 * (lower + upper)])).all()
    for i in range(4):  # one coordinate just outside either end: out, for each coordinate
        for end, step in ((lower, -np.inf), (upper, np.inf)):
            x = 0.5 * (lower + upper)
            x[i] = np.nextafter(end[i], step)
            assert not goal.contains(x)[0], (i, step)
            assert not in_goal({"lower": lower.tolist(), "upper": upper.tolist()}, x)


def test_goal_membership_agrees_with_the_oracle_on_random_points():
    rng = np.random.default_rng(1)
    b = ball([0.2, -0.1, 0.3], 0.4)
    box = BoxGoal(np.array([-0.2, -0.3, 0.0]), np.array([0.3, 0.1, 0.5]))
    pts = rng.uniform(-0.5, 0.6, (3000, 3))
    spec_b = {"center": b.center.tolist(), "radius": 0.4}
    spec_x = {"lower": box.lower.tolist(), "upper": box.upper.tolist()}
    assert b.contains(pts).tolist() == [in_goal(spec_b, p) for p in pts]
    assert box.contains(pts).tolist() == [in_goal(spec_x, p) for p in pts]
    assert min(b.contains(pts).sum(), box.contains(pts).sum()) > 150  # both sides are tested


def test_goal_membership_is_per_state_for_any_batch_shape():
    """(K, S, n) states, as a batch of sampled edges: one verdict per state, as for one row."""
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.3, 0.5, (5, 7, 3))
    for goal in (ball([0.2, -0.1, 0.3], 0.4),
                 BoxGoal(np.array([-0.2, -0.3, 0.0]), np.array([0.3, 0.1, 0.5]))):
        inside = goal.contains(pts)
        assert inside.shape == (5, 7)
        assert inside.tolist() == [goal.contains(row).tolist() for row in pts]
        assert 0 < inside.sum() < inside.size
