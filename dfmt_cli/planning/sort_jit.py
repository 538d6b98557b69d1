"""Stable counting sorts of edge arrays by node, compiled: how the Near search's blocks and the
Near graph's CSR arrays (graph.py) are put in order.

A counting sort is O(edges + nodes) and writes each array once, straight to its place: no
comparison sort, no permutation array, no gathered copies. That matters beyond the operation
count: a Near graph at N = 100 000 holds ~10⁷ edges (80 MB per array), and on a machine where
fresh memory costs milliseconds per megabyte (a virtual machine that returns freed pages to its
host) each avoided copy saved about a second. tests/planning/test_graph.py compares every
result with numpy's stable argsort.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..jit import kernel


@kernel
def count_nodes(nodes: NDArray, counts: NDArray) -> None:
    """counts[i] += how often node i occurs in nodes."""
    for k in range(nodes.size):
        counts[nodes[k]] += 1


@kernel
def _kept(dst: int, cost: float, below: float, goal: int, goal_mode: int) -> bool:
    """The filter of `count_sources` / `place_by_source`: c < below, and with goal_mode 0 only
    edges not into node `goal`, with 1 only those into it (−1: every edge)."""
    return cost < below and (goal_mode < 0 or (dst == goal) == (goal_mode == 1))


@kernel
def _moved(node: int, first_moved: int, shift: int) -> int:
    return node + shift if node >= first_moved else node


@kernel
def count_sources(src: NDArray, dst: NDArray, cost: NDArray, below: float, first_moved: int,
                  shift: int, goal_mode: int, counts: NDArray) -> None:
    """counts[i] += the pairs `place_by_source` would place at source i."""
    for k in range(src.size):
        if _kept(dst[k], cost[k], below, first_moved + 1, goal_mode):
            counts[_moved(src[k], first_moved, shift)] += 1


@kernel
def place_by_source(src: NDArray, dst: NDArray, cost: NDArray, tau: NDArray, verdict: NDArray,
                    below: float, first_moved: int, shift: int, goal_mode: int, slot: NDArray,
                    out_src: NDArray, out_dst: NDArray, out_cost: NDArray, out_tau: NDArray,
                    out_verdict: NDArray) -> None:
    """Copy pair k to position slot[i] of the out arrays, i its source, and advance that slot:
    pairs placed part after part end up grouped by source, each source's in the order they
    came. Only pairs with cost < below (and the `_kept` goal filter; the goal node is
    first_moved + 1) are placed, with nodes ≥ first_moved renumbered + shift (the start and
    goal node after more samples). verdict (or, if empty, 0) goes to out_verdict unless that
    is empty."""
    for k in range(src.size):
        if not _kept(dst[k], cost[k], below, first_moved + 1, goal_mode):
            continue
        i = _moved(src[k], first_moved, shift)
        at = slot[i]
        out_src[at], out_dst[at] = i, _moved(dst[k], first_moved, shift)
        out_cost[at], out_tau[at] = cost[k], tau[k]
        if out_verdict.size:
            out_verdict[at] = verdict[k] if verdict.size else 0
        slot[i] = at + 1


@kernel
def targets_sorted(indptr: NDArray, dst: NDArray) -> bool:
    """Whether every source's targets dst[indptr[i]:indptr[i+1]] are strictly increasing."""
    for i in range(indptr.size - 1):
        for k in range(indptr[i] + 1, indptr[i + 1]):
            if dst[k] <= dst[k - 1]:
                return False
    return True


@kernel
def transpose(src: NDArray, dst: NDArray, cost: NDArray, slot: NDArray, bwd_edge: NDArray,
              bwd_src: NDArray, bwd_cost: NDArray) -> None:
    """The edges grouped by target, in edge order within a target (by source, when the edges
    are sorted by source): edge e goes to position slot[dst[e]], which then advances."""
    for e in range(src.size):
        j = dst[e]
        at = slot[j]
        bwd_edge[at], bwd_src[at], bwd_cost[at] = e, src[e], cost[e]
        slot[j] = at + 1


def place_parts(parts: Sequence[tuple], num_sources: int, verdicts: bool) -> tuple[NDArray, ...]:
    """The pairs of `parts`, each a tuple of `place_by_source`'s arguments up to `slot` (src,
    dst, cost, tau, verdict, below, first_moved, shift, goal_mode), grouped by source by one
    stable counting sort: (indptr, src, dst, cost, tau, verdict), the row pointer of
    num_sources + 1 entries first, verdict empty unless `verdicts`."""
    counts = np.zeros(num_sources + 1, dtype=np.int64)
    for src, dst, cost, _, _, below, first_moved, shift, goal_mode in parts:
        count_sources(src, dst, cost, below, first_moved, shift, goal_mode, counts[1:])
    indptr = np.cumsum(counts)
    E = int(indptr[-1])
    out = (np.empty(E, dtype=np.int64), np.empty(E, dtype=np.int64), np.empty(E), np.empty(E),
           np.empty(E if verdicts else 0, dtype=np.int8))
    slot = indptr[:-1].copy()
    for part in parts:
        place_by_source(*part, slot, *out)
    return (indptr, *out)
