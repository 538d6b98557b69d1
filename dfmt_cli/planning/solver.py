"""The library entry point: a Problem in, a SolveResult out (what `dfmt solve` calls).

Data flow: roadmap (SampleFree → cost threshold r → Near⁺/Near⁻ graph, or a neighbour cache)
→ DFMT*, DPRM* or BDFMT* with the collision checker → the trajectory π*[x₀, …, x_K] along the
returned path, re-verified at a finer resolution.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from ..dynamics.steering import Connections, steer
from ..dynamics.trajectory import Trajectory, initial_costates_compiled
from ..errors import DfmtError
from ..progress import Progress, silent
from ..world.problem import Problem
from ..world.settings import PlannerConfig
from .batches import AnytimeRun, Batch
from .budget import check_resolution
from .cache import NeighbourCache
from .collision import VERIFY_FACTOR, CollisionChecker
from .deadline import settle
from .planners import PLANNERS, Plan, variant_label
from .refinement import Refinement, refine, waypoints
from .roadmap import Roadmap, build_roadmap, roadmap_from_cache

# A returned segment's cost must agree with the steering core's to this relative tolerance
# (per-pair kernels give the same bits in any batch; a true edge agrees far closer).
SEGMENT_RTOL = 1e-9


@dataclass(frozen=True)
class Verification:
    resolution: float
    collision_free: bool
    endpoints_error: float  # max |x(τ) − waypoint| over segments
    within_control_bounds: bool | None = None  # None without control bounds
    # u's range along the whole path per channel (m,): exact for nilpotent A, else sampled
    control_min: NDArray | None = None
    control_max: NDArray | None = None
    control_exact: bool = True


@dataclass(frozen=True)
class Closest:
    """Of the nodes a failed search reached, the one nearest the goal region."""

    node: int
    state: NDArray
    distance: float  # Euclidean, in the full state, to the goal region
    cost_to_come: float


@dataclass(frozen=True)
class SolveResult:
    """What `solve` returns: the problem, its roadmap, the plan and, when solved, the
    trajectory π*[x₀, …, x_K] along the path with its re-check at a finer resolution.

    Attributes
    ----------
    problem : Problem
        As solved (its planner settings included).
    roadmap : Roadmap
        The nodes, the cost threshold r and the Near graph.
    plan : Plan
        The planner's outcome: status, path, tree, counts.
    trajectory : Trajectory or None
        The solution (None when the search failed).
    verification : Verification or None
        The trajectory re-checked at a 10× finer collision resolution.
    timing : dict
        Seconds per phase.
    counts : dict
        Samples, nodes, edges, cost evaluations, collision checks, tree size, …
    notes : tuple of str
        What a neighbour cache decided, if one was used.
    closest : Closest or None
        For a failed search: the reached node nearest the goal.
    anytime : AnytimeRun or None
        With a time limit: every batch's N, r, cost and the time it was found
        (``result.history``), the returned one, why planning stopped.

    Examples
    --------
    >>> from dfmt_cli import load_problem, solve
    >>> result = solve(load_problem("problems/maze_di.yaml").with_planner(samples=500))
    >>> result.solved, result.trajectory.waypoints.shape[1], result.hints()
    (True, 4, [])
    """

    problem: Problem
    roadmap: Roadmap
    plan: Plan
    trajectory: Trajectory | None
    verification: Verification | None
    timing: dict[str, float]
    counts: dict[str, int]
    notes: tuple[str, ...] = field(default=())
    # seconds of the whole command, when a command ran it: from the process's start to the
    # problem's loading ("startup"), numba's one-time start-up ("kernels"), from the start
    # to the writing of the results ("before_writing"), and how much of the command compiled
    # kernels ("compiling": the first run after an install or upgrade) or loaded them from
    # the cache in the phases that first called them ("loading"; compiling.py)
    wall: dict[str, float] = field(default_factory=dict)
    closest: Closest | None = None
    # with a time limit: the batches, which one was returned, why planning stopped
    anytime: AnytimeRun | None = None
    # with `refine: shortcut` or `optimize`: what it did to the found path (the plan and the
    # trajectory hold the refined path)
    refinement: Refinement | None = None

    @property
    def history(self) -> tuple[Batch, ...]:
        """The plans of a time-limited solve, in order (empty without a time limit)."""
        return self.anytime.history if self.anytime is not None else ()

    @property
    def config(self) -> PlannerConfig:
        """The planner settings used."""
        return self.problem.planner

    @property
    def solved(self) -> bool:
        """Whether a path to the goal region was found."""
        return self.plan.solved

    def hints(self) -> list[str]:
        """What to try after a failed search (empty when solved)."""
        if self.solved:
            return []
        cfg, th = self.config, self.roadmap.threshold
        by_controls = self.counts.get("control_rejected_edges", 0)
        controls = [f"{by_controls:,} of {self.counts['collision_edges_checked']:,} edges "
                    f"checked broke the control bounds: widen control_bounds, or raise R so that "
                    f"the optimal connections are slower and use less control"] * bool(by_controls)
        if self.anytime is not None:
            last = [b for b in self.history if b.status != "abandoned"]
            hints = [f"a longer time limit: --time-limit {2 * cfg.time_limit:g}"]
            if last:
                hints.append(f"the last batch that finished had N = {last[-1].N:,} and r = "
                             f"{last[-1].r:.4g}; a larger cost threshold reaches farther: "
                             f"--cost-threshold {2 * last[-1].r:.4g}")
            return hints + controls
        hints = []
        only_controls = 0 < by_controls == self.counts["collision_edges_checked"]
        if self.plan.tree_size <= 1 and not only_controls:
            hints.append("no edge out of the start is feasible: the start may be about to leave "
                         "the state bounds (a velocity at its bound pointing outwards) or sit "
                         "against an obstacle")
        hints += controls
        hints += [
            f"more samples: --samples {2 * cfg.samples}",
            f"a larger cost threshold, so each node reaches farther neighbours: "
            f"--cost-threshold {2 * th.value:.4g} (now r = {th.value:.4g}, {th.mode})",
            "the goal may be unreachable within the state bounds: check that the velocity "
            "limits of state_bounds and the obstacles leave a way into the goal region",
        ]
        return hints


def verify(problem: Problem, trajectory: Trajectory, resolution: float) -> Verification:
    """Re-check the returned trajectory with a finer collision resolution."""
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace, resolution)
    conns = trajectory.connections()
    ok = bool(checker.edges_free(conns).all()) if len(conns) else True
    within = lo = hi = None
    exact = True
    if len(conns):
        lam0 = initial_costates_compiled(problem.system, conns)  # as the planner's check
        lo, hi, exact = checker.control_range(lam0, conns.tau)
        lo, hi = lo.min(axis=0), hi.max(axis=0)
        if problem.control_bounds is not None:
            bounded = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                                       resolution, controls=problem.control_bounds)
            within = bool(bounded.control_verdicts(lam0, conns.tau).all())
    states, steps = checker.sample_edges(conns) if len(conns) else (None, None)
    err = 0.0
    if states is not None:
        ends = states[np.arange(len(conns)), steps]
        err = float(np.abs(ends - conns.x1).max())
    return Verification(resolution, ok, err, within, lo, hi, exact)


def recheck_segments(problem: Problem, roadmap: Roadmap, plan: Plan) -> None:
    """Recompute every segment of the returned path with the steering core (τ* below r, or
    the fixed τ) and refuse the plan if a cost or τ disagrees with the graph's: the graph may
    come from a cache file, which is untrusted input (planning/cache.py)."""
    x = roadmap.nodes[plan.path]
    fixed = problem.planner.connection == "fixed"
    true = steer(problem.system, x[:-1], x[1:], tau=problem.planner.tau if fixed else None,
                 tau_max=roadmap.threshold.value)
    bad = ~(np.abs(true.cost - plan.edge_cost) <= SEGMENT_RTOL * np.abs(true.cost))
    bad |= ~(np.abs(true.tau - plan.edge_tau) <= 1e-6 * np.abs(true.tau))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        origin = "the neighbour cache was modified or forged" if "cache_load" in roadmap.timing \
            else "this is a bug in dfmt, please report it"
        raise DfmtError(f"the plan is not reported: its segment {k} (of {bad.size}) has cost "
                        f"{plan.edge_cost[k]:.10g} at τ {plan.edge_tau[k]:.10g} in the graph, "
                        f"but the steering core gives {true.cost[k]:.10g} at τ "
                        f"{true.tau[k]:.10g} ({origin})")


def edge_connections(roadmap: Roadmap, edges: NDArray) -> Connections:
    """The connections of the roadmap's edge ids."""
    g = roadmap.graph
    return Connections(roadmap.nodes[g.src[edges]], roadmap.nodes[g.indices[edges]],
                       g.tau[edges], g.cost[edges])


