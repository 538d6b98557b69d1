"""Near⁺ and Near⁻ (Section V): the directed graph of pairs with c*(x, y) < r, as CSR arrays.

near_forward returns every pair (i → j) of sources × targets with c*(sources[i], targets[j])
below the cost threshold r, computed exactly (`steering`) on a conservative candidate set:
- fixed τ: c(τ) < r ⟺ ‖W y − (W e^{Aτ} x + W k(τ))‖² < r − τ, an exact Euclidean ball query
  in whitened coordinates (KD-tree), confirmed with the exact cost;
- optimal τ*: for τ in a time slice [a, b] ⊂ (0, r), G(τ) ≼ G(b) gives
  ‖W_b (y − x̄_x(τ))‖² ≤ ‖y − x̄_x(τ)‖²_{G(τ)⁻¹} < r − a, and x̄_x(τ) stays within ρ(x) of
  x̄_x(m) (m the slice's midpoint; ρ bounds the free motion over half a slice, term by term),
  so every neighbour lies in a ball of radius √(r − a) + ρ(x) around W_b x̄_x(m). The union over
  the slices covering (0, r) is the candidate set; τ* is then computed for candidates only.
R⁻ is the transpose of R⁺ (graph.py): one code path for both directions.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..dynamics.batched import rows_matmul
from ..dynamics.double_integrator import closed_form_tau_star_indexed
from ..dynamics.global_search import global_tau_star_under, near_target_images
from ..dynamics.steering import FixedTauMap
from ..dynamics.system import System
from ..progress import Progress, silent
from ..threads import map_blocks
from .time_slices import SLACK, slice_arrays

_SOURCE_BLOCK = 256  # sources per compiled block: a few thousand candidate pairs each


@dataclass(frozen=True)
class PairSet:
    """Directed pairs (src[k] → dst[k]) with their optimal cost and arrival time."""

    src: NDArray
    dst: NDArray
    cost: NDArray
    tau: NDArray
    evaluated: int = 0  # exact cost evaluations spent finding them

    @classmethod
    def empty(cls) -> PairSet:
        z = np.zeros(0)
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), z, z, 0)

    def __len__(self) -> int:
        return self.src.size

    def shifted(self, src_offset: int, dst_offset: int) -> PairSet:
        return PairSet(self.src + src_offset, self.dst + dst_offset, self.cost, self.tau,
                       self.evaluated)


def concat(parts: list[PairSet]) -> PairSet:
    parts = [p for p in parts if len(p) or p.evaluated]
    if not parts:
        return PairSet.empty()
    return PairSet(np.concatenate([p.src for p in parts]), np.concatenate([p.dst for p in parts]),
                   np.concatenate([p.cost for p in parts]), np.concatenate([p.tau for p in parts]),
                   sum(p.evaluated for p in parts))


def _blocks(count: int) -> list[tuple[int, int]]:
    """Blocks of sources: at most `_SOURCE_BLOCK`, and at least 16 blocks when there are enough
    sources, so a few hundred (the threshold's calibration) still share the threads and show
    progress."""
    size = max(16, min(_SOURCE_BLOCK, -(-count // 16)))
    return [(s, min(s + size, count)) for s in range(0, count, size)]


def exact_costs(system: System, sources: NDArray, targets: NDArray, src: NDArray,
                dst: NDArray, r: float, connection: str, tau: float
                ) -> tuple[NDArray, NDArray]:
    """(τ, c) of the pairs sources[src[k]] → targets[dst[k]] (grouped by source): τ* ≤ r for
    optimal connections, the fixed τ otherwise (compiled kernels, batch-independent)."""
    return ExactCosts.prepare(system, sources, targets, r, connection, tau)(src, dst)


@dataclass(frozen=True)
class ExactCosts:
    """The exact cost of a Near search's pairs, with what every block of pairs shares (the
    fixed-τ images of all sources and targets, or the targets' images on the τ* grid)
    computed once, not once per block."""

    system: System
    sources: NDArray
    targets: NDArray
    r: float
    connection: str
    tau: float
    source_images: NDArray | None = None
    target_images: NDArray | None = None

    @classmethod
    def prepare(cls, system: System, sources: NDArray, targets: NDArray, r: float,
                connection: str, tau: float) -> ExactCosts:
        sources = np.ascontiguousarray(sources, dtype=float)
        targets = np.ascontiguousarray(targets, dtype=float)
        if connection == "fixed":
            fmap = FixedTauMap.build(system, tau)
            return cls(system, sources, targets, r, connection, tau, fmap.source(sources),
                       fmap.target(targets))
        if system.double_integrator_dim is not None:
            return cls(system, sources, targets, r, connection, tau)
        return cls(system, sources, targets, r, connection, tau, None,
                   near_target_images(system, targets, r))

    def __call__(self, src: NDArray, dst: NDArray) -> tuple[NDArray, NDArray]:
        if self.connection == "fixed":
            from .neighbours_jit import fixed_costs

            cost = np.empty(src.size)
            fixed_costs(self.source_images, self.target_images, src, dst, float(self.tau),
                        cost)
            return np.full(src.size, float(self.tau)), cost
        if self.system.double_integrator_dim is not None:
            return closed_form_tau_star_indexed(self.system, self.sources, self.targets, src,
                                                dst, self.r)
        return global_tau_star_under(self.system, self.sources, self.targets, src, dst,
                                     self.r, self.target_images)


def near_forward(system: System, sources: NDArray, targets: NDArray, r: float, *,
                 connection: str = "optimal", tau: float = 0.5, same_set: bool = False,
                 own: NDArray | None = None, progress: Progress = silent) -> PairSet:
    """Every (i → j) with c*(sources[i], targets[j]) < r (R⁺ of each source; R⁻ = transpose),
    sorted by source then target.

    With same_set, sources and targets are the same points and i = j is excluded; with own,
    source i is targets[own[i]] and that pair is excluded. The pairs come from compiled
    candidate searches over blocks of sources, each followed by the exact cost of its
    candidates (blocks run on several threads; the result does not depend on it).
    """
    parts = near_forward_blocks(system, sources, targets, r, connection=connection, tau=tau,
                                same_set=same_set, own=own, progress=progress)
    return by_source(parts, np.asarray(sources).shape[0])[1]


def near_forward_blocks(system: System, sources: NDArray, targets: NDArray, r: float, *,
                        connection: str = "optimal", tau: float = 0.5, same_set: bool = False,
                        own: NDArray | None = None,
                        progress: Progress = silent) -> list[PairSet]:
    """The pairs of `near_forward`, as its blocks found them: each source's pairs in one block,
    sorted by target, the blocks in a spatial order of the sources (`by_source` puts them in
    order; a graph built from them needs no sorted copy first). With `own`, source i is
    targets[own[i]] (a growing set's new samples against all of it, the calibration's sources
    against all samples), and that pair is left out before its cost is evaluated: its bound
    below each table (global_search.lower_bound_below) is 0, so its search would descend
    through every table down to the floor, each one built for it alone (fresh, a third of
    the quadrotor's calibration)."""
    from .kdtree import Forest
    from .neighbours_jit import ball_candidates, below_threshold, by_sub_centre, candidates

    sources = np.ascontiguousarray(sources, dtype=float)
    targets = np.ascontiguousarray(targets, dtype=float)
    if sources.shape[0] == 0 or targets.shape[0] == 0 or (connection == "fixed" and r <= tau):
        return []
    if connection == "fixed":
        fmap = FixedTauMap.build(system, tau)
        centres = fmap.source(sources)
        forest = Forest.build(fmap.target(targets)[None])
        order = _spatial_order(forest.perm[0] if same_set else None, centres)
        radius = math.sqrt(r - tau) * (1 + SLACK) + SLACK

        def search(block: tuple[int, int]) -> tuple[NDArray, NDArray]:
            return ball_candidates(centres, order, *block, radius, forest.tpoints[0],
                                   forest.perm[0], forest.mid[0], forest.half[0], forest.start,
                                   forest.end, forest.left, same_set)
    else:
        first, WPhi, Wk, base, reach, tail, W = slice_arrays(system, r, (sources, targets))
        # BLAS (5–15× einsum's own loops here): tree points only decide which pairs are
        # candidates, within SLACK of every ball; no cost is computed from them
        forest = Forest.build(targets @ W.transpose(0, 2, 1))
        middle = W.shape[0] // 2
        order = _spatial_order(forest.perm[middle] if same_set else None,
                               rows_matmul(sources, W[middle].T))
        A, c = np.ascontiguousarray(system.A), np.ascontiguousarray(system.c)
        WPhi, Wk, reach = by_sub_centre(WPhi, Wk, reach)

        def search(block: tuple[int, int]) -> tuple[NDArray, NDArray]:
            return candidates(sources, order, *block, A, c, first, WPhi, Wk, base, reach, tail,
                              SLACK, forest.tpoints, forest.perm, forest.mid, forest.half,
                              forest.start, forest.end, forest.left, same_set)

    exact = ExactCosts.prepare(system, sources, targets, r, connection, tau)

    def block_pairs(block: tuple[int, int]) -> PairSet:
        src, dst = search(block)
        if own is not None:
            others = dst != own[src]
            src, dst = src[others], dst[others]
        taus, cost = exact(src, dst)
        evaluated = int(src.size)
        return PairSet(*below_threshold(src, dst, cost, taus, float(r)), evaluated=evaluated)

    blocks = _blocks(sources.shape[0])
    message = f"neighbours of {sources.shape[0]:,} samples (candidates, exact costs)"
    finished = itertools.count(1)  # next() is atomic: blocks finish on several threads

    def counted(block: tuple[int, int]) -> PairSet:
        pairs = block_pairs(block)
        progress(message, next(finished), len(blocks))
        return pairs

    progress(message, 0, len(blocks))
    return map_blocks(counted, blocks)


def _spatial_order(tree_order: NDArray | None, points: NDArray) -> NDArray:
    """The order in which the sources are searched: a k-d tree's order of them (given, or of
    `points`, the sources in the search's metric), so that consecutive searches visit the same
    nodes while they are in the cache (1.3× at N = 6 000, 1.6× at 50 000 on the maze). The
    pairs found do not depend on it (`by_source` restores the order)."""
    from .kdtree import Forest

    if tree_order is not None:
        return tree_order
    return Forest.build(np.ascontiguousarray(points)[None]).perm[0]


def by_source(parts: Sequence[PairSet], num_sources: int) -> tuple[NDArray, PairSet]:
    """The pairs of `parts` as one set grouped by source (a stable counting sort: each source's
    pairs in the order the parts give them) and its CSR row pointer (num_sources + 1,). Sorted
    by source then target when each part is and every source's pairs come from one part, or
    its targets ascend from part to part (near_forward_blocks' blocks; the start's and goal's
    pairs after them)."""
    from .sort_jit import place_parts

    none = np.zeros(0, dtype=np.int8)  # no verdicts, no filter, no renumbering
    indptr, src, dst, cost, tau, _ = place_parts(
        [(p.src, p.dst, p.cost, p.tau, none, math.inf, num_sources, 0, -1) for p in parts],
        num_sources, verdicts=False)
    return indptr, PairSet(src, dst, cost, tau, sum(p.evaluated for p in parts))


def all_pairs(system: System, sources: NDArray, targets: NDArray, r: float, *,
              connection: str = "optimal", tau: float = 0.5, same_set: bool = False) -> PairSet:
    """Brute force over every source × target pair (the reference for the pruned search;
    also the cheap way for a handful of extra states such as start and goal)."""
    S, T = sources.shape[0], targets.shape[0]
    src = np.repeat(np.arange(S, dtype=np.int64), T)
    dst = np.tile(np.arange(T, dtype=np.int64), S)
    if same_set:
        keep = src != dst
        src, dst = src[keep], dst[keep]
    taus, cost = exact_costs(system, np.asarray(sources, float), np.asarray(targets, float),
                             src, dst, r, connection, tau)
    keep = cost < r
    return PairSet(src[keep], dst[keep], cost[keep], taus[keep], evaluated=int(src.size))
