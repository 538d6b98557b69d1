"""CollisionFree[x₁, x₂] (Algorithm 1, line 9) for the whole connection π*[x₁, x₂].

The connection is sampled densely enough that the position moves less than `resolution`
between consecutive samples (measured on the samples themselves, refining until it holds), every
sample must lie inside the state bounds in all n coordinates (velocity limits included), and
every polyline segment between consecutive positions must miss every (closed) obstacle. The
checker knows geometry and the steering core's trajectories, nothing of planners.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .problem import StateBounds, Workspace
from .steering import Connections
from .system import System
from .trajectory import initial_costates, rollout

_INITIAL_STEPS = 16
_MAX_REFINEMENTS = 6


@dataclass
class CollisionStats:
    edges_checked: int = 0
    segments_checked: int = 0
    seconds: float = 0.0


@dataclass
class CollisionChecker:
    system: System
    bounds: StateBounds
    workspace: Workspace
    resolution: float
    stats: CollisionStats = field(default_factory=CollisionStats)

    def states_valid(self, states: NDArray) -> NDArray:
        """Inside M and outside every obstacle, per state."""
        states = np.atleast_2d(states)
        return self.bounds.contains(states) & ~self.workspace.in_collision(states)

    def _passes(self, conns: Connections, res: float, reject: bool
                ) -> Iterator[tuple[NDArray, NDArray, NDArray, NDArray]]:
        """Per refinement pass: (edge indices, their states (k, S+1, n), steps (k,), invalid (k,))
        for the connections settled in that pass (see sample_edges)."""
        P = len(conns)
        steps = np.full(P, _INITIAL_STEPS)
        z0 = initial_costates(self.system, conns)
        todo = np.arange(P)
        pos_idx = list(self.workspace.position_indices)
        for _ in range(_MAX_REFINEMENTS):
            sub = Connections(conns.x0[todo], conns.x1[todo], conns.tau[todo], conns.cost[todo])
            st = steps[todo]
            states = rollout(self.system, sub, st, z0[todo])
            live = np.arange(states.shape[1])[None, :] <= st[:, None]
            invalid = np.zeros(todo.size, dtype=bool)
            if reject:
                # rows beyond an edge's own steps continue its motion: only rows ≤ steps count
                n = states.shape[2]
                bad = ~self.bounds.contains(states) | self.workspace.in_collision(
                    states.reshape(-1, n)).reshape(states.shape[:2])
                invalid = (bad & live).any(axis=1)
            seg = np.linalg.norm(np.diff(states[:, :, pos_idx], axis=1), axis=2)
            seg[~live[:, 1:]] = 0.0
            longest = seg.max(axis=1, initial=0.0)
            done = (longest < res) | invalid
            yield todo[done], states[done], st[done], invalid[done]
            if done.all():
                return
            grow = ~done
            steps[todo[grow]] = st[grow] * np.ceil(1.5 * longest[grow] / res).astype(int)
            todo = todo[grow]
        raise RuntimeError("collision sampling did not reach the resolution")

    def sample_edges(self, conns: Connections, resolution: float | None = None,
                     reject: bool = False) -> tuple[NDArray, NDArray, NDArray]:
        """States along each connection (P, S+1, n), each one's step count (P,), and whether a
        sample already showed it invalid (P,).

        Steps are refined per connection until consecutive positions are closer than the
        resolution: from 16 steps, multiplied by 1.5 ⌈longest segment / resolution⌉ (chords
        under-estimate the arc) until it holds; only connections still short of it are rolled
        out again. With `reject`, a connection one of whose samples lies outside M or inside an
        obstacle is settled at once: that point is on the true trajectory, so the edge is in
        collision whatever the resolution, and most rejected edges never need the fine pass.
        """
        res = self.resolution if resolution is None else resolution
        P = len(conns)
        blocks = list(self._passes(conns, res, reject))
        steps = np.zeros(P, dtype=int)
        invalid = np.zeros(P, dtype=bool)
        for idx, _, st, inv in blocks:
            steps[idx], invalid[idx] = st, inv
        out = np.empty((P, int(steps.max(initial=0)) + 1, self.system.n))
        for idx, states, _, _ in blocks:
            width = states.shape[1]
            out[idx, :width] = states
            out[idx, width:] = states[:, -1:]  # pad with x₁ (rows beyond a connection's steps)
        return out, steps, invalid

    def edges_free(self, conns: Connections) -> NDArray:
        """CollisionFree for each connection of the batch."""
        t0 = time.perf_counter()
        P = len(conns)
        free = np.ones(P, dtype=bool)
        obstacles = self.workspace.obstacle_set
        pos_idx = list(self.workspace.position_indices)
        for idx, states, steps, invalid in (self._passes(conns, self.resolution, True)
                                            if P else ()):
            free[idx[invalid]] = False
            ok = ~invalid
            if not ok.any() or not len(obstacles):
                continue
            pos = states[ok][:, :, pos_idx]
            k, j = np.nonzero(np.arange(pos.shape[1] - 1)[None, :] < steps[ok][:, None])
            hit = obstacles.segments_hit(pos[k, j], pos[k, j + 1])
            free[idx[ok][np.unique(k[hit])]] = False
            self.stats.segments_checked += int(k.size)
        self.stats.edges_checked += P
        self.stats.seconds += time.perf_counter() - t0
        return free
