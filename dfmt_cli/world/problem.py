"""The planning problem: (Σ, M_free, x_init, M_goal) plus the planner's settings.

Frozen dataclasses whose constructors validate and normalise what they are given (lists are
accepted; every mistake raises `DfmtError` naming the field as a problem file would, e.g.
`state_bounds.lower` or `workspace.obstacles[1]`). `spec.problem_from_dict` builds them from the
plain data of a problem file, so a problem built in Python is checked exactly like a file. The
state bounds and goal regions live in regions.py (and are importable from here).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ..dynamics.system import System
from ..errors import DfmtError
from ..values import as_list, check_keys, frozen, integer, kind, positive, vector
from .geometry import Ball, Box, Obstacle, ObstacleSet, Polygon, inflated
from .regions import BallGoal, BoxGoal, ControlBounds, Goal, StateBounds
from .settings import PlannerConfig, planner_from_mapping

# The name becomes an output directory, so it must be one path component on every platform.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")
NAME_MAX = 100
_AXES = "xyz"
# Enough points to find a free part of a goal that obstacles cover all but a few percent of,
# while keeping validation in the millisecond range.
GOAL_PROBES = 2000


def valid_name(name: str) -> bool:
    """Whether `name` can be a problem's name (one portable path component)."""
    return len(name) <= NAME_MAX and NAME_PATTERN.fullmatch(name) is not None


def _states(n: int) -> str:
    return f"the system has {n} states"


# ---- obstacles: the checks a problem file's shapes get, for objects built in Python too -----

def checked_box(box: Box, field: str) -> Box:
    """`box` with float arrays, min < max on every axis."""
    lower, upper = vector(box.lower, f"{field}.lower"), vector(box.upper, f"{field}.upper")
    if lower.size != upper.size:
        raise DfmtError(f"has a {lower.size}-D lower and a {upper.size}-D upper corner",
                        field=field)
    for axis in range(lower.size):
        if not lower[axis] < upper[axis]:
            name = _AXES[axis] if axis < 3 else f"axis {axis} "
            raise DfmtError(f"must have {name}min < {name}max, got {name}min {lower[axis]:g} ≥ "
                            f"{name}max {upper[axis]:g}", field=field)
    return Box(lower=lower, upper=upper)


def checked_ball(ball: Ball, field: str) -> Ball:
    """`ball` with a float centre and a positive radius."""
    return Ball(center=vector(ball.center, f"{field}.center"),
                radius=positive(ball.radius, f"{field}.radius"))


def checked_polygon(vertices: object, field: str) -> Polygon:
    """The polygon with these vertices if it is simple with non-zero area."""
    items = as_list(vertices, field, "a list of [x, y] vertices")
    if len(items) < 3:
        raise DfmtError(f"has {len(items)} vertices, a polygon needs at least 3", field=field)
    vertices = frozen([vector(v, f"{field}[{j}]", 2, "a vertex is [x, y]")
                       for j, v in enumerate(items)])
    shape = shapely.Polygon(vertices)
    if shape.convex_hull.area == 0:
        # Collinear or repeated vertices: shapely calls these invalid too, but less plainly.
        raise DfmtError("has zero area (its vertices are collinear or repeated)", field=field)
    if not shape.is_valid:
        raise DfmtError(f"is not a simple polygon ({shapely.is_valid_reason(shape)}); list the "
                        f"vertices in order around the boundary without crossings", field=field)
    if not shape.area > 0:
        raise DfmtError("has zero area", field=field)  # valid yet empty: not seen, but cheap
    return Polygon(vertices=vertices)


def _checked_obstacle(obstacle: object, field: str, d: int) -> Obstacle:
    if isinstance(obstacle, Box):
        out: Obstacle = checked_box(obstacle, field)
    elif isinstance(obstacle, Ball):
        out = checked_ball(obstacle, field)
    elif isinstance(obstacle, Polygon):
        if d != 2:
            raise DfmtError(f"is a polygon, which is only allowed in a 2-D workspace, but "
                            f"position_indices has {d} entries (use box or sphere)", field=field)
        out = checked_polygon(obstacle.vertices, field)
    else:
        raise DfmtError(f"must be a Box, Ball or Polygon (dfmt_cli.world.geometry), got "
                        f"{kind(obstacle)}", field=field)
    if out.dim != d:
        raise DfmtError(f"is {out.dim}-D, but the workspace is {d}-D (position_indices has {d} "
                        f"entries)", field=field)
    return out


