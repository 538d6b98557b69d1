"""Compiled point and segment tests against the obstacles, with a uniform grid as index.

The same predicates as geometry.ObstacleSet (its numpy form, the test oracle): closed sets,
boxes and balls inflated by a relative 1e-12 so that rounding never turns a touching point or
segment into a free one, and 2-D polygons tested as "an endpoint inside, or the segment within
that tolerance of an edge" (shapely's exact `intersects` in the numpy form; the two differ only
within 1e-12 of touching, where the compiled form is the more conservative). A uniform grid
over the workspace lists the obstacles whose inflated bounding box meets each cell, so a short
segment is tested against the few obstacles near it and memory stays linear in their number,
however many there are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, kernel

BOX, BALL, POLYGON = 0, 1, 2
_GRID_MIN_OBSTACLES = 16  # below this every query simply tests every obstacle
_MAX_CELLS = 1 << 20


@dataclass(frozen=True)
class CompiledObstacles:
    """The obstacles as arrays, with the grid index (see the module docstring)."""

    box_lo: NDArray  # (B, d), inflated
    box_hi: NDArray
    ball_c: NDArray  # (C, d)
    ball_r: NDArray  # (C,), inflated
    poly_xy: NDArray  # (V, 2): the vertices of all polygons, in order
    poly_start: NDArray  # (P+1,): polygon k has vertices poly_start[k] … poly_start[k+1]−1
    poly_tol: NDArray  # (P,): the touching tolerance of each polygon
    kind: NDArray  # (O,): BOX, BALL or POLYGON, the obstacles of the grid lists
    index: NDArray  # (O,): its index among the obstacles of its kind
    origin: NDArray  # (d,) grid origin
    cell: NDArray  # (d,) cell sizes
    shape: NDArray  # (d,) cells per axis
    cell_start: NDArray  # (cells+1,) CSR over cells
    cell_items: NDArray  # obstacle numbers (into kind/index)

    @property
    def count(self) -> int:
        return int(self.kind.size)

    def arrays(self) -> tuple[NDArray, ...]:
        """The arrays in the order the kernels take them."""
        return (self.box_lo, self.box_hi, self.ball_c, self.ball_r, self.poly_xy,
                self.poly_start, self.poly_tol, self.kind, self.index, self.origin, self.cell,
                self.shape, self.cell_start, self.cell_items)


def compile_obstacles(box_lo: NDArray, box_hi: NDArray, ball_c: NDArray, ball_r: NDArray,
                      polygons: list[NDArray], d: int, touch: float) -> CompiledObstacles:
    """Arrays and grid for the (already inflated) boxes and balls and the polygons' vertex
    lists in d dimensions; the grid spans the obstacles' bounding boxes (a query outside it
    is clamped to its border cells, which only costs tests)."""
    P = len(polygons)
    poly_xy = (np.concatenate(polygons) if P else np.zeros((0, 2))).astype(float)
    poly_start = np.concatenate([[0], np.cumsum([len(p) for p in polygons])]).astype(np.int64)
    poly_tol = np.array([touch * max(1.0, float(np.abs(p).max())) for p in polygons])
    kinds = [np.full(box_lo.shape[0], BOX), np.full(ball_r.size, BALL), np.full(P, POLYGON)]
    kind = np.concatenate(kinds).astype(np.int64)
    index = np.concatenate([np.arange(k.size) for k in kinds]).astype(np.int64)
    # the inflated bounding box of every obstacle
    lo = [box_lo, ball_c - ball_r[:, None]] + [p.min(axis=0)[None] - t
                                               for p, t in zip(polygons, poly_tol, strict=True)]
    hi = [box_hi, ball_c + ball_r[:, None]] + [p.max(axis=0)[None] + t
                                               for p, t in zip(polygons, poly_tol, strict=True)]
    aabb_lo = np.concatenate(lo).reshape(-1, d) if kind.size else np.zeros((0, d))
    aabb_hi = np.concatenate(hi).reshape(-1, d) if kind.size else np.zeros((0, d))
    lower = aabb_lo.min(axis=0, initial=0.0) if kind.size else np.zeros(d)
    upper = aabb_hi.max(axis=0, initial=1.0) if kind.size else np.ones(d)
    span = np.maximum(upper - lower, 1e-300)
    per_axis = 1
    if kind.size >= _GRID_MIN_OBSTACLES:
        per_axis = int(min(max(1, round(kind.size ** (1.0 / d))), _MAX_CELLS ** (1.0 / d)))
    shape = np.full(d, per_axis, dtype=np.int64)
    cell = span / shape
    first = np.clip(np.floor((aabb_lo - lower) / cell), 0, shape - 1).astype(np.int64)
    last = np.clip(np.floor((aabb_hi - lower) / cell), 0, shape - 1).astype(np.int64)
    cell_start, cell_items = _grid_lists(first, last, shape)
    return CompiledObstacles(
        np.ascontiguousarray(box_lo, float), np.ascontiguousarray(box_hi, float),
        np.ascontiguousarray(ball_c, float).reshape(-1, d), np.ascontiguousarray(ball_r, float),
        poly_xy, poly_start, poly_tol, kind, index, np.asarray(lower, float), cell, shape,
        cell_start, cell_items)


def _grid_lists(first: NDArray, last: NDArray, shape: NDArray) -> tuple[NDArray, NDArray]:
    """CSR lists: for each cell the obstacles whose cell range [first, last] holds it."""
    ncells = int(np.prod(shape))
    owners = np.arange(first.shape[0])
    cells = np.zeros(first.shape[0], dtype=np.int64)
    for axis in range(first.shape[1]):  # the product of the per-axis ranges, axis by axis
        span = last[owners, axis] - first[owners, axis] + 1
        offset = np.arange(int(span.sum())) - np.repeat(np.cumsum(span) - span, span)
        cells = np.repeat(cells, span) * shape[axis] + np.repeat(first[owners, axis],
                                                                 span) + offset
        owners = np.repeat(owners, span)
    order = np.argsort(cells, kind="stable")
    start = np.searchsorted(cells[order], np.arange(ncells + 1)).astype(np.int64)
    return start, owners[order].astype(np.int64)


@borrowing
def _segment_hits_box(p0: NDArray, p1: NDArray, lo: NDArray, hi: NDArray, k: int) -> bool:
    """Slab test of the closed segment p0–p1 against the closed box [lo[k], hi[k]]
    (geometry._segments_hit_boxes)."""
    d = p0.size
    for i in range(d):  # bounding boxes first
        if max(p0[i], p1[i]) < lo[k, i] or min(p0[i], p1[i]) > hi[k, i]:
            return False
    t_in = 0.0
    t_out = 1.0
    enter = -math.inf
    leave = math.inf
    for i in range(d):
        v = p1[i] - p0[i]
        if v == 0.0:
            if p0[i] >= lo[k, i] and p0[i] <= hi[k, i]:
                continue
            return False
        t1 = (lo[k, i] - p0[i]) / v
        t2 = (hi[k, i] - p0[i]) / v
        enter = max(enter, min(t1, t2))
        leave = min(leave, max(t1, t2))
    return max(enter, t_in) <= min(leave, t_out)


@borrowing
def _segment_hits_ball(p0: NDArray, p1: NDArray, c: NDArray, r: NDArray, k: int) -> bool:
    """The closest point of the segment to c[k] is within r[k] (geometry._segments_hit_balls)."""
    d = p0.size
    dd = 0.0
    wd = 0.0
    for i in range(d):
        v = p1[i] - p0[i]
        dd += v * v
        wd += (c[k, i] - p0[i]) * v
    t = wd / dd if dd > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    d2 = 0.0
    for i in range(d):
        u = p0[i] + t * (p1[i] - p0[i]) - c[k, i]
        d2 += u * u
    return d2 <= r[k] * r[k]


@borrowing
def _orient(px: float, py: float, qx: float, qy: float, rx: float, ry: float) -> float:
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


@borrowing
def _point_segment2(px: float, py: float, qx: float, qy: float, rx: float,
                    ry: float) -> float:
    """Squared distance from p to the closed segment qr."""
    vx, vy = rx - qx, ry - qy
    vv = vx * vx + vy * vy
    t = ((px - qx) * vx + (py - qy) * vy) / vv if vv > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex, ey = qx + t * vx - px, qy + t * vy - py
    return ex * ex + ey * ey


@borrowing
def _segment_distance2(ax: float, ay: float, bx: float, by: float, cx: float, cy: float,
                       dx: float, dy: float) -> float:
    """Squared distance between the closed segments ab and cd (0 when they cross)."""
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
            (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)):
        return 0.0
    return min(_point_segment2(ax, ay, cx, cy, dx, dy), _point_segment2(bx, by, cx, cy, dx, dy),
               _point_segment2(cx, cy, ax, ay, bx, by), _point_segment2(dx, dy, ax, ay, bx, by))


@borrowing
def _inside_polygon(x: float, y: float, xy: NDArray, first: int, stop: int) -> bool:
    """Even–odd rule (the boundary is handled by the distance test of the caller)."""
    inside = False
    j = stop - 1
    for i in range(first, stop):
        xi, yi, xj, yj = xy[i, 0], xy[i, 1], xy[j, 0], xy[j, 1]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


@borrowing
def _segment_hits_polygon(p0: NDArray, p1: NDArray, xy: NDArray, first: int, stop: int,
                          tol: float) -> bool:
    if _inside_polygon(p0[0], p0[1], xy, first, stop):
        return True
    j = stop - 1
    for i in range(first, stop):
        if _segment_distance2(p0[0], p0[1], p1[0], p1[1], xy[j, 0], xy[j, 1], xy[i, 0],
                              xy[i, 1]) <= tol * tol:
            return True
        j = i
    return False


@kernel
def path_hits(states: NDArray, pos: NDArray, count: int, points: bool, box_lo: NDArray,
              box_hi: NDArray, ball_c: NDArray, ball_r: NDArray, poly_xy: NDArray,
              poly_start: NDArray, poly_tol: NDArray, kind: NDArray, index: NDArray,
              origin: NDArray, cell: NDArray, shape: NDArray, cell_start: NDArray,
              cell_items: NDArray, seen: NDArray, tag: int) -> tuple[bool, int]:
    """Whether the polyline through the positions states[0 … count][:, pos] meets an obstacle
    (with `points`, only its vertices are tested). seen: (obstacles,) scratch whose entries
    are all below `tag`; returns (hit, the next free tag). One call per path: the per-segment
    work below passes few arguments (measured: a call with all of them costs ~0.5 µs)."""
    d = pos.size
    p0 = np.empty(d)
    p1 = np.empty(d)
    first = np.empty(d, dtype=np.int64)
    last = np.empty(d, dtype=np.int64)
    at = np.empty(d, dtype=np.int64)
    grid = cell_start.size > 2
    for s in range(count if not points else count + 1):
        for i in range(d):
            p0[i] = states[s, pos[i]]
            p1[i] = p0[i] if points else states[s + 1, pos[i]]
        tag += 1
        ncells = 1
        if grid:
            for i in range(d):
                a = (min(p0[i], p1[i]) - origin[i]) / cell[i]
                b = (max(p0[i], p1[i]) - origin[i]) / cell[i]
                top = shape[i] - 1.0
                first[i] = 0 if not a > 0.0 else int(min(a, top))
                last[i] = 0 if not b > 0.0 else int(min(b, top))
                ncells *= last[i] - first[i] + 1
                at[i] = first[i]
        for _ in range(ncells):  # every cell of the segment's bounding box
            flat = 0
            if grid:
                for i in range(d):
                    flat = flat * shape[i] + at[i]
            for h in range(cell_start[flat], cell_start[flat + 1]):
                o = cell_items[h]
                if seen[o] == tag:
                    continue
                seen[o] = tag
                k = index[o]
                if kind[o] == BOX:
                    hit = _segment_hits_box(p0, p1, box_lo, box_hi, k)
                elif kind[o] == BALL:
                    hit = _segment_hits_ball(p0, p1, ball_c, ball_r, k)
                else:
                    hit = _segment_hits_polygon(p0, p1, poly_xy, poly_start[k],
                                                poly_start[k + 1], poly_tol[k])
                if hit:
                    return True, tag
            for i in range(d - 1, -1, -1):  # next cell, last axis fastest
                at[i] += 1
                if at[i] <= last[i]:
                    break
                at[i] = first[i]
    return False, tag


@kernel
def points_hit(points: NDArray, box_lo: NDArray, box_hi: NDArray, ball_c: NDArray,
               ball_r: NDArray, poly_xy: NDArray, poly_start: NDArray, poly_tol: NDArray,
               kind: NDArray, index: NDArray, origin: NDArray, cell: NDArray, shape: NDArray,
               cell_start: NDArray, cell_items: NDArray, out: NDArray) -> None:
    """out[i]: whether points[i] lies in (or on) an obstacle."""
    pos = np.arange(points.shape[1])
    seen = np.zeros(max(kind.size, 1), dtype=np.int64)
    tag = 0
    for i in range(points.shape[0]):
        hit, tag = path_hits(points[i:i + 1], pos, 0, True, box_lo, box_hi, ball_c, ball_r,
                             poly_xy, poly_start, poly_tol, kind, index, origin, cell, shape,
                             cell_start, cell_items, seen, tag)
        out[i] = hit
