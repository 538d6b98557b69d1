"""DFMT* (Algorithm 1): a lazily collision-checked tree grown by dynamic programming.

`dfmt` reads line by line against Algorithm 1; two optimisations live in the helpers beside it
and change nothing it computes (tests/test_planners.py runs a literal transcription of
Algorithm 1 against it, ties included):

- Lines 6–13 run for all x ∈ X_near at once. Every y_min is chosen from H before any x of the
  batch joins the tree (new nodes go to H_new, which line 15 merges only after the loop), so
  choosing all y_min first and checking all (y_min, x) edges together is the sequential loop.
  Ties in line 8 go to the lowest node index; ties in line 19 to the lowest node index too.
- Lines 7–8 are not rescanned for every x: `_Parents` keeps each x's y_min up to date as H
  changes (a node joining H can only improve it; a node leaving H invalidates the entries it
  was y_min of), which is exact and spares most scans of Near⁻(x).

Collision checks go through `LazyChecks` (plan.py): each verdict is kept, as FMT* suggests, and
the edges the next wavefront nodes would ask about are checked in the same call.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from functools import partial

import numpy as np
from numpy.typing import NDArray

from ..graph import NeighbourGraph
from .plan import LOOKAHEAD, EdgeChecker, LazyChecks, Plan, Tree, failed, peek, solved


def dfmt(graph: NeighbourGraph, start: int, goal: NDArray, check: EdgeChecker, *,
         lookahead: int = LOOKAHEAD) -> Plan:
    """DFMT* from node `start` until a node with goal[node] is popped (Algorithm 1)."""
    tree = Tree.rooted(graph.num_nodes, start)  # line 1: V = nodes of the graph, E ← ∅
    unvisited = np.ones(graph.num_nodes, dtype=bool)  # line 2: W ← V \ {x_init}
    unvisited[start] = False
    H = _Wavefront(graph, start)  # line 2: H ← {x_init}
    checks = LazyChecks(graph.num_edges, check)
    z, expanded = start, 0  # line 2: z ← x_init
    while not goal[z]:  # line 3
        expanded += 1
        near = graph.successors(z)
        x_near = near[unvisited[near]]  # line 5: X_near ← Near⁺(z) ∩ W
        if x_near.size:  # lines 6–14, for every x ∈ X_near at once
            y_min, cost, edge = H.best_parents(x_near)  # lines 7–8
            free = checks.free(edge, partial(H.guesses, lookahead, unvisited, x_near))  # line 9
            new = x_near[free]
            tree.connect(new, y_min[free], cost[free], edge[free], graph)  # line 10
            H.add(new, cost[free])  # line 11: H_new ← H_new ∪ {x}
            unvisited[new] = False  # line 12: W ← W \ {x}
        H.remove(z, near)  # line 15: H ← (H ∪ H_new) \ {z}
        if H.empty():  # line 16
            return failed("the wavefront H emptied before reaching the goal region "  # line 17
                          f"({expanded} nodes expanded)", tree=tree, checks=checks.asked,
                          expanded=expanded)
        z = H.pop_min()  # line 19: z ← argmin_{y ∈ H} Cost[y]
    return solved(z, tree=tree, checks=checks.asked, expanded=expanded)  # line 21


class _Wavefront:
    """H: its members' costs-to-come (inf for y ∉ H), a binary heap for line 19, and the
    y_min bookkeeping of lines 7–8 (`_Parents`)."""

    def __init__(self, graph: NeighbourGraph, root: int) -> None:
        self.graph = graph
        self.cost = np.full(graph.num_nodes, np.inf)
        self.cost[root] = 0.0
        self.heap: list[tuple[float, int]] = []
        self.parents = _Parents(graph, self.cost)
        self.mark = np.full(graph.num_nodes, -1, dtype=np.int64)

    def best_parents(self, xs: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """y_min, Cost[y_min] + c*(y_min, x) and the edge id of (y_min, x), per x ∈ xs."""
        return self.parents.query(xs)

    def guesses(self, lookahead: int, unvisited: NDArray, x_near: NDArray,
                useful: Callable[[NDArray, NDArray], NDArray] | None = None) -> list[NDArray]:
        """The parent edges the next `lookahead` wavefront nodes would ask line 9 about as H
        stands now (their X_near and y_min), for LazyChecks to check along; with `useful`
        (x, Cost → keep), only those of the x it keeps."""
        ahead = [self.graph.successors(v) for _, v in peek(self.heap, lookahead)]
        if not ahead:
            return []
        xs = np.concatenate(ahead)
        xs = xs[unvisited[xs]]
        # once each and none of this X_near, in O(len) with a scratch array (no sorting)
        self.mark[xs] = np.arange(xs.size)
        self.mark[x_near] = -1
        xs = xs[self.mark[xs] == np.arange(xs.size)]
        if not xs.size:
            return []
        _, cost, edge = self.parents.query(xs)
        return [edge if useful is None else edge[useful(xs, cost)]]

    def add(self, new: NDArray, cost: NDArray) -> None:
        """The nodes `new` join H at Cost `cost`. Their y_min entries are not read before
        the next iteration, so H_new needs no separate set (module docstring)."""
        self.cost[new] = cost
        if new.size:
            self.parents.joined(new, cost)
        for c, v in zip(cost.tolist(), new.tolist(), strict=True):
            heapq.heappush(self.heap, (c, v))

    def remove(self, z: int, near_z: NDArray) -> None:
        """z leaves H (Near⁺(z) = near_z)."""
        self.cost[z] = np.inf
        self.parents.left(z, near_z)

    def empty(self) -> bool:
        return not self.heap

    def pop_min(self) -> int:
        return heapq.heappop(self.heap)[1]


class _Parents:
    """Lines 7–8 kept up to date instead of recomputed: for each x, y_min = argmin over
    Near⁻(x) ∩ H of Cost[y] + c*(y, x) (lowest index among ties), its total and edge id.

    A scan of Near⁻(x) fills an x's entry; when nodes join H their Near⁺ entries are
    improved in place (a new y can only lower the minimum); when a node leaves H the entries it
    was y_min of go stale and are scanned again on their next use. Entries of other x are
    exact throughout, so `query` returns what a fresh scan would.
    """

    def __init__(self, graph: NeighbourGraph, h_cost: NDArray) -> None:
        from . import parents_jit  # numba, on first use only

        self.jit = parents_jit
        N = graph.num_nodes
        self.graph, self.h_cost = graph, h_cost
        self.known = np.zeros(N, dtype=bool)
        self.y = np.full(N, -1, dtype=np.int64)
        self.best = np.full(N, np.inf)
        self.edge = np.zeros(N, dtype=np.int64)

    def query(self, xs: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        g = self.graph
        self.jit.scan(xs, g.bwd_indptr, g.bwd_indices, g.bwd_cost, g.bwd_edge, self.h_cost,
                         self.known, self.y, self.best, self.edge)
        return self.y[xs], self.best[xs], self.edge[xs]

    def joined(self, new: NDArray, cost: NDArray) -> None:
        """The nodes `new` (with Cost `cost`) entered H."""
        g = self.graph
        self.jit.joined(new, cost, g.indptr, g.indices, g.cost, self.known, self.y,
                           self.best, self.edge)

    def left(self, z: int, fwd: NDArray) -> None:
        """z (with Near⁺(z) = fwd) left H: its children-to-be must scan again."""
        self.jit.left(z, fwd, self.y, self.known)
