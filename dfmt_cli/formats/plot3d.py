"""The 3-D workspace figure of plot.png: a true 3-D view (mplot3d) with translucent obstacles,
the tree and the path, beside the x–y, x–z and y–z projections with outlined obstacles."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from ..planning.solver import SolveResult
from ..world.geometry import Ball, Box
from ..world.problem import BallGoal
from .plot import Curves, draw_plane, label

# The corners of the unit cube and its six faces (indices into the corners).
_CORNERS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
_FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8)
          if bin(a ^ b).count("1") == 1]


def _box_faces(lower: np.ndarray, upper: np.ndarray) -> list[np.ndarray]:
    corners = lower + _CORNERS * (upper - lower)
    return [corners[f] for f in _FACES]


def _sphere(center: np.ndarray, radius: float, k: int = 18) -> tuple[np.ndarray, ...]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, k), np.linspace(0, np.pi, k))
    return (center[0] + radius * np.cos(u) * np.sin(v), center[1] + radius * np.sin(u) *
            np.sin(v), center[2] + radius * np.cos(v))


def draw_3d(ax, result: SolveResult, curves: Curves, solution) -> None:
    """The 3-D view: obstacles translucent, tree, path, start, goal, closest node."""
    p = result.problem
    pos = list(p.workspace.position_indices)
    faces = [f for o in p.workspace.obstacles if isinstance(o, Box)
             for f in _box_faces(o.lower, o.upper)]
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, facecolor=(0.4, 0.4, 0.45, 0.16),
                                             edgecolor=(0.15, 0.15, 0.2, 0.6), linewidth=0.6))
    for o in p.workspace.obstacles:
        if isinstance(o, Ball):
            ax.plot_surface(*_sphere(o.center, o.radius), color="0.4", alpha=0.2, linewidth=0)
    for tree, colour in zip(curves, ("0.55", "tab:orange"), strict=True):
        if tree.shape[0]:
            ax.add_collection3d(Line3DCollection(tree[:, :, pos], colors=colour, linewidths=0.3,
                                                 alpha=0.5))
    if solution is not None:
        x, wp, _ = solution
        ax.plot(*x[:, pos].T, color="tab:blue", linewidth=2.4)
        ax.plot(*wp[:, pos].T, "o", color="tab:blue", markersize=3)
    ax.plot(*p.start[pos, None], "s", color="tab:green", markersize=8)
    goal = p.goal
    if isinstance(goal, BallGoal):
        ax.plot_wireframe(*_sphere(goal.center[pos], goal.radius, 12), color="tab:red",
                          linewidth=0.7)
    else:
        corners = goal.lower[pos] + _CORNERS * (goal.upper[pos] - goal.lower[pos])
        for a, b in _EDGES:
            ax.plot(*corners[[a, b]].T, color="tab:red", linewidth=1.5)
    if result.closest is not None:
        ax.plot(*result.closest.state[pos, None], "*", color="tab:orange", markersize=14,
                markeredgecolor="k")
    lo, hi = p.bounds.lower[pos], p.bounds.upper[pos]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    for setter, i in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), pos, strict=True):
        setter(label(p.system, i))
    ax.view_init(elev=22, azim=-60)
    ax.set_title("3-D view (obstacles translucent)", fontsize=9)


def figure_3d(result: SolveResult, curves: Curves, solution) -> Figure:
    """Four panels: the 3-D view, then the x–y (from above), x–z and y–z projections."""
    pos = list(result.problem.workspace.position_indices)
    fig = Figure(figsize=(13, 12.4), layout="constrained")
    draw_3d(fig.add_subplot(2, 2, 1, projection="3d"), result, curves, solution)
    names = result.problem.system.state_names
    for k, (a, b) in enumerate(((0, 1), (0, 2), (1, 2)), start=2):
        ax = fig.add_subplot(2, 2, k)
        draw_plane(ax, result, [pos[a], pos[b]], curves, solution, "outline")
        ax.set_aspect("equal")
        ax.set_title(f"{names[pos[a]]}–{names[pos[b]]} projection (obstacles outlined)",
                     fontsize=9)
    return fig
