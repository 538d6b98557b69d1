"""The library entry point: a Problem in, a SolveResult out (what `dfmt solve` calls).

Data flow: SampleFree → cost threshold r → Near⁺/Near⁻ graph (samples among themselves, then
start and goal, which are never cached) → DFMT* or DPRM* with the collision checker →
the trajectory π*[x₀, …, x_K] along the returned path, re-verified at a finer resolution.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .collision import CollisionChecker
from .neighbours import NeighbourGraph, PairSet, all_pairs, concat, near_forward
from .planners import PLANNERS, Plan
from .problem import PlannerConfig, Problem
from .radius import CostThreshold, choose_threshold
from .sampling import SampleSet, sample_free
from .steering import Connections
from .trajectory import Trajectory

Progress = Callable[[str], None]
VERIFY_FACTOR = 10  # the final trajectory is re-checked at a 10× finer resolution


@dataclass(frozen=True)
class Roadmap:
    """The obstacle-specific part of a plan's input: nodes, threshold and Near graph."""

    samples: SampleSet
    nodes: NDArray  # samples, then start, then (ball goal) the goal centre
    start: int
    goal_node: int | None
    threshold: CostThreshold
    graph: NeighbourGraph
    cost_evaluations: int
    calibration_evaluations: int = 0
    notes: tuple[str, ...] = ()
    timing: dict[str, float] = field(default_factory=dict)  # seconds spent building it


@dataclass(frozen=True)
class Verification:
    resolution: float
    collision_free: bool
    endpoints_error: float  # max |x(τ) − waypoint| over segments


@dataclass(frozen=True)
class SolveResult:
    problem: Problem
    config: PlannerConfig
    roadmap: Roadmap
    plan: Plan
    trajectory: Trajectory | None
    verification: Verification | None
    timing: dict[str, float]
    counts: dict[str, int]
    notes: tuple[str, ...] = field(default=())

    @property
    def solved(self) -> bool:
        return self.plan.solved


def _extras(problem: Problem) -> list[NDArray]:
    """The start, and the goal's centre as a node (Section V adds the goal centre of a ball;
    a box goal's centre is added too, which makes a point goal, lower = upper, possible)."""
    extra = [problem.start]
    centre = problem.goal.representative
    if problem.bounds.contains(centre) and not problem.workspace.in_collision(centre)[0]:
        extra.append(centre)
    return extra


def connect_extras(problem: Problem, config: PlannerConfig, samples: NDArray, r: float
                   ) -> tuple[NDArray, PairSet, int, int | None]:
    """Start (and goal centre) joined to the samples by their own Near sets, never cached.

    Start needs only outgoing edges and the goal centre only incoming ones: nothing enters the
    root, and the search stops at the goal.
    """
    extra = np.array(_extras(problem))
    N = samples.shape[0]
    kw = dict(connection=config.connection, tau=config.tau)
    start = N
    parts = [all_pairs(problem.system, extra[:1], samples, r, **kw).shifted(start, 0)]
    goal_node = None
    if extra.shape[0] > 1:
        goal_node = N + 1
        parts.append(all_pairs(problem.system, samples, extra[1:], r, **kw).shifted(0, goal_node))
        parts.append(all_pairs(problem.system, extra[:1], extra[1:], r, **kw)
                     .shifted(start, goal_node))
    return np.concatenate([samples, extra]), concat(parts), start, goal_node


def build_roadmap(problem: Problem, config: PlannerConfig,
                  progress: Progress | None = None) -> Roadmap:
    """Samples, threshold and Near graph for a problem without a cache."""
    timing: dict[str, float] = {}
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    say("sampling")
    samples = sample_free(problem, config.samples, config.seed, config.sampler)
    timing["sampling"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say("choosing the cost threshold")
    threshold = choose_threshold(problem.system, config, samples.states, samples.free_volume)
    timing["radius"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say(f"neighbours ({threshold.describe()})")
    ss = near_forward(problem.system, samples.states, samples.states, threshold.value,
                      connection=config.connection, tau=config.tau, same_set=True,
                      progress=progress)
    nodes, extra_pairs, start, goal_node = connect_extras(problem, config, samples.states,
                                                          threshold.value)
    pairs = concat([ss, extra_pairs])
    graph = NeighbourGraph.from_pairs(nodes.shape[0], pairs)
    timing["neighbours"] = time.perf_counter() - t0
    return Roadmap(samples, nodes, start, goal_node, threshold, graph,
                   cost_evaluations=pairs.evaluated,
                   calibration_evaluations=int(threshold.details.get("cost_evaluations", 0)),
                   timing=timing)


def verify(problem: Problem, trajectory: Trajectory, resolution: float) -> Verification:
    """Re-check the returned trajectory with a finer collision resolution."""
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace, resolution)
    conns = trajectory.connections()
    ok = bool(checker.edges_free(conns).all()) if len(conns) else True
    states, steps = checker.sample_edges(conns) if len(conns) else (None, None)
    err = 0.0
    if states is not None:
        ends = states[np.arange(len(conns)), steps]
        err = float(np.abs(ends - conns.x1).max())
    return Verification(resolution, ok, err)


def solve(problem: Problem, *, roadmap: Roadmap | None = None,
          progress: Progress | None = None) -> SolveResult:
    """Plan for `problem` with its PlannerConfig (a prebuilt roadmap, e.g. from a cache, is
    used as given)."""
    config = problem.planner
    if roadmap is None:
        roadmap = build_roadmap(problem, config, progress)
    timing = dict(roadmap.timing)
    say = progress or (lambda _msg: None)
    nodes = roadmap.nodes
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)

    graph = roadmap.graph

    def check(edges: NDArray) -> NDArray:
        conns = Connections(nodes[graph.src[edges]], nodes[graph.indices[edges]],
                            graph.tau[edges], graph.cost[edges])
        return checker.edges_free(conns)

    goal = problem.goal.contains(nodes)
    say(f"searching ({'DFMT*' if config.algorithm == 'dfmt' else 'DPRM*'}, "
        f"{roadmap.graph.num_edges:,} edges)")
    t0 = time.perf_counter()
    plan = PLANNERS[config.algorithm](graph, roadmap.start, goal, check)
    elapsed = time.perf_counter() - t0
    timing["collision_checks"] = checker.stats.seconds
    timing["search"] = elapsed - checker.stats.seconds
    trajectory = verification = None
    if plan.solved:
        t0 = time.perf_counter()
        trajectory = Trajectory(problem.system, nodes[plan.path], plan.edge_tau, plan.edge_cost)
        verification = verify(problem, trajectory, problem.collision_resolution / VERIFY_FACTOR)
        timing["verification"] = time.perf_counter() - t0
    counts = {
        "samples": int(roadmap.samples.states.shape[0]),
        "samples_drawn": int(roadmap.samples.drawn),
        "nodes": int(nodes.shape[0]),
        "edges": int(roadmap.graph.num_edges),
        "cost_evaluations": int(roadmap.cost_evaluations),
        "calibration_cost_evaluations": int(roadmap.calibration_evaluations),
        "collision_checks": int(plan.collision_checks),
        "collision_segments": int(checker.stats.segments_checked),
        "collision_edges_checked": int(checker.stats.edges_checked),
        "nodes_expanded": int(plan.expanded),
        "tree_size": int(plan.tree_size),
    }
    return SolveResult(problem, config, roadmap, plan, trajectory, verification, timing, counts,
                       roadmap.notes)
