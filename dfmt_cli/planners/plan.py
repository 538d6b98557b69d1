"""The result every planner returns, the edge-checking callback it is given, and the queue
peek both planners use to batch their checks."""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# check(edges) -> collision-free flags, one per edge id of the planner's NeighbourGraph (the
# caller knows the states and what it may have precomputed about each edge; planners do not)
EdgeChecker = Callable[[NDArray], NDArray]


@dataclass(frozen=True)
class Plan:
    """A planner's outcome: the node path (if solved), the tree it grew, and its counts."""

    status: str  # "solved" | "failed"
    reason: str  # why it failed ("" when solved)
    path: NDArray  # node indices from the start to the goal node (empty when failed)
    cost: float  # Σ of edge costs along the path (inf when failed)
    edge_tau: NDArray  # per path edge
    edge_cost: NDArray  # per path edge
    parent: NDArray  # tree: parent[v] (−1 for the root and unreached nodes)
    cost_to_come: NDArray  # Cost[v, T] (inf where unreached)
    tree_tau: NDArray  # τ of the tree edge into v
    tree_cost: NDArray  # c* of the tree edge into v
    collision_checks: int
    expanded: int  # nodes popped from the wavefront / Dijkstra queue

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def tree_size(self) -> int:
        return int(np.count_nonzero(np.isfinite(self.cost_to_come)))


def trace_path(parent: NDArray, node: int) -> NDArray:
    path = [node]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    return np.array(path[::-1], dtype=np.int64)


def failed(reason: str, parent: NDArray, cost: NDArray, edge_cost_of: NDArray,
           edge_tau_of: NDArray, checks: int, expanded: int) -> Plan:
    empty = np.zeros(0)
    return Plan("failed", reason, np.zeros(0, dtype=np.int64), float("inf"), empty, empty,
                parent, cost, edge_tau_of, edge_cost_of, checks, expanded)


def solved(node: int, parent: NDArray, cost: NDArray, edge_cost_of: NDArray,
           edge_tau_of: NDArray, checks: int, expanded: int) -> Plan:
    """edge_cost_of[v], edge_tau_of[v]: cost and τ of the tree edge into v."""
    path = trace_path(parent, node)
    return Plan("solved", "", path, float(cost[node]), edge_tau_of[path[1:]].copy(),
                edge_cost_of[path[1:]].copy(), parent, cost, edge_tau_of, edge_cost_of, checks,
                expanded)


def peek(heap: list[tuple[float, int]], k: int,
         live: Callable[[float, int], bool] | None = None) -> list[tuple[float, int]]:
    """The k smallest heap entries (those `live` accepts), in order, without popping: a
    best-first walk down the heap's tree (a child is never smaller than its parent)."""
    out: list[tuple[float, int]] = []
    frontier = [(heap[0], 0)] if heap else []
    while frontier and len(out) < k:
        entry, i = heapq.heappop(frontier)
        if live is None or live(*entry):
            out.append(entry)
        for child in (2 * i + 1, 2 * i + 2):
            if child < len(heap):
                heapq.heappush(frontier, (heap[child], child))
    return out