def lazy_checks(checker: CollisionChecker, roadmap: Roadmap) -> Callable[[NDArray], NDArray]:
    """CollisionFree for the roadmap's edge ids (Algorithm 1, line 9), as the planners ask."""
    g = roadmap.graph
    return lambda edges: checker.graph_edges_free(roadmap.nodes, g.src, g.indices, g.tau,
                                                  g.cost, edges)


def solve(problem: Problem, *, roadmap: Roadmap | None = None,
          cache: NeighbourCache | None = None, progress: Progress = silent,
          max_memory: int | None = None) -> SolveResult:
    """Plan for `problem` with DFMT* (Algorithm 1) or DPRM*, as its planner settings say.

    SampleFree draws N samples of M_free, the cost threshold r sets the Near⁺/Near⁻ sets of
    the optimal (or fixed-τ) connections c*(x, y) < r (Section V), the planner searches them
    with lazy CollisionFree checks, and the path's trajectory π*[x₀, …, x_K] (eqns optu and
    exptraj) is re-checked at a 10× finer collision resolution. With the setting
    `time_limit` (and no `roadmap`), the planner runs in batches of growing N within that many
    seconds and returns the cheapest path found (planning/anytime.py; README, "Anytime
    planning"); ``result.history`` lists the batches.

    Parameters
    ----------
    problem : Problem
        The problem with its planner settings (`Problem.with_planner` changes them).
    roadmap : Roadmap, optional
        A prebuilt roadmap, e.g. from a neighbour cache (`roadmap_from_cache`), used as given.
    cache : NeighbourCache, optional
        A neighbour cache (`formats.cache_file.load_cache`): its samples and Near lists
        instead of fresh ones; with a time limit its samples, in cache order, are the growing
        sample set.
    progress : callable, optional
        Called with a message (and done/total counts) as the work goes on.
    max_memory : int, optional
        A run whose memory estimate exceeds this many bytes is refused (default: what the
        process can get; planning/budget.py).

    Returns
    -------
    SolveResult
        ``result.solved``, ``result.trajectory`` (cost, duration, waypoints, ``sample``), the
        tree, timings and counts; for a failed search ``result.closest`` and ``hints()``.

    Examples
    --------
    >>> from dfmt_cli import load_problem, solve
    >>> result = solve(load_problem("problems/free_di2.yaml").with_planner(samples=300))
    >>> result.solved, round(result.trajectory.cost, 2) >= 3.47
    (True, True)
    """
    config = problem.planner
    check_resolution(problem)
    settle()  # a batch an earlier time limit abandoned ends before this solve starts
    if config.time_limit is not None and roadmap is None:
        from .anytime import anytime_solve

        return anytime_solve(problem, cache=cache, progress=progress, max_memory=max_memory)
    if roadmap is None and cache is not None:
        roadmap = roadmap_from_cache(problem, cache, progress, max_memory)
    if roadmap is None:
        roadmap = build_roadmap(problem, progress, max_memory)
    timing = dict(roadmap.timing)
    nodes = roadmap.nodes
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution, controls=problem.control_bounds)

    goal = problem.goal.contains(nodes)
    progress(f"searching ({variant_label(config.algorithm, config.connection)}, "
             f"{roadmap.graph.num_edges:,} edges)")
    t0 = time.perf_counter()
    _, planner, reads = PLANNERS[config.algorithm]
    plan = planner(roadmap.graph, roadmap.start, goal, lazy_checks(checker, roadmap),
                   **{name: getattr(config, name) for name in reads})
    elapsed = time.perf_counter() - t0
    if not plan.solved and plan.tree_size <= 1 and problem.control_bounds is not None:
        plan = replace(plan, reason=start_blocked(problem, roadmap) or plan.reason)
    timing["collision_checks"] = checker.stats.seconds
    timing["search"] = elapsed - checker.stats.seconds
    trajectory = verification = refinement = None
    if plan.solved:
        t0 = time.perf_counter()
        recheck_segments(problem, roadmap, plan)
        plan, refinement = refine(problem, nodes, plan)
        trajectory = Trajectory(problem.system, waypoints(nodes, plan, refinement),
                                plan.edge_tau, plan.edge_cost)
        verification = verify(problem, trajectory, problem.collision_resolution / VERIFY_FACTOR)
        timing["verification"] = time.perf_counter() - t0
        if refinement is not None:
            timing["refinement"] = refinement.seconds
            timing["verification"] -= refinement.seconds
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
        "control_rejected_edges": int(checker.stats.control_rejected),
        "collision_rejected_edges": int(checker.stats.collision_rejected),
        "nodes_expanded": int(plan.expanded),
        "tree_size": int(plan.tree_size),
    }
    return SolveResult(problem, roadmap, plan, trajectory, verification, timing, counts,
                       roadmap.notes, closest=None if plan.solved
                       else closest_reached(problem, roadmap, plan), refinement=refinement)


