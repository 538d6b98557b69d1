"""The roadmap of a growing sample set (anytime planning, planning/anytime.py).

Batch k plans on the first N_k samples of one sample stream with a cost threshold r_k, where
N_k grows and r_k never grows. Nothing is computed twice across batches:
- samples: the stream is continued, never redrawn (the first N collision-free candidates, as
  `sample_free` gives them, so batch k's samples are exactly `sample_free(N_k)`);
- Near pairs: only pairs with a new sample are evaluated (new → old, old → new, new → new at
  r_k); the pairs found before are kept when c* < r_k, a filter (c* < r_k ≤ r_{k−1});
- the start's and the goal centre's own Near sets: only their pairs with new samples;
- collision verdicts: an edge's verdict is a property of the edge (collision.py), so every
  verdict found in a batch is kept with its edge and reused by the next ones.

With a neighbour cache the stream is the cache's candidates in cache order (those outside
this problem's obstacles) and the new pairs are read from its Near⁺ lists, so a cached anytime
solve plans on prefixes of the cache.

Batch k's roadmap is the fresh roadmap (`build_roadmap`) of the same samples with the
explicit threshold r_k, edge for edge (tests/planning/test_anytime.py); for systems whose τ* is
found by the general search, a carried pair's c* and τ* were computed under an earlier, larger
threshold and may differ from a fresh evaluation in the last bits (the search grid depends on
the threshold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import DfmtError
from ..progress import Progress, silent
from ..world.problem import Problem
from .cache import NeighbourCache, check_compatible
from .graph import NeighbourGraph
from .neighbours import PairSet, all_pairs, concat, near_forward
from .roadmap import Roadmap, _extras
from .sampling import _MAX_DRAWS, SampleSet, candidate_stream
from .threshold import CostThreshold

# Stable labels of the start and the goal centre in the carried edges: a sample keeps its
# index for ever, the start and the goal node are renumbered after the samples each batch.
START, GOAL = -1, -2


class StreamSamples:
    """The collision-free members of the sampler's candidate stream, drawn on demand."""

    def __init__(self, problem: Problem) -> None:
        cfg = problem.planner
        self.problem = problem
        self.box_volume = problem.bounds.volume
        self._stream = candidate_stream(problem.bounds, cfg.sampler, cfg.seed)
        self._blocks: list[NDArray] = []
        self._positions: list[NDArray] = []  # each free sample's index in the stream
        self._count = 0
        self._consumed = 0
        self.states = np.zeros((0, problem.system.n))
        self.positions = np.zeros(0, dtype=np.int64)
        self.limit: int | None = None  # a stream never runs out

    def ensure(self, N: int) -> None:
        """Draw until at least N free samples are known."""
        while self._count < N:
            block = next(self._stream)
            free = np.flatnonzero(~self.problem.workspace.in_collision(block))
            self._blocks.append(block[free])
            self._positions.append(free + self._consumed)
            self._count += free.size
            self._consumed += block.shape[0]
            if self._consumed > _MAX_DRAWS:
                raise DfmtError(f"found only {self._count} collision-free samples in "
                                f"{self._consumed} draws: the obstacles cover (almost) all of "
                                "the state space", field="workspace.obstacles")
        if self.states.shape[0] < self._count:
            self.states = np.concatenate([self.states, *self._blocks])
            self.positions = np.concatenate([self.positions, *self._positions])
            self._blocks, self._positions = [], []

    def sample_set(self, N: int) -> SampleSet:
        """`sample_free(N)`: the first N free samples and the candidates they took."""
        self.ensure(N)
        return SampleSet(self.states[:N].copy(), int(self.positions[N - 1]) + 1 if N else 0,
                         self.box_volume)

    def new_pairs(self, old: int, new: int, r: float, progress: Progress) -> PairSet:
        """The Near pairs among the first `new` samples with c* < r and at least one endpoint
        at index ≥ `old`: new → new, old → new and new → old."""
        system, cfg = self.problem.system, self.problem.planner
        kw = dict(connection=cfg.connection, tau=cfg.tau, progress=progress)
        x_old, x_new = self.states[:old], self.states[old:new]
        parts = [near_forward(system, x_new, x_new, r, same_set=True, **kw).shifted(old, old)]
        if old:
            parts.append(near_forward(system, x_old, x_new, r, **kw).shifted(0, old))
            parts.append(near_forward(system, x_new, x_old, r, **kw).shifted(old, 0))
        return concat(parts)


