"""CollisionFree[x₁, x₂] (Algorithm 1, line 9) for the whole connection π*[x₁, x₂].

The connection is sampled densely enough that the position moves less than `resolution`
between consecutive samples (measured on the samples themselves, refining until it holds), every
sample must lie inside the state bounds in all n coordinates (velocity limits included), and
every polyline segment between consecutive positions must miss every (closed) obstacle. The
checker knows geometry and the steering core's trajectories, nothing of planners.
"""

from __future__ import annotations

import time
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
        steps = np.full(P, _INITIAL_STEPS)
        invalid = np.zeros(P, dtype=bool)
        z0 = initial_costates(self.system, conns)
        todo = np.arange(P)
        finished: list[tuple[NDArray, NDArray]] = []  # (edge indices, their states) per pass
        for _ in range(_MAX_REFINEMENTS):
            sub = Connections(conns.x0[todo], conns.x1[todo], conns.tau[todo], conns.cost[todo])
            states = rollout(self.system, sub, steps[todo], z0[todo])
            live = np.arange(states.shape[1])[None, :] <= steps[todo, None]
            if reject:
                # rows beyond an edge's own steps repeat nothing harmful: they continue the
                # same motion, so only rows ≤ steps are tested
                bad = ~self.bounds.contains(states) | self.workspace.in_collision(
                    states.reshape(-1, states.shape[2])).reshape(states.shape[:2])
                invalid[todo[(bad & live).any(axis=1)]] = True
            pos = states[:, :, list(self.workspace.position_indices)]
            seg = np.linalg.norm(np.diff(pos, axis=1), axis=2)
            seg[~live[:, 1:]] = 0.0
            longest = seg.max(axis=1, initial=0.0)
            done = (longest < res) | invalid[todo]
            finished.append((todo[done], states[done]))
            if done.all():
                break
            grow = todo[~done]
            steps[grow] = steps[grow] * np.ceil(1.5 * longest[~done] / res).astype(int)
            todo = grow
        else:
            raise RuntimeError("collision sampling did not reach the resolution")
        out = np.empty((P, int(steps.max(initial=0)) + 1, self.system.n))
        for idx, states in finished:
            width = states.shape[1]
            out[idx, :width] = states
            out[idx, width:] = states[:, -1:]  # pad with x₁ (rows beyond a connection's steps)
        return out, steps, invalid

    def edges_free(self, conns: Connections) -> NDArray:
        """CollisionFree for each connection of the batch."""
        t0 = time.perf_counter()
        P = len(conns)
        free = np.ones(P, dtype=bool)
        if P:
            states, steps, invalid = self.sample_edges(conns, reject=True)
            free &= ~invalid
            S = states.shape[1] - 1
            pos = states[:, :, list(self.workspace.position_indices)]
            e, j = np.nonzero(np.arange(S)[None, :] < steps[:, None])
            keep = free[e]  # edges already rejected need no segment test
            e, j = e[keep], j[keep]
            if e.size and len(self.workspace.obstacle_set):
                hit = self.workspace.obstacle_set.segments_hit(pos[e, j], pos[e, j + 1])
                free[np.unique(e[hit])] = False
            self.stats.segments_checked += int(e.size)
        self.stats.edges_checked += P
        self.stats.seconds += time.perf_counter() - t0
        return free
