"""A static k-d tree with ball queries, compiled: the spatial index behind the Near sets.

Built once per point set (median splits on the widest coordinate, leaves of at most `_LEAF`
points, the points copied in tree order and by coordinate, so a leaf's points lie together in
memory; node boxes as centre and half-width, so the distance to a box is branch-light);
queried from compiled loops, a few balls per traversal, so the candidate search of
neighbours_jit.py never returns to Python. A query reports every point within any of its
balls (‖p − c_q‖² ≤ r_q²), whatever the tree's shape, so the results do not depend on how the
tree was split (tests/planning/test_kdtree.py compares them with brute force). Trees of the
same number of points have the same shape, which lets several trees share one set of node
ranges (`Forest`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, kernel

_LEAF = 16  # measured on the maze's Near search: 8 … 48 within 10 %, 16 fastest


def node_count(m: int) -> int:
    """Nodes of a tree over m points (the same for every tree of m points)."""
    return int(_count(m))


@borrowing
def _count(m: int) -> int:
    if m <= _LEAF:
        return 1
    half = m // 2
    return 1 + _count(half) + _count(m - half)


@borrowing
def _select(perm: NDArray, key: NDArray, lo: int, hi: int, k: int) -> None:
    """Reorder perm[lo:hi] and key[lo:hi] alike (key[i], perm[i]'s value) so that key[k] is
    the k-th smallest, every key before it ≤ it and every key after it ≥ it (quickselect,
    median of three, on `_partition`)."""
    while hi - lo > 1:
        mid = (lo + hi - 1) // 2
        a, b, c = key[lo], key[mid], key[hi - 1]
        pivot = max(min(a, b), min(max(a, b), c))
        split = _partition(perm, key, lo, hi, pivot, False)
        if k < split:
            hi = split
            continue
        if split == lo:  # no key below the pivot: set the pivot's equals apart, so lo advances
            split = _partition(perm, key, lo, hi, pivot, True)
            if k < split:
                return  # key[k] equals the pivot, as do all before it
        lo = split


@borrowing
def _partition(perm: NDArray, key: NDArray, lo: int, hi: int, pivot: float,
               inclusive: bool) -> int:
    """Move the entries of [lo, hi) with key < pivot (≤ if inclusive) to its front, in place;
    returns where the others begin. Without a branch on the keys (Lomuto's scheme, each entry
    swapped with the front's end, which advances by the comparison's 0 or 1): Hoare's scheme
    mispredicted about half its comparisons on random keys, and a tree's selections took 2.8×
    as long (70 % of the maze's tree builds)."""
    i = lo
    for j in range(lo, hi):
        v = key[j]
        p = perm[j]
        key[j] = key[i]
        perm[j] = perm[i]
        key[i] = v
        perm[i] = p
        i += (v <= pivot) if inclusive else (v < pivot)
    return i


@kernel
def build(points: NDArray, perm: NDArray, tpoints: NDArray, mid: NDArray, half: NDArray,
          start: NDArray, end: NDArray, left: NDArray) -> None:
    """Fill one tree's arrays for `points` (m, D): perm (m,) tree order → point index,
    tpoints (D, m) the points by coordinate in tree order, node boxes mid ± half (nn, D),
    node ranges [start, end) and the left child (the right one is left + 1; −1 for leaves)."""
    m, D = points.shape
    for i in range(m):
        perm[i] = i
    column = np.empty(m)
    lo = np.empty(D)
    hi = np.empty(D)
    stack = np.empty((64, 3), dtype=np.int64)  # node, first, stop
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, 0, m
    top = 1
    free = 1
    while top:
        top -= 1
        node, first, stop = stack[top, 0], stack[top, 1], stack[top, 2]
        start[node], end[node] = first, stop
        # a point's row at a time, every coordinate's bounds beside each other: D independent
        # min/max chains that vectorise, where a coordinate at a time waited on each min
        lo[:] = math.inf
        hi[:] = -math.inf
        for i in range(first, stop):
            row = perm[i]
            for d in range(D):
                v = points[row, d]
                lo[d] = min(lo[d], v)
                hi[d] = max(hi[d], v)
        for d in range(D):
            a, b = lo[d], hi[d]
            mid[node, d] = 0.5 * (a + b)
            # rounded up, so the box always holds its points
            half[node, d] = max(b - mid[node, d], mid[node, d] - a)
        if stop - first <= _LEAF:
            left[node] = -1
            continue
        widest = 0
        for d in range(1, D):
            if hi[d] - lo[d] > hi[widest] - lo[widest]:
                widest = d
        for i in range(first, stop):
            column[i] = points[perm[i], widest]
        middle = first + (stop - first) // 2
        _select(perm, column, first, stop, middle)
        left[node] = free
        stack[top, 0], stack[top, 1], stack[top, 2] = free, first, middle
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2] = free + 1, middle, stop
        top += 2
        free += 2
    for d in range(D):
        for i in range(m):
            tpoints[d, i] = points[perm[i], d]


@borrowing
def _near(mid: NDArray, half: NDArray, node: int, centres: NDArray, r2: NDArray) -> bool:
    """Whether some ball (centres[q], √r2[q]) meets the node's box."""
    Q, D = centres.shape
    for q in range(Q):  # the squared distance from a centre to the node's box
        gap = 0.0
        for d in range(D):
            t = abs(centres[q, d] - mid[node, d]) - half[node, d]
            if t > 0.0:
                gap += t * t
        if gap <= r2[q]:
            return True
    return False


@kernel
def query(tpoints: NDArray, perm: NDArray, mid: NDArray, half: NDArray, start: NDArray,
          end: NDArray, left: NDArray, centres: NDArray, r2: NDArray, stack: NDArray,
          out: NDArray, count: int) -> int:
    """Append to out[count:] the index of every point within √r2[q] of some centres[q]
    (centres (Q, D)), each once; returns the new count (out must have room for all points;
    stack, scratch of depth + 2 entries).

    Children are tested before they are pushed (a rejected node costs no stack round trip:
    8 % less time than pushing every child, on the maze's Near search, N = 6000), and a leaf's
    points are tested against every ball and appended without a branch (the hit added as 0
    or 1: a branch on it mispredicted; 5 % less time than trying each point's balls until one
    held it, and than carrying with each node the balls that meet it), for the same points in
    the same order (right child first, a leaf's points in tree order)."""
    Q, D = centres.shape
    if not _near(mid, half, 0, centres, r2):
        return count
    stack[0] = 0
    top = 1
    while top:
        top -= 1
        node = stack[top]
        child = left[node]
        if child >= 0:
            if _near(mid, half, child, centres, r2):
                stack[top] = child
                top += 1
            if _near(mid, half, child + 1, centres, r2):
                stack[top] = child + 1
                top += 1
            continue
        for i in range(start[node], end[node]):
            inside = False
            for q in range(Q):
                gap = 0.0
                for d in range(D):
                    u = tpoints[d, i] - centres[q, d]
                    gap += u * u
                inside |= gap <= r2[q]
            out[count] = perm[i]  # out has room: count never passes the points tested
            count += inside
    return count


@dataclass(frozen=True)
class Forest:
    """J trees over J transformations of the same m points (one per time slice of the Near
    search): one shape, J sets of bounds, orders and ordered points."""

    tpoints: NDArray  # (J, D, m)
    perm: NDArray  # (J, m)
    mid: NDArray  # (J, nn, D)
    half: NDArray  # (J, nn, D)
    start: NDArray  # (nn,)
    end: NDArray  # (nn,)
    left: NDArray  # (nn,)

    @classmethod
    def build(cls, points: NDArray) -> Forest:
        """points (J, m, D): the J transformed copies of the point set."""
        J, m, D = points.shape
        nn = node_count(m)
        tpoints = np.empty((J, D, m))
        perm = np.empty((J, m), dtype=np.int64)
        mid, half = np.empty((J, nn, D)), np.empty((J, nn, D))
        start, end = np.empty(nn, dtype=np.int64), np.empty(nn, dtype=np.int64)
        left = np.empty(nn, dtype=np.int64)
        from ..threads import map_blocks

        def one(j: int) -> None:
            # the node ranges depend on m alone: tree 0 keeps them, the others fill their own
            ranges = (start, end, left) if j == 0 else tuple(np.empty_like(a) for a in
                                                             (start, end, left))
            build(np.ascontiguousarray(points[j]), perm[j], tpoints[j], mid[j], half[j], *ranges)

        map_blocks(one, range(J))  # independent trees, compiled without the GIL
        return cls(tpoints, perm, mid, half, start, end, left)
