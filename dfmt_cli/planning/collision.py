"""CollisionFree[x₁, x₂] (Algorithm 1, line 9) for the whole connection π*[x₁, x₂].

The connection is sampled densely enough that the position moves less than `resolution`
between consecutive samples (measured on the samples themselves, refining until it holds), every
sample must lie inside the state bounds in all n coordinates (velocity limits included), and
every polyline segment between consecutive positions must miss every (closed) obstacle. A
sample of a coarser pass found inside M's complement or an obstacle settles the edge at once:
that point is on the true trajectory. The checker knows geometry and the steering core's
trajectories, nothing of planners.

A connection's samples are a function of the connection alone (rollouts give the same bits
whatever batch they run in), so a verdict never depends on which other edges share the call:
planners may batch and speculate freely.

With control bounds (Problem.control_bounds) an edge is also feasible only if its optimal
control stays within them on all of [0, τ]: checked first (it needs no rollout), exactly for
nilpotent A and with a reject-only bound otherwise (dynamics/control_range.py). It too depends
on the edge alone, so the Near sets, the neighbour cache and the lazy checking are unchanged.
An edge that breaks both is counted once, under the control bounds.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..dynamics import control_range
from ..dynamics.steering import Connections
from ..dynamics.system import System
from ..dynamics.trajectory import (
    _hamiltonian,
    costate_arguments,
    initial_costates,
    initial_costates_compiled,
    rollout,
)
from ..world.problem import ControlBounds, StateBounds, Workspace

_INITIAL_STEPS = 16
# the returned trajectory is re-checked at a 10× finer resolution (solver.verify), and the
# waypoints `refine: optimize` moves are checked at that resolution too (planning/refinement.py)
VERIFY_FACTOR = 10
_MAX_REFINEMENTS = 6


@dataclass
class CollisionStats:
    edges_checked: int = 0
    segments_checked: int = 0
    seconds: float = 0.0
    control_rejected: int = 0  # edges whose optimal control leaves the control bounds
    collision_rejected: int = 0  # the others that leave M or meet an obstacle


@dataclass
class CollisionChecker:
    system: System
    bounds: StateBounds
    workspace: Workspace
    resolution: float
    stats: CollisionStats = field(default_factory=CollisionStats)
    controls: ControlBounds | None = None

    def states_valid(self, states: NDArray) -> NDArray:
        """Inside M and outside every obstacle, per state."""
        states = np.atleast_2d(states)
        return self.bounds.contains(states) & ~self.workspace.in_collision(states)

    def _passes(self, conns: Connections, res: float, reject: bool
                ) -> Iterator[tuple[NDArray, NDArray, NDArray, NDArray]]:
        """Per refinement pass: (edge indices, their states (k, S+1, n), steps (k,), invalid (k,))
        for the connections settled in that pass.

        Steps are refined per connection until consecutive positions are closer than `res`:
        from 16 steps, multiplied by ⌈1.1 · longest segment / res⌉ (a margin for chords
        under-estimating the arc; the few that still fall short get another pass). With
        `reject`, a connection with a sample outside M, or (if it needs a finer pass) inside an
        obstacle, is settled as invalid at once, so most colliding edges never need the fine
        pass. For a connection settled by resolution, obstacles are left to the caller's closed
        segments, which contain every sample.
        """
        P = len(conns)
        steps = np.full(P, _INITIAL_STEPS)
        lam0 = initial_costates(self.system, conns)
        todo = np.arange(P)
        pos = self.workspace.position_key
        n = self.system.n
        sub = conns
        for _ in range(_MAX_REFINEMENTS):
            st = steps[todo]
            states = rollout(self.system, sub, st, lam0)  # rows beyond steps hold x(τ)
            invalid = ~self.bounds.contains(states).all(axis=1) if reject else (
                np.zeros(todo.size, dtype=bool))
            longest = np.zeros(todo.size)
            valid = np.flatnonzero(~invalid)  # an invalid edge is settled whatever its sampling
            if valid.size:
                seg = np.linalg.norm(np.diff(states[valid][:, :, pos], axis=1), axis=2)
                longest[valid] = seg.max(axis=1)
            if reject and len(self.workspace.obstacle_set):
                # Points in obstacles, only for edges that need a finer pass: a settled edge's
                # closed segments (edges_free) contain its points.
                probe = np.flatnonzero(~invalid & (longest >= res))
                if probe.size:
                    invalid[probe] = self.workspace.in_collision(
                        states[probe].reshape(-1, n)).reshape(probe.size, -1).any(axis=1)
            done = (longest < res) | invalid
            yield todo[done], states[done], st[done], invalid[done]
            if done.all():
                return
            grow = ~done
            steps[todo[grow]] = st[grow] * np.ceil(1.1 * longest[grow] / res).astype(int)
            todo = todo[grow]
            sub = conns.subset(todo)
            lam0 = lam0[grow]
        raise RuntimeError("collision sampling did not reach the resolution")

    def sample_edges(self, conns: Connections, resolution: float | None = None
                     ) -> tuple[NDArray, NDArray]:
        """States along each connection at the collision sampling (P, S+1, n) and each one's
        step count (P,); rows beyond a connection's steps hold its final state x(τ)."""
        res = self.resolution if resolution is None else resolution
        P = len(conns)
        blocks = list(self._passes(conns, res, reject=False))
        steps = np.zeros(P, dtype=int)
        for idx, _, st, _ in blocks:
            steps[idx] = st
        out = np.empty((P, int(steps.max(initial=0)) + 1, self.system.n))
        for idx, states, _, _ in blocks:
            width = states.shape[1]
            out[idx, :width] = states
            out[idx, width:] = states[:, -1:]
        return out, steps

    def edges_free(self, conns: Connections) -> NDArray:
        """CollisionFree for each connection of the batch (the compiled kernels of
        collision_jit; `edges_free_numpy` is its oracle)."""
        t0 = time.perf_counter()
        P = len(conns)
        x0, x1, tau = conns.x0, conns.x1, conns.tau
        todo = None  # without control bounds every edge goes on to its rollout
        if P and self.controls is not None:
            todo = np.flatnonzero(self.control_verdicts(
                initial_costates_compiled(self.system, conns), tau))
            x0, x1, tau = x0[todo], x1[todo], tau[todo]
        # as the edges of a graph of their ends: the one compiled path the lazy checks take
        # (a fresh process then loads one rollout kernel from the cache, not two); the kernel
        # computes λ(0) again for edges within control bounds, a few per cent of their check
        ids = np.arange(tau.size)
        verdict = self._rollouts_free(np.concatenate([x0, x1]), ids, ids + tau.size, tau, ids)
        free = verdict
        if todo is not None:
            free = np.zeros(P, dtype=np.bool_)
            free[todo] = verdict
        self.stats.edges_checked += P
        self.stats.seconds += time.perf_counter() - t0
        return free

    def graph_edges_free(self, states: NDArray, src: NDArray, dst: NDArray, tau: NDArray,
                         cost: NDArray, edges: NDArray) -> NDArray:
        """`edges_free` for the edges `edges` of a graph whose edge e is the connection
        states[src[e]] → states[dst[e]] arriving at tau[e] with cost cost[e]: the planners'
        lazy checks. Without control bounds their states are gathered, their λ(0) computed
        and their rollouts checked in one compiled call (a batch is some 50 edges)."""
        if self.controls is not None:
            return self.edges_free(Connections(states[src[edges]], states[dst[edges]],
                                               tau[edges], cost[edges]))
        t0 = time.perf_counter()
        free = self._rollouts_free(states, src, dst, tau, edges)
        self.stats.edges_checked += edges.size
        self.stats.seconds += time.perf_counter() - t0
        return free

    def _rollouts_free(self, states: NDArray, src: NDArray, dst: NDArray, tau: NDArray,
                       edges: NDArray) -> NDArray:
        """Whether each edge's rollout stays in M and misses the obstacles (check_graph_edges),
        counted in the stats; an edge the sampling could not settle is a bug."""
        from .collision_jit import check_graph_edges

        free = np.ones(edges.size, dtype=np.bool_)
        steps = np.empty(edges.size, dtype=np.int64)
        before, after = self._rollout_arguments
        segments, settled = check_graph_edges(
            np.ascontiguousarray(states, dtype=float), np.ascontiguousarray(src),
            np.ascontiguousarray(dst), np.ascontiguousarray(tau, dtype=float),
            np.ascontiguousarray(edges, dtype=np.int64), *costate_arguments(self.system),
            *before, float(self.resolution), *after, free, steps)
        if not settled:
            raise RuntimeError("collision sampling did not reach the resolution")
        self.stats.segments_checked += int(segments)
        self.stats.collision_rejected += int(free.size - np.count_nonzero(free))
        return free

    @cached_property
    def _rollout_arguments(self) -> tuple[tuple, tuple]:
        """check_graph_edges' arguments that are the same for every batch, before and after the
        resolution: the Hamiltonian, its Taylor rows, the positions and state bounds, then the
        sampling's limits and the obstacles. The maze's lazy checks come some 50 edges at a
        time, and gathering these again for each batch took about a third of its Python."""
        H, taylor = _hamiltonian(self.system)
        n = self.system.n
        return ((taylor if taylor is not None else np.zeros((0, 2 * n + 1)), H,
                 taylor is not None, self._position_indices, self.bounds.lower,
                 self.bounds.upper),
                (_INITIAL_STEPS, _MAX_REFINEMENTS,
                 *self.workspace.obstacle_set.compiled.arrays()))

    def control_verdicts(self, lam0: NDArray, tau: NDArray) -> NDArray:
        """Whether each edge's optimal control stays within the control bounds on [0, τ]
        (all True without bounds), given its λ(0) and τ; counts the others."""
        P = tau.size
        if self.controls is None:
            return np.ones(P, dtype=np.bool_)
        from .control_jit import control_ranges

        s = self.system
        poly = control_range.control_polynomial(s)
        a_norm, mu, curvature, gain_norm = control_range.general_constants(s)
        within = np.zeros(P, dtype=np.bool_)
        lo, hi = np.empty((P, s.m)), np.empty((P, s.m))
        control_ranges(np.ascontiguousarray(lam0, dtype=float),
                       np.ascontiguousarray(tau, dtype=float),
                       poly if poly is not None else np.zeros((0, s.m, s.n)), poly is not None,
                       control_range.control_gain(s), np.ascontiguousarray(-s.A.T), a_norm, mu,
                       curvature, gain_norm, self.controls.lower, self.controls.upper,
                       control_range.ROUNDING, control_range.SAMPLES_PER_NORM,
                       control_range.REFINEMENTS, control_range.MAX_STEPS, within, lo, hi)
        self.stats.control_rejected += int(P - np.count_nonzero(within))
        return within

    def control_range(self, lam0: NDArray, tau: NDArray) -> tuple[NDArray, NDArray, bool]:
        """control_range.control_range compiled for a general A (its numpy form is the test
        oracle): the range of each edge's control over [0, τ], (P, m) each, and whether exact."""
        s = self.system
        if control_range.control_polynomial(s) is not None:
            return control_range.control_range(s, lam0, tau)
        from .control_jit import sampled_ranges

        tau = np.ascontiguousarray(np.atleast_1d(tau), dtype=float)
        steps = control_range.initial_steps(s.A_norm, tau) * 4 ** control_range.REFINEMENTS
        lo, hi = np.empty((tau.size, s.m)), np.empty((tau.size, s.m))
        sampled_ranges(np.ascontiguousarray(np.atleast_2d(lam0), dtype=float), tau, steps,
                       np.ascontiguousarray(control_range.control_gain(s)),
                       np.ascontiguousarray(-s.A.T), lo, hi)
        return lo, hi, False

    def control_verdicts_numpy(self, lam0: NDArray, tau: NDArray) -> NDArray:
        """The control-bound verdict of each edge, in numpy (the compiled kernel's oracle)."""
        if self.controls is None:
            return np.ones(tau.size, dtype=bool)
        return control_range.controls_within(self.system, lam0, tau, self.controls.lower,
                                             self.controls.upper)[0]

    @cached_property
    def _position_indices(self) -> NDArray:
        return np.array(self.workspace.position_indices, dtype=np.int64)

    def edges_free_numpy(self, conns: Connections) -> NDArray:
        """CollisionFree for each connection of the batch, in numpy (the test oracle)."""
        t0 = time.perf_counter()
        P = len(conns)
        free = np.ones(P, dtype=bool)
        obstacles = self.workspace.obstacle_set
        key, d = self.workspace.position_key, self.workspace.dim
        within = np.ones(P, dtype=bool)
        if P and self.controls is not None:
            within = self.control_verdicts_numpy(initial_costates(self.system, conns),
                                                 conns.tau)
            self.stats.control_rejected += int(P - np.count_nonzero(within))
        todo = np.flatnonzero(within)
        free[~within] = False
        sub = conns.subset(todo)
        for idx, states, steps, invalid in (self._passes(sub, self.resolution, True)
                                            if todo.size else ()):
            free[todo[idx[invalid]]] = False
            ok = ~invalid
            if not ok.any() or not len(obstacles):
                continue
            ok = np.flatnonzero(ok)
            pos = states[ok][:, :, key]  # rows beyond steps hold x(τ): empty segments
            p0, p1 = pos[:, :-1].reshape(-1, d), pos[:, 1:].reshape(-1, d)
            hit = obstacles.segments_hit(p0, p1).reshape(pos.shape[0], -1).any(axis=1)
            free[todo[idx[ok][hit]]] = False
            self.stats.segments_checked += int(steps[ok].sum())
        self.stats.collision_rejected += int(todo.size - np.count_nonzero(free[todo]))
        self.stats.edges_checked += P
        self.stats.seconds += time.perf_counter() - t0
        return free
