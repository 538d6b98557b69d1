"""plot.png: obstacles, the tree's edges as their true curved trajectories in position space,
the solution highlighted with velocity arrows (as in the paper's Fig. 1, bottom), start, goal.

3-D workspaces get two projections (x–y from above, x–z from the side).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from ..dynamics.steering import Connections
from ..dynamics.trajectory import rollout
from ..files import atomic_write
from ..planning.planners import variant_label
from ..planning.solver import SolveResult
from ..world.geometry import Ball, Box, Polygon
from ..world.problem import BallGoal

_TREE_STEPS = 12
_MAX_TREE_EDGES = 40_000


def _tree_curves(result: SolveResult, backward: bool = False) -> np.ndarray:
    """The tree's edges (parent → child), or the backward tree's (node → its successor
    towards the goal region), as rolled-out trajectories."""
    plan, nodes = result.plan, result.roadmap.nodes
    parent, tau, cost = ((plan.backward.parent, plan.backward.edge_tau, plan.backward.edge_cost)
                         if backward else (plan.parent, plan.tree_tau, plan.tree_cost))
    child = np.flatnonzero(parent >= 0)[:_MAX_TREE_EDGES]
    if child.size == 0:
        return np.zeros((0, _TREE_STEPS + 1, nodes.shape[1]))
    ends = (nodes[child], nodes[parent[child]]) if backward else (nodes[parent[child]],
                                                                   nodes[child])
    conns = Connections(*ends, tau[child], cost[child])
    return rollout(result.problem.system, conns, _TREE_STEPS)


def _draw_obstacles(ax, obstacles, axes: tuple[int, int]) -> None:
    a, b = axes
    style = dict(facecolor="0.35", edgecolor="0.1", linewidth=0.8, zorder=2)
    for o in obstacles:
        if isinstance(o, Box):
            ax.add_patch(Rectangle((o.lower[a], o.lower[b]), o.upper[a] - o.lower[a],
                                   o.upper[b] - o.lower[b], **style))
        elif isinstance(o, Ball):
            ax.add_patch(Circle((o.center[a], o.center[b]), o.radius, **style))
        elif isinstance(o, Polygon):
            ax.add_patch(PolygonPatch(o.vertices, closed=True, **style))


def render(result: SolveResult, path: Path) -> None:
    """Write the PNG for a solve result (atomically)."""
    p = result.problem
    pos = list(p.workspace.position_indices)
    views = [(0, 1)] if len(pos) == 2 else [(0, 1), (0, 2)]
    lo, hi = p.bounds.lower[pos], p.bounds.upper[pos]
    # 7.5 in per view, about 6.6 in of it for the axes; as tall as the workspace's aspect asks
    # (within 2:1 either way), plus room for the title and the legend below
    aspect = min(max(max((hi[b] - lo[b]) / (hi[a] - lo[a]) for a, b in views), 0.5), 2.0)
    fig = Figure(figsize=(7.5 * len(views), 6.6 * aspect + 1.8))  # no pyplot: no global state
    axs = fig.subplots(1, len(views), squeeze=False)
    curves = _tree_curves(result)[..., pos]
    two_trees = result.plan.backward is not None
    back = _tree_curves(result, backward=True)[..., pos] if two_trees else curves[:0]
    traj = result.trajectory
    if traj is not None:
        _, x, _ = traj.sample(traj.duration / 1000)
        wp_t = np.concatenate([traj.segment_starts, [traj.duration]])
        wx, wu = traj.at(wp_t)
        # velocity in position space: the position rows of ẋ = A x + B u + c
        wv = (wx @ p.system.A.T + wu @ p.system.B.T + p.system.c)[:, pos]
    for ax, (a, b) in zip(axs[0], views, strict=True):
        _draw_obstacles(ax, p.workspace.obstacles, (a, b))
        if curves.shape[0]:
            ax.add_collection(LineCollection(curves[:, :, [a, b]], colors="0.6", linewidths=0.35,
                                             alpha=0.7, zorder=1,
                                             label="forward tree" if two_trees else None))
        if back.shape[0]:
            ax.add_collection(LineCollection(back[:, :, [a, b]], colors="tab:orange",
                                             linewidths=0.35, alpha=0.6, zorder=1,
                                             label="backward tree (to the goal region)"))
        if traj is not None:
            ax.plot(x[:, pos[a]], x[:, pos[b]], color="tab:blue", linewidth=2.2, zorder=4,
                    label=f"solution, cost {traj.cost:.4g}, duration {traj.duration:.4g}")
            wp = traj.waypoints[:, pos]
            ax.plot(wp[:, a], wp[:, b], "o", color="tab:blue", markersize=3, zorder=5)
            span = float(np.max(hi - lo))
            speed = np.linalg.norm(wv[:, [a, b]], axis=1).max(initial=0.0) or 1.0
            ax.quiver(wp[:, a], wp[:, b], wv[:, a], wv[:, b], angles="xy", scale_units="xy",
                      scale=speed / (0.06 * span), color="tab:blue", width=0.004, zorder=6)
        start = p.start[pos]
        ax.plot(start[a], start[b], "s", color="tab:green", markersize=9, zorder=7,
                label="start")
        goal = p.goal
        if isinstance(goal, BallGoal):
            ax.add_patch(Circle((goal.center[pos][a], goal.center[pos][b]), goal.radius,
                                facecolor="none", edgecolor="tab:red", linewidth=2, zorder=7,
                                label="goal (position projection)"))
        else:
            gl, gh = goal.lower[pos], goal.upper[pos]
            ax.add_patch(Rectangle((gl[a], gl[b]), gh[a] - gl[a], gh[b] - gl[b], facecolor="none",
                                   edgecolor="tab:red", linewidth=2, zorder=7, label="goal"))
        ax.set_xlim(lo[a], hi[a])
        ax.set_ylim(lo[b], hi[b])
        ax.set_aspect("equal")
        names = "xyz"
        ax.set_xlabel(f"{names[a]} (state {pos[a]})")
        ax.set_ylabel(f"{names[b]} (state {pos[b]})")
    cfg = result.config
    status = (f"cost {result.plan.cost:.4g}" if result.solved
              else f"FAILED: {result.plan.reason}")
    fig.suptitle(f"{p.name}: {variant_label(cfg.algorithm, cfg.connection, cfg.tau)}, "
                 f"N = {result.counts['samples']}, "
                 f"{result.roadmap.threshold.describe().split(' (')[0]}, {status}\n"
                 + (f"trees: {result.plan.tree_size} nodes (true edge trajectories)" if two_trees
                    else f"tree: {result.plan.tree_size} nodes (grey: true edge trajectories)")
                 + ("; 3-D: projections of the paths and obstacles" if len(pos) == 3 else ""),
                 fontsize=10)
    # one legend below the views: it never hides the tree, the start or the goal
    fig.legend(*axs[0][0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.9 / fig.get_figheight(), 1, 1))
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
