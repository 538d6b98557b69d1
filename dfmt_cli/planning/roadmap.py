"""The roadmap a planner searches: nodes (samples, start, goal centre), the cost threshold r and
the Near graph, built in one place, fresh (SampleFree, r, Near⁺ among the samples) or from a
neighbour cache (its samples outside this problem's obstacles and the edges between them).

Either way the start and the goal's centre are joined by their own Near sets, never cached, so
a cached roadmap is the fresh roadmap of the same samples and threshold, edge for edge
(tests/test_cache.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..limits import default_max_memory
from ..progress import Progress, silent
from ..world.problem import Problem
from .budget import check_run, measured_degree
from .cache import NeighbourCache, check_compatible, threshold_of
from .graph import NeighbourGraph
from .neighbours import PairSet, all_pairs, concat, near_forward_blocks
from .sampling import SampleSet, sample_free
from .threshold import CostThreshold, choose_threshold


@dataclass(frozen=True)
class Roadmap:
    """The obstacle-specific part of a plan's input: nodes, threshold and Near graph."""

    samples: SampleSet
    nodes: NDArray  # samples, then start, then (when free) the goal's centre
    start: int
    goal_node: int | None
    threshold: CostThreshold
    graph: NeighbourGraph
    cost_evaluations: int
    calibration_evaluations: int = 0
    notes: tuple[str, ...] = ()
    timing: dict[str, float] = field(default_factory=dict)  # seconds spent building it


def _extras(problem: Problem) -> list[NDArray]:
    """The start, and the goal's centre as a node (Section V adds the goal centre of a ball;
    a box goal's centre is added too, which makes a point goal, lower = upper, possible)."""
    extra = [problem.start]
    centre = problem.goal.representative
    if problem.bounds.contains(centre) and not problem.workspace.in_collision(centre)[0]:
        extra.append(centre)
    return extra


def connect_extras(problem: Problem, samples: NDArray, r: float
                   ) -> tuple[NDArray, PairSet, int, int | None]:
    """Start (and goal centre) joined to the samples by their own Near sets, never cached.

    Start needs only outgoing edges and the goal centre only incoming ones: nothing enters the
    root, and the search stops at the goal.
    """
    extra = np.array(_extras(problem))
    N = samples.shape[0]
    kw = dict(connection=problem.planner.connection, tau=problem.planner.tau)
    start = N
    parts = [all_pairs(problem.system, extra[:1], samples, r, **kw).shifted(start, 0)]
    goal_node = None
    if extra.shape[0] > 1:
        goal_node = N + 1
        parts.append(all_pairs(problem.system, samples, extra[1:], r, **kw).shifted(0, goal_node))
        parts.append(all_pairs(problem.system, extra[:1], extra[1:], r, **kw)
                     .shifted(start, goal_node))
    return np.concatenate([samples, extra]), concat(parts), start, goal_node


def check_fits(problem: Problem, samples: NDArray, threshold: CostThreshold, limit: int) -> None:
    """The memory estimate once r is known (budget.py): an explicit or theorem threshold's
    neighbour count is measured on a few samples; the calibrated one's is k₀ log N."""
    config = problem.planner
    degree = None if threshold.mode == "calibrated" else measured_degree(
        problem.system, samples, threshold.value, config.connection, config.tau)
    check_run(problem, samples.shape[0], limit, degree=degree, r=threshold.value)


def build_roadmap(problem: Problem, progress: Progress = silent,
                  max_memory: int | None = None) -> Roadmap:
    """Samples, threshold and Near graph for a problem, with no cache; a run whose memory
    estimate exceeds `max_memory` (default: what the process can get) is refused first."""
    config = problem.planner
    limit = default_max_memory() if max_memory is None else max_memory
    check_run(problem, config.samples, limit)
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    progress("sampling")
    samples = sample_free(problem, config.samples, config.seed, config.sampler)
    timing["sampling"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    progress("choosing the cost threshold")
    threshold = choose_threshold(problem.system, config, samples.states, samples.free_volume,
                                 progress)
    timing["cost_threshold"] = time.perf_counter() - t0
    check_fits(problem, samples.states, threshold, limit)
    t0 = time.perf_counter()
    progress(f"neighbours ({threshold.describe()})")
    blocks = near_forward_blocks(problem.system, samples.states, samples.states,
                                 threshold.value, connection=config.connection,
                                 tau=config.tau, same_set=True, progress=progress)
    nodes, extra_pairs, start, goal_node = connect_extras(problem, samples.states,
                                                          threshold.value)
    parts = [*blocks, extra_pairs]  # into the graph as they are: one copy of each edge
    graph = NeighbourGraph.from_parts(nodes.shape[0], parts)
    timing["neighbours"] = time.perf_counter() - t0
    return Roadmap(samples, nodes, start, goal_node, threshold, graph,
                   cost_evaluations=sum(p.evaluated for p in parts),
                   calibration_evaluations=int(threshold.details.get("cost_evaluations", 0)),
                   timing=timing)


def roadmap_from_cache(problem: Problem, cache: NeighbourCache, progress: Progress = silent,
                       max_memory: int | None = None) -> Roadmap:
    """The roadmap of an uncached solve on the cache's collision-free samples and threshold:
    drop the samples in this problem's obstacles, keep the edges between the others, connect
    start and goal. Its notes say what the cache decided."""
    check_compatible(cache, problem)
    check_run(problem, cache.num_samples, default_max_memory() if max_memory is None
              else max_memory, degree=cache.indices.size / cache.num_samples,
              r=cache.cost_threshold, what=f"a solve with the {cache.num_samples:,}-sample cache")
    t0 = time.perf_counter()
    progress("dropping the cache's samples that collide here")
    N = cache.num_samples
    deps = cache.deps
    free = ~problem.workspace.in_collision(cache.samples)
    keep = np.flatnonzero(free)
    new_index = np.full(N, -1, dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    src = np.repeat(np.arange(N, dtype=np.int64), np.diff(cache.indptr))
    both = free[src] & free[cache.indices]
    ss = PairSet(new_index[src[both]], new_index[cache.indices[both]], cache.cost[both],
                 cache.tau[both], evaluated=0)
    samples = SampleSet(states=cache.samples[keep], drawn=N, box_volume=problem.bounds.volume)
    r = cache.cost_threshold
    t1 = time.perf_counter()
    nodes, extra, start, goal_node = connect_extras(problem, samples.states, r)
    graph = NeighbourGraph.from_parts(nodes.shape[0], [ss, extra])
    t2 = time.perf_counter()
    notes = [f"neighbour cache {cache.source or '(in memory)'}: {N} samples over M (sampler "
             f"{deps['sampler']}, seed {deps['seed']}), {keep.size} collision-free here, "
             f"r = {r:.6g} "
             f"({cache.meta['threshold']['mode']} when built)"]
    cfg = problem.planner
    ignored = [f"{k} = {v}" for k, v, own in (("samples", cfg.samples, N),
                                              ("seed", cfg.seed, deps["seed"]),
                                              ("sampler", cfg.sampler, deps["sampler"]))
               if v != own]
    if cfg.cost_threshold is not None and cfg.cost_threshold != r:
        ignored.append(f"cost_threshold = {cfg.cost_threshold}")
    if ignored:
        notes.append("the cache's own samples and threshold are used, not the requested "
                     + ", ".join(ignored))
    return Roadmap(samples, nodes, start, goal_node, threshold_of(cache), graph,
                   cost_evaluations=extra.evaluated, notes=tuple(notes),
                   timing={"cache_load": cache.load_seconds + t1 - t0,
                           "neighbours": t2 - t1})
