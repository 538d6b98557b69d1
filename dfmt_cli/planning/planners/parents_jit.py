"""The y_min bookkeeping of Algorithm 1 lines 7–8, compiled: called by DFMT*'s compiled loop
(dfmt_jit.expand) and, for BDFMT*'s two trees, by wavefront.Parents, once per wavefront node
each. The semantics are wavefront.Parents' (ties to the lowest node index; an x's entry is exact
whenever it is marked known); tests/planning/test_planners.py runs the literal Algorithm 1
against the planners that use them."""

from __future__ import annotations

import math

from numpy.typing import NDArray

from ...jit import borrowing


@borrowing
def scan(xs: NDArray, bwd_indptr: NDArray, bwd_indices: NDArray, bwd_cost: NDArray,
         bwd_edge: NDArray, h_cost: NDArray, known: NDArray, y: NDArray, best: NDArray,
         edge: NDArray) -> None:
    """Fill the entries of the xs not known: y_min = argmin over Near⁻(x) ∩ H of
    Cost[y] + c*(y, x), the first (lowest index) among ties, its total and edge id."""
    for x in xs:
        if known[x]:
            continue
        lowest = math.inf
        at = -1
        for k in range(bwd_indptr[x], bwd_indptr[x + 1]):
            total = h_cost[bwd_indices[k]] + bwd_cost[k]
            if total < lowest:
                lowest = total
                at = k
        y[x] = bwd_indices[at] if at >= 0 else -1
        best[x] = lowest
        edge[x] = bwd_edge[at] if at >= 0 else 0
        known[x] = True


@borrowing
def joined(new: NDArray, cost: NDArray, indptr: NDArray, indices: NDArray, gcost: NDArray,
           known: NDArray, y: NDArray, best: NDArray, edge: NDArray) -> None:
    """The nodes `new` entered H at Cost `cost`: improve the known entries of their Near⁺
    (the lowest (total, y) wins, as a fresh scan would decide)."""
    for k in range(new.size):
        v = new[k]
        for e in range(indptr[v], indptr[v + 1]):
            x = indices[e]
            if not known[x]:
                continue
            total = cost[k] + gcost[e]
            if total < best[x] or (total == best[x] and v < y[x]):
                y[x] = v
                best[x] = total
                edge[x] = e


@borrowing
def left(z: int, near_z: NDArray, y: NDArray, known: NDArray) -> None:
    """z left H: the entries it was y_min of go stale."""
    for x in near_z:
        if y[x] == z:
            known[x] = False
