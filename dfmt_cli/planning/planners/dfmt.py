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

from ..graph import NeighbourGraph, csr_rows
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


def _best_parents(graph: NeighbourGraph, xs: NDArray, h_cost: NDArray, bwd_len: NDArray
                  ) -> tuple[NDArray, NDArray, NDArray]:
    """Lines 7–8 for every x of xs at once: y_min = argmin_{y ∈ Near⁻(x) ∩ H} Cost[y] + c*(y, x)
    (the lowest node index among ties), that total, and the edge id of (y_min, x). h_cost[y] is
    Cost[y] for y ∈ H and inf elsewhere; every x must have a neighbour in H. bwd_len: the
    lengths of the Near⁻ lists."""
    flat, offsets, lengths = csr_rows(graph.bwd_indptr, bwd_len, xs)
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
        self.bwd_len = graph.in_degree
        self.fwd_len = graph.out_degree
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
        e, _, lengths = csr_rows(g.indptr, self.fwd_len, new)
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