@dataclass(frozen=True, eq=False)
class Workspace:
    """Which state coordinates are the robot's position (d = 1, 2 or 3 of them), and the
    obstacles there (closed sets: touching one is a collision).

    Parameters
    ----------
    position_indices : sequence of int
        The state coordinates that form the position, distinct.
    obstacles : sequence of Box, Ball or Polygon
        In position space (polygons in 2-D only).

    Examples
    --------
    >>> from dfmt_cli.world.geometry import Box
    >>> ws = Workspace([0, 1], [Box(lower=[0.4, 0.0], upper=[0.6, 0.5])])
    >>> ws.dim, bool(ws.in_collision([0.5, 0.2, 0.0, 0.0])[0])
    (2, True)
    """

    position_indices: tuple[int, ...]
    obstacles: tuple[Obstacle, ...] = ()
    obstacle_set: ObstacleSet = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        where = "workspace.position_indices"
        items = as_list(self.position_indices, where, "a list of 1, 2 or 3 state indices")
        if len(items) not in (1, 2, 3):
            raise DfmtError(f"has {len(items)} entries, expected 1, 2 or 3 (a line, a plane or "
                            f"space)", field=where)
        indices = tuple(integer(item, f"{where}[{i}]") for i, item in enumerate(items))
        if len(set(indices)) != len(indices):
            raise DfmtError(f"must be distinct, got {list(indices)}", field=where)
        obstacles = tuple(_checked_obstacle(o, f"workspace.obstacles[{k}]", len(indices))
                          for k, o in enumerate(as_list(self.obstacles, "workspace.obstacles",
                                                        "a list of obstacles")))
        object.__setattr__(self, "position_indices", indices)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "obstacle_set", ObstacleSet(obstacles))

    @property
    def dim(self) -> int:
        """d, the number of position coordinates."""
        return len(self.position_indices)

    @property
    def position_key(self) -> slice | list[int]:
        """Index of the position coordinates: a slice (a view, no copy) when contiguous."""
        idx = self.position_indices
        if idx == tuple(range(idx[0], idx[0] + len(idx))):
            return slice(idx[0], idx[0] + len(idx))
        return list(idx)

    def positions(self, states: NDArray) -> NDArray:
        """The position coordinates of states (…, n) → (…, d)."""
        return states[..., self.position_key]

    def inflated(self, margin: float) -> Workspace:
        """The same workspace with every obstacle grown by `margin` (geometry.inflated)."""
        return Workspace(self.position_indices,
                         tuple(inflated(o, margin) for o in self.obstacles))

    def in_collision(self, states: ArrayLike) -> NDArray:
        """Whether each state's position lies in (or touches) an obstacle."""
        return self.obstacle_set.points_hit(self.positions(np.atleast_2d(states)))

    def first_hit(self, state: NDArray) -> int | None:
        """Index of the first obstacle the state's position lies in or touches, else None."""
        point = self.positions(np.asarray(state)[None, :])
        if not self.obstacle_set.points_hit(point)[0]:  # one test for the common case
            return None
        for i, obstacle in enumerate(self.obstacles):
            if ObstacleSet((obstacle,)).points_hit(point)[0]:
                return i
        return None


def _outside(state: NDArray, bounds: StateBounds) -> int | None:
    """The first coordinate of `state` outside [lower, upper], else None."""
    bad = np.flatnonzero((state < bounds.lower) | (state > bounds.upper))
    return int(bad[0]) if bad.size else None


def _out_of_bounds(state: NDArray, bounds: StateBounds, field: str, extra: str = "") -> None:
    i = _outside(state, bounds)
    if i is not None:
        raise DfmtError(f"lies outside state_bounds: coordinate {i} is {state[i]:g}, not in "
                        f"[{bounds.lower[i]:g}, {bounds.upper[i]:g}]{extra}", field=field)


