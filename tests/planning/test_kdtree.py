"""The compiled k-d tree finds exactly the points of every ball, whatever the data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli.planning.kdtree import Forest, build, node_count, query


def brute(points, centre, r):
    return np.flatnonzero(((points - centre) ** 2).sum(axis=1) <= r * r)


def ball(forest, j, centre, r):
    m = forest.perm.shape[1]
    out = np.empty(m, dtype=np.int64)
    count = query(forest.tpoints[j], forest.perm[j], forest.mid[j], forest.half[j],
                  forest.start, forest.end, forest.left, np.atleast_2d(centre).astype(float),
                  np.atleast_1d(np.asarray(r, float) ** 2), np.empty(256, dtype=np.int64), out, 0)
    return np.sort(out[:count])


@pytest.mark.parametrize("m", [1, 5, 12, 13, 100, 1000, 5000])
@pytest.mark.parametrize("D", [2, 4, 10])
def test_ball_queries_equal_brute_force(m, D):
    rng = np.random.default_rng(m * 10 + D)
    pts = rng.standard_normal((2, m, D)) * rng.uniform(0.1, 3.0, D)  # anisotropic
    forest = Forest.build(pts)
    for j in range(2):
        for _ in range(20):
            centre = rng.standard_normal(D) * 2
            r = rng.uniform(0.0, 3.0)
            assert np.array_equal(ball(forest, j, centre, r), brute(pts[j], centre, r))


def test_every_point_is_in_exactly_one_leaf_and_the_tree_order_is_a_permutation():
    rng = np.random.default_rng(0)
    m, D = 777, 3
    # one coordinate below zero, one across it, one above: boxes started from 0 fail tightness
    pts = rng.uniform(-1.0, 1.0, size=(m, D)) + np.array([-3.0, 0.0, 3.0])
    nn = node_count(m)
    perm, tp = np.empty(m, np.int64), np.empty((D, m))
    mid, half = np.empty((nn, D)), np.empty((nn, D))
    start, end, left = (np.empty(nn, np.int64) for _ in range(3))
    build(pts, perm, tp, mid, half, start, end, left)
    assert np.array_equal(np.sort(perm), np.arange(m))
    assert np.array_equal(tp, pts[perm].T)
    leaves = np.flatnonzero(left < 0)
    covered = np.concatenate([np.arange(start[k], end[k]) for k in leaves])
    assert np.array_equal(np.sort(covered), np.arange(m))
    for k in range(nn):  # every node's box holds its points, and is their bounding box
        block = tp[:, start[k]:end[k]].T
        assert np.all(np.abs(block - mid[k]) <= half[k])
        a, b = block.min(axis=0), block.max(axis=0)
        assert np.array_equal(mid[k], 0.5 * (a + b))
        assert np.array_equal(half[k], np.maximum(b - mid[k], mid[k] - a))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(17, 600), D=st.sampled_from([1, 2, 4, 10]),
       levels=st.sampled_from([2, 5, 1000]))
def test_every_split_is_a_median_split_on_the_widest_coordinate(seed, m, D, levels):
    """Each inner node's children hold its lower and upper halves along its box's widest
    coordinate (what makes the boxes tight and the queries prune), ties included (few
    coordinate values)."""
    rng = np.random.default_rng(seed)
    pts = rng.integers(0, levels, (m, D)).astype(float) * rng.uniform(0.5, 2.0, D)
    nn = node_count(m)
    perm, tp = np.empty(m, np.int64), np.empty((D, m))
    mid, half = np.empty((nn, D)), np.empty((nn, D))
    start, end, left = (np.empty(nn, np.int64) for _ in range(3))
    build(pts, perm, tp, mid, half, start, end, left)
    for k in np.flatnonzero(left >= 0):
        lo, hi = pts[perm[start[k]:end[k]]], pts[perm[start[left[k]]:end[left[k]]]]
        up = pts[perm[start[left[k] + 1]:end[left[k] + 1]]]
        width = lo.max(axis=0) - lo.min(axis=0)
        d = int(np.argmax(width))  # the first of the widest, as the build picks it
        assert hi.shape[0] == lo.shape[0] // 2
        assert hi[:, d].max() <= up[:, d].min()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 400), dup=st.integers(1, 5))
def test_duplicates_and_ties_on_the_boundary(seed, m, dup):
    """Repeated points and points exactly on a ball's sphere (integer lattice) are found."""
    rng = np.random.default_rng(seed)
    base = rng.integers(-3, 4, (max(1, m // dup), 2)).astype(float)
    pts = np.repeat(base, dup, axis=0)[None]
    forest = Forest.build(pts)
    centre = rng.integers(-3, 4, 2).astype(float)
    r = float(rng.integers(0, 4))
    assert np.array_equal(ball(forest, 0, centre, r), brute(pts[0], centre, r))


def test_several_balls_in_one_traversal_find_their_union_once_each():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1, 1, (1, 3000, 4))
    forest = Forest.build(pts)
    centres = rng.uniform(-1, 1, (3, 4))
    radii = np.array([0.3, 0.5, 0.2])
    out = np.empty(3000, dtype=np.int64)
    count = query(forest.tpoints[0], forest.perm[0], forest.mid[0], forest.half[0],
                  forest.start, forest.end, forest.left, centres, radii ** 2,
                  np.empty(256, dtype=np.int64), out, 0)
    union = np.unique(np.concatenate([brute(pts[0], c, r) for c, r in zip(centres, radii,
                                                                            strict=True)]))
    assert count == union.size and np.array_equal(np.sort(out[:count]), union)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), Q=st.integers(2, 5), D=st.sampled_from([2, 3, 10]),
       spread=st.floats(0.0, 3.0))
def test_several_balls_on_a_lattice_find_their_union_in_tree_order(seed, Q, D, spread):
    """Several balls in one traversal lose nothing, not even a point exactly on a sphere, and
    their union comes in traversal order (right child first, a leaf's points in tree
    order)."""
    rng = np.random.default_rng(seed)
    pts = rng.integers(-4, 5, (1, 600, D)).astype(float)
    forest = Forest.build(pts)
    centres = np.round(rng.standard_normal((Q, D)) * spread)
    radii = rng.integers(0, 5, Q).astype(float)
    out = np.empty(600, dtype=np.int64)
    count = query(forest.tpoints[0], forest.perm[0], forest.mid[0], forest.half[0],
                  forest.start, forest.end, forest.left, centres, radii ** 2,
                  np.empty(256, dtype=np.int64), out, 0)
    inside = np.zeros(600, dtype=bool)
    for c, r in zip(centres, radii, strict=True):
        inside[brute(pts[0], c, r)] = True
    assert count == inside.sum()
    visited = np.concatenate([np.arange(forest.start[k], forest.end[k])
                              for k in _leaves_in_traversal_order(forest)])
    expected = forest.perm[0][visited][inside[forest.perm[0][visited]]]
    assert np.array_equal(out[:count], expected)


def _leaves_in_traversal_order(forest: Forest) -> list[int]:
    """The leaves in the order query visits them: a stack, the right child pushed last."""
    order, stack = [], [0]
    while stack:
        node = stack.pop()
        child = forest.left[node]
        if child < 0:
            order.append(node)
        else:
            stack += [child, child + 1]
    return order
