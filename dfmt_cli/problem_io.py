"""Load and validate planning problems written in YAML (schema: problems/README.md).

The file is parsed with `yaml.safe_load` only, so a document can hold plain data but never
construct Python objects. Everything a user can get wrong raises `DfmtError` with `source` (the
file) and `field` (a dotted path such as `workspace.obstacles[2].box`); no other exception type
escapes for bad input.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import re
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import yaml
from numpy.typing import NDArray

from . import presets
from .errors import DfmtError
from .geometry import Ball, Box, Obstacle, ObstacleSet, Polygon
from .problem import BallGoal, BoxGoal, Goal, PlannerConfig, Problem, StateBounds, Workspace
from .system import System

__all__ = ["load_problem", "problem_from_dict", "validate_planner"]

TOP_KEYS = ("name", "system", "state_bounds", "workspace", "start", "goal", "planner")
REQUIRED_TOP_KEYS = ("system", "state_bounds", "workspace", "start", "goal")
MATRIX_KEYS = ("A", "B", "c", "R")
BOUNDS_KEYS = ("lower", "upper")
WORKSPACE_KEYS = ("position_indices", "obstacles")
SHAPE_KEYS = ("box", "polygon", "circle", "sphere")
BALL_KEYS = ("center", "radius")
GOAL_BALL_KEYS = ("center", "radius")
GOAL_BOX_KEYS = ("lower", "upper")
PLANNER_KEYS = ("algorithm", "connection", "tau", "samples", "eta", "radius", "k0", "seed",
                "sampler", "collision_resolution")
ALGORITHMS = ("dfmt", "dprm")
CONNECTIONS = ("optimal", "fixed")
SAMPLERS = ("uniform", "halton")

# The name becomes an output directory, so it must be one path component on every platform.
_NAME_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")
_NAME_MAX = 100
_AXES = "xyz"
# Enough points to find a free part of a goal that obstacles cover all but a few percent of,
# while keeping validation in the millisecond range.
_GOAL_PROBES = 2000


# ---- entry points ------------------------------------------------------------------------------

def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read, validate and build the problem in the YAML file at `path`."""
    source = str(path)
    data = _read_yaml(Path(path), source)
    return problem_from_dict(data, source=source, default_name=Path(path).stem)


def problem_from_dict(data: object, source: str | None = None,
                      default_name: str | None = None) -> Problem:
    """Validate an already-parsed mapping (the YAML document) and build the Problem.

    `default_name` is used when the mapping has no `name` (the loader passes the file stem);
    without either the problem is called "problem".
    """
    try:
        return _build_problem(data, source, default_name)
    except DfmtError as err:
        raise err.located(source) from None


def _read_yaml(path: Path, source: str) -> object:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DfmtError("no such file", source=source) from None
    except IsADirectoryError:
        raise DfmtError("is a directory, not a problem file", source=source) from None
    except PermissionError:
        raise DfmtError("cannot read the file (permission denied)", source=source) from None
    except UnicodeDecodeError as exc:
        raise DfmtError(f"the file is not UTF-8 text (byte {exc.start})", source=source) from None
    except OSError as exc:
        raise DfmtError(f"cannot read the file ({exc.strerror or exc})", source=source) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DfmtError(_yaml_message(exc), source=source) from None
    except RecursionError:
        raise DfmtError("the YAML is nested too deeply to parse", source=source) from None
    if data is None:
        raise DfmtError("the file is empty (expected a YAML mapping with system, "
                        "state_bounds, workspace, start and goal)", source=source)
    return data


def _yaml_message(exc: yaml.YAMLError) -> str:
    where = ""
    mark = getattr(exc, "problem_mark", None)
    if mark is not None:
        # yaml's marks are 0-based; editors count from 1.
        where = f" at line {mark.line + 1}, column {mark.column + 1}"
    problem = getattr(exc, "problem", None) or str(exc)
    tag = re.search(r"tag '([^']*)'", problem)
    if isinstance(exc, yaml.constructor.ConstructorError) and tag:
        shown = tag.group(1).replace("tag:yaml.org,2002:", "!!")
        return (f"invalid YAML{where}: the tag '{shown}' is not allowed; problem files hold "
                f"only plain data (mappings, lists, numbers, strings, null)")
    context = getattr(exc, "context", None)
    detail = f"{context}, {problem}" if context else problem
    return f"invalid YAML{where}: {detail}"


