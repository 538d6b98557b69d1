"""Obstacles in position space and their vectorised predicates.

Obstacles are closed sets: touching one counts as collision. Boxes and balls (circles in 2-D,
spheres in 3-D) are tested with numpy in any dimension, each inflated by a relative 1e-12 so
that rounding can never turn a touching point or segment into a free one; polygons (2-D) with
shapely 2's vectorised predicates on an STRtree. Every predicate takes arrays of points or
segments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .obstacles_jit import CompiledObstacles

_TOUCH = 1e-12
_GRID_FROM = 64  # obstacles: from here point tests use the compiled grid index
_PAIRS_PER_CHUNK = 1_000_000  # (point, obstacle) pairs per numpy intermediate: ~8–24 MB


@dataclass(frozen=True, eq=False)
class Box:
    """Axis-aligned box [lower, upper] in position space (1, 2 or 3 dimensions).

    Parameters
    ----------
    lower, upper : array_like, (d,)
        Opposite corners (``Workspace`` checks lower < upper and converts lists).

    Examples
    --------
    >>> Box(lower=[0.4, 0.0], upper=[0.6, 0.5]).lower
    [0.4, 0.0]
    """

    lower: NDArray
    upper: NDArray

    @property
    def dim(self) -> int:
        return self.lower.size


@dataclass(frozen=True, eq=False)
class Ball:
    """Closed interval (1-D), disc (2-D) or ball (3-D) in position space.

    Parameters
    ----------
    center : array_like, (d,)
    radius : float
        Positive (``Workspace`` checks it).

    Examples
    --------
    >>> Ball(center=[0.5, 0.8], radius=0.05).radius
    0.05
    """

    center: NDArray
    radius: float

    @property
    def dim(self) -> int:
        return self.center.size


@dataclass(frozen=True, eq=False)
class Polygon:
    """Closed simple polygon in the plane (vertices in order; the last joins the first).

    Parameters
    ----------
    vertices : array_like, (k, 2)
        At least 3, in order around the boundary (``Workspace`` checks simplicity and area).

    Examples
    --------
    >>> Polygon(vertices=[[0.7, 0.1], [0.9, 0.1], [0.8, 0.25]]).shape.area > 0
    True
    """

    vertices: NDArray  # (k, 2)
    shape: shapely.Polygon = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "shape", shapely.Polygon(self.vertices))

    @property
    def dim(self) -> int:
        return 2


Obstacle = Box | Ball | Polygon


def inflated(obstacle: Obstacle, margin: float) -> Obstacle:
    """A closed set containing every point within `margin` of `obstacle`: a box grown by the
    margin on every side, a ball's radius grown by it, a polygon offset outwards with mitred
    corners (the mitre, or its clip at 5 margins, lies outside the round offset)."""
    if isinstance(obstacle, Box):
        return Box(obstacle.lower - margin, obstacle.upper + margin)
    if isinstance(obstacle, Ball):
        return Ball(obstacle.center, obstacle.radius + margin)
    grown = obstacle.shape.buffer(margin, join_style="mitre", mitre_limit=5.0)
    return Polygon(np.asarray(grown.exterior.coords)[:-1])


def _boxes(obstacles: tuple[Obstacle, ...]) -> tuple[NDArray, NDArray]:
    boxes = [o for o in obstacles if isinstance(o, Box)]
    d = obstacles[0].dim if obstacles else 0
    if not boxes:
        return np.zeros((0, d)), np.zeros((0, d))
    return np.stack([b.lower for b in boxes]), np.stack([b.upper for b in boxes])


def _balls(obstacles: tuple[Obstacle, ...]) -> tuple[NDArray, NDArray]:
    balls = [o for o in obstacles if isinstance(o, Ball)]
    d = obstacles[0].dim if obstacles else 0
    if not balls:
        return np.zeros((0, d)), np.zeros(0)
    return np.stack([b.center for b in balls]), np.array([b.radius for b in balls])


class ObstacleSet:
    """All obstacles of a workspace, with batched point and segment tests."""

    def __init__(self, obstacles: tuple[Obstacle, ...]):
        self.obstacles = obstacles
        lo, hi = _boxes(obstacles)
        pad = _TOUCH * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        self.box_lo, self.box_hi = lo - pad, hi + pad
        self.ball_c, r = _balls(obstacles)
        self.ball_r = r * (1.0 + _TOUCH) + _TOUCH * np.abs(self.ball_c).max(axis=1, initial=1.0)
        polys = [o.shape for o in obstacles if isinstance(o, Polygon)]
        self.polygons = np.array(polys, dtype=object)
        self.tree = shapely.STRtree(self.polygons) if polys else None

    def __len__(self) -> int:
        return len(self.obstacles)

    @cached_property
    def compiled(self) -> CompiledObstacles:
        """The obstacles as the compiled kernels take them, with a grid index
        (obstacles_jit)."""
        from .obstacles_jit import compile_obstacles

        d = self.obstacles[0].dim if self.obstacles else 2
        return compile_obstacles(self.box_lo, self.box_hi, self.ball_c, self.ball_r,
                                 [o.vertices for o in self.obstacles if isinstance(o, Polygon)],
                                 d, _TOUCH)

    def points_hit(self, points: NDArray) -> NDArray:
        """Whether each point (P, d) lies in (or on) an obstacle. Many obstacles go through the
        compiled grid index; a few through numpy (and shapely for polygons), in chunks of
        points so that the (points × obstacles) intermediates stay bounded."""
        if len(self) > _GRID_FROM and points.shape[0]:
            from .obstacles_jit import points_hit

            out = np.empty(points.shape[0], dtype=np.bool_)
            points_hit(np.ascontiguousarray(points, dtype=float), *self.compiled.arrays(), out)
            return out
        hit = np.zeros(points.shape[0], dtype=bool)
        chunk = max(1, _PAIRS_PER_CHUNK // max(len(self), 1))
        for start in range(0, points.shape[0], chunk):
            hit[start:start + chunk] = self._points_hit(points[start:start + chunk])
        return hit

    def _points_hit(self, points: NDArray) -> NDArray:
        hit = np.zeros(points.shape[0], dtype=bool)
        if points.shape[0] == 0:
            return hit
        if self.box_lo.shape[0]:
            hit |= _in_boxes(points, points, self.box_lo, self.box_hi).any(axis=1)
        if self.ball_r.size:
            d2 = ((points[:, None, :] - self.ball_c[None]) ** 2).sum(axis=2)
            hit |= (d2 <= self.ball_r[None] ** 2).any(axis=1)
        if self.tree is not None:
            idx, _ = self.tree.query(shapely.points(points[:, :2]), predicate="intersects")
            hit[idx] = True
        return hit

    def segments_hit(self, p0: NDArray, p1: NDArray) -> NDArray:
        """Whether each closed segment p0[i]–p1[i] (S, d) meets an obstacle (in chunks, as
        `points_hit`)."""
        hit = np.zeros(p0.shape[0], dtype=bool)
        chunk = max(1, _PAIRS_PER_CHUNK // max(len(self), 1))
        for start in range(0, p0.shape[0], chunk):
            hit[start:start + chunk] = self._segments_hit(p0[start:start + chunk],
                                                          p1[start:start + chunk])
        return hit

    def _segments_hit(self, p0: NDArray, p1: NDArray) -> NDArray:
        S = p0.shape[0]
        hit = np.zeros(S, dtype=bool)
        if S == 0:
            return hit
        d = p1 - p0
        if self.box_lo.shape[0]:
            hit |= _segments_hit_boxes(p0, d, self.box_lo, self.box_hi)
        if self.ball_r.size:
            hit |= _segments_hit_balls(p0, d, self.ball_c, self.ball_r)
        if self.tree is not None:
            lines = shapely.linestrings(np.stack([p0[:, :2], p1[:, :2]], axis=1))
            idx, _ = self.tree.query(lines, predicate="intersects")
            hit[idx] = True
        return hit


def _in_boxes(upper: NDArray, lower: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """(K, B): the box [lower_k, upper_k] meets the closed box [lo_b, hi_b] (a point when
    lower = upper), coordinate by coordinate (faster than all() over a short axis)."""
    meet = (upper[:, :1] >= lo[:, 0]) & (lower[:, :1] <= hi[:, 0])
    for i in range(1, lo.shape[1]):
        meet &= (upper[:, i:i + 1] >= lo[:, i]) & (lower[:, i:i + 1] <= hi[:, i])
    return meet


def _segments_hit_boxes(p0: NDArray, d: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """Slab test: the segment p0 + t d, t ∈ [0, 1], meets the closed box [lo, hi].

    Only (segment, box) pairs whose bounding boxes overlap reach the slab test.
    """
    p1 = p0 + d
    seg, box = np.nonzero(_in_boxes(np.maximum(p0, p1), np.minimum(p0, p1), lo, hi))
    hit = np.zeros(p0.shape[0], dtype=bool)
    if seg.size:
        hit[seg[_slab(p0[seg], d[seg], lo[box], hi[box])]] = True
    return hit


def _slab(p: NDArray, v: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """Row-wise slab test of segments p + t v against boxes [lo, hi] (all (K, d))."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - p) / v
        t2 = (hi - p) / v
    parallel = v == 0.0
    inside_slab = (p >= lo) & (p <= hi)
    t_enter = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
    t_exit = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
    t_in = np.maximum(t_enter.max(axis=1), 0.0)
    t_out = np.minimum(t_exit.min(axis=1), 1.0)
    return t_in <= t_out


def _segments_hit_balls(p0: NDArray, d: NDArray, centers: NDArray, radii: NDArray) -> NDArray:
    """The closest point of each segment to each centre is within the radius."""
    w = centers[None] - p0[:, None, :]  # (S, B, d)
    dd = (d * d).sum(axis=1)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, (w * d[:, None, :]).sum(axis=2) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = p0[:, None, :] + t[:, :, None] * d[:, None, :]
    d2 = ((closest - centers[None]) ** 2).sum(axis=2)
    return (d2 <= radii[None] ** 2).any(axis=1)
