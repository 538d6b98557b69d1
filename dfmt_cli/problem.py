"""The planning problem: (Σ, M_free, x_init, M_goal) plus the planner's settings.

Specifications only (frozen dataclasses); `problem_io` builds them from YAML and validates.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .geometry import Obstacle, ObstacleSet
from .system import System


@dataclass(frozen=True, eq=False)
class StateBounds:
    """The compact state space M: a box in all n coordinates (positions, velocities, …)."""

    lower: NDArray
    upper: NDArray

    def contains(self, states: NDArray) -> NDArray:
        inside = (states[..., 0] >= self.lower[0]) & (states[..., 0] <= self.upper[0])
        for i in range(1, self.lower.size):  # per coordinate: faster than all() over a short axis
            inside &= (states[..., i] >= self.lower[i]) & (states[..., i] <= self.upper[i])
        return inside

    @property
    def volume(self) -> float:
        return float(np.prod(self.upper - self.lower))


@dataclass(frozen=True, eq=False)
class Workspace:
    """Which state coordinates are the robot's position, and the obstacles there."""

    position_indices: tuple[int, ...]
    obstacles: tuple[Obstacle, ...] = ()
    obstacle_set: ObstacleSet = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for k, obstacle in enumerate(self.obstacles):
            if obstacle.dim != self.dim:
                raise ValueError(f"obstacle {k} is {obstacle.dim}-D in a {self.dim}-D workspace")
        object.__setattr__(self, "obstacle_set", ObstacleSet(self.obstacles))

    @property
    def dim(self) -> int:
        return len(self.position_indices)

    @property
    def position_key(self) -> slice | list[int]:
        """Index of the position coordinates: a slice (a view, no copy) when contiguous."""
        idx = self.position_indices
        if idx == tuple(range(idx[0], idx[0] + len(idx))):
            return slice(idx[0], idx[0] + len(idx))
        return list(idx)

    def positions(self, states: NDArray) -> NDArray:
        return states[..., self.position_key]

    def in_collision(self, states: NDArray) -> NDArray:
        """Whether each state's position lies in (or touches) an obstacle."""
        return self.obstacle_set.points_hit(self.positions(np.atleast_2d(states)))


@dataclass(frozen=True, eq=False)
class BallGoal:
    """{x : ‖x − center‖ ≤ radius} in the full state (Euclidean)."""

    center: NDArray
    radius: float

    def contains(self, states: NDArray) -> NDArray:
        return np.linalg.norm(np.atleast_2d(states) - self.center, axis=-1) <= self.radius

    @property
    def representative(self) -> NDArray:
        return self.center


@dataclass(frozen=True, eq=False)
class BoxGoal:
    """{x : lower ≤ x ≤ upper} in the full state."""

    lower: NDArray
    upper: NDArray

    def contains(self, states: NDArray) -> NDArray:
        s = np.atleast_2d(states)
        return np.all((s >= self.lower) & (s <= self.upper), axis=-1)

    @property
    def representative(self) -> NDArray:
        return 0.5 * (self.lower + self.upper)


Goal = BallGoal | BoxGoal
Algorithm = Literal["dfmt", "dprm"]
ConnectionKind = Literal["optimal", "fixed"]
SamplerKind = Literal["uniform", "halton"]


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings; every field can be overridden from the command line.

    radius: None → the calibrated default (mean forward-neighbour count k0·log N with the
    theorem's (log N / N)^{1/D̃} scaling); "theorem" → r_N of Theorem IV.1; a number → that r.
    k0: the neighbour-count constant of the default; None → min(2^{D̃}·e/D̃, 8): FMT*'s k-nearest
    rule in D̃ dimensions, capped where measurements showed more neighbours no longer pay.
    collision_resolution: largest position step between collision checks along an edge;
    None → 1/200 of the workspace diagonal.
    """

    algorithm: Algorithm = "dfmt"
    connection: ConnectionKind = "optimal"
    tau: float = 0.5
    samples: int = 2000
    eta: float = 0.5
    radius: float | Literal["theorem"] | None = None
    k0: float | None = None
    seed: int = 0
    sampler: SamplerKind = "uniform"
    collision_resolution: float | None = None

    def with_overrides(self, **changes: object) -> PlannerConfig:
        """A copy with the given fields replaced (None values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


@dataclass(frozen=True, eq=False)
class Problem:
    """A complete planning problem (what a YAML file describes)."""

    name: str
    system: System
    bounds: StateBounds
    workspace: Workspace
    start: NDArray
    goal: Goal
    planner: PlannerConfig = PlannerConfig()
    source: str | None = None

    @property
    def workspace_diagonal(self) -> float:
        idx = list(self.workspace.position_indices)
        return float(np.linalg.norm(self.bounds.upper[idx] - self.bounds.lower[idx]))

    @property
    def collision_resolution(self) -> float:
        if self.planner.collision_resolution is not None:
            return float(self.planner.collision_resolution)
        return self.workspace_diagonal / 200.0

    def with_planner(self, **changes: object) -> Problem:
        return replace(self, planner=self.planner.with_overrides(**changes))