# ---- the document ------------------------------------------------------------------------------

def _build_problem(data: object, source: str | None, default_name: str | None) -> Problem:
    if not isinstance(data, Mapping):
        raise DfmtError(f"the top level must be a mapping (system: …, start: …), got "
                        f"{_kind(data)}")
    _check_keys(data, TOP_KEYS, None, required=REQUIRED_TOP_KEYS)
    name = _name(data.get("name"), default_name)
    system = _system(data["system"], name)
    n = system.n
    bounds = _state_bounds(data["state_bounds"], n)
    workspace = _workspace(data["workspace"], n)
    start = _start(data["start"], n, bounds, workspace)
    goal = _goal(data["goal"], n, bounds, workspace)
    planner = _planner(data.get("planner"))
    return Problem(name=name, system=system, bounds=bounds, workspace=workspace, start=start,
                   goal=goal, planner=planner, source=source)


def _name(value: object, default_name: str | None) -> str:
    if value is None:
        if default_name is None:
            return "problem"
        if not _valid_name(default_name):
            raise DfmtError(f"is not given, and the file name '{default_name}' cannot serve as "
                            f"one (letters, digits, '-', '_', '.' only, not starting with '.'); "
                            f"add a 'name:' line", field="name")
        return default_name
    if not isinstance(value, str):
        raise DfmtError(f"must be a string, got {_kind(value)}", field="name")
    if not _valid_name(value):
        raise DfmtError(f"'{value}' is not usable as a directory name: use letters, digits, "
                        f"'-', '_', '.' only, not starting with '.', at most {_NAME_MAX} "
                        f"characters", field="name")
    return value


def _valid_name(name: str) -> bool:
    return len(name) <= _NAME_MAX and _NAME_PATTERN.fullmatch(name) is not None


# ---- system ------------------------------------------------------------------------------------

def _system(value: object, name: str) -> System:
    mapping = _mapping(value, "system")
    if "preset" in mapping:
        return _preset_system(mapping)
    _check_keys(mapping, MATRIX_KEYS, "system", required=("A", "B"))
    A = _matrix(mapping["A"], "system.A")
    # A single-input B may be written as a flat list (System reshapes it to a column).
    B = _matrix(mapping["B"], "system.B", allow_vector=True)
    c = None if mapping.get("c") is None else _vector(mapping["c"], "system.c")
    R_value = mapping.get("R")
    R: float | NDArray | None
    if R_value is None:
        R = None
    elif _is_number(R_value):
        R = _positive(R_value, "system.R")
    else:
        R = _matrix(R_value, "system.R")
    try:
        return System(A, B, c, R, name=name)
    except DfmtError as err:
        raise err.located(None, "system") from None
    except (TypeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise DfmtError(f"cannot be built ({exc})", field="system") from None


def _preset_system(mapping: Mapping[Any, Any]) -> System:
    preset = mapping["preset"]
    if not isinstance(preset, str):
        raise DfmtError(f"must be a preset name (one of {', '.join(presets.PRESETS)}), got "
                        f"{_kind(preset)}", field="system.preset")
    params: dict[str, Any] = {}
    for key, param in mapping.items():
        if key == "preset":
            continue
        if not isinstance(key, str):
            raise DfmtError(f"has a parameter named {key!r}; parameter names are strings",
                            field="system")
        # Every preset parameter is a number or an array of numbers; checking here keeps
        # YAML booleans (bool is an int) and strings from reaching numpy's lenient converters.
        params[key] = _numeric_tree(param, f"system.{key}")
    try:
        return presets.from_preset(preset, params)
    except DfmtError as err:
        located = err.located(None, "system")
        if err.field == "R" and "r" in params:
            # The preset turns the YAML parameter r into the matrix R; point at what was written.
            located.field = "system.r"
        raise located from None
    except (TypeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise DfmtError(f"cannot build preset '{preset}' ({exc})", field="system") from None


def _numeric_tree(value: object, field: str) -> object:
    """A number, or a (nested) list of numbers, returned with lists as plain Python lists."""
    if isinstance(value, list | tuple):
        return [_numeric_tree(item, f"{field}[{i}]") for i, item in enumerate(value)]
    number = _number(value, field)
    # Keep integers integers: presets such as double_integrator(dim) index with them.
    return int(value) if isinstance(value, numbers.Integral) else number  # type: ignore[arg-type]


# ---- numbers and arrays ------------------------------------------------------------------------

def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(value: object, field: str) -> float:
    if not _is_number(value):
        raise DfmtError(f"must be a number, got {_kind(value)}{_string_hint(value)}", field=field)
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number):
        raise DfmtError(f"must be a finite number, got {number}", field=field)
    return number


def _string_hint(value: object) -> str:
    if not isinstance(value, str):
        return ""
    try:
        float(value)
    except ValueError:
        return ""
    if "e" in value.lower() and "." not in value:
        # PyYAML (YAML 1.1) reads 1e-3 as a string; only 1.0e-3 is a float.
        return " (YAML reads exponent notation without a decimal point as text: write 1.0e-3)"
    return " (write numbers without quotes)"


def _positive(value: object, field: str) -> float:
    number = _number(value, field)
    if number <= 0:
        raise DfmtError(f"must be positive, got {number:g}", field=field)
    return number


def _integer(value: object, field: str) -> int:
    # Floats are refused even when integral: a count written as 2000.0 or 2.0e3 is more likely
    # a mistake than a choice, and silently truncating 2000.5 would be worse.
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise DfmtError(f"must be an integer, got {_kind(value)}", field=field)
    return int(value)


def _as_list(value: object, field: str, what: str) -> list[Any]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple):
        raise DfmtError(f"must be {what}, got {_kind(value)}", field=field)
    return list(value)


