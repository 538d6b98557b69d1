"""DFMT*'s main loop (Algorithm 1, lines 3–19) compiled, run by dfmt.dfmt until it needs
collision verdicts it does not have.

`expand` runs the wavefront from the state it is given until the goal is popped, H empties, or
line 9 asks about an edge whose verdict is unknown. Then it writes those edges, and the ones the
next `lookahead` wavefront nodes would ask about as H stands (LazyChecks' guesses, plan.py), to
`request` and returns; the caller checks them and calls again, and the same iteration starts
over. Restarting it is exact: nothing of the wavefront, the tree or W has changed since the
iteration began, and the y_min entries its first pass filled are exact as H stands (the scans
are idempotent), so each iteration completes once, with every verdict known.

Per wavefront node the loop touches only Near⁺(z) and the look-ahead's Near⁺ sets; interpreted,
the same iteration cost ≈ 20 µs in numpy calls and heap pushes (measured on the maze).
tests/planning/test_planners.py runs the literal Algorithm 1 against it, ties included.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...jit import borrowing, kernel
from .parents_jit import joined, left, scan

NEEDS_VERDICTS, REACHED, EMPTIED = 0, 1, 2  # what `expand` returned
# `state`'s entries: z, nodes expanded, edges asked about (Algorithm 1's count), H's size,
# edges in `request`, and the stamp that marks nodes seen by the current look-ahead
STATE = ("z", "expanded", "asked", "h_size", "requested", "stamp")
Z, EXPANDED, ASKED, H_SIZE, REQUESTED, STAMP = range(len(STATE))


@borrowing
def _before(c1: float, v1: int, c2: float, v2: int) -> bool:
    """Heap order: by Cost, then by node index (line 19's ties go to the lowest index)."""
    return c1 < c2 or (c1 == c2 and v1 < v2)


@borrowing
def push(h_key: NDArray, h_node: NDArray, size: int, c: float, v: int) -> int:
    """v joins the binary heap at key c; returns the new size."""
    i = size
    while i > 0:
        p = (i - 1) // 2
        if not _before(c, v, h_key[p], h_node[p]):
            break
        h_key[i], h_node[i] = h_key[p], h_node[p]
        i = p
    h_key[i], h_node[i] = c, v
    return size + 1


@borrowing
def pop(h_key: NDArray, h_node: NDArray, size: int) -> int:
    """Remove the heap's first node and return it (the heap then holds size − 1)."""
    top = h_node[0]
    size -= 1
    c, v = h_key[size], h_node[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and _before(h_key[child + 1], h_node[child + 1], h_key[child],
                                        h_node[child]):
            child += 1
        if not _before(h_key[child], h_node[child], c, v):
            break
        h_key[i], h_node[i] = h_key[child], h_node[child]
        i = child
    if size > 0:
        h_key[i], h_node[i] = c, v
    return top


@borrowing
def peek(h_key: NDArray, h_node: NDArray, size: int, k: int, front: NDArray,
         out: NDArray) -> int:
    """The nodes of the k first heap entries, in order, into `out` (plan.peek: a best-first walk
    down the heap's tree); `front` is scratch of at least k + 1 entries. Returns their count."""
    n, nf = 0, 0
    if size > 0 and k > 0:
        front[0] = 0
        nf = 1
    while nf > 0 and n < k:
        b = 0
        for j in range(1, nf):
            if _before(h_key[front[j]], h_node[front[j]], h_key[front[b]], h_node[front[b]]):
                b = j
        i = front[b]
        nf -= 1
        front[b] = front[nf]
        out[n] = h_node[i]
        n += 1
        for child in (2 * i + 1, 2 * i + 2):
            if child < size:
                front[nf] = child
                nf += 1
    return n


@borrowing
def _unknown_parent_edges(xs: NDArray, edge: NDArray, verdict: NDArray, request: NDArray,
                          n: int) -> int:
    """Append to request[:n] the edges (y_min, x) of the xs whose verdict is unknown (distinct
    xs: distinct edges); returns the new count."""
    for x in xs:
        if verdict[edge[x]] == 0:
            request[n] = edge[x]
            n += 1
    return n


@borrowing
def _guesses(x_near: NDArray, indptr: NDArray, indices: NDArray, bwd_indptr: NDArray,
             bwd_indices: NDArray, bwd_cost: NDArray, bwd_edge: NDArray, h_cost: NDArray,
             unvisited: NDArray, h_key: NDArray, h_node: NDArray, known: NDArray, y: NDArray,
             best: NDArray, edge: NDArray, mark: NDArray, verdict: NDArray, scratch: NDArray,
             front: NDArray, request: NDArray, n: int, state: NDArray, lookahead: int) -> int:
    """Append to request[:n] the unknown parent edges of the x the next `lookahead` wavefront
    nodes would ask line 9 about (once each, none of x_near); returns the new count."""
    stamp = state[STAMP] + 1
    state[STAMP] = stamp
    for x in x_near:
        mark[x] = stamp
    ahead = scratch[:lookahead]
    count = peek(h_key, h_node, state[H_SIZE], lookahead, front, ahead)
    xs = scratch[lookahead:]
    m = 0
    for j in range(count):
        v = ahead[j]
        for k in range(indptr[v], indptr[v + 1]):
            x = indices[k]
            if unvisited[x] and mark[x] != stamp:
                mark[x] = stamp
                xs[m] = x
                m += 1
    scan(xs[:m], bwd_indptr, bwd_indices, bwd_cost, bwd_edge, h_cost, known, y, best, edge)
    return _unknown_parent_edges(xs[:m], edge, verdict, request, n)  # none of x_near's


@kernel
def expand(indptr: NDArray, indices: NDArray, gcost: NDArray, gtau: NDArray,
           bwd_indptr: NDArray, bwd_indices: NDArray, bwd_cost: NDArray, bwd_edge: NDArray,
           goal: NDArray, parent: NDArray, cost: NDArray, edge_cost: NDArray,
           edge_tau: NDArray, unvisited: NDArray, h_cost: NDArray, h_key: NDArray,
           h_node: NDArray, known: NDArray, y: NDArray, best: NDArray, edge: NDArray,
           mark: NDArray, verdict: NDArray, seen: NDArray, buffers: NDArray,
           new_cost: NDArray, front: NDArray, request: NDArray, state: NDArray,
           lookahead: int) -> int:
    """Algorithm 1, lines 3–19, from z = state[Z] (module docstring); returns REACHED (z is in
    the goal region), EMPTIED (line 17) or NEEDS_VERDICTS (request[:state[REQUESTED]])."""
    x_buf, new, scratch = buffers[0], buffers[1], buffers[2]
    z = state[Z]
    while not goal[z]:  # line 3
        m = 0
        for k in range(indptr[z], indptr[z + 1]):  # line 5: X_near ← Near⁺(z) ∩ W
            x = indices[k]
            if unvisited[x]:
                x_buf[m] = x
                m += 1
        x_near = x_buf[:m]
        # lines 7–8 for every x ∈ X_near at once: y_min chosen before any x joins the tree
        scan(x_near, bwd_indptr, bwd_indices, bwd_cost, bwd_edge, h_cost, known, y, best, edge)
        n = _unknown_parent_edges(x_near, edge, verdict, request, 0)  # line 9 needs these
        if n:
            state[REQUESTED] = _guesses(x_near, indptr, indices, bwd_indptr, bwd_indices,
                                        bwd_cost, bwd_edge, h_cost, unvisited, h_key, h_node,
                                        known, y, best, edge, mark, verdict, scratch, front,
                                        request, n, state, lookahead)
            return NEEDS_VERDICTS
        joining = 0
        for x in x_near:
            e = edge[x]
            if not seen[e]:
                seen[e] = True
                state[ASKED] += 1
            if verdict[e] > 0:  # line 9: CollisionFree(y_min, x)
                parent[x] = y[x]  # line 10: E ← E ∪ {(y_min, x)}
                cost[x] = best[x]
                edge_cost[x] = gcost[e]
                edge_tau[x] = gtau[e]
                unvisited[x] = False  # line 12: W ← W \ {x}
                new[joining] = x
                new_cost[joining] = best[x]
                joining += 1
        for j in range(joining):  # line 11: H_new ← H_new ∪ {x}, merged by line 15
            h_cost[new[j]] = new_cost[j]
            state[H_SIZE] = push(h_key, h_node, state[H_SIZE], new_cost[j], new[j])
        joined(new[:joining], new_cost[:joining], indptr, indices, gcost, known, y, best, edge)
        state[EXPANDED] += 1
        h_cost[z] = math.inf  # line 15: H ← (H ∪ H_new) \ {z}
        left(z, indices[indptr[z]:indptr[z + 1]], y, known)
        if state[H_SIZE] == 0:  # line 16
            return EMPTIED  # line 17
        z = pop(h_key, h_node, state[H_SIZE])  # line 19: z ← argmin_{y ∈ H} Cost[y]
        state[H_SIZE] -= 1
        state[Z] = z
    return REACHED


def scratch(num_nodes: int, lookahead: int) -> tuple[NDArray, NDArray, NDArray]:
    """`expand`'s buffers (X_near, the joining nodes, the look-ahead: each at most every node
    once), their costs, and the look-ahead's heap walk."""
    return (np.empty((3, num_nodes + lookahead), dtype=np.int64), np.empty(num_nodes),
            np.empty(lookahead + 2, dtype=np.int64))
