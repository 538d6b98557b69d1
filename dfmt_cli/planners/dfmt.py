"""DFMT* (Algorithm 1): a lazily collision-checked tree grown by dynamic programming.

The for-loop over X_near (lines 6–13) is batched: every y_min is chosen from H before any x of
the batch joins the tree (new nodes go to H_new, which Algorithm 1 merges only after the loop),
so choosing all y_min first and checking all (y_min, x) edges at once is exactly the sequential
loop. Ties in line 8 go to the lowest node index; ties in line 16 to the lowest node index too.
As FMT* suggests, each collision result is kept: an edge found in collision is never checked
again when the same x picks the same y_min from a later wavefront.
"""

from __future__ import annotations

import heapq

import numpy as np
from numpy.typing import NDArray

from ..neighbours import NeighbourGraph
from .plan import EdgeChecker, Plan, failed, solved


def _gather(indptr: NDArray, nodes: NDArray) -> tuple[NDArray, NDArray]:
    """Flat CSR positions of the rows `nodes`, and the row offsets within that flat list."""
    starts = indptr[nodes]
    lengths = indptr[nodes + 1] - starts
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    flat = np.repeat(starts - offsets, lengths) + np.arange(int(lengths.sum()))
    return flat, offsets


def dfmt(graph: NeighbourGraph, start: int, goal: NDArray, check: EdgeChecker) -> Plan:
    """Run DFMT* from node `start` until a node with goal[node] is popped (Algorithm 1)."""
    N = graph.num_nodes
    cost = np.full(N, np.inf)  # Cost[·, T]
    parent = np.full(N, -1, dtype=np.int64)
    edge_cost = np.zeros(N)
    edge_tau = np.zeros(N)
    unvisited = np.ones(N, dtype=bool)  # W (line 2)
    in_wavefront = np.zeros(N, dtype=bool)  # H (line 2)
    cost[start] = 0.0
    unvisited[start] = False
    in_wavefront[start] = True
    heap: list[tuple[float, int]] = []
    z = start
    checks = 0
    expanded = 0
    colliding: set[int] = set()  # edges y·N + x found in collision: never checked twice
    while not goal[z]:  # line 3
        expanded += 1
        fwd = graph.indices[graph.forward(z)]
        x_near = fwd[unvisited[fwd]]  # line 5: Near⁺(z) ∩ W
        if x_near.size:
            # lines 7–8: y_min = argmin_{y ∈ Near⁻(x) ∩ H} Cost[y] + c*(y, x), for all x at once
            flat, offsets = _gather(graph.bwd_indptr, x_near)
            ys = graph.bwd_indices[flat]
            total = np.where(in_wavefront[ys], cost[ys] + graph.bwd_cost[flat], np.inf)
            best = np.minimum.reduceat(total, offsets)
            pos = np.where(total == np.repeat(best, np.diff(np.append(offsets, flat.size))),
                           np.arange(flat.size), flat.size)
            first = np.minimum.reduceat(pos, offsets)  # lowest index among the minimisers
            reachable = np.isfinite(best)
            x_near, first, best = x_near[reachable], first[reachable], best[reachable]
            y_min = ys[first]
            codes = y_min * N + x_near
            known = np.fromiter((c in colliding for c in codes.tolist()), bool, codes.size)
            free = np.zeros(x_near.size, dtype=bool)
            ask = np.flatnonzero(~known)
            if ask.size:  # line 9: CollisionFree[y_min, x]
                e = flat[first[ask]]
                free[ask] = check(y_min[ask], x_near[ask], graph.bwd_tau[e], graph.bwd_cost[e])
                checks += int(ask.size)
                colliding.update(codes[ask[~free[ask]]].tolist())
            new = x_near[free]
            cost[new] = best[free]  # line 10: E ← E ∪ {(y_min, x)}
            parent[new] = y_min[free]
            edge_cost[new] = graph.bwd_cost[flat[first[free]]]
            edge_tau[new] = graph.bwd_tau[flat[first[free]]]
            unvisited[new] = False  # line 12
            in_wavefront[new] = True  # line 11 (H_new, merged below)
            for v in new.tolist():
                heapq.heappush(heap, (float(cost[v]), v))
        in_wavefront[z] = False  # line 15: H ← (H ∪ H_new) \ {z}
        if not heap:  # lines 16–18
            return failed("the wavefront H emptied before reaching the goal region "
                          f"({expanded} nodes expanded)", parent, cost, edge_cost, edge_tau,
                          checks, expanded)
        _, z = heapq.heappop(heap)  # line 19: z ← argmin_{y ∈ H} Cost[y]
    return solved(z, parent, cost, edge_cost, edge_tau, checks, expanded)
