"""Shortcutting a path (the planner setting `refine: shortcut`, and the last step of `optimize`):
the cheapest path from the first to the last waypoint that uses only the path's own waypoints,
in their order.

The planner's path x₀, …, x_K joins samples whose connections all cost less than the
threshold r. A direct connection π*[x_i, x_j] (j > i + 1) with the same steering (τ*, or the
fixed τ) may cost less than the segments it replaces, since the samples between force the
trajectory through states nobody chose. Every such connection that is cheaper than the part
of the path it replaces is checked like a planner edge (state bounds, obstacles and control
bounds, at the problem's collision resolution), and the cheapest chain of original segments
and free shortcuts is a shortest path in the DAG of waypoints (dynamic programming in order).
The original segments are in that DAG, so the result never costs more than the path; its
segments are exact optimal connections, verified like any other (solver.verify), and
`tests/planning/test_shortcut.py` checks the dynamic programme against every subsequence.
Like OMPL's PathSimplifier::shortcutPath, but exhaustive over the waypoints and exact.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..dynamics.steering import Connections, steer
from ..world.problem import Problem
from .collision import CollisionChecker
from .threshold import max_threshold

# Shortcuts span at most this many segments: a path of K segments tries at most K·SPAN pairs,
# so the time stays bounded on long paths (the shipped problems' paths have 4–12 segments).
SPAN = 32


@dataclass(frozen=True)
class Shortcut:
    """The shortcut path: positions `keep` of the original path's waypoints, with the arrival
    times and costs of the connections between consecutive kept ones."""

    keep: NDArray  # increasing positions in the original path, first 0 and last K
    tau: NDArray
    cost: NDArray
    cost_before: float  # the planner's path's, as its trajectory sums it (Trajectory.cost)
    tried: int  # shortcuts steered
    checked: int  # of those, cheaper than what they replace, so collision-checked
    seconds: float

    @property
    def total(self) -> float:
        return float(self.cost.sum())  # as the returned trajectory sums it (Trajectory.cost)


def candidate_pairs(K: int, span: int = SPAN) -> tuple[NDArray, NDArray]:
    """(i, j), 0 ≤ i, i + 2 ≤ j ≤ min(K, i + span): the shortcuts of a path of K segments."""
    i, j = np.triu_indices(K + 1, 2)
    keep = j - i <= span
    return i[keep].astype(np.int64), j[keep].astype(np.int64)


def cheapest_chain(K: int, seg_cost: NDArray, i: NDArray, j: NDArray, cost: NDArray,
                   free: NDArray) -> NDArray:
    """The positions of the cheapest chain 0 → K over the segments (k, k+1) (cost
    seg_cost[k]) and the free shortcuts (i, j) (cost[·]); among equally cheap chains the one
    whose last step leaves the earliest waypoint, recursively (deterministic)."""
    best = np.full(K + 1, np.inf)
    best[0] = 0.0
    came = np.full(K + 1, -1, dtype=np.int64)
    usable = np.flatnonzero(free)
    into = [usable[j[usable] == b] for b in range(K + 1)]
    for b in range(1, K + 1):
        best[b], came[b] = best[b - 1] + seg_cost[b - 1], b - 1
        for k in into[b]:  # ascending i: a tie keeps the earlier waypoint's step
            value = best[i[k]] + cost[k]
            if value < best[b] or (value == best[b] and i[k] < came[b]):
                best[b], came[b] = value, i[k]
    chain = [K]
    while chain[-1] > 0:
        chain.append(int(came[chain[-1]]))
    return np.array(chain[::-1], dtype=np.int64)


def shortcut(problem: Problem, states: NDArray, seg_tau: NDArray, seg_cost: NDArray,
             checker: CollisionChecker | None = None) -> Shortcut:
    """The cheapest chain of the path through `states` (K + 1, n), whose segments have the
    arrival times `seg_tau` and costs `seg_cost` (module docstring); shortcuts are checked by
    `checker` (default: the planner's checks at the problem's collision resolution)."""
    t0 = time.perf_counter()
    K = seg_cost.size
    i, j = candidate_pairs(K)
    if not i.size:  # a single segment: nothing to skip
        return Shortcut(np.arange(K + 1), seg_tau, seg_cost, float(seg_cost.sum()), 0, 0,
                        time.perf_counter() - t0)
    cfg, system = problem.planner, problem.system
    before = np.concatenate([[0.0], np.cumsum(seg_cost)])
    if cfg.connection == "fixed":
        conns = steer(system, states[i], states[j], tau=cfg.tau)
    else:  # τ* ≤ c*, and a shortcut costlier than the whole path is of no use
        conns = steer(system, states[i], states[j],
                      tau_max=min(float(before[-1]), max_threshold(system)))
    worth = np.flatnonzero(conns.cost < before[j] - before[i])  # cheaper than what it skips
    free = np.zeros(i.size, dtype=bool)
    if worth.size:
        if checker is None:
            checker = CollisionChecker(system, problem.bounds, problem.workspace,
                                       problem.collision_resolution,
                                       controls=problem.control_bounds)
        free[worth] = checker.edges_free(Connections(conns.x0[worth], conns.x1[worth],
                                                     conns.tau[worth], conns.cost[worth]))
    keep = cheapest_chain(K, seg_cost, i, j, conns.cost, free)
    tau, step_cost = np.empty(keep.size - 1), np.empty(keep.size - 1)
    pair = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(i, j, strict=True))}
    for s, (a, b) in enumerate(itertools.pairwise(keep)):
        if b == a + 1:
            tau[s], step_cost[s] = seg_tau[a], seg_cost[a]
        else:
            k = pair[(int(a), int(b))]
            tau[s], step_cost[s] = conns.tau[k], conns.cost[k]
    return Shortcut(keep, tau, step_cost, float(seg_cost.sum()), int(i.size), int(worth.size),
                    time.perf_counter() - t0)
