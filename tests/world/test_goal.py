"""M_goal membership: the Euclidean ball (norm, not its square) and the closed box, every
coordinate, boundaries included."""

from __future__ import annotations

import numpy as np
import pytest

from dfmt_cli.errors import DfmtError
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


def test_the_distance_to_a_goal_is_euclidean_in_the_full_state_and_zero_inside():
    """What a failed solve reports as the closest node's gap to the goal region."""
    b = ball([0.2, -0.1, 0.3], 0.4)
    direction = np.array([2.0, -1.0, 2.0]) / 3.0
    pts = np.array([b.center, b.center + 0.39 * direction, b.center + 0.4 * direction,
                    b.center + 1.4 * direction, b.center - 0.9 * direction])
    assert b.distance(pts) == pytest.approx([0.0, 0.0, 0.0, 1.0, 0.5], abs=1e-15)
    box = BoxGoal(np.array([-0.2, -0.3, 0.0]), np.array([0.3, 0.1, 0.5]))
    pts = np.array([[0.0, 0.0, 0.2],     # inside
                    [0.3, -0.3, 0.5],    # a corner
                    [-0.5, 0.0, 0.2],    # below the lower face of one coordinate
                    [0.0, 0.4, 0.2],     # above the upper face of another
                    [0.6, -0.7, 0.2],    # beyond an edge: both gaps
                    [-0.4, 0.3, -0.2]])  # beyond a corner: three gaps
    assert box.distance(pts) == pytest.approx(
        [0.0, 0.0, 0.3, 0.3, 0.5, np.sqrt(0.04 + 0.04 + 0.04)], abs=1e-15)
    # one distance per state, for any batch shape, as for one row
    batch = np.random.default_rng(3).uniform(-1.0, 1.0, (4, 6, 3))
    for goal in (b, box):
        assert goal.distance(batch).shape == (4, 6)
        assert goal.distance(batch).tolist() == [goal.distance(row).tolist() for row in batch]
        assert np.all((goal.distance(batch) == 0) == goal.contains(batch))


def test_goals_normalise_what_they_are_given_and_name_their_fields():
    b = BallGoal(center=[0, 1], radius=1)
    assert type(b.radius) is float and b.center.dtype == float and not b.center.flags.writeable
    box = BoxGoal(lower=[0, 0], upper=[1, 2])
    for corner in (box.lower, box.upper):
        assert isinstance(corner, np.ndarray) and corner.dtype == float
        assert not corner.flags.writeable
    assert box.representative.tolist() == [0.5, 1.0]
    for make, field, words in (
            (lambda: BallGoal([0, "a"], 1.0), "goal.center[1]", "must be a number"),
            (lambda: BoxGoal([0, "a"], [1, 1]), "goal.lower[1]", "must be a number"),
            (lambda: BoxGoal([0, 0], [1, "b"]), "goal.upper[1]", "must be a number"),
            (lambda: BoxGoal([0, 0], [1]), "goal.upper", "has 1 entries, goal.lower has 2")):
        with pytest.raises(DfmtError) as err:
            make()
        assert err.value.field == field and words in err.value.message
