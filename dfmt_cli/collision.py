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
        resolution: from 16 steps, multiplied by ⌈longest segment / resolution⌉ until it holds.
        With `reject`, a connection one of whose samples lies outside M or inside an obstacle
        is settled at once: that point is on the true trajectory, so the edge is in collision
        whatever the resolution, and most rejected edges never need the fine pass.
        """
        res = self.resolution if resolution is None else resolution
        P = len(conns)
        steps = np.full(P, _INITIAL_STEPS)
        invalid = np.zeros(P, dtype=bool)
        pos_idx = list(self.workspace.position_indices)
        z0 = initial_costates(self.system, conns)
        for _ in range(_MAX_REFINEMENTS):
            states = rollout(self.system, conns, steps, z0)
            rows = np.arange(states.shape[1])[None, :]
            if reject:
                live = rows <= steps[:, None]
                flat = states[live]
                bad = ~self.bounds.contains(flat) | self.workspace.in_collision(flat)
                owner = np.nonzero(live)[0]
                invalid[owner[bad]] = True
            seg = np.linalg.norm(np.diff(states[:, :, pos_idx], axis=1), axis=2)
            seg[rows[:, :-1] >= steps[:, None]] = 0.0
            longest = seg.max(axis=1, initial=0.0)
            ok = (longest < res) | invalid
            if ok.all():
                return states, steps, invalid
            factor = np.ceil(np.where(ok, 1.0, longest / res * 1.05)).astype(int)
            steps = steps * np.maximum(factor, 1)
        raise RuntimeError("collision sampling did not reach the resolution (diverging edge)")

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
