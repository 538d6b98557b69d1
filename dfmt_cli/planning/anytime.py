"""Anytime planning under a time budget (`time_limit`): DFMT* or DPRM* in batches of growing N
on one growing sample set, returning the cheapest path found before the deadline.

Batch k plans on the first N_k samples with threshold r_k ≤ r_{k−1} (planning/tuning.py);
nothing is computed twice across batches (planning/incremental.py). Batch k's plan is the plan
of a one-shot solve with `samples: N_k` and `cost_threshold: r_k` (tests/planning/
test_anytime.py), so every entry of the history can be reproduced on its own, and a run is a
deterministic function of the batch sizes it completed (`batches=` replays them). The sizes
adapt to the remaining time: N quadruples while the next batch is predicted to finish, and
the last one is sized to fit (`BatchSizes`). A batch that cannot finish is abandoned at the next
clock reading (planning/deadline.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import DfmtError
from ..limits import default_max_memory
from ..progress import Progress, silent
from ..world.problem import Problem
from ..world.settings import TIME_LIMIT_RANGE
from .batches import AnytimeRun, Batch, BatchSizes
from .budget import check_resolution, check_run
from .cache import NeighbourCache
from .collision import CollisionChecker
from .deadline import Deadline, DeadlineError, settle
from .graph import NeighbourGraph
from .incremental import CacheSamples, GrowingRoadmap, StreamSamples
from .neighbours import PairSet
from .planners import PLANNERS, variant_label
from .planners.plan import Tree, failed
from .refinement import refine, waypoints
from .roadmap import Roadmap
from .threshold import CostThreshold
from .tuning import PROBE_SAMPLES, Observation, degree_threshold, rule_for

_WARMED: set[tuple[Any, ...]] = set()


def warm_up(problem: Problem) -> float:
    """numba's start-up (`jit.warm_up`), then the compiled kernels a solve of this problem
    uses, loaded by a 48-sample solve once per process and kind of solve, so the budget is
    spent planning; returns the seconds taken."""
    from .. import jit
    from .solver import solve

    s, cfg = problem.system, problem.planner
    key = (s.double_integrator_dim is None, cfg.connection, cfg.algorithm, problem.workspace.dim,
           problem.control_bounds is not None)
    if key in _WARMED:
        return 0.0
    t0 = time.perf_counter()
    jit.warm_up()
    try:
        tiny = replace(cfg, samples=48, time_limit=None, cost_threshold=None, k0=8.0)
        solve(replace(problem, planner=tiny))
    except DfmtError:
        pass  # too few samples to calibrate on: the kernels that ran are loaded all the same
    _WARMED.add(key)
    return time.perf_counter() - t0


@dataclass
class _Best:
    """The plan to return: the cheapest solved one, else the last completed one."""

    roadmap: Roadmap | None = None
    plan: Any = None
    trajectory: Any = None
    verification: Any = None
    refinement: Any = None
    index: int | None = None
    cost: float = math.inf


def anytime_solve(problem: Problem, *, cache: NeighbourCache | None = None,
                  batches: Sequence[int] | None = None, probes: Sequence[bool] | None = None,
                  progress: Progress = silent, max_memory: int | None = None) -> Any:
    """Plan within `problem.planner.time_limit` seconds (module docstring); returns a
    SolveResult with `anytime` set. `batches` replays given batch sizes (no sizing by time), and
    `probes` says which of them may plan the rule's probe (all when None; `replay` leaves out
    those the history lacks: the last batch's, and one the deadline cut).
    The budget counts from the end of `warm_up`."""
    from .solver import SolveResult, closest_reached

    check_resolution(problem)
    if batches is not None and (not batches or min(batches) < 2 or
                                any(np.diff(batches) <= 0)):
        raise ValueError(f"batches must be increasing sample counts of at least 2: {batches}")
    limit = default_max_memory() if max_memory is None else max_memory
    run = _Run(problem, cache, progress)
    settle()
    warm = warm_up(problem)
    run.start(time.perf_counter())
    sizes = BatchSizes(run.samples.limit, batches, probes)
    N, k = sizes.first(), 0
    stopped = "the deadline passed"
    while True:
        try:
            check_run(problem, N, limit, what=f"an anytime batch with N = {N:,} samples")
        except DfmtError:
            if k == 0:
                raise
            stopped = f"the next batch (N = {N:,}) would not fit the memory limit"
            break
        try:
            main = run.deadline.within(run.batch, k, N, sizes)
        except DeadlineError:
            run.abandoned(k, N)
            break
        run.rule.advance(run.seen)
        k_ratio = run.rule.k_for(N) / main.k0 if main.k0 else 1.0
        N_next = sizes.next(k + 1, N, k_ratio * main.edges / N, run.deadline.remaining())
        if N_next is None:
            stopped = ("the replayed batches are done" if batches is not None else
                       "the cache's samples are all used" if run.samples.limit is not None
                       and run.samples.limit <= N else "no further batch would finish in time")
            break
        N, k = N_next, k + 1
    elapsed = time.perf_counter() - run.t0
    best = run.best
    record = AnytimeRun(problem.planner.time_limit, tuple(run.history), best.index, stopped,
                        elapsed, warm, tuple(run.notes))
    roadmap, plan = best.roadmap, best.plan
    if roadmap is None:
        roadmap, plan = _empty(problem, run.growing)
    elif not plan.solved:
        plan = replace(plan, reason=f"no batch found a path before the time limit of "
                                    f"{problem.planner.time_limit:g} s; the last, N = "
                                    f"{roadmap.samples.states.shape[0]:,}: {plan.reason}")
    counts = {
        "samples": int(roadmap.samples.states.shape[0]),
        "samples_drawn": int(roadmap.samples.drawn),
        "nodes": int(roadmap.nodes.shape[0]),
        "edges": int(roadmap.graph.num_edges),
        "cost_evaluations": int(run.growing.evaluations),
        "calibration_cost_evaluations": int(run.calibration),
        "collision_checks": int(plan.collision_checks),
        "collision_segments": int(run.checker.stats.segments_checked),
        "collision_edges_checked": int(run.checker.stats.edges_checked),
        "control_rejected_edges": int(run.checker.stats.control_rejected),
        "collision_rejected_edges": int(run.checker.stats.collision_rejected),
        "nodes_expanded": int(plan.expanded),
        "tree_size": int(plan.tree_size),
        "batches": sum(1 for h in run.history if h.role == "batch" and h.status != "abandoned"),
    }
    # copies: an abandoned batch may still be winding down on its thread
    return SolveResult(problem, roadmap, plan, best.trajectory, best.verification, dict(run.timing),
                       counts, tuple(run.notes), closest=None if plan.solved
                       else closest_reached(problem, roadmap, plan), anytime=record,
                       refinement=best.refinement)


def replay(problem: Problem, history: Sequence[Batch | dict[str, Any]], *,
           cache: NeighbourCache | None = None, progress: Progress = silent) -> Any:
    """The time-limited solve whose `history` this is (`result.history`, or the `history`
    records of its trajectory.json), again without the clock: the batches it completed and
    the probes that finished, so the same plans and the same returned path, bit for bit
    (a run depends on the clock only through them)."""
    entries = [b.record() if isinstance(b, Batch) else b for b in history]
    done = [e for e in entries if e["status"] != "abandoned"]
    sizes = [e["N"] for e in done if e["role"] == "batch"]
    if not sizes:
        raise ValueError("no batch of this history finished: there is nothing to replay")
    probed = {e["batch"] for e in done if e["role"] == "probe"}
    unlimited = replace(problem.planner, time_limit=TIME_LIMIT_RANGE[1])  # no deadline
    return anytime_solve(replace(problem, planner=unlimited), cache=cache, batches=sizes,
                         probes=[k in probed for k in range(len(sizes))], progress=progress)


def _empty(problem: Problem, growing: GrowingRoadmap) -> tuple[Roadmap, Any]:
    """No batch completed: the start (and goal centre) alone, and a failed plan saying so."""
    from .sampling import SampleSet

    nodes = growing.extra
    graph = NeighbourGraph.from_pairs(nodes.shape[0], PairSet.empty())
    roadmap = Roadmap(SampleSet(np.zeros((0, problem.system.n)), 0, problem.bounds.volume),
                      nodes, 0, 1 if nodes.shape[0] > 1 else None,
                      CostThreshold(math.nan, "none"), graph, cost_evaluations=0)
    reason = (f"the time limit of {problem.planner.time_limit:g} s passed before the first "
              f"batch finished")
    return roadmap, failed(reason, tree=Tree.rooted(nodes.shape[0], 0), checks=0, expanded=0)


class _Run:
    """The state of one anytime solve: the growing roadmap, the carried verdicts (inside it),
    the history, the best plan so far, the time spent per phase."""

    def __init__(self, problem: Problem, cache: NeighbourCache | None,
                 progress: Progress) -> None:
        self.problem = problem
        self.progress = progress
        self.samples = StreamSamples(problem) if cache is None else CacheSamples(problem, cache)
        self.cache = cache
        self.rule = rule_for(problem)
        self.growing = GrowingRoadmap(problem, self.samples)
        self.checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                                        problem.collision_resolution,
                                        controls=problem.control_bounds)
        self.history: list[Batch] = []
        self.seen: list[Observation] = []
        self.best = _Best()
        self.timing: dict[str, float] = {}
        self.calibration = 0
        self.notes: list[str] = []
        if cache is not None:
            self.notes.append(f"neighbour cache {cache.source or '(in memory)'}: its "
                              f"{self.samples.limit} samples free here, in cache order, are "
                              f"the growing sample set (r ≤ {cache.cost_threshold:.6g}, its "
                              f"threshold)")

    def start(self, t0: float) -> None:
        self.t0 = t0
        self.deadline = Deadline(t0 + self.problem.planner.time_limit)
        self.hook = self.deadline.progress(self.progress)

    def _phase(self, name: str, since: float) -> float:
        now = time.perf_counter()
        self.timing[name] = self.timing.get(name, 0.0) + now - since
        return now

    def abandoned(self, k: int, N: int) -> None:
        """The plan under way (the batch, or its probe) ran into the deadline."""
        started = self.history[-1].found_at if self.history else 0.0
        probe = bool(self.history) and self.history[-1].index == k
        self.history.append(Batch(k, N, self.growing.r if probe else math.nan, None,
                                  "probe" if probe else "batch", "abandoned", None, None,
                                  time.perf_counter() - self.t0 - (started or 0.0), 0, 0, 0))

    def threshold(self, k: int, N: int, old: int) -> CostThreshold:
        sample_set = self.samples.sample_set(N)
        if k == 0 and self.cache is None:
            th = self.rule.first(sample_set, self.hook)
            self.calibration = int(th.details.get("cost_evaluations", 0))
        else:
            known = old if k else N
            costs = self.growing.sample_costs() if k else self.cache_costs(N)
            r_known = self.growing.r if k else self.cache.cost_threshold
            th = self.rule.next(N, r_known, costs, known, sample_set, self.seen)
        r = min(th.value, self.growing.r)
        if self.cache is not None and r > self.cache.cost_threshold:
            r = self.cache.cost_threshold
            if k == 0:
                self.notes.append(f"the cache holds the pairs below its r = {r:.6g} only: "
                                  f"every batch uses at most that, not {th.value:.6g}")
        return CostThreshold(r, th.mode, th.details)

    def cache_costs(self, N: int) -> np.ndarray:
        """c* of the cached pairs among the first N samples (the first batch's calibration)."""
        parts = self.samples.new_pairs(0, N, self.cache.cost_threshold, silent)
        return np.concatenate([p.cost for p in parts])

    def batch(self, k: int, N: int, sizes: BatchSizes) -> Batch:
        """Plan batch k on the first N samples (and its probe); returns its main entry."""
        t = time.perf_counter()
        old = self.growing.N
        self.samples.ensure(N)
        t = self._phase("sampling", t)
        self.progress(f"batch {k + 1}: N = {N:,}, choosing the cost threshold")
        th = self.threshold(k, N, old)
        t = self._phase("cost_threshold", t)
        self.deadline.check()
        self.progress(f"batch {k + 1}: N = {N:,}, neighbours ({th.describe()})")
        t_work = t  # the batch's work from here (the first threshold's calibration is one-off)
        evaluated = self.growing.grow(N, th.value, self.hook, self.deadline.check)
        t = self._phase("neighbours", t)
        self.deadline.check()
        roadmap = self.growing.roadmap(th, {})
        self.deadline.check()
        main = self.plan(k, "batch", roadmap, evaluated, t)
        t_probe = time.perf_counter()
        probe = None
        k0 = th.details.get("k0")
        # the rule compares the probe with the gain since the last solved batch: none yet,
        # nothing to compare; a batch sized as the last has none (its history says so: replays
        # agree)
        earlier = any(math.isfinite(o.cost) for o in self.seen)
        if self.rule.probes and main.status == "solved" and k0 and earlier and \
                N >= PROBE_SAMPLES and sizes.probing:
            r_half = degree_threshold(self.growing.sample_costs(), N, N, k0 / 2)
            if r_half is not None and r_half < th.value:
                keep = np.flatnonzero(self.growing.edges.cost < r_half)
                half = CostThreshold(r_half, th.mode, {**th.details, "k0": k0 / 2})
                probe = self.plan(k, "probe", _restricted(roadmap, half, keep), 0,
                                  time.perf_counter(), full=roadmap, keep=keep)
        sizes.learn(old, N, main.edges / N, t_probe - t_work,
                    None if probe is None else time.perf_counter() - t_probe)
        self.seen.append(Observation(N, k0 if k0 else math.nan, self.best.cost,
                                     _finite(main.cost),
                                     _finite(probe.cost if probe is not None else None)))
        return main

    def plan(self, k: int, role: str, roadmap: Roadmap, evaluated: int, t: float, *,
             full: Roadmap | None = None, keep: np.ndarray | None = None) -> Batch:
        """Search `roadmap` (the batch's, or `full` restricted to the edges `keep`), verify a
        path, keep it if it is the cheapest; its history entry."""
        from ..dynamics.trajectory import Trajectory
        from .solver import (
            VERIFY_FACTOR,
            lazy_checks,
            recheck_segments,
            start_blocked,
            verify,
        )

        problem, cfg, checker = self.problem, self.problem.planner, self.checker
        full = roadmap if full is None else full
        carried = self.growing.check_with_verdicts(lazy_checks(checker, full))
        check = carried if keep is None else (lambda edges: carried(keep[edges]))
        checked, seconds = checker.stats.edges_checked, checker.stats.seconds
        self.progress(f"batch {k + 1}: searching ({variant_label(cfg.algorithm, cfg.connection)}"
                      f", {roadmap.graph.num_edges:,} edges)")
        goal = problem.goal.contains(roadmap.nodes)
        _, planner, reads = PLANNERS[cfg.algorithm]
        plan = planner(roadmap.graph, roadmap.start, goal, self.deadline.edges(check),
                       **{name: getattr(cfg, name) for name in reads})
        if not plan.solved and plan.tree_size <= 1 and problem.control_bounds is not None:
            plan = replace(plan, reason=start_blocked(problem, roadmap) or plan.reason)
        collision = checker.stats.seconds - seconds
        self.timing["collision_checks"] = self.timing.get("collision_checks", 0.0) + collision
        t = self._phase("search", t + collision)
        trajectory = verification = refinement = None
        if plan.solved:  # its refinement is what would be returned
            recheck_segments(problem, roadmap, plan)
            plan, refinement = refine(problem, roadmap.nodes, plan, poll=self.deadline.check)
            if refinement is not None:  # its seconds are the refinement's, not verification's
                self.timing["refinement"] = self.timing.get("refinement", 0.0) + \
                    refinement.seconds
                t += refinement.seconds
        if plan.solved and plan.cost < self.best.cost:  # the others are never returned
            trajectory = Trajectory(problem.system, waypoints(roadmap.nodes, plan, refinement),
                                    plan.edge_tau, plan.edge_cost)
            verification = verify(problem, trajectory,
                                  problem.collision_resolution / VERIFY_FACTOR)
        self._phase("verification", t)
        with self.deadline.lock:  # published whole, or (the deadline closed) not at all
            return self._publish(k, role, roadmap, plan, trajectory, verification, refinement,
                                 evaluated, checker.stats.edges_checked - checked)

    def _publish(self, k: int, role: str, roadmap: Roadmap, plan: Any, trajectory: Any,
                 verification: Any, refinement: Any, evaluated: int, checked: int) -> Batch:
        now = time.perf_counter()
        self.deadline.check(now)  # the same reading: a plan kept was found within the budget
        begun = self.history[-1].found_at if self.history else 0.0
        entry = Batch(k, roadmap.samples.states.shape[0], roadmap.threshold.value,
                      roadmap.threshold.details.get("k0"), role, plan.status,
                      plan.cost if plan.solved else None, now - self.t0,
                      now - self.t0 - (begun or 0.0), roadmap.graph.num_edges, evaluated,
                      checked)
        self.history.append(entry)
        best = self.best
        if (plan.solved and plan.cost < best.cost) or (
                not math.isfinite(best.cost) and role == "batch"):
            best.roadmap, best.plan, best.trajectory = roadmap, plan, trajectory
            best.verification, best.index = verification, len(self.history) - 1
            best.refinement = refinement
            best.cost = plan.cost if plan.solved else math.inf
        return entry


def _restricted(full: Roadmap, th: CostThreshold, keep: np.ndarray) -> Roadmap:
    """`full` with only the edges `keep` (increasing edge ids: those below a smaller r), in
    their order, so edge e of it is edge keep[e] of `full`. A subsequence of sorted forward
    arrays is sorted, so only the transpose is computed (at N ≈ 16 000 the copies of a sort
    took more than the probe's search)."""
    g = full.graph
    indptr = np.searchsorted(keep, g.indptr)  # kept edges before each source's first
    sub = NeighbourGraph.from_sorted(g.num_nodes, indptr, PairSet(
        g.src[keep], g.indices[keep], g.cost[keep], g.tau[keep]))
    return replace(full, graph=sub, threshold=th)


def _finite(cost: float | None) -> float:
    return math.inf if cost is None else cost