def _vector(value: object, field: str, length: int | None = None,
            reason: str | None = None) -> NDArray:
    """A read-only float vector of finite numbers; `reason` explains a length mismatch."""
    what = f"a list of {length} numbers" if length is not None else "a list of numbers"
    items = _as_list(value, field, what)
    if length is not None and len(items) != length:
        raise DfmtError(f"has {len(items)} entries, {reason or f'expected {length}'}",
                        field=field)
    if not items:
        raise DfmtError("is empty, expected a list of numbers", field=field)
    return _frozen([_number(item, f"{field}[{i}]") for i, item in enumerate(items)])


def _matrix(value: object, field: str, allow_vector: bool = False) -> NDArray:
    """A read-only rectangular float matrix (list of rows); System checks the shape."""
    rows = _as_list(value, field, "a matrix (a list of rows)")
    if not rows:
        raise DfmtError("is empty, expected a matrix (a list of rows)", field=field)
    if allow_vector and all(_is_number(row) for row in rows):
        return _vector(rows, field)
    matrix = [_vector(row, f"{field}[{i}]") for i, row in enumerate(rows)]
    width = matrix[0].size
    for i, row in enumerate(matrix):
        if row.size != width:
            raise DfmtError(f"has {row.size} entries, but row 0 has {width} (matrices must be "
                            f"rectangular)", field=f"{field}[{i}]")
    return _frozen(np.stack(matrix))


def _frozen(values: object) -> NDArray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


