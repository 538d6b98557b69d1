"""The library entry point: a Problem in, a SolveResult out (what `dfmt solve` calls).

Data flow: roadmap (SampleFree → cost threshold r → Near⁺/Near⁻ graph, or a neighbour cache)
→ DFMT*, DPRM* or BDFMT* with the collision checker → the trajectory π*[x₀, …, x_K] along the
returned path, re-verified at a finer resolution.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..dynamics.steering import Connections
from ..dynamics.trajectory import Trajectory
from ..progress import Progress, silent
from ..world.problem import Problem
from ..world.settings import PlannerConfig
from .collision import CollisionChecker
from .planners import PLANNERS, Plan, variant_label
from .roadmap import Roadmap, build_roadmap

VERIFY_FACTOR = 10  # the final trajectory is re-checked at a 10× finer resolution


@dataclass(frozen=True)
class Verification:
    resolution: float
    collision_free: bool
    endpoints_error: float  # max |x(τ) − waypoint| over segments


@dataclass(frozen=True)
class SolveResult:
    problem: Problem
    roadmap: Roadmap
    plan: Plan
    trajectory: Trajectory | None
    verification: Verification | None
    timing: dict[str, float]
    counts: dict[str, int]
    notes: tuple[str, ...] = field(default=())

    @property
    def config(self) -> PlannerConfig:
        return self.problem.planner

    @property
    def solved(self) -> bool:
        return self.plan.solved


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


def edge_connections(roadmap: Roadmap, edges: NDArray) -> Connections:
    """The connections of the roadmap's edge ids."""
    g = roadmap.graph
    return Connections(roadmap.nodes[g.src[edges]], roadmap.nodes[g.indices[edges]],
                       g.tau[edges], g.cost[edges])


def solve(problem: Problem, *, roadmap: Roadmap | None = None,
          progress: Progress = silent) -> SolveResult:
    """Plan for `problem` with its planner settings; a prebuilt roadmap (e.g. from a neighbour
    cache, `roadmap_from_cache`) is used as given."""
    config = problem.planner
    if roadmap is None:
        roadmap = build_roadmap(problem, progress)
    timing = dict(roadmap.timing)
    nodes = roadmap.nodes
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)

    def check(edges: NDArray) -> NDArray:
        return checker.edges_free(edge_connections(roadmap, edges))

    goal = problem.goal.contains(nodes)
    progress(f"searching ({variant_label(config.algorithm, config.connection)}, "
             f"{roadmap.graph.num_edges:,} edges)")
    t0 = time.perf_counter()
    _, planner, reads = PLANNERS[config.algorithm]
    plan = planner(roadmap.graph, roadmap.start, goal, check,
                   **{name: getattr(config, name) for name in reads})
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
    return SolveResult(problem, roadmap, plan, trajectory, verification, timing, counts,
                       roadmap.notes)
