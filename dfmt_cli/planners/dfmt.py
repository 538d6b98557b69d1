"""DFMT* (Algorithm 1): a lazily collision-checked tree grown by dynamic programming.

The for-loop over X_near (lines 6–13) is batched: every y_min is chosen from H before any x of
the batch joins the tree (new nodes go to H_new, which Algorithm 1 merges only after the loop),
so choosing all y_min first and checking all (y_min, x) edges at once is exactly the sequential
loop. Ties in line 8 go to the lowest node index; ties in line 16 to the lowest node index too.
As FMT* suggests, each collision result is kept: an edge found in collision is never checked
again when the same x picks the same y_min from a later wavefront.

Checking is batched across iterations too, without changing what Algorithm 1 computes: when an
iteration needs an edge whose verdict is unknown, the edges the next `lookahead` wavefront nodes
would need as H stands now (their X_near and y_min, lines 5–8) are checked in the same call and
their verdicts kept. A verdict is a property of the edge alone, so a guess that H later changes
only costs a wasted check (measured on the maze: under 0.2 % of the checks), while each call's
fixed cost (a rollout, the geometry) is shared by several iterations. `Plan.collision_checks`
counts the edges Algorithm 1 itself asked about.

Lines 7–8 are not rescanned for every x of every X_near: `_Parents` keeps each x's y_min as H
changes (a node joining H can only improve it; a node leaving H invalidates the entries it was
y_min of), which is exact and spares most scans of Near⁻(x).
"""

from __future__ import annotations

import heapq

import numpy as np
from numpy.typing import NDArray

from ..neighbours import NeighbourGraph
from .plan import EdgeChecker, Plan, failed, peek, solved