def _kind(value: object) -> str:
    """How a YAML value reads to a user (used in 'got …' messages)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string '{shown}'"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)} entries"
    if isinstance(value, numbers.Number):
        return repr(value)
    return f"a {type(value).__name__}"


# ---- mappings ----------------------------------------------------------------------------------

def _mapping(value: object, field: str) -> Mapping[Any, Any]:
    if not isinstance(value, Mapping):
        raise DfmtError(f"must be a mapping, got {_kind(value)}", field=field)
    return value


def _join(field: str | None, key: object) -> str:
    return f"{field}.{key}" if field else str(key)


def _check_keys(mapping: Mapping[Any, Any], allowed: Collection[str], field: str | None,
                required: Collection[str] = ()) -> None:
    """Reject keys outside `allowed` (suggesting the closest one) and report missing ones."""
    for key in mapping:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise DfmtError(f"is an unknown key{hint} (allowed here: {', '.join(allowed)})",
                            field=_join(field, key))
    for key in required:
        if key not in mapping:
            raise DfmtError("is missing (it is required)", field=_join(field, key))


# ---- state space and workspace -----------------------------------------------------------------

def _states(n: int) -> str:
    return f"the system has {n} states"


def _state_bounds(value: object, n: int) -> StateBounds:
    mapping = _mapping(value, "state_bounds")
    _check_keys(mapping, BOUNDS_KEYS, "state_bounds", required=BOUNDS_KEYS)
    lower = _vector(mapping["lower"], "state_bounds.lower", n, _states(n))
    upper = _vector(mapping["upper"], "state_bounds.upper", n, _states(n))
    for i in range(n):
        if not lower[i] < upper[i]:
            raise DfmtError(f"must have lower < upper in every coordinate, but coordinate {i} "
                            f"has lower {lower[i]:g} ≥ upper {upper[i]:g}", field="state_bounds")
    return StateBounds(lower=lower, upper=upper)


def _workspace(value: object, n: int) -> Workspace:
    mapping = _mapping(value, "workspace")
    _check_keys(mapping, WORKSPACE_KEYS, "workspace", required=("position_indices",))
    indices = _position_indices(mapping["position_indices"], n)
    entries = mapping.get("obstacles")
    # `obstacles:` with nothing after it is YAML null: the same as no obstacles.
    items = [] if entries is None else _as_list(entries, "workspace.obstacles",
                                                "a list of obstacles")
    obstacles = tuple(_obstacle(item, f"workspace.obstacles[{i}]", len(indices))
                      for i, item in enumerate(items))
    return Workspace(position_indices=indices, obstacles=obstacles)


def _position_indices(value: object, n: int) -> tuple[int, ...]:
    field = "workspace.position_indices"
    items = _as_list(value, field, "a list of 2 or 3 state indices")
    if len(items) not in (2, 3):
        raise DfmtError(f"has {len(items)} entries, expected 2 or 3 (a planar or spatial "
                        f"workspace)", field=field)
    indices = tuple(_integer(item, f"{field}[{i}]") for i, item in enumerate(items))
    for i, index in enumerate(indices):
        if not 0 <= index < n:
            raise DfmtError(f"is {index}, outside 0 … {n - 1} ({_states(n)})",
                            field=f"{field}[{i}]")
    if len(set(indices)) != len(indices):
        raise DfmtError(f"must be distinct, got {list(indices)}", field=field)
    return indices


def _obstacle(value: object, field: str, d: int) -> Obstacle:
    mapping = _mapping(value, field)
    _check_keys(mapping, SHAPE_KEYS, field)
    shapes = [key for key in SHAPE_KEYS if key in mapping]
    if len(shapes) != 1:
        got = " and ".join(shapes) if shapes else "none"
        raise DfmtError(f"must have exactly one shape key (box, polygon, circle or sphere), "
                        f"got {got}", field=field)
    shape = shapes[0]
    if shape == "box":
        return _box(mapping[shape], f"{field}.box", d)
    if shape == "polygon":
        return _polygon(mapping[shape], f"{field}.polygon", d)
    return _ball(mapping[shape], f"{field}.{shape}", d)


def _box(value: object, field: str, d: int) -> Box:
    layout = "[xmin, ymin, xmax, ymax]" if d == 2 else "[xmin, ymin, zmin, xmax, ymax, zmax]"
    numbers_ = _vector(value, field, 2 * d, f"a box in a {d}-D workspace needs {2 * d}: {layout}")
    lower, upper = _frozen(numbers_[:d]), _frozen(numbers_[d:])
    for axis in range(d):
        if not lower[axis] < upper[axis]:
            name = _AXES[axis]
            raise DfmtError(f"must have {name}min < {name}max, got {name}min {lower[axis]:g} ≥ "
                            f"{name}max {upper[axis]:g}", field=field)
    return Box(lower=lower, upper=upper)


def _polygon(value: object, field: str, d: int) -> Polygon:
    if d != 2:
        raise DfmtError(f"is only allowed in a 2-D workspace, but position_indices has {d} "
                        f"entries (use box or sphere)", field=field)
    items = _as_list(value, field, "a list of [x, y] vertices")
    if len(items) < 3:
        raise DfmtError(f"has {len(items)} vertices, a polygon needs at least 3", field=field)
    vertices = _frozen([_vector(v, f"{field}[{j}]", 2, "a vertex is [x, y]")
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


def _ball(value: object, field: str, d: int) -> Ball:
    mapping = _mapping(value, field)
    _check_keys(mapping, BALL_KEYS, field, required=BALL_KEYS)
    center = _vector(mapping["center"], f"{field}.center", d,
                     f"the workspace has {d} position coordinates")
    radius = _positive(mapping["radius"], f"{field}.radius")
    return Ball(center=center, radius=radius)


def _obstacle_hit(workspace: Workspace, state: NDArray) -> int | None:
    """Index of the first obstacle the state's position lies in or touches, else None."""
    point = workspace.positions(state[None, :])
    for i, obstacle in enumerate(workspace.obstacles):
        if ObstacleSet((obstacle,)).points_hit(point)[0]:
            return i
    return None