class CacheSamples(StreamSamples):
    """The cache's candidates in cache order, those free here; pairs from its Near⁺ lists."""

    def __init__(self, problem: Problem, cache: NeighbourCache) -> None:
        check_compatible(cache, problem)
        self.problem = problem
        self.cache = cache
        self.box_volume = problem.bounds.volume
        free = ~problem.workspace.in_collision(cache.samples)
        self.positions = np.flatnonzero(free)
        self.states = cache.samples[self.positions]
        self.limit = int(self.positions.size)
        index = np.full(cache.num_samples, -1, dtype=np.int64)  # cache row → sample
        index[self.positions] = np.arange(self.positions.size)
        rows = np.repeat(np.arange(cache.num_samples, dtype=np.int64), np.diff(cache.indptr))
        self.i, self.j = index[rows], index[cache.indices]  # each cached pair, as samples

    def ensure(self, N: int) -> None:
        if self.limit < N:
            raise ValueError(f"the cache holds {self.limit} free samples, not {N}")

    def new_pairs(self, old: int, new: int, r: float, progress: Progress) -> PairSet:
        if r > self.cache.cost_threshold:
            raise ValueError("a cache holds the pairs below its own threshold only")
        i, j = self.i, self.j
        keep = (i >= 0) & (j >= 0) & (i < new) & (j < new) & ((i >= old) | (j >= old))
        keep &= self.cache.cost < r
        return PairSet(i[keep], j[keep], self.cache.cost[keep], self.cache.tau[keep])


@dataclass
class _Edges:
    """Every carried pair in stable labels (START, GOAL, sample indices), with its verdict
    (+1 free, −1 in collision, 0 not yet checked), kept in the last batch's edge order."""

    src: NDArray
    dst: NDArray
    cost: NDArray
    tau: NDArray
    verdict: NDArray

    @classmethod
    def of(cls, pairs: PairSet) -> _Edges:
        return cls(pairs.src, pairs.dst, pairs.cost, pairs.tau,
                   np.zeros(pairs.src.size, dtype=np.int8))

    def take(self, index: NDArray) -> _Edges:
        return _Edges(self.src[index], self.dst[index], self.cost[index], self.tau[index],
                      self.verdict[index])

    def arrays(self) -> tuple[NDArray, ...]:
        return self.src, self.dst, self.cost, self.tau, self.verdict


