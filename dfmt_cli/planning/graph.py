"""The Near graph as CSR arrays: Near⁺ lists (forward) and Near⁻ lists (their transpose).

Edge e (its id) is position e of the forward arrays, sorted by source then target; the backward
arrays are the same edges sorted by target then source, with `bwd_edge` mapping back to the id.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .neighbours import PairSet, by_source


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
        """The graph of these pairs (each edge once, in any order)."""
        return cls.from_parts(num_nodes, [pairs])

    @classmethod
    def from_parts(cls, num_nodes: int, parts: Sequence[PairSet]) -> NeighbourGraph:
        """The graph of the pairs of all parts (each edge once, in any order), built by counting
        sorts (sort_jit.py) without concatenating the parts first: one pass puts the edges in
        source order; only if some source's targets are then out of order (not the case for
        near_forward's blocks followed by the start's and goal's pairs) are they sorted."""
        from .sort_jit import targets_sorted

        indptr, pairs = by_source(parts, num_nodes)
        if not targets_sorted(indptr, pairs.dst):
            order = np.lexsort((pairs.dst, pairs.src))  # stable, as the counting sort
            pairs = PairSet(pairs.src[order], pairs.dst[order], pairs.cost[order],
                            pairs.tau[order], pairs.evaluated)
        return cls.from_sorted(num_nodes, indptr, pairs)

    @classmethod
    def from_sorted(cls, num_nodes: int, indptr: NDArray, pairs: PairSet) -> NeighbourGraph:
        """The graph whose forward arrays these are (sorted by source then target; indptr the
        row pointer), kept as they are: only the transpose is computed."""
        from .sort_jit import count_nodes, transpose

        counts = np.zeros(num_nodes + 1, dtype=np.int64)
        count_nodes(pairs.dst, counts[1:])
        bwd_indptr = np.cumsum(counts)
        E = len(pairs)
        bwd_edge, bwd_src, bwd_cost = np.empty(E, dtype=np.int64), np.empty(E, dtype=np.int64), \
            np.empty(E)
        transpose(pairs.src, pairs.dst, pairs.cost, bwd_indptr[:-1].copy(), bwd_edge, bwd_src,
                  bwd_cost)
        return cls(num_nodes, indptr, pairs.src, pairs.dst, pairs.cost, pairs.tau, bwd_indptr,
                   bwd_src, bwd_cost, bwd_edge)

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

