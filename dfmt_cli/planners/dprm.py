"""DPRM*: the shortest path in the directed graph of all collision-free Near connections.

Dijkstra from the start, stopping when a goal node is settled. Edges are collision-checked
lazily but exactly: an edge (u, v) is checked only when u is settled and Cost[u] + c(u, v) would
improve v, which is the only moment the edge can matter, so the result is the shortest path of
the fully checked graph. All such edges of one settled node are checked in one batch, together
with the edges the next `lookahead` queue entries would ask about as the costs stand now (their
verdicts are kept; a guess that later turns out unneeded only costs a wasted check, as in
dfmt.py). `Plan.collision_checks` counts the edges the search itself asked about.
"""

from __future__ import annotations

import heapq

import numpy as np

from ..neighbours import NeighbourGraph
from .plan import EdgeChecker, Plan, failed, peek, solved


def _improving(graph: NeighbourGraph, u: int, c_u: float, cost: np.ndarray,
               settled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge ids out of u that would improve an unsettled target, and those totals."""
    sl = graph.forward(u)
    vs = graph.indices[sl]
    total = c_u + graph.cost[sl]
    improving = np.flatnonzero(~settled[vs] & (total < cost[vs]))
    return sl.start + improving, total[improving]


def dprm(graph: NeighbourGraph, start: int, goal: np.ndarray, check: EdgeChecker, *,
         lookahead: int = 12) -> Plan:
    N = graph.num_nodes
    cost = np.full(N, np.inf)
    parent = np.full(N, -1, dtype=np.int64)
    edge_cost = np.zeros(N)
    edge_tau = np.zeros(N)
    settled = np.zeros(N, dtype=bool)
    cost[start] = 0.0
    heap: list[tuple[float, int]] = [(0.0, start)]
    verdict = np.zeros(graph.num_edges, dtype=np.int8)  # +1 free, −1 in collision, 0 unknown
    asked = np.zeros(graph.num_edges, dtype=bool)
    checks = 0
    expanded = 0
    while heap:
        c_u, u = heapq.heappop(heap)
        if settled[u] or c_u > cost[u]:
            continue  # a stale queue entry
        settled[u] = True
        expanded += 1
        if goal[u]:
            return solved(u, parent, cost, edge_cost, edge_tau, checks, expanded)
        edges, total = _improving(graph, u, c_u, cost, settled)
        if not edges.size:
            continue
        unknown = edges[verdict[edges] == 0]
        if unknown.size:
            batch = [unknown]
            for c_v, v in peek(heap, lookahead, lambda c, v: not settled[v] and c <= cost[v]):
                guess = _improving(graph, v, c_v, cost, settled)[0]
                batch.append(guess[verdict[guess] == 0])
            ask = np.unique(np.concatenate(batch))
            verdict[ask] = np.where(check(ask), 1, -1)
        checks += int(np.count_nonzero(~asked[edges]))
        asked[edges] = True
        for k in np.flatnonzero(verdict[edges] > 0).tolist():
            e = int(edges[k])
            v = int(graph.indices[e])
            cost[v] = total[k]
            parent[v] = u
            edge_cost[v] = graph.cost[e]
            edge_tau[v] = graph.tau[e]
            heapq.heappush(heap, (float(total[k]), v))
    return failed(f"the goal region is not reachable in the graph ({expanded} nodes settled)",
                  parent, cost, edge_cost, edge_tau, checks, expanded)