# ---- start and goal ----------------------------------------------------------------------------

def _outside(state: NDArray, lower: NDArray, upper: NDArray) -> int | None:
    """The first coordinate of `state` outside [lower, upper], else None."""
    bad = np.flatnonzero((state < lower) | (state > upper))
    return int(bad[0]) if bad.size else None


def _start(value: object, n: int, bounds: StateBounds, workspace: Workspace) -> NDArray:
    start = _vector(value, "start", n, _states(n))
    i = _outside(start, bounds.lower, bounds.upper)
    if i is not None:
        raise DfmtError(f"lies outside state_bounds: coordinate {i} is {start[i]:g}, not in "
                        f"[{bounds.lower[i]:g}, {bounds.upper[i]:g}]", field="start")
    hit = _obstacle_hit(workspace, start)
    if hit is not None:
        raise DfmtError(f"lies in collision: its position touches or is inside obstacle "
                        f"workspace.obstacles[{hit}]", field="start")
    return start


def _goal(value: object, n: int, bounds: StateBounds, workspace: Workspace) -> Goal:
    mapping = _mapping(value, "goal")
    _check_keys(mapping, GOAL_BALL_KEYS + GOAL_BOX_KEYS, "goal")
    is_ball = any(key in mapping for key in GOAL_BALL_KEYS)
    is_box = any(key in mapping for key in GOAL_BOX_KEYS)
    if is_ball == is_box:
        problem = "mixes" if is_ball else "has neither"
        raise DfmtError(f"{problem} the ball form {{center, radius}} and the box form "
                        f"{{lower, upper}}; use exactly one", field="goal")
    goal: Goal
    if is_ball:
        _check_keys(mapping, GOAL_BALL_KEYS, "goal", required=GOAL_BALL_KEYS)
        center = _vector(mapping["center"], "goal.center", n, _states(n))
        radius = _positive(mapping["radius"], "goal.radius")
        i = _outside(center, bounds.lower, bounds.upper)
        if i is not None:
            raise DfmtError(f"lies outside state_bounds: coordinate {i} is {center[i]:g}, not "
                            f"in [{bounds.lower[i]:g}, {bounds.upper[i]:g}]", field="goal.center")
        goal = BallGoal(center=center, radius=radius)
    else:
        _check_keys(mapping, GOAL_BOX_KEYS, "goal", required=GOAL_BOX_KEYS)
        lower = _vector(mapping["lower"], "goal.lower", n, _states(n))
        upper = _vector(mapping["upper"], "goal.upper", n, _states(n))
        for i in range(n):
            if lower[i] > upper[i]:
                raise DfmtError(f"must have lower ≤ upper in every coordinate, but coordinate "
                                f"{i} has lower {lower[i]:g} > upper {upper[i]:g}", field="goal")
        for field, corner in (("goal.lower", lower), ("goal.upper", upper)):
            i = _outside(corner, bounds.lower, bounds.upper)
            if i is not None:
                raise DfmtError(f"lies outside state_bounds: coordinate {i} is {corner[i]:g}, "
                                f"not in [{bounds.lower[i]:g}, {bounds.upper[i]:g}] (the goal "
                                f"box must lie inside the state space)", field=field)
        goal = BoxGoal(lower=lower, upper=upper)
    if workspace.obstacles and not _goal_reachable(goal, bounds, workspace):
        raise DfmtError(f"lies entirely inside obstacles: none of {_GOAL_PROBES + 1} points "
                        f"tested in it is collision-free", field="goal")
    return goal


