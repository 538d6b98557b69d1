"""DFMT* (Algorithm 1): a lazily collision-checked tree grown by dynamic programming.

Lines 1–2 are set up here and lines 3–19 run compiled (`dfmt_jit.expand`, which cites them line
by line), returning to `dfmt` only when line 9 needs collision verdicts it lacks. Two
optimisations live in it and change nothing it computes (tests/test_planners.py runs a literal
transcription of Algorithm 1 against it, ties included):

- Lines 6–13 run for all x ∈ X_near at once. Every y_min is chosen from H before any x of the
  batch joins the tree (new nodes go to H_new, which line 15 merges only after the loop), so
  choosing all y_min first and checking all (y_min, x) edges together is the sequential loop.
  Ties in line 8 go to the lowest node index; ties in line 19 to the lowest node index too.
- Lines 7–8 are not rescanned for every x: each x's y_min is kept up to date as H changes (a
  node joining H can only improve it; a node leaving H invalidates the entries it was y_min
  of), which is exact and spares most scans of Near⁻(x) (`parents_jit`).

Collision checks go through `LazyChecks` (plan.py): each verdict is kept, as FMT* suggests, and
the edges the next wavefront nodes would ask about are checked in the same call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..graph import NeighbourGraph
from .plan import LOOKAHEAD, EdgeChecker, LazyChecks, Plan, Tree, failed, solved


def dfmt(graph: NeighbourGraph, start: int, goal: NDArray, check: EdgeChecker, *,
         lookahead: int = LOOKAHEAD) -> Plan:
    """DFMT* from node `start` until a node with goal[node] is popped (Algorithm 1)."""
    from . import dfmt_jit  # numba, on first use only

    N = graph.num_nodes
    tree = Tree.rooted(N, start)  # line 1: V = nodes of the graph, E ← ∅
    unvisited = np.ones(N, dtype=bool)  # line 2: W ← V \ {x_init}
    unvisited[start] = False
    h_cost = np.full(N, np.inf)  # line 2: H ← {x_init}, Cost[x_init] = 0 (inf: not in H)
    h_cost[start] = 0.0
    state = np.zeros(len(dfmt_jit.STATE), dtype=np.int64)
    state[dfmt_jit.Z] = start  # line 2: z ← x_init
    checks = LazyChecks(graph.num_edges, check)
    g = graph  # the arrays in `expand`'s order
    buffers, new_cost, front = dfmt_jit.scratch(N, lookahead)
    request = np.empty(N + 1, dtype=np.int64)  # x_near's and the look-ahead's: each x once
    arrays = (g.indptr, g.indices, g.cost, g.tau, g.bwd_indptr, g.bwd_indices, g.bwd_cost,
              g.bwd_edge, np.ascontiguousarray(goal, dtype=bool), tree.parent, tree.cost,
              tree.edge_cost, tree.edge_tau, unvisited, h_cost,
              np.empty(N), np.empty(N, dtype=np.int64),  # H's heap: keys and nodes
              np.zeros(N, dtype=bool), np.full(N, -1, dtype=np.int64), np.full(N, np.inf),
              np.zeros(N, dtype=np.int64),  # y_min entries: known, y, total, edge id
              np.zeros(N, dtype=np.int64),  # the look-ahead's marks (stamps, state[STAMP])
              checks.verdict, checks.seen, buffers, new_cost, front, request, state, lookahead)
    while (outcome := dfmt_jit.expand(*arrays)) == dfmt_jit.NEEDS_VERDICTS:  # lines 3–19
        checks.settle(request[:state[dfmt_jit.REQUESTED]])  # line 9's CollisionFree
    expanded, asked = int(state[dfmt_jit.EXPANDED]), int(state[dfmt_jit.ASKED])
    if outcome == dfmt_jit.EMPTIED:
        return failed("the wavefront H emptied before reaching the goal region "  # line 17
                      f"({expanded} nodes expanded)", tree=tree, checks=asked,
                      expanded=expanded)
    return solved(int(state[dfmt_jit.Z]), tree=tree, checks=asked, expanded=expanded)  # line 21
