"""BDFMT*: DFMT* grown from both ends, the bidirectional version the paper's conclusion asks for.

A forward tree T⁺ grows from x_init over Near⁺ with costs-to-come Cost⁺, a backward tree T⁻
grows from every node of the goal region over Near⁻ with costs-to-go Cost⁻ (0 on X_goal), each
by Algorithm 1's lazily checked dynamic programming; the side with the smaller wavefront minimum
expands next (as BFMT* does), and the cheapest node found in both trees joins the two paths.
Costs are directed, c*[x, y] ≠ c*[y, x]: the backward tree connects x to its successor
y_min = argmin_{y ∈ Near⁺(x) ∩ H⁻} c*[x, y] + Cost⁻[y] and checks CollisionFree[x, y_min], an
edge of the same Near graph, so both trees share one verdict per edge (`LazyChecks`).

Pseudocode (`bdfmt` cites these lines; T^s = (V, E^s) for s ∈ {+, −}, Cost^s[∅] = ∞):

 1  V ← {x_init} ∪ SampleFree[N]; X_goal ← V ∩ M_goal; E⁺ ← ∅; E⁻ ← ∅
 2  W⁺ ← V \\ {x_init}; H⁺ ← {x_init}; z⁺ ← x_init                       (Cost⁺[x_init] = 0)
 3  W⁻ ← V \\ X_goal; H⁻ ← X_goal; z⁻ ← argmin_{y ∈ H⁻} Cost⁻[y]          (Cost⁻ = 0 on X_goal)
 4  μ ← Cost⁺[x_init] + Cost⁻[x_init]; x_meet ← x_init              (μ = ∞ unless x_init ∈ M_goal)
 5  while not Stop:
 6      s ← + if Cost⁺[z⁺] ≤ Cost⁻[z⁻] else −
 7      H_new ← Expand_s(z^s, μ)
 8      for x ∈ H_new: if Cost⁺[x] + Cost⁻[x] < μ: μ ← Cost⁺[x] + Cost⁻[x]; x_meet ← x
 9      z^s ← argmin_{y ∈ H^s} Cost^s[y]                                  (∅ when H^s = ∅)
10  if μ = ∞: return Failure
11  return Path[x_meet, T⁺] followed by Path[x_meet, T⁻]

Stop = (H⁺ = H⁻ = ∅) or (μ < ∞ and (first connection or μ ≤ Cost⁺[z⁺] + Cost⁻[z⁻])). The
default is the best path; `termination="first"` stops at the first meeting.
Expand₊(z, μ) is Algorithm 1, lines 4–15, on T⁺, W⁺, H⁺, except that an x ∈ X_near whose
c_x = Cost⁺[y_min] + c*[y_min, x] has c_x + L⁻(x) ≥ μ is skipped (neither checked nor connected;
it stays in W⁺), with L⁻(x) = Cost⁻[x] if x ∈ T⁻ and Cost⁻[z⁻] otherwise: no meeting through x
could beat μ (nothing is skipped while μ = ∞, so without a meeting T⁺ grows exactly as DFMT*'s
tree and BDFMT* solves whenever DFMT* does). Expand₋(z, μ) is the same on the transposed graph:
X_near ← Near⁻[V∖{z}, z, r] ∩ W⁻; for x ∈ X_near: Y_near ← Near⁺[V∖{x}, x, r] ∩ H⁻, y_min ←
argmin_{y ∈ Y_near} c*[x, y] + Cost⁻[y], the same skip with L⁺, and if CollisionFree[x, y_min]:
x joins T⁻ by (x, y_min).
Ties: line 6 goes forward, line 9 (either side) and y_min go to the lowest node index, line 8
keeps the earlier meeting and, within one H_new, the lowest index.

Why the best path is the Near graph's shortest path without obstacles (DPRM*'s cost). Let every
CollisionFree be true, connections optimal (τ*), d⁺(x) the graph's shortest cost from x_init to
x, d⁻(x) from x to X_goal, c_G = min_{X_goal} d⁺, and P = (p₀ = x_init, …, p_k ∈ X_goal) a
shortest path. "Closed" means expanded.
(a) c* is a quasi-metric: c*[x, y] ≤ c*[x, w] + c*[w, y] (π*[x, w] then π*[w, y] is a trajectory
    from x to y, and c* is the least cost of all of them), and (x, y) is an edge iff
    c*[x, y] < r (Near sets are exact; the start has no in-edges and the goal centre no
    out-edges, which no path uses). So any path from x to y costs ≥ c*[x, y].
(b) While μ > c_G, every p ∈ P joins T⁺ at Cost⁺ = d⁺(p) and T⁻ at Cost⁻ = d⁻(p), and line 7
    skips none of them; by induction over the expansions. p_j joins T⁺ while some z is
    expanded; let u be the last of p₀ … p_{j−1} outside W⁺ as it starts. u's successor on P is
    in W⁺, so u is not closed (it would have joined when u was, checks never fail and P is
    never skipped), so u ∈ H⁺ with Cost⁺[u] = d⁺(u), and by (a) d⁺(p_j) ≥ Cost⁺[u] + c*[u, p_j].
    If c*[u, p_j] < r, u ∈ Y_near, so c_{p_j} ≤ d⁺(p_j); otherwise d⁺(p_j) ≥ Cost⁺[u] + r ≥
    Cost⁺[z] + r > Cost⁺[z] + c*[z, p_j] ≥ c_{p_j} (z ∈ Y_near, Cost⁺[z] ≤ Cost⁺[u] by line 9).
    c_{p_j} is a path's cost, so c_{p_j} = d⁺(p_j). Skip: L⁻(p_j) ≤ d⁻(p_j), since p_j ∈ T⁻ has
    Cost⁻ = d⁻, and otherwise its first successor w on P in T⁻ (p_k is a root) is not closed
    (as for u), so d⁻(p_j) ≥ Cost⁻[w] ≥ Cost⁻[z⁻]; hence c_{p_j} + L⁻(p_j) ≤ c_G < μ. Expand₋ is
    Algorithm 1 on the transpose, where (a) holds read backwards, with X_goal as one root.
(c) At Stop, μ = c_G. Suppose μ > c_G. Let p_a be P's first node not closed in T⁺ and p_b its
    last node not closed in T⁻. By (b) p_a ∈ H⁺ (its predecessor is closed) with
    Cost⁺[p_a] = d⁺(p_a) ≥ Cost⁺[z⁺], likewise p_b ∈ H⁻. If a ≤ b, c_G = d⁺(p_a) + c(P[a..b]) +
    d⁻(p_b) ≥ Cost⁺[z⁺] + Cost⁻[z⁻] ≥ μ at Stop. Otherwise (an empty H included) some p_i is in
    both trees, line 8 saw it when it joined the second, and μ ≤ d⁺(p_i) + d⁻(p_i) = c_G. Both
    contradict μ > c_G, and μ is a path's cost, so μ = c_G. ∎
Without the triangle inequality (a) this fails, for DFMT* as for BDFMT* (tests/planning show a
graph where it does); for fixed τ, c(τ) is not a quasi-metric, so there neither is exact.

What it keeps of Theorem IV.1. The theorem's proof (ES-LJ-MP:15a Thm VI.1, as for FMT*) takes,
on an event of probability 1 − O(N^{−η/D̃} log^{−1/D̃} N), sample waypoints x₀ … x_K tracing an
optimal path π with weak δ-clearance, whose connections and Near balls lie in M_free; it bounds
the Cost Algorithm 1 gives each waypoint by the cost of the traced path σ up to it, using only
lines 4–19 on one tree and the clearance. That argument applies to T⁺ verbatim and to T⁻, which
is Algorithm 1 for the time-reversed system x' = −Ax − Bu − c (linear affine, same cost, same D̃
and r_N, its R⁺ is Σ's R⁻) rooted at X_goal: Cost⁻[x_k] ≤ c(σ[k..K]). Steps (b) and (c) with
σ's waypoints in place of P's nodes (a closed waypoint's successor joins its tree on that event,
unless skipped, and a skip of x_k means μ ≤ c_{x_k} + L⁻(x_k) ≤ c(σ[0..k]) + c(σ[k..K])) give
μ ≤ c(σ) ≤ (1+ε)c(π) at Stop. So the best-path variant keeps the theorem's statement and rate
(the backward event at most doubles the failure probability). With obstacles near the trees, as
in DFMT*, μ can exceed c_G: Stop certifies the bound against every traced path, not against
every graph path. The first-connection variant keeps only that a path is found on that event,
not the cost bound.

The main loop reads against the lines above; line 7's batched, memoised and look-ahead checked
expansion is wavefront.py's (`Wavefront`, the same helpers for both sides; the skip also filters
the look-ahead). Only the nodes that join a tree can create a meeting (line 8), so μ costs
O(|H_new|) per step.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
from numpy.typing import NDArray

from ...world.settings import TERMINATIONS
from ..graph import NeighbourGraph
from .plan import LOOKAHEAD, EdgeChecker, LazyChecks, Plan, Tree, failed, met
from .wavefront import Wavefront

Useful = Callable[[NDArray, NDArray], NDArray]  # (nodes, their Cost) -> keep them?


def bdfmt(graph: NeighbourGraph, start: int, goal: NDArray, check: EdgeChecker, *,
          lookahead: int = LOOKAHEAD, termination: str = "best") -> Plan:
    """BDFMT* from node `start` to the nodes with goal[node] (module docstring, lines 1–11).

    termination: "best" returns the cheapest meeting of the two trees once no cheaper one can
    exist; "first" returns the first meeting.
    """
    if termination not in TERMINATIONS:
        raise ValueError(f"termination must be one of {TERMINATIONS}, got {termination!r}")
    checks = LazyChecks(graph.num_edges, check)
    forward = _Side(graph, np.array([start]), None)  # line 2
    backward = _Side(graph.reversed(), np.flatnonzero(goal), graph.bwd_edge)  # line 3
    meeting = _Meeting(forward.tree.cost, backward.tree.cost)
    meeting.offer(np.array([start]))  # line 4
    while not meeting.stop(forward.top, backward.top, first=termination == "first"):  # line 5
        side, other = (forward, backward) if forward.top <= backward.top else (  # line 6
            backward, forward)
        new = side.expand(checks, lookahead, partial(meeting.useful, other))  # lines 7, 9
        meeting.offer(new)  # line 8
    expanded = forward.expanded + backward.expanded
    if meeting.node < 0:  # line 10
        return failed("the wavefronts H⁺ and H⁻ emptied before the trees met "
                      f"({expanded} nodes expanded)", tree=forward.tree, checks=checks.asked,
                      expanded=expanded, backward=backward.tree)
    return met(meeting.node, tree=forward.tree, backward=backward.tree,  # line 11
               checks=checks.asked, expanded=expanded)


class _Side:
    """One tree of BDFMT*: Algorithm 1's T, W, H and z for one direction.

    `graph` is the Near graph (forward side) or its transpose (backward side, `reversed`);
    `edge_ids` maps its edge ids to the Near graph's (None: the same), so both sides ask one
    `LazyChecks` about the same edges.
    """

    def __init__(self, graph: NeighbourGraph, roots: NDArray, edge_ids: NDArray | None) -> None:
        self.graph, self.edge_ids = graph, edge_ids
        self.tree = Tree.rooted(graph.num_nodes, roots)
        self.unvisited = np.ones(graph.num_nodes, dtype=bool)  # W
        self.unvisited[roots] = False
        self.expanded = 0
        self.z: int | None = None  # ∅: the side is exhausted
        if roots.size:
            self.H = Wavefront(graph, int(roots[0]))  # z ← the lowest-index root (all Cost 0)
            self.H.add(roots[1:], np.zeros(roots.size - 1))
            self.z = int(roots[0])

    @property
    def top(self) -> float:
        """Cost[z], the minimum over H (inf once H is empty)."""
        return float("inf") if self.z is None else float(self.tree.cost[self.z])

    def _ids(self, edges: NDArray) -> NDArray:
        return edges if self.edge_ids is None else self.edge_ids[edges]

    def expand(self, checks: LazyChecks, lookahead: int, useful: Useful) -> NDArray:
        """Lines 7 and 9: Algorithm 1's lines 4–15 for z, then the next z. Returns H_new.

        useful(x, cost): whether x reached at Cost `cost` could still lie on a meeting cheaper
        than μ (line 7's rule); the others are neither checked nor connected."""
        z, H, W = self.z, self.H, self.unvisited
        assert z is not None
        self.expanded += 1
        near = self.graph.successors(z)
        x_near = near[W[near]]  # Algorithm 1, line 5: X_near ← Near(z) ∩ W
        new = x_near[:0]
        if x_near.size:  # Algorithm 1, lines 6–14, for every x ∈ X_near at once (dfmt.py)
            y_min, cost, edge = H.best_parents(x_near)  # Algorithm 1, lines 7–8
            keep = useful(x_near, cost)  # BDFMT* line 7: skip the x that cannot beat μ
            x_near, y_min, cost, edge = x_near[keep], y_min[keep], cost[keep], edge[keep]
            free = checks.free(self._ids(edge), lambda: [  # Algorithm 1, line 9
                self._ids(e) for e in H.guesses(lookahead, W, x_near, useful)])
            new = x_near[free]
            self.tree.connect(new, y_min[free], cost[free], edge[free], self.graph)  # line 10
            H.add(new, cost[free])  # Algorithm 1, line 11
            W[new] = False  # Algorithm 1, line 12
        H.remove(z, near)  # Algorithm 1, line 15: H ← (H ∪ H_new) \ {z}
        self.z = None if H.empty() else H.pop_min()  # BDFMT* line 9 (Algorithm 1, 16 and 19)
        return new


class _Meeting:
    """μ and x_meet (lines 4 and 8): the cheapest node found in both trees so far."""

    def __init__(self, cost_to_come: NDArray, cost_to_go: NDArray) -> None:
        self.cost_to_come, self.cost_to_go = cost_to_come, cost_to_go
        self.mu = float("inf")
        self.node = -1

    def offer(self, new: NDArray) -> None:
        """Nodes that just joined a tree: those in the other tree too are meetings."""
        if not new.size:
            return
        total = self.cost_to_come[new] + self.cost_to_go[new]  # inf unless in both trees
        k = int(np.argmin(total))  # the first minimum: the lowest node index of H_new
        if total[k] < self.mu:
            self.mu, self.node = float(total[k]), int(new[k])

    def useful(self, other: _Side, xs: NDArray, cost: NDArray) -> NDArray:
        """Line 7's rule, for nodes xs about to join one tree at Cost `cost`: a meeting through
        x costs at least cost + Cost[x] in the other tree if x is in it, cost + that tree's
        minimum Cost[z] otherwise; keep the x for which that bound is below μ. Before the first
        meeting nothing is skipped: with the other side exhausted its minimum is ∞, yet its
        tree may still be met."""
        if self.node < 0:
            return np.ones(xs.size, dtype=bool)
        there = other.tree.cost[xs]
        return cost + np.where(np.isfinite(there), there, other.top) < self.mu

    def stop(self, top_forward: float, top_backward: float, *, first: bool) -> bool:
        """Stop (line 5): both wavefronts empty, or a meeting that is the first one asked for,
        or one no later meeting can undercut (μ ≤ Cost⁺[z⁺] + Cost⁻[z⁻])."""
        if top_forward == top_backward == float("inf"):
            return True
        return self.node >= 0 and (first or self.mu <= top_forward + top_backward)
