"""The Near graph as CSR arrays: Near⁺ lists (forward) and Near⁻ lists (their transpose).

Edge e (its id) is position e of the forward arrays, sorted by source then target; the backward
arrays are the same edges sorted by target then source, with `bwd_edge` mapping back to the id.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .neighbours import PairSet


def _stable_node_argsort(nodes: NDArray, num_nodes: int) -> NDArray:
    """np.argsort(nodes, kind="stable") for indices below num_nodes, as radix passes over
    16-bit digits (numpy radix-sorts 16-bit keys: about 8× faster than sorting int64)."""
    if num_nodes <= 1 << 16:
        return np.argsort(nodes.astype(np.uint16), kind="stable")
    order = np.argsort((nodes & 0xFFFF).astype(np.uint16), kind="stable")
    high = nodes[order] >> 16
    if num_nodes <= 1 << 32:
        return order[np.argsort(high.astype(np.uint16), kind="stable")]
    return order[np.argsort(high, kind="stable")]


@dataclass(frozen=True)
class NeighbourGraph:
    """Directed edges with c* < r over nodes 0 … num_nodes−1: forward CSR and backward CSR.

    Edge e (its id) is position e of the forward arrays: src[e] → indices[e], sorted by source
    then target, so forward(i) lists Near⁺(i) = R⁺[x_i, r] ∩ V with costs and times.
    backward(j) lists Near⁻(j) = R⁻[x_j, r] ∩ V sorted by source (the transpose); bwd_edge maps
    a backward position to its edge id.
    """

    num_nodes: int
    indptr: NDArray
    src: NDArray
    indices: NDArray
    cost: NDArray
    tau: NDArray
    bwd_indptr: NDArray
    bwd_indices: NDArray
    bwd_cost: NDArray
    bwd_edge: NDArray

    @classmethod
    def from_pairs(cls, num_nodes: int, pairs: PairSet) -> NeighbourGraph:
        # one int64 key per edge; a stable sort is fast on the (mostly) presorted cached pairs
        order = np.argsort(pairs.src * num_nodes + pairs.dst, kind="stable")
        src, dst = pairs.src[order], pairs.dst[order]
        indptr = np.searchsorted(src, np.arange(num_nodes + 1))
        border = _stable_node_argsort(dst, num_nodes)  # by target, then source (src is sorted)
        bwd_indptr = np.searchsorted(dst[border], np.arange(num_nodes + 1))
        cost, tau = pairs.cost[order], pairs.tau[order]
        return cls(num_nodes, indptr, src, dst, cost, tau, bwd_indptr, src[border],
                   cost[border], border)

    @property
    def num_edges(self) -> int:
        return int(self.indices.size)

    @property
    def out_degree(self) -> NDArray:
        """|Near⁺(i)| per node."""
        return np.diff(self.indptr)

    @property
    def in_degree(self) -> NDArray:
        """|Near⁻(j)| per node."""
        return np.diff(self.bwd_indptr)

    def forward(self, i: int) -> slice:
        return slice(int(self.indptr[i]), int(self.indptr[i + 1]))

    def successors(self, i: int) -> NDArray:
        """The nodes of Near⁺(i)."""
        return self.indices[self.forward(i)]

    def backward(self, j: int) -> slice:
        return slice(int(self.bwd_indptr[j]), int(self.bwd_indptr[j + 1]))

    def reversed(self) -> NeighbourGraph:
        """The transpose, for searches that grow backwards over Near⁻: its Near⁺(j) is this
        graph's Near⁻(j) and vice versa, with the same c* and τ. Its edge e is this graph's
        edge bwd_edge[e] (from indices[bwd_edge[e]] back to src[bwd_edge[e]]), so verdicts
        about edges can be shared between the two; reversing it again gives this graph."""
        forward_of = np.empty_like(self.bwd_edge)
        forward_of[self.bwd_edge] = np.arange(self.bwd_edge.size)
        return NeighbourGraph(self.num_nodes, self.bwd_indptr, self.indices[self.bwd_edge],
                              self.bwd_indices, self.bwd_cost, self.tau[self.bwd_edge],
                              self.indptr, self.indices, self.cost, forward_of)

