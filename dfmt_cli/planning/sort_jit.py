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

from numpy.typing import NDArray

from ..jit import kernel


@kernel
def count_nodes(nodes: NDArray, counts: NDArray) -> None:
    """counts[i] += how often node i occurs in nodes."""
    for k in range(nodes.size):
        counts[nodes[k]] += 1


@kernel
def place_by_source(src: NDArray, dst: NDArray, cost: NDArray, tau: NDArray, slot: NDArray,
                    out_src: NDArray, out_dst: NDArray, out_cost: NDArray,
                    out_tau: NDArray) -> None:
    """Copy pair k to position slot[src[k]] of the out arrays and advance that slot: pairs
    placed part after part end up grouped by source, each source's in the order they came."""
    for k in range(src.size):
        i = src[k]
        at = slot[i]
        out_src[at], out_dst[at], out_cost[at], out_tau[at] = i, dst[k], cost[k], tau[k]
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
