"""The state space M: a closed box, every coordinate with its own bounds."""

from __future__ import annotations

import numpy as np
import pytest

from dfmt_cli.world.problem import StateBounds

# every coordinate with bounds of its own, so a bound read from the wrong coordinate shows
LOWER = np.array([0.1, -0.2, -1.5, 0.3])
UPPER = np.array([0.9, 0.4, -0.5, 2.0])


def test_the_state_box_is_closed_and_checks_every_coordinate_against_its_own_bounds():
    bounds = StateBounds(LOWER, UPPER)
    centre = 0.5 * (LOWER + UPPER)
    assert bounds.contains(np.stack([LOWER, UPPER, centre])).tolist() == [True] * 3
    for i in range(4):
        for end, step in ((LOWER, -np.inf), (UPPER, np.inf)):
            x = centre.copy()
            x[i] = end[i]
            assert bounds.contains(x[None])[0], (i, "on the face")
            x[i] = np.nextafter(end[i], step)
            assert not bounds.contains(x[None])[0], (i, "just outside")


def test_state_box_membership_agrees_with_a_plain_comparison_for_any_batch_shape():
    bounds = StateBounds(LOWER, UPPER)
    pts = np.random.default_rng(0).uniform(LOWER - 0.1, UPPER + 0.1, (6, 50, 4))
    inside = bounds.contains(pts)
    assert inside.shape == (6, 50)
    assert inside.tolist() == np.all((pts >= LOWER) & (pts <= UPPER), axis=-1).tolist()
    assert 0 < inside.sum() < inside.size
    assert bounds.volume == pytest.approx(np.prod(UPPER - LOWER), rel=1e-15)

