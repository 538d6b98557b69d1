"""DPRM*: the shortest path in the directed graph of all collision-free Near connections.

Dijkstra from the start, stopping when a goal node is settled. Edges are collision-checked
lazily but exactly: an edge (u, v) is checked only when u is settled and Cost[u] + c(u, v) would
improve v, which is the only moment the edge can matter, so the result is the shortest path of
the fully checked graph. All such edges of one settled node are checked in one batch.
"""

from __future__ import annotations

import heapq

import numpy as np

from ..neighbours import NeighbourGraph
from .plan import EdgeChecker, Plan, failed, solved


def dprm(graph: NeighbourGraph, start: int, goal: np.ndarray, check: EdgeChecker) -> Plan:
    N = graph.num_nodes
    cost = np.full(N, np.inf)
    parent = np.full(N, -1, dtype=np.int64)
    edge_cost = np.zeros(N)
    edge_tau = np.zeros(N)
    settled = np.zeros(N, dtype=bool)
    cost[start] = 0.0
    heap: list[tuple[float, int]] = [(0.0, start)]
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
        sl = graph.forward(u)
        vs = graph.indices[sl]
        total = c_u + graph.cost[sl]
        improving = ~settled[vs] & (total < cost[vs])
        if not improving.any():
            continue
        idx = np.nonzero(improving)[0]
        free = check(np.full(idx.size, u), vs[idx], graph.tau[sl][idx], graph.cost[sl][idx])
        checks += int(idx.size)
        for k in idx[free].tolist():
            v = int(vs[k])
            cost[v] = total[k]
            parent[v] = u
            edge_cost[v] = graph.cost[sl][k]
            edge_tau[v] = graph.tau[sl][k]
            heapq.heappush(heap, (float(total[k]), v))
    return failed(f"the goal region is not reachable in the graph ({expanded} nodes settled)",
                  parent, cost, edge_cost, edge_tau, checks, expanded)
