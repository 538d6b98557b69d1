"""What the planner setting `refine` does to a found path before it is returned.

- `none`: nothing; the planner's path (the paper's Algorithm 1).
- `shortcut`: the cheapest chain of the path's own waypoints (planning/shortcut.py).
- `optimize`: a feasible descent that moves the path's waypoints after the start off the
  samples (planning/descent.py), then the shortcut of the moved path. The descent pushes
  connections against obstacles, where any check's slack would be found and used, so its
  candidates (and the shortcuts after it) are checked at the verification's resolution (the
  problem's / VERIFY_FACTOR) against obstacles grown by `CLEARANCE` of the workspace diagonal:
  the returned path keeps that clearance, far more than the chords between a check's samples
  can stray from the trajectory, so a denser check (`dfmt verify`, the tests' oracle) finds no
  contact that this one missed (tests/planning/test_descent.py measures it).

Both only ever lower the cost, keep the start, end in the goal region, and return exact optimal
connections between their waypoints; the search tree is kept as found.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..world.problem import Problem
from .collision import VERIFY_FACTOR, CollisionChecker
from .descent import Descent, descend
from .planners.plan import Plan
from .shortcut import Shortcut, shortcut

CLEARANCE = 1e-5  # of the workspace diagonal: what `optimize` keeps from every obstacle


@dataclass(frozen=True)
class Refinement:
    """The refined path (`states`; its connections are the shortcut's) and what each step
    did."""

    method: str  # "shortcut" | "optimize"
    states: NDArray  # the returned path's waypoints (k + 1, n)
    cost_before: float  # the planner's path's, as its trajectory sums it (Trajectory.cost)
    segments_before: int
    shortcut: Shortcut
    descent: Descent | None  # with `optimize`
    moved: int = 0  # returned waypoints that are not the samples they came from

    @property
    def total(self) -> float:
        return self.shortcut.total  # as the returned trajectory sums it (Trajectory.cost)

    @property
    def seconds(self) -> float:
        return self.shortcut.seconds + (self.descent.seconds if self.descent else 0.0)

    @property
    def keep(self) -> NDArray:
        """Positions in the planner's path of the returned waypoints (or of the samples they
        moved from)."""
        return self.shortcut.keep

    def record(self) -> dict[str, Any]:
        """What trajectory.json records under `refinement`."""
        sc = self.shortcut
        doc: dict[str, Any] = {
            "method": self.method, "cost_before": self.cost_before, "cost": self.total,
            "segments_before": self.segments_before, "segments": int(self.keep.size - 1),
            "kept_waypoints": self.keep.tolist(), "shortcuts_tried": sc.tried,
            "shortcuts_checked": sc.checked, "seconds": round(self.seconds, 6)}
        if self.descent is not None:
            d = self.descent
            doc["descent"] = {"cost": float(d.cost.sum()), "sweeps": d.sweeps,
                              "moves": d.moves, "steered": d.steered, "checked": d.checked,
                              "moved_waypoints": self.moved,
                              "seconds": round(d.seconds, 6)}
        return doc


def refine(problem: Problem, nodes: NDArray, plan: Plan,
           poll: Callable[[], None] | None = None) -> tuple[Plan, Refinement | None]:
    """The plan to return under the problem's `refine` setting, and what refining did.

    With `none` (or a failed plan) the plan itself and None. Otherwise the plan with its path
    (the node ids of the kept waypoints, or of the samples they moved from), edges and cost
    replaced, the search tree kept; the plan object itself when nothing changed, bit for bit.
    `poll` is called between the descent's sweeps (a deadline may raise there)."""
    method = problem.planner.refine
    if method == "none" or not plan.solved:
        return plan, None
    states, tau, cost, descent = nodes[plan.path], plan.edge_tau, plan.edge_cost, None
    checker = None
    if method == "optimize":
        grown = problem.workspace.inflated(CLEARANCE * problem.workspace_diagonal)
        checker = CollisionChecker(problem.system, problem.bounds, grown,
                                   problem.collision_resolution / VERIFY_FACTOR,
                                   controls=problem.control_bounds)
        descent = descend(problem, states, tau, cost, checker, poll=poll)
        states, tau, cost = descent.states, descent.tau, descent.cost
    found = shortcut(problem, states, tau, cost, checker)
    kept = states[found.keep]
    moved = int(np.count_nonzero(np.any(kept != nodes[plan.path[found.keep]], axis=1)))
    refined = Refinement(method, kept, float(plan.edge_cost.sum()), int(plan.path.size - 1),
                         found, descent, moved)
    if found.keep.size == plan.path.size and (descent is None or descent.moves == 0):
        return plan, refined  # nothing paid: the plan as it was, bit for bit
    return replace(plan, path=plan.path[found.keep], cost=refined.total, edge_tau=found.tau,
                   edge_cost=found.cost), refined


def waypoints(nodes: NDArray, plan: Plan, refinement: Refinement | None) -> NDArray:
    """The returned trajectory's waypoints: the refined ones, else the plan's nodes."""
    return nodes[plan.path] if refinement is None else refinement.states