def _goal_reachable(goal: Goal, bounds: StateBounds, workspace: Workspace) -> bool:
    """Whether some tested point of the goal is inside the bounds and collision-free.

    A deterministic sample (fixed seed), so the same problem is always accepted or rejected.
    """
    rng = np.random.default_rng(0)
    n = goal.representative.size
    if isinstance(goal, BallGoal):
        directions = rng.standard_normal((GOAL_PROBES, n))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        radii = goal.radius * rng.random(GOAL_PROBES) ** (1.0 / n)  # uniform in the ball
        samples = goal.center + radii[:, None] * directions
    else:
        samples = rng.uniform(goal.lower, goal.upper, size=(GOAL_PROBES, n))
    points = np.vstack([goal.representative, samples])
    points = points[bounds.contains(points)]
    return bool(points.size) and not bool(workspace.in_collision(points).all())


def _checked_controls(value: object, m: int) -> ControlBounds | None:
    """The control bounds (a mapping is read as {lower, upper}), m channels each."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        check_keys(value, ("lower", "upper"), "control_bounds", required=("lower", "upper"))
        value = ControlBounds(lower=value["lower"], upper=value["upper"])
    if not isinstance(value, ControlBounds):
        raise DfmtError(f"must be a ControlBounds or a mapping {{lower, upper}}, got "
                        f"{kind(value)}", field="control_bounds")
    for key in ("lower", "upper"):
        size = getattr(value, key).size
        if size != m:
            raise DfmtError(f"has {size} entries, the system has {m} control"
                            f"{'s' if m != 1 else ''}", field=f"control_bounds.{key}")
    return value


@dataclass(frozen=True, eq=False)
class Problem:
    """A complete planning problem (what a problem file describes), validated on construction.

    Parameters
    ----------
    name : str
        Letters, digits, '-', '_', '.'; the default output directory is ``outputs/<name>``.
    system : System
        Σ = (A, B, c, R) with its state and control names.
    bounds : StateBounds
        The state space M.
    workspace : Workspace
        Position coordinates and obstacles.
    start : array_like, (n,)
        x_init: inside M and collision-free.
    goal : BallGoal or BoxGoal
        M_goal in the full state: inside M and not entirely inside obstacles.
    planner : PlannerConfig or mapping, optional
        The planner settings (a mapping is read like a problem file's ``planner:`` block).
    source : str, optional
        The file it came from, for messages.
    control_bounds : ControlBounds or mapping, optional
        Actuator limits lower ≤ u(t) ≤ upper (m each), checked along every edge; a mapping
        ``{"lower": …, "upper": …}`` is read like a problem file's ``control_bounds:``.

    Raises
    ------
    DfmtError
        With the same message and field as the problem-file loader (e.g. ``start lies in
        collision: …``).

    See Also
    --------
    Problem.from_dict : the same from plain data (a problem file's mapping).

    Examples
    --------
    >>> from dfmt_cli import presets
    >>> from dfmt_cli.world.geometry import Box
    >>> p = Problem(name="demo", system=presets.double_integrator(2),
    ...             bounds=StateBounds([0, 0, -1, -1], [1, 1, 1, 1]),
    ...             workspace=Workspace([0, 1], [Box([0.4, 0.0], [0.6, 0.5])]),
    ...             start=[0.1, 0.1, 0, 0], goal=BallGoal([0.9, 0.1, 0, 0], 0.05))
    >>> p.with_planner(samples=500).planner.samples
    500
    """

    name: str
    system: System
    bounds: StateBounds
    workspace: Workspace
    start: NDArray
    goal: Goal
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    source: str | None = None
    control_bounds: ControlBounds | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise DfmtError(f"must be a string, got {kind(self.name)}", field="name")
        if not valid_name(self.name):
            raise DfmtError(f"'{self.name}' is not usable as a directory name: use letters, "
                            f"digits, '-', '_', '.' only, not starting with '.', at most "
                            f"{NAME_MAX} characters", field="name")
        for key, cls in (("system", System), ("bounds", StateBounds),
                         ("workspace", Workspace)):
            if not isinstance(getattr(self, key), cls):
                raise DfmtError(f"must be a {cls.__name__}, got {kind(getattr(self, key))}",
                                field=key)
        n = self.system.n
        b = self.bounds
        if b.lower.size != n:
            raise DfmtError(f"has {b.lower.size} entries, {_states(n)}",
                            field="state_bounds.lower")
        for i, index in enumerate(self.workspace.position_indices):
            if not 0 <= index < n:
                raise DfmtError(f"is {index}, outside 0 … {n - 1} ({_states(n)})",
                                field=f"workspace.position_indices[{i}]")
        start = vector(self.start, "start", n, _states(n))
        _out_of_bounds(start, b, "start")
        hit = self.workspace.first_hit(start)
        if hit is not None:
            raise DfmtError(f"lies in collision: its position touches or is inside obstacle "
                            f"workspace.obstacles[{hit}]", field="start")
        object.__setattr__(self, "start", start)
        self._check_goal()
        planner = self.planner
        if isinstance(planner, Mapping) or planner is None:
            planner = planner_from_mapping(planner)
        if not isinstance(planner, PlannerConfig):
            raise DfmtError(f"must be a PlannerConfig or a mapping, got {kind(planner)}",
                            field="planner")
        object.__setattr__(self, "planner", planner)
        object.__setattr__(self, "control_bounds", _checked_controls(self.control_bounds,
                                                                     self.system.m))

    def _check_goal(self) -> None:
        goal, n, b = self.goal, self.system.n, self.bounds
        if isinstance(goal, BallGoal):
            if goal.center.size != n:
                raise DfmtError(f"has {goal.center.size} entries, {_states(n)}",
                                field="goal.center")
            _out_of_bounds(goal.center, b, "goal.center")
        elif isinstance(goal, BoxGoal):
            if goal.lower.size != n:
                raise DfmtError(f"has {goal.lower.size} entries, {_states(n)}", field="goal.lower")
            for key, corner in (("goal.lower", goal.lower), ("goal.upper", goal.upper)):
                _out_of_bounds(corner, b, key, " (the goal box must lie inside the state space)")
        else:
            raise DfmtError(f"must be a BallGoal or a BoxGoal, got {kind(goal)}", field="goal")
        if self.workspace.obstacles and not _goal_reachable(goal, b, self.workspace):
            raise DfmtError(f"lies entirely inside obstacles: none of {GOAL_PROBES + 1} points "
                            f"tested in it is collision-free", field="goal")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str | None = None) -> Problem:
        """The problem described by plain data, validated exactly like a problem file.

        Parameters
        ----------
        data : mapping
            What a problem file holds (problems/README.md); ``system`` may also be a
            `System` (e.g. a preset).
        source : str, optional
            Named in error messages as the file.

        Returns
        -------
        Problem

        Examples
        --------
        >>> p = Problem.from_dict({
        ...     "system": {"preset": "double_integrator", "dim": 1},
        ...     "state_bounds": {"lower": [0, -1], "upper": [1, 1]},
        ...     "workspace": {"position_indices": [0]},
        ...     "start": [0.1, 0], "goal": {"center": [0.9, 0], "radius": 0.05}})
        >>> p.name, p.workspace.dim, p.system.state_names
        ('problem', 1, ('x', 'vx'))
        """
        from .spec import problem_from_dict  # spec builds Problems: imported when used

        return problem_from_dict(data, source=source)

    @property
    def workspace_diagonal(self) -> float:
        """Length of the diagonal of M in the position coordinates."""
        idx = list(self.workspace.position_indices)
        return float(np.linalg.norm(self.bounds.upper[idx] - self.bounds.lower[idx]))

    @property
    def collision_resolution(self) -> float:
        """The largest position step between collision checks along an edge."""
        if self.planner.collision_resolution is not None:
            return float(self.planner.collision_resolution)
        return self.workspace_diagonal / 200.0

    def with_planner(self, **changes: object) -> Problem:
        """A copy with the given planner settings replaced (validated)."""
        return replace(self, planner=self.planner.with_overrides(**changes))


__all__ = ["BallGoal", "BoxGoal", "ControlBounds", "Goal", "Problem", "StateBounds", "Workspace",
           "valid_name"]