def start_blocked(problem: Problem, roadmap: Roadmap) -> str | None:
    """The failure's reason when every edge out of the start breaks the control bounds (the
    least demanding one named), else None."""
    g = roadmap.graph
    edges = np.arange(g.forward(roadmap.start).start, g.forward(roadmap.start).stop)
    if not edges.size:
        return None
    conns = edge_connections(roadmap, edges)
    s, cb = problem.system, problem.control_bounds
    lam0 = initial_costates_compiled(s, conns)
    checker = CollisionChecker(s, problem.bounds, problem.workspace, 1.0, controls=cb)
    if checker.control_verdicts(lam0, conns.tau).any():
        return None
    lo, hi, _ = checker.control_range(lam0, conns.tau)
    excess = np.maximum(cb.lower - lo, hi - cb.upper) / (cb.upper - cb.lower)
    k = int(np.argmin(excess.max(axis=1)))
    j = int(np.argmax(excess[k]))
    name, unit = s.control_names[j], f" {s.control_units[j]}" if s.control_units[j] else ""
    need = (f"{name} down to {lo[k, j]:.4g}{unit} (lower bound {cb.lower[j]:.4g})"
            if cb.lower[j] - lo[k, j] >= hi[k, j] - cb.upper[j] else
            f"{name} up to {hi[k, j]:.4g}{unit} (upper bound {cb.upper[j]:.4g})")
    return (f"every one of the {edges.size:,} edges out of the start breaks control_bounds "
            f"(the least demanding needs {need})")


def closest_reached(problem: Problem, roadmap: Roadmap, plan: Plan) -> Closest:
    """The reached node (finite cost-to-come) nearest the goal region; the lowest index among
    ties."""
    reached = np.flatnonzero(np.isfinite(plan.cost_to_come))
    distance = problem.goal.distance(roadmap.nodes[reached])
    k = int(np.argmin(distance))
    node = int(reached[k])
    return Closest(node, roadmap.nodes[node].copy(), float(distance[k]),
                   float(plan.cost_to_come[node]))
