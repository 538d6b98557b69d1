"""The wavefront H of Algorithm 1 with its y_min bookkeeping, as numpy calls around compiled
updates: BDFMT* (bdfmt.py) expands both of its trees with it. DFMT*'s compiled loop
(dfmt_jit.py) keeps the same state in arrays and follows the same rules: lines 6–14 for every
x ∈ X_near at once (each y_min chosen from H before any x joins the tree), ties to the lowest
node index, and y_min entries kept up to date instead of rescanned (`Parents`).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..graph import NeighbourGraph
from .plan import peek


class Wavefront:
    """H: its members' costs-to-come (inf for y ∉ H), a binary heap for line 19, and the
    y_min bookkeeping of lines 7–8 (`Parents`)."""

    def __init__(self, graph: NeighbourGraph, root: int) -> None:
        self.graph = graph
        self.cost = np.full(graph.num_nodes, np.inf)
        self.cost[root] = 0.0
        self.heap: list[tuple[float, int]] = []
        self.parents = Parents(graph, self.cost)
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


class Parents:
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
