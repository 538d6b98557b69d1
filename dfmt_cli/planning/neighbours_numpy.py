"""The numpy forms of the compiled Near candidate searches (neighbours.py), with scipy's
cKDTree: the test oracles of neighbours_jit.py (tests/planning/test_kernels.py compares them).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..dynamics.batched import rows_matmul
from ..dynamics.propagation import free_motion_bound
from ..dynamics.steering import FixedTauMap
from ..dynamics.system import System
from . import time_slices
from .time_slices import SLACK

_BITMAP_BYTES = 64_000_000


def _ball_pairs(centres: NDArray, radius: NDArray | float, tree) -> tuple[NDArray, NDArray]:
    """(i, j) with ‖centres[i] − tree point j‖ ≤ radius[i] (inflated by the rounding slack),
    with scipy's cKDTree (the numpy forms' index)."""
    from scipy.spatial import cKDTree

    radius = np.asarray(radius, dtype=float) * (1 + SLACK) + SLACK
    found = cKDTree(centres).sparse_distance_matrix(tree, float(radius.max()),
                                                    output_type="ndarray")
    i = found["i"].astype(np.int64)
    keep = found["v"] <= (radius[i] if radius.ndim else radius)
    return i[keep], found["j"][keep].astype(np.int64)


def candidates_fixed_numpy(system: System, sources: NDArray, targets: NDArray, r: float,
                           tau: float) -> tuple[NDArray, NDArray]:
    """All pairs within the exact fixed-τ ball (inflated by rounding slack): the numpy form of
    the compiled candidates of `near_forward`, its test oracle."""
    from scipy.spatial import cKDTree

    if r <= tau:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    fmap = FixedTauMap.build(system, tau)
    return _ball_pairs(fmap.source(sources), math.sqrt(r - tau), cKDTree(fmap.target(targets)))


def candidates_optimal_numpy(system: System, sources: NDArray, targets: NDArray, r: float
                             ) -> tuple[NDArray, NDArray]:
    """A superset of all pairs with c*(x, y) < r: the union over time slices (module doc),
    with scipy's cKDTree: the numpy form of the compiled candidates, its test oracle.

    Duplicates across slices are merged with a (block × targets) bitmap, which is far cheaper
    than sorting the raw candidate lists.
    """
    from scipy.spatial import cKDTree

    slices = time_slices.slices(system, r, (sources, targets))
    trees = [cKDTree(rows_matmul(targets, sl.W.T)) for sl in slices]
    T = targets.shape[0]
    block = max(1, _BITMAP_BYTES // max(T, 1))
    out_src, out_dst = [], []
    for start in range(0, sources.shape[0], block):
        xs = sources[start:start + block]
        z = rows_matmul(xs, system.A.T) + system.c  # x̄'(0) = A x + c
        seen = np.zeros((xs.shape[0], T), dtype=bool)
        for sl, tree in zip(slices, trees, strict=True):
            base = math.sqrt(r - sl.a)
            for WPhi, Wk in zip(sl.WPhi, sl.Wk, strict=True):
                centres = rows_matmul(xs, WPhi.T) + Wk
                radius = base + free_motion_bound(system, WPhi, z, sl.half_width)
                i, j = _ball_pairs(centres, radius, tree)
                seen[i, j] = True
        i, j = np.nonzero(seen)
        out_src.append(i + start)
        out_dst.append(j)
    return np.concatenate(out_src), np.concatenate(out_dst)