class GrowingRoadmap:
    """Batch after batch, the roadmap of the first N samples at threshold r (module doc)."""

    def __init__(self, problem: Problem, samples: StreamSamples) -> None:
        self.problem = problem
        self.samples = samples
        self.extra = np.array(_extras(problem))  # start, then the goal centre when free
        self.N = 0
        self.r = np.inf
        self.edges = _Edges.of(PairSet.empty())
        self.evaluations = 0  # exact cost evaluations of all batches

    @property
    def has_goal_node(self) -> bool:
        return self.extra.shape[0] > 1

    def sample_costs(self) -> NDArray:
        """c* of the carried sample → sample pairs (for the threshold's calibration)."""
        both = (self.edges.src >= 0) & (self.edges.dst >= 0)
        return self.edges.cost[both]

    def grow(self, N: int, r: float, progress: Progress = silent,
             check: Callable[[], None] = lambda: None) -> int:
        """Move to the first N ≥ self.N samples and threshold r ≤ self.r; returns the exact
        cost evaluations it took. `check` is called between its steps and may raise (a
        deadline), as `progress` may during the Near search; the roadmap is then as it was."""
        if N < self.N or r > self.r:
            raise ValueError("a growing roadmap only adds samples and lowers the threshold")
        self.samples.ensure(N)
        old = self.N
        found = self.samples.new_pairs(old, N, r, progress)
        check()
        cfg, system = self.problem.planner, self.problem.system
        kw = dict(connection=cfg.connection, tau=cfg.tau)
        x_new = self.samples.states[old:N]
        parts = [found, all_pairs(system, self.extra[:1], x_new, r, **kw)
                 .shifted(START, old)]  # start → new samples (src 0 − 1 = START)
        if self.has_goal_node:
            parts.append(all_pairs(system, x_new, self.extra[1:], r, **kw)
                         .shifted(old, GOAL))  # new samples → goal centre
            if old == 0:
                parts.append(all_pairs(system, self.extra[:1], self.extra[1:], r, **kw)
                             .shifted(START, GOAL))
        new = concat(parts)
        check()
        kept = self.edges.take(np.flatnonzero(self.edges.cost < r))  # c* < r_k: a filter
        self.edges = self._merge(kept, _Edges.of(new), N)
        self.N, self.r = N, r
        self.evaluations += new.evaluated
        return new.evaluated

    def _key(self, edges: _Edges, N: int) -> NDArray:
        """Each edge's position in the order of the graph of the first N samples: by source,
        then target, the start and goal node numbered after the samples."""
        src = np.where(edges.src == START, N, edges.src)
        dst = np.where(edges.dst == GOAL, N + 1, edges.dst)
        return src * (N + 2) + dst

    def _merge(self, kept: _Edges, new: _Edges, N: int) -> _Edges:
        """The kept and the new edges in the graph's order, so the edge ids of the graph are
        positions in `self.edges`. The kept edges are in that order already (renumbering the
        start and goal node after more samples keeps them last), so only the new ones are
        sorted, then merged in (keys are distinct: a new edge has a new endpoint)."""
        key_new = self._key(new, N)
        order = np.argsort(key_new, kind="stable")
        slots = np.searchsorted(self._key(kept, N), key_new[order]) + np.arange(order.size)
        taken = np.zeros(len(kept.src) + order.size, dtype=bool)
        taken[slots] = True
        rest = np.flatnonzero(~taken)
        merged = []
        for a, b in zip(kept.arrays(), new.arrays(), strict=True):
            out = np.empty(taken.size, dtype=a.dtype)
            out[rest], out[slots] = a, b[order]
            merged.append(out)
        return _Edges(*merged)

    def _labels(self) -> tuple[NDArray, NDArray, int]:
        """The carried edges in this batch's node numbering: samples, start, goal node."""
        start, goal = self.N, self.N + 1
        src = np.where(self.edges.src == START, start, self.edges.src)
        dst = np.where(self.edges.dst == GOAL, goal, self.edges.dst)
        return src, dst, self.N + self.extra.shape[0]

    def roadmap(self, threshold: CostThreshold, timing: dict[str, float]) -> Roadmap:
        """This batch's roadmap: nodes (samples, start, goal centre) and the Near graph."""
        src, dst, num_nodes = self._labels()
        e = self.edges
        graph = NeighbourGraph.from_pairs(num_nodes, PairSet(src, dst, e.cost, e.tau))
        sample_set = self.samples.sample_set(self.N)
        nodes = np.concatenate([sample_set.states, self.extra])
        return Roadmap(sample_set, nodes, self.N, self.N + 1 if self.has_goal_node else None,
                       threshold, graph, cost_evaluations=self.evaluations, timing=timing)

    def check_with_verdicts(self, check):
        """The planner's edge checker over this batch's edge ids, consulting and filling the
        carried verdicts: an edge checked in an earlier batch is not checked again."""
        verdict = self.edges.verdict

        def checked(edges: NDArray) -> NDArray:
            todo = edges[verdict[edges] == 0]
            if todo.size:
                verdict[todo] = np.where(check(todo), 1, -1)
            return verdict[edges] > 0

        return checked
