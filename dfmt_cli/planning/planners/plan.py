"""What every planner shares: the tree it grows, lazy collision checking with look-ahead, the
queue peek that feeds it, and the `Plan` it returns."""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..graph import NeighbourGraph

# check(edges) -> collision-free flags, one per edge id of the planner's NeighbourGraph (the
# caller knows the states and what it may have precomputed about each edge; planners do not)
EdgeChecker = Callable[[NDArray], NDArray]

# Queue entries whose edges are checked together with the ones a step needs (see LazyChecks).
LOOKAHEAD = 12


@dataclass
class Tree:
    """T = (V, E) as arrays: parent[v] (−1 for the root and unreached nodes), Cost[v, T] (inf
    where unreached), and the c* and τ of the tree edge into v."""

    parent: NDArray
    cost: NDArray
    edge_cost: NDArray
    edge_tau: NDArray

    @classmethod
    def rooted(cls, num_nodes: int, root: int | NDArray) -> Tree:
        """The tree of the root(s) alone, at Cost 0."""
        cost = np.full(num_nodes, np.inf)
        cost[root] = 0.0
        return cls(np.full(num_nodes, -1, dtype=np.int64), cost, np.zeros(num_nodes),
                   np.zeros(num_nodes))

    def connect(self, children: NDArray, parents: NDArray, costs: NDArray, edges: NDArray,
                graph: NeighbourGraph) -> None:
        """E ← E ∪ {(parents[k], children[k])}, reached at Cost `costs[k]` over edge ids
        `edges[k]`."""
        self.parent[children] = parents
        self.cost[children] = costs
        self.edge_cost[children] = graph.cost[edges]
        self.edge_tau[children] = graph.tau[edges]

    def path_to(self, node: int) -> NDArray:
        path = [node]
        while self.parent[path[-1]] >= 0:
            path.append(int(self.parent[path[-1]]))
        return np.array(path[::-1], dtype=np.int64)


class LazyChecks:
    """CollisionFree (Algorithm 1, line 9) for edge ids, each edge checked at most once.

    A verdict is a property of the edge alone (collision.py: an edge's samples do not depend
    on the batch it is rolled out in), so it is kept and reused, and a call may check more
    edges than were asked for: whenever a step needs an unknown verdict, the edges the next
    queue entries would need as things stand (`guesses`) are checked in the same call. A
    guess the search later overtakes only costs a wasted check (measured on the maze: under
    0.2 %), while each call's fixed cost (a rollout, the geometry) serves several steps.
    `asked` counts the distinct edges the search itself asked about (Algorithm 1's count).
    """

    def __init__(self, num_edges: int, check: EdgeChecker) -> None:
        self.check = check
        self.verdict = np.zeros(num_edges, dtype=np.int8)  # +1 free, −1 in collision, 0 unknown
        self.seen = np.zeros(num_edges, dtype=bool)
        self.asked = 0

    def free(self, edges: NDArray, guesses: Callable[[], list[NDArray]]) -> NDArray:
        """Whether each of `edges` is collision-free."""
        unknown = edges[self.verdict[edges] == 0]
        if unknown.size:
            # the planners' guesses are other nodes' edges, so the batch has no duplicates
            self.settle(np.concatenate([unknown, *(g[self.verdict[g] == 0] for g in guesses())]))
        self.asked += int(np.count_nonzero(~self.seen[edges]))
        self.seen[edges] = True
        return self.verdict[edges] > 0

    def settle(self, batch: NDArray) -> None:
        """Check the edges `batch` (unknown, no duplicates): what `free` does for a step and
        its guesses, for a planner that counts `seen` and `asked` itself (dfmt_jit)."""
        self.verdict[batch] = np.where(self.check(batch), 1, -1)


@dataclass(frozen=True)
class Plan:
    """A planner's outcome: the node path (if solved), the tree it grew, and its counts."""

    status: str  # "solved" | "failed"
    reason: str  # why it failed ("" when solved)
    # node indices from the start to the goal node (empty when failed); after `refine:
    # optimize`, of the samples the returned waypoints moved from (planning/refinement.py)
    path: NDArray
    cost: float  # Σ of edge costs along the path (inf when failed)
    edge_tau: NDArray  # per path edge
    edge_cost: NDArray  # per path edge
    parent: NDArray  # tree: parent[v] (−1 for the root and unreached nodes)
    cost_to_come: NDArray  # Cost[v, T] (inf where unreached)
    tree_tau: NDArray  # τ of the tree edge into v
    tree_cost: NDArray  # c* of the tree edge into v
    collision_checks: int
    expanded: int  # nodes popped from the wavefront / Dijkstra queue (both queues, for bdfmt)
    # A bidirectional search's backward tree (None otherwise): its parent[v] is v's next node
    # towards the goal region, cost[v] v's cost-to-go, edge_cost/edge_tau those of the edge
    # (v, parent[v]). The fields above hold the forward tree.
    backward: Tree | None = None

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def tree_size(self) -> int:
        """Nodes in the tree (in either tree, for a bidirectional search)."""
        reached = np.isfinite(self.cost_to_come)
        if self.backward is not None:
            reached |= np.isfinite(self.backward.cost)
        return int(np.count_nonzero(reached))


def solved(node: int, *, tree: Tree, checks: int, expanded: int) -> Plan:
    """The plan ending at `node`: its path through `tree`."""
    path = tree.path_to(node)
    return Plan("solved", "", path, float(tree.cost[node]), tree.edge_tau[path[1:]].copy(),
                tree.edge_cost[path[1:]].copy(), tree.parent, tree.cost, tree.edge_tau,
                tree.edge_cost, checks, expanded)


def met(node: int, *, tree: Tree, backward: Tree, checks: int, expanded: int) -> Plan:
    """The plan through `node`, a node of both trees: its path through `tree` from the root,
    then its path through `backward` to a root of the backward tree (in the goal region)."""
    head = tree.path_to(node)
    tail = backward.path_to(node)[::-1]  # node, its successor, …, the backward root
    path = np.concatenate([head, tail[1:]])
    edge_tau = np.concatenate([tree.edge_tau[head[1:]], backward.edge_tau[tail[:-1]]])
    edge_cost = np.concatenate([tree.edge_cost[head[1:]], backward.edge_cost[tail[:-1]]])
    return Plan("solved", "", path, float(tree.cost[node] + backward.cost[node]), edge_tau,
                edge_cost, tree.parent, tree.cost, tree.edge_tau, tree.edge_cost, checks,
                expanded, backward)


def failed(reason: str, *, tree: Tree, checks: int, expanded: int,
           backward: Tree | None = None) -> Plan:
    """No path: the reason and the tree(s) grown before giving up, never a partial cost."""
    empty = np.zeros(0)
    return Plan("failed", reason, np.zeros(0, dtype=np.int64), float("inf"), empty, empty,
                tree.parent, tree.cost, tree.edge_tau, tree.edge_cost, checks, expanded,
                backward)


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