def _goal_reachable(goal: Goal, bounds: StateBounds, workspace: Workspace) -> bool:
    """Whether some tested point of the goal is inside the bounds and collision-free.

    A deterministic sample (fixed seed), so the same file is always accepted or rejected.
    """
    rng = np.random.default_rng(0)
    n = goal.representative.size
    if isinstance(goal, BallGoal):
        directions = rng.standard_normal((_GOAL_PROBES, n))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        radii = goal.radius * rng.random(_GOAL_PROBES) ** (1.0 / n)  # uniform in the ball
        samples = goal.center + radii[:, None] * directions
    else:
        samples = rng.uniform(goal.lower, goal.upper, size=(_GOAL_PROBES, n))
    points = np.vstack([goal.representative, samples])
    points = points[bounds.contains(points)]
    return bool(points.size) and not bool(workspace.in_collision(points).all())


# ---- planner -----------------------------------------------------------------------------------

def validate_planner(settings: Mapping[str, object], source: str | None = None) -> PlannerConfig:
    """A PlannerConfig from plain settings (e.g. command-line overrides), validated as in a file."""
    try:
        return _planner(dict(settings))
    except DfmtError as exc:
        raise exc.located(source) from None


def _planner(value: object) -> PlannerConfig:
    # `planner:` with nothing after it is YAML null: all defaults.
    if value is None:
        return PlannerConfig()
    mapping = _mapping(value, "planner")
    _check_keys(mapping, PLANNER_KEYS, "planner")
    settings: dict[str, object] = {}
    for key, item in mapping.items():
        field = f"planner.{key}"
        if key in ("algorithm", "connection", "sampler"):
            choices = {"algorithm": ALGORITHMS, "connection": CONNECTIONS, "sampler": SAMPLERS}
            settings[key] = _choice(item, field, choices[key])
        elif key == "tau":
            settings[key] = _positive(item, field)
        elif key == "samples":
            settings[key] = _at_least(_integer(item, field), 2, field)
        elif key == "eta":
            settings[key] = _non_negative(item, field)
        elif key == "seed":
            settings[key] = _at_least(_integer(item, field), 0, field)
        elif key == "radius":
            settings[key] = _radius(item, field)
        else:  # k0, collision_resolution: null means "derive it"
            settings[key] = None if item is None else _positive(item, field)
    return PlannerConfig(**settings)  # type: ignore[arg-type]


def _choice(value: object, field: str, choices: tuple[str, ...]) -> str:
    if isinstance(value, str) and value in choices:
        return value
    close = difflib.get_close_matches(value, choices, n=1) if isinstance(value, str) else []
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise DfmtError(f"must be one of {', '.join(choices)}, got {_kind(value)}{hint}", field=field)


def _at_least(value: int, minimum: int, field: str) -> int:
    if value < minimum:
        raise DfmtError(f"must be at least {minimum}, got {value}", field=field)
    return value


def _non_negative(value: object, field: str) -> float:
    number = _number(value, field)
    if number < 0:
        raise DfmtError(f"must be at least 0, got {number:g}", field=field)
    return number


def _radius(value: object, field: str) -> float | str | None:
    if value is None or value == "theorem":
        return value  # type: ignore[return-value]
    if isinstance(value, str):
        close = difflib.get_close_matches(value, ["theorem"], n=1)
        hint = "; did you mean 'theorem'?" if close else ""
        raise DfmtError(f"must be null, 'theorem' or a positive number, got {_kind(value)}{hint}",
                        field=field)
    if not _is_number(value):
        raise DfmtError(f"must be null, 'theorem' or a positive number, got {_kind(value)}",
                        field=field)
    return _positive(value, field)
