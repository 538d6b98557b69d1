"""plot.png: obstacles, the tree's edges as their true curved trajectories, the solution with
velocity arrows (as in the paper's Fig. 1, bottom), start and goal; for a failed run the tree
and the reached node closest to the goal.

- 1-D workspaces: the phase plane, position against the velocity that drives it (the state j
  with the largest |A[p, j]|), obstacles as bands of forbidden positions;
- 2-D: the plane, obstacles filled;
- 3-D: a true 3-D view (mplot3d: translucent obstacles, tree, path) next to the x–y, x–z and
  y–z projections, where obstacles are outlines over a faint fill, so an opening such as a
  window in a wall stays visible.

Axis labels come from the system's state names and units; the legend sits below the axes,
outside the data; titles wrap. The tree is one LineCollection of polylines rolled out once.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from ..dynamics.steering import Connections
from ..dynamics.system import System
from ..dynamics.trajectory import rollout
from ..files import atomic_write
from ..planning.planners import variant_label
from ..planning.solver import SolveResult
from ..world.geometry import Ball, Box, Polygon
from ..world.problem import BallGoal, Problem

_TREE_STEPS = 12
_MAX_TREE_EDGES = 40_000
_FILL = dict(facecolor="0.35", edgecolor="0.1", linewidth=0.8, zorder=2)
_BACKWARD = "tab:orange"  # BDFMT*'s backward tree
# the forward tree's and the backward tree's edges, each (E, steps + 1, n)
Curves = tuple[np.ndarray, np.ndarray]
_OUTLINE = dict(facecolor=(0.35, 0.35, 0.35, 0.12), edgecolor="0.15", linewidth=1.0, zorder=2)


def label(system: System, i: int) -> str:
    """An axis label for state i: its name and unit."""
    unit = system.state_units[i]
    return f"{system.state_names[i]} [{unit}]" if unit else system.state_names[i]


def tree_curves(result: SolveResult, backward: bool = False) -> np.ndarray:
    """Every tree edge (parent → child), or every edge of BDFMT*'s backward tree (node → its
    successor towards the goal region), as a polyline in the full state: (E, steps + 1, n)."""
    plan, nodes = result.plan, result.roadmap.nodes
    if backward and plan.backward is None:
        return np.zeros((0, _TREE_STEPS + 1, nodes.shape[1]))
    parent, tau, cost = ((plan.backward.parent, plan.backward.edge_tau, plan.backward.edge_cost)
                         if backward else (plan.parent, plan.tree_tau, plan.tree_cost))
    child = np.flatnonzero(parent >= 0)[:_MAX_TREE_EDGES]
    if child.size == 0:
        return np.zeros((0, _TREE_STEPS + 1, nodes.shape[1]))
    ends = (nodes[child], nodes[parent[child]]) if backward else (nodes[parent[child]],
                                                                   nodes[child])
    return rollout(result.problem.system, Connections(*ends, tau[child], cost[child]),
                   _TREE_STEPS)


def title(result: SolveResult, width: int) -> str:
    """The figure title, wrapped to `width` characters."""
    p, cfg = result.problem, result.config
    status = (f"cost {result.plan.cost:.4g}" if result.solved
              else f"FAILED: no path found ({result.plan.reason})")
    if result.solved and result.refinement is not None:
        status += (f" ({result.refinement.method}; the planner's path "
                   f"{result.refinement.cost_before:.4g})")
    text = (f"{p.name}: {variant_label(cfg.algorithm, cfg.connection, cfg.tau)}, "
            f"N = {result.counts['samples']}, "
            f"{result.roadmap.threshold.describe().split(' (')[0]}, {status}. "
            + (f"Trees: {result.plan.tree_size} nodes (true edge trajectories)."
               if result.plan.backward is not None
               else f"Tree: {result.plan.tree_size} nodes (grey: true edge trajectories)."))
    return "\n".join(textwrap.wrap(text, width))


def phase_partner(system: System, p: int) -> int:
    """The state plotted against a 1-D position p: the one that drives it most (ṗ = Σ A[p, j]
    x_j), the first other state when none does."""
    row = np.abs(system.A[p]).copy()
    row[p] = -1.0
    j = int(np.argmax(row))
    return j if row[j] > 0 else (1 if p == 0 else 0)


def _obstacles_2d(ax, obstacles, axes: tuple[int, int], style: dict) -> None:
    a, b = axes
    for o in obstacles:
        if isinstance(o, Box):
            ax.add_patch(Rectangle((o.lower[a], o.lower[b]), o.upper[a] - o.lower[a],
                                   o.upper[b] - o.lower[b], **style))
        elif isinstance(o, Ball):
            ax.add_patch(Circle((o.center[a], o.center[b]), o.radius, **style))
        elif isinstance(o, Polygon):
            ax.add_patch(PolygonPatch(o.vertices, closed=True, **style))


def _obstacles_1d(ax, obstacles) -> None:
    for o in obstacles:
        lo, hi = ((o.lower[0], o.upper[0]) if isinstance(o, Box)
                  else (o.center[0] - o.radius, o.center[0] + o.radius))
        ax.axvspan(lo, hi, color="0.35", alpha=0.8, zorder=2, lw=0)


def _goal(ax, p: Problem, idx: list[int]) -> None:
    goal = p.goal
    style = dict(facecolor="none", edgecolor="tab:red", linewidth=2, zorder=7)
    if isinstance(goal, BallGoal):
        ax.add_patch(Circle((goal.center[idx[0]], goal.center[idx[1]]), goal.radius, **style))
    else:
        lo, hi = goal.lower[idx], goal.upper[idx]
        ax.add_patch(Rectangle(lo, hi[0] - lo[0], hi[1] - lo[1], **style))


def draw_plane(ax, result: SolveResult, idx: list[int], curves: Curves, solution,
               obstacles: str) -> None:
    """One 2-D panel over the state coordinates idx = [i, j]: obstacles ('fill', 'outline'
    or 'bands'), the trees (forward, backward), solution with velocity arrows, start, goal,
    closest node."""
    p = result.problem
    pos = list(p.workspace.position_indices)
    if obstacles == "bands":
        _obstacles_1d(ax, p.workspace.obstacles)
    else:
        axes = (pos.index(idx[0]), pos.index(idx[1]))
        _obstacles_2d(ax, p.workspace.obstacles, axes, _FILL if obstacles == "fill" else _OUTLINE)
    forward, backward = curves
    if forward.shape[0]:
        ax.add_collection(LineCollection(forward[:, :, idx], colors="0.6", linewidths=0.35,
                                         alpha=0.7, zorder=1))
    if backward.shape[0]:
        ax.add_collection(LineCollection(backward[:, :, idx], colors=_BACKWARD, linewidths=0.35,
                                         alpha=0.6, zorder=1))
    if solution is not None:
        x, wp, wv = solution
        ax.plot(x[:, idx[0]], x[:, idx[1]], color="tab:blue", linewidth=2.2, zorder=4)
        ax.plot(wp[:, idx[0]], wp[:, idx[1]], "o", color="tab:blue", markersize=3, zorder=5)
        if wv is not None:
            lo, hi = p.bounds.lower[idx], p.bounds.upper[idx]
            speed = np.linalg.norm(wv[:, idx], axis=1).max(initial=0.0) or 1.0
            ax.quiver(wp[:, idx[0]], wp[:, idx[1]], wv[:, idx[0]], wv[:, idx[1]], angles="xy",
                      scale_units="xy", scale=speed / (0.06 * float(np.max(hi - lo))),
                      color="tab:blue", width=0.004, zorder=6)
    ax.plot(p.start[idx[0]], p.start[idx[1]], "s", color="tab:green", markersize=9, zorder=7)
    _goal(ax, p, idx)
    if result.closest is not None:
        c = result.closest.state
        ax.plot(c[idx[0]], c[idx[1]], "*", color="tab:orange", markersize=16,
                markeredgecolor="k", zorder=8)
    ax.set_xlim(p.bounds.lower[idx[0]], p.bounds.upper[idx[0]])
    ax.set_ylim(p.bounds.lower[idx[1]], p.bounds.upper[idx[1]])
    ax.set_xlabel(label(p.system, idx[0]))
    ax.set_ylabel(label(p.system, idx[1]))


def legend_handles(result: SolveResult, phase: bool) -> list[Line2D]:
    """What the panels show, for one legend below them all."""
    two_trees = result.plan.backward is not None
    handles = [Line2D([], [], color="0.6", lw=1, label="forward tree (true trajectories)"
                      if two_trees else "tree edges (true trajectories)"),
               *([Line2D([], [], color=_BACKWARD, lw=1,
                         label="backward tree (to the goal region)")] if two_trees else []),
               Line2D([], [], marker="s", color="tab:green", ls="", markersize=8,
                      label="start"),
               Line2D([], [], color="tab:red", lw=2,
                      label="goal (its projection)" if phase or result.problem.workspace.dim
                      == 3 else "goal (position projection)")]
    if result.solved:
        traj = result.trajectory
        handles.insert(1, Line2D([], [], color="tab:blue", lw=2.2, marker="o", markersize=3,
                                 label=f"solution: cost {traj.cost:.4g}, duration "
                                       f"{traj.duration:.4g}" + ("" if phase else
                                                                 ", arrows: velocity")))
    if result.closest is not None:
        handles.append(Line2D([], [], marker="*", color="tab:orange", ls="", markersize=13,
                              markeredgecolor="k",
                              label=f"closest reached node, {result.closest.distance:.3g} from "
                                    f"the goal"))
    return handles


def _solution(result: SolveResult):
    traj = result.trajectory
    if traj is None:
        return None
    p = result.problem
    _, x, _ = traj.sample(traj.duration / 1000)
    wx, wu = traj.at(np.concatenate([traj.segment_starts, [traj.duration]]))
    # velocity in state space: ẋ = A x + B u + c at the waypoints
    wv = wx @ p.system.A.T + wu @ p.system.B.T + p.system.c
    return x, traj.waypoints, wv


def figure(result: SolveResult) -> Figure:
    """plot.png's figure for a solve result (module docstring)."""
    p = result.problem
    pos = list(p.workspace.position_indices)
    curves = (tree_curves(result), tree_curves(result, backward=True))
    solution = _solution(result)
    d = len(pos)
    if d == 3:
        from .plot3d import figure_3d  # mplot3d only for 3-D workspaces

        fig = figure_3d(result, curves, solution)
        width = 130
    else:
        # an equal-aspect workspace fills the axes: as tall as its shape asks (within 2:1 either
        # way), plus about 1.6 in for the title and the legend
        lo, hi = p.bounds.lower[pos], p.bounds.upper[pos]
        aspect = 1.0 if d == 1 else min(max((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.5), 2.0)
        fig = Figure(figsize=(8, 7 * aspect + 1.6), layout="constrained")  # no pyplot state
        ax = fig.add_subplot()
        if d == 1:
            idx = [pos[0], phase_partner(p.system, pos[0])]
            x, wp, _ = solution if solution is not None else (None, None, None)
            draw_plane(ax, result, idx, curves, None if x is None else (x, wp, None), "bands")
            ax.set_title("phase plane (grey bands: obstacles)", fontsize=9)
        else:
            draw_plane(ax, result, pos, curves, solution, "fill")
            ax.set_aspect("equal")
        width = 85
    fig.suptitle(title(result, width), fontsize=10)
    fig.legend(handles=legend_handles(result, d == 1), loc="outside lower center", ncols=2,
               fontsize=8, frameon=False)
    return fig


def render(result: SolveResult, path: Path) -> None:
    """Write plot.png for a solve result (atomically)."""
    fig = figure(result)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
