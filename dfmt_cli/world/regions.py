"""Regions of the state space: M (the state bounds) and the goal region M_goal, a ball or a
box in the full state; and the box of admissible controls (the control bounds). Their
constructors validate and normalise what they are given, with the fields a problem file would
name."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DfmtError
from ..values import positive, vector

# The state space's numerical domain (README, "Limits"): spans far below or bounds far above
# these take costs, arrival times and Gramians out of float64's useful range.
MAX_COORDINATE = 1e8
MIN_SPAN = 1e-6


@dataclass(frozen=True, eq=False)
class StateBounds:
    """The compact state space M: a box lower ≤ x ≤ upper in all n coordinates.

    Parameters
    ----------
    lower, upper : array_like, (n,)
        The corners; ``lower[i] < upper[i]`` for every coordinate.

    Examples
    --------
    >>> StateBounds(lower=[0, 0, -1, -1], upper=[1, 1, 1, 1]).volume
    4.0
    """

    lower: NDArray
    upper: NDArray

    def __post_init__(self) -> None:
        lower = vector(self.lower, "state_bounds.lower")
        upper = vector(self.upper, "state_bounds.upper", lower.size,
                       f"state_bounds.lower has {lower.size}")
        for i in range(lower.size):
            if not lower[i] < upper[i]:
                raise DfmtError(f"must have lower < upper in every coordinate, but coordinate "
                                f"{i} has lower {lower[i]:g} ≥ upper {upper[i]:g}",
                                field="state_bounds")
            big = max(abs(lower[i]), abs(upper[i]))
            span = upper[i] - lower[i]
            if big > MAX_COORDINATE or not span >= MIN_SPAN or span < 1e-9 * big:
                raise DfmtError(f"coordinate {i} spans [{lower[i]:g}, {upper[i]:g}]; dfmt "
                                f"supports bounds up to {MAX_COORDINATE:g} in magnitude and "
                                f"spans of at least {MIN_SPAN:g} and 1e-9 of the bounds' "
                                f"magnitude (choose units in which the state space is of "
                                f"moderate size)", field="state_bounds")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def contains(self, states: NDArray) -> NDArray:
        """Whether each state (…, n) lies in M (boundary included)."""
        inside = (states[..., 0] >= self.lower[0]) & (states[..., 0] <= self.upper[0])
        for i in range(1, self.lower.size):  # per coordinate: faster than all() over a short axis
            inside &= (states[..., i] >= self.lower[i]) & (states[..., i] <= self.upper[i])
        return inside

    @property
    def volume(self) -> float:
        """μ(M), the box's volume."""
        return float(np.prod(self.upper - self.lower))


@dataclass(frozen=True, eq=False)
class ControlBounds:
    """Actuator limits: lower ≤ u(t) ≤ upper in every control channel, all along every edge.

    An edge is feasible only if its optimal control (eqn optu) respects them for every
    t ∈ [0, τ], checked exactly by CollisionFree (dynamics/control_range.py). The planner then
    optimises over paths whose optimal local connections respect the bounds: not the optimum
    of the bounded optimal-control problem (README, "Control bounds").

    Parameters
    ----------
    lower, upper : array_like, (m,)
        Finite, ``lower[j] < upper[j]`` for every channel j.

    See Also
    --------
    ControlBounds.typical : a preset's typical limits.

    Examples
    --------
    >>> ControlBounds(lower=[-1, -1], upper=[1, 1]).contains([[0.5, -1.0], [0.0, 1.5]]).tolist()
    [True, False]
    """

    lower: NDArray
    upper: NDArray

    def __post_init__(self) -> None:
        lower = vector(self.lower, "control_bounds.lower")
        upper = vector(self.upper, "control_bounds.upper", lower.size,
                       f"control_bounds.lower has {lower.size}")
        for j in range(lower.size):
            if not lower[j] < upper[j]:
                raise DfmtError(f"must have lower < upper in every channel, but channel {j} "
                                f"has lower {lower[j]:g} ≥ upper {upper[j]:g}",
                                field="control_bounds")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @classmethod
    def typical(cls, preset: str, **params: object) -> ControlBounds:
        """The typical limits of a preset system (`presets.typical_limits`): its parameters
        that the limits depend on (``dim``, ``gravity``, ``mass``) and the limits' options
        (``max_acceleration``; the quadrotor's ``thrust_to_weight``, ``arm_length``).

        Examples
        --------
        >>> b = ControlBounds.typical("quadrotor", mass=1.0)
        >>> b.lower.round(3).tolist(), b.upper.round(3).tolist()
        ([0.0, -1.226, -1.226], [19.62, 1.226, 1.226])
        """
        from ..dynamics.presets import typical_limits

        lower, upper = typical_limits(preset, params)
        return cls(lower=lower, upper=upper)

    def contains(self, controls: ArrayLike) -> NDArray:
        """Whether each control (…, m) lies within the bounds (boundary included)."""
        u = np.atleast_2d(controls)
        return np.all((u >= self.lower) & (u <= self.upper), axis=-1)


