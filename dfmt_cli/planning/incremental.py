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
from .neighbours import PairSet, all_pairs, near_forward_blocks
from .roadmap import Roadmap, _extras
from .sampling import _MAX_DRAWS, SampleSet, candidate_stream
from .threshold import CostThreshold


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

    def new_pairs(self, old: int, new: int, r: float, progress: Progress) -> list[PairSet]:
        """The Near pairs among the first `new` samples with c* < r and at least one endpoint
        at index ≥ `old`, as parts: new → all, then old → new (each source's pairs in one part
        of each search, sorted by target: `GrowingRoadmap.grow` relies on it). The new samples'
        pairs are one search against all targets: a source's search costs about as much
        whatever the targets' number, so two searches (new → old, new → new) cost more (1.2×
        at 4000 → 16 000 on the maze)."""
        system, cfg = self.problem.system, self.problem.planner
        kw = dict(connection=cfg.connection, tau=cfg.tau, progress=progress)
        x_old, x_new = self.states[:old], self.states[old:new]
        if not old:
            return near_forward_blocks(system, x_new, x_new, r, same_set=True, **kw)
        parts = _shifted(near_forward_blocks(system, x_new, self.states[:new], r,
                                             own=np.arange(old, new), **kw), old, 0)
        return parts + _shifted(near_forward_blocks(system, x_old, x_new, r, **kw), 0, old)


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

    def new_pairs(self, old: int, new: int, r: float, progress: Progress) -> list[PairSet]:
        if r > self.cache.cost_threshold:
            raise ValueError("a cache holds the pairs below its own threshold only")
        i, j = self.i, self.j
        keep = (i >= 0) & (j >= 0) & (i < new) & (j < new) & ((i >= old) | (j >= old))
        keep &= self.cache.cost < r
        return [PairSet(i[keep], j[keep], self.cache.cost[keep], self.cache.tau[keep])]


def _shifted(parts: list[PairSet], src_offset: int, dst_offset: int) -> list[PairSet]:
    """The parts with offsets added to their nodes, in place (they are near_forward_blocks'
    own arrays: a copy of every pair saved)."""
    for p in parts:
        p.src[:] += src_offset
        p.dst[:] += dst_offset
    return parts


@dataclass
class _Edges:
    """The carried pairs as the last batch's graph has them (by source, then target; samples
    0 … N−1, then the start N and the goal node N + 1), its row pointer, and each pair's
    verdict (+1 free, −1 in collision, 0 not yet checked): edge e of that graph is entry e."""

    indptr: NDArray
    src: NDArray
    dst: NDArray
    cost: NDArray
    tau: NDArray
    verdict: NDArray

    @classmethod
    def empty(cls) -> _Edges:
        e = PairSet.empty()
        return cls(np.zeros(3, dtype=np.int64), e.src, e.dst, e.cost, e.tau,
                   np.zeros(0, dtype=np.int8))


class GrowingRoadmap:
    """Batch after batch, the roadmap of the first N samples at threshold r (module doc)."""

    def __init__(self, problem: Problem, samples: StreamSamples) -> None:
        self.problem = problem
        self.samples = samples
        self.extra = np.array(_extras(problem))  # start, then the goal centre when free
        self.N = 0
        self.r = np.inf
        self.edges = _Edges.empty()
        self.evaluations = 0  # exact cost evaluations of all batches

    @property
    def has_goal_node(self) -> bool:
        return self.extra.shape[0] > 1

    def sample_costs(self) -> NDArray:
        """c* of the carried sample → sample pairs (for the threshold's calibration)."""
        both = (self.edges.src < self.N) & (self.edges.dst < self.N)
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
        start, goal = N, N + 1  # this batch's numbers of the start and the goal node
        news = [*found, all_pairs(system, self.extra[:1], x_new, r, **kw)
                .shifted(start, old)]  # start → new samples
        if self.has_goal_node:
            news.append(all_pairs(system, x_new, self.extra[1:], r, **kw)
                        .shifted(old, goal))  # new samples → goal node
        if self.has_goal_node and old == 0:
            news.append(all_pairs(system, self.extra[:1], self.extra[1:], r, **kw)
                        .shifted(start, goal))
        check()
        self.edges = self._placed(self.edges, news, r, N)
        self.N, self.r = N, r
        evaluated = sum(p.evaluated for p in news)
        self.evaluations += evaluated
        return evaluated

    def _placed(self, carried: _Edges, news: list[PairSet], r: float, N: int) -> _Edges:
        """The carried pairs with c* < r (a filter) and the new ones, in this batch's graph
        order, by one stable counting sort by source (sort_jit.py) with the parts in an order
        that leaves every source's targets ascending: the carried pairs into old samples
        (and the start's), the new pairs (new → all, old → new, start → new, new → goal), then
        the carried pairs into the goal node. Renumbering the start and goal node
        after the new samples is part of the copy."""
        from .sort_jit import place_parts

        old = self.N
        none = np.zeros(0, dtype=np.int8)
        c = carried
        parts = [(c.src, c.dst, c.cost, c.tau, c.verdict, r, old, N - old, 0),
                 *((p.src, p.dst, p.cost, p.tau, none, np.inf, N + 2, 0, -1) for p in news),
                 (c.src, c.dst, c.cost, c.tau, c.verdict, r, old, N - old, 1)]
        return _Edges(*place_parts(parts, N + 2, verdicts=True))  # samples, start, goal

    def roadmap(self, threshold: CostThreshold, timing: dict[str, float]) -> Roadmap:
        """This batch's roadmap: nodes (samples, start, goal centre) and the Near graph."""
        e = self.edges
        num_nodes = self.N + self.extra.shape[0]
        pairs = PairSet(e.src, e.dst, e.cost, e.tau)
        graph = NeighbourGraph.from_sorted(num_nodes, e.indptr[:num_nodes + 1], pairs)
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