def _rows(indptr: NDArray, lengths: NDArray, nodes: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The CSR rows `nodes` concatenated: their flat positions, each row's offset in that list
    and each row's length (lengths = np.diff(indptr), passed in to be computed once)."""
    starts, ln = indptr[nodes], lengths[nodes]
    offsets = np.cumsum(ln) - ln
    return np.repeat(starts - offsets, ln) + np.arange(int(ln.sum())), offsets, ln


def _best_parents(graph: NeighbourGraph, xs: NDArray, h_cost: NDArray, bwd_len: NDArray
                  ) -> tuple[NDArray, NDArray, NDArray]:
    """Lines 7–8 for every x of xs at once: y_min = argmin_{y ∈ Near⁻(x) ∩ H} Cost[y] + c*(y, x)
    (the lowest node index among ties), that total, and the edge id of (y_min, x). h_cost[y] is
    Cost[y] for y ∈ H and inf elsewhere; every x must have a neighbour in H. bwd_len: the
    lengths of the Near⁻ lists."""
    flat, offsets, lengths = _rows(graph.bwd_indptr, bwd_len, xs)
    ys = graph.bwd_indices[flat]
    total = h_cost[ys] + graph.bwd_cost[flat]
    best = np.minimum.reduceat(total, offsets)
    # Near⁻ lists are sorted by node index: each row's first position reaching its minimum wins
    first = np.flatnonzero(total == np.repeat(best, lengths))
    if first.size > xs.size:  # ties: keep the first hit of each row
        row = np.searchsorted(offsets, first, side="right") - 1
        keep = np.ones(first.size, dtype=bool)
        keep[1:] = row[1:] != row[:-1]
        first = first[keep]
    return ys[first], best, graph.bwd_edge[flat[first]]


class _Parents:
    """Lines 7–8 kept up to date instead of recomputed: for each x, y_min = argmin over
    Near⁻(x) ∩ H of Cost[y] + c*(y, x) (lowest index among ties), its total and edge id.

    A scan (`_best_parents`) fills an x's entry; when nodes join H their Near⁺ entries are
    improved in place (a new y can only lower the minimum); when a node leaves H the entries it
    was y_min of go stale and are scanned again on their next use. Entries of other x are
    exact throughout, so `query` returns what a fresh scan would.
    """

    def __init__(self, graph: NeighbourGraph, h_cost: NDArray) -> None:
        N = graph.num_nodes
        self.graph, self.h_cost = graph, h_cost
        self.bwd_len = np.diff(graph.bwd_indptr)
        self.fwd_len = np.diff(graph.indptr)
        self.known = np.zeros(N, dtype=bool)
        self.y = np.full(N, -1, dtype=np.int64)
        self.best = np.full(N, np.inf)
        self.edge = np.zeros(N, dtype=np.int64)

    def query(self, xs: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        stale = xs[~self.known[xs]]
        if stale.size:
            y, best, edge = _best_parents(self.graph, stale, self.h_cost, self.bwd_len)
            self.y[stale], self.best[stale], self.edge[stale] = y, best, edge
            self.known[stale] = True
        return self.y[xs], self.best[xs], self.edge[xs]

    def joined(self, new: NDArray, cost: NDArray) -> None:
        """The nodes `new` (with Cost `cost`) entered H."""
        g = self.graph
        e, _, lengths = _rows(g.indptr, self.fwd_len, new)
        xs = g.indices[e]
        v = np.repeat(new, lengths)
        total = np.repeat(cost, lengths) + g.cost[e]
        keep = self.known[xs]
        xs, v, total, e = xs[keep], v[keep], total[keep], e[keep]
        better = (total < self.best[xs]) | ((total == self.best[xs]) & (v < self.y[xs]))
        if not better.any():
            return
        xs, v, total, e = xs[better], v[better], total[better], e[better]
        if new.size > 1:  # one x improved by several new nodes: the lowest (total, y) wins
            order = np.lexsort((v, total, xs))
            xs, v, total, e = xs[order], v[order], total[order], e[order]
            first = np.ones(xs.size, dtype=bool)
            first[1:] = xs[1:] != xs[:-1]
            xs, v, total, e = xs[first], v[first], total[first], e[first]
        self.y[xs], self.best[xs], self.edge[xs] = v, total, e

    def left(self, z: int, fwd: NDArray) -> None:
        """z (with Near⁺(z) = fwd) left H: its children-to-be must scan again."""
        self.known[fwd[self.y[fwd] == z]] = False


def dfmt(graph: NeighbourGraph, start: int, goal: NDArray, check: EdgeChecker, *,
         lookahead: int = 12) -> Plan:
    """Run DFMT* from node `start` until a node with goal[node] is popped (Algorithm 1)."""
    N = graph.num_nodes
    cost = np.full(N, np.inf)  # Cost[·, T]
    parent = np.full(N, -1, dtype=np.int64)
    edge_cost = np.zeros(N)
    edge_tau = np.zeros(N)
    unvisited = np.ones(N, dtype=bool)  # W (line 2)
    h_cost = np.full(N, np.inf)  # H (line 2), as Cost[y] for y ∈ H and inf for y ∉ H
    cost[start] = 0.0
    unvisited[start] = False
    h_cost[start] = 0.0
    mark = np.full(N, -1, dtype=np.int64)  # scratch for de-duplicating node lists
    parents = _Parents(graph, h_cost)
    heap: list[tuple[float, int]] = []
    z = start
    checks = 0
    expanded = 0
    verdict = np.zeros(graph.num_edges, dtype=np.int8)  # +1 free, −1 in collision, 0 unknown
    asked = np.zeros(graph.num_edges, dtype=bool)  # line 9 reached for this edge
    while not goal[z]:  # line 3
        expanded += 1
        fwd = graph.indices[graph.forward(z)]
        x_near = fwd[unvisited[fwd]]  # line 5: Near⁺(z) ∩ W
        if x_near.size:
            # x ∈ Near⁺(z) and z ∈ H: every x has a finite y_min
            y_min, best, edge = parents.query(x_near)
            ask = np.flatnonzero(verdict[edge] == 0)
            if ask.size:  # line 9: CollisionFree[y_min, x], with the next iterations' guesses
                batch = edge[ask]
                ahead = [graph.indices[graph.forward(v)] for _, v in peek(heap, lookahead)]
                if ahead:
                    xs = np.concatenate(ahead)
                    xs = xs[unvisited[xs]]
                    mark[xs] = np.arange(xs.size)
                    mark[x_near] = -1
                    xs = xs[mark[xs] == np.arange(xs.size)]  # once each, none of x_near
                    if xs.size:
                        e = parents.query(xs)[2]
                        batch = np.concatenate([batch, e[verdict[e] == 0]])
                verdict[batch] = np.where(check(batch), 1, -1)
            checks += int(np.count_nonzero(~asked[edge]))
            asked[edge] = True
            free = verdict[edge] > 0
            new = x_near[free]
            cost[new] = best[free]  # line 10: E ← E ∪ {(y_min, x)}
            parent[new] = y_min[free]
            edge_cost[new] = graph.cost[edge[free]]
            edge_tau[new] = graph.tau[edge[free]]
            unvisited[new] = False  # line 12
            h_cost[new] = cost[new]  # line 11 (H_new, merged below)
            if new.size:
                parents.joined(new, cost[new])
            for v in new.tolist():
                heapq.heappush(heap, (float(cost[v]), v))
        h_cost[z] = np.inf  # line 15: H ← (H ∪ H_new) \ {z}
        parents.left(z, fwd)
        if not heap:  # lines 16–18
            return failed("the wavefront H emptied before reaching the goal region "
                          f"({expanded} nodes expanded)", parent, cost, edge_cost, edge_tau,
                          checks, expanded)
        _, z = heapq.heappop(heap)  # line 19: z ← argmin_{y ∈ H} Cost[y]
    return solved(z, parent, cost, edge_cost, edge_tau, checks, expanded)