@dataclass(frozen=True, eq=False)
class BallGoal:
    """M_goal = {x : ‖x − center‖ ≤ radius} in the full state (Euclidean).

    Parameters
    ----------
    center : array_like, (n,)
    radius : float
        Positive.

    Examples
    --------
    >>> bool(BallGoal(center=[0.9, 0.9, 0, 0], radius=0.05).contains([0.9, 0.92, 0, 0])[0])
    True
    """

    center: NDArray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vector(self.center, "goal.center"))
        object.__setattr__(self, "radius", positive(self.radius, "goal.radius"))

    def contains(self, states: ArrayLike) -> NDArray:
        """Whether each state lies in the goal (boundary included)."""
        return np.linalg.norm(np.atleast_2d(states) - self.center, axis=-1) <= self.radius

    def distance(self, states: ArrayLike) -> NDArray:
        """Euclidean distance of each state to the goal region (0 inside)."""
        gap = np.linalg.norm(np.atleast_2d(states) - self.center, axis=-1) - self.radius
        return np.maximum(gap, 0.0)

    @property
    def representative(self) -> NDArray:
        """The state the planner adds as a goal node: the centre."""
        return self.center


@dataclass(frozen=True, eq=False)
class BoxGoal:
    """M_goal = {x : lower ≤ x ≤ upper} in the full state (lower = upper: a point goal).

    Parameters
    ----------
    lower, upper : array_like, (n,)
        ``lower ≤ upper`` in every coordinate.

    Examples
    --------
    >>> BoxGoal(lower=[0.9, 0.9, 0, 0], upper=[0.9, 0.9, 0, 0]).representative.tolist()
    [0.9, 0.9, 0.0, 0.0]
    """

    lower: NDArray
    upper: NDArray

    def __post_init__(self) -> None:
        lower = vector(self.lower, "goal.lower")
        upper = vector(self.upper, "goal.upper", lower.size, f"goal.lower has {lower.size}")
        for i in range(lower.size):
            if lower[i] > upper[i]:
                raise DfmtError(f"must have lower ≤ upper in every coordinate, but coordinate "
                                f"{i} has lower {lower[i]:g} > upper {upper[i]:g}", field="goal")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def contains(self, states: ArrayLike) -> NDArray:
        """Whether each state lies in the goal (boundary included)."""
        s = np.atleast_2d(states)
        return np.all((s >= self.lower) & (s <= self.upper), axis=-1)

    def distance(self, states: ArrayLike) -> NDArray:
        """Euclidean distance of each state to the goal region (0 inside)."""
        s = np.atleast_2d(states)
        return np.linalg.norm(s - np.clip(s, self.lower, self.upper), axis=-1)

    @property
    def representative(self) -> NDArray:
        """The state the planner adds as a goal node: the centre."""
        return 0.5 * (self.lower + self.upper)


Goal = BallGoal | BoxGoal
