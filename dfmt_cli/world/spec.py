"""Problems from plain data: validate a mapping (what a problem file holds) and build the
Problem, with every mistake reported as `DfmtError` naming the field (a dotted path such as
`workspace.obstacles[2].box`). The file layer (formats/problem_yaml.py) only reads YAML into
such a mapping; the same checks serve problems built in Python.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..dynamics import presets
from ..dynamics.system import System
from ..errors import DfmtError
from ..values import (
    as_list,
    check_keys,
    frozen,
    is_number,
    kind,
    matrix,
    number,
    positive,
    suggest,
    vector,
)
from ..values import mapping as as_mapping
from .geometry import Ball, Box, Obstacle, Polygon
from .problem import (
    BallGoal,
    BoxGoal,
    ControlBounds,
    Goal,
    Problem,
    StateBounds,
    Workspace,
    checked_box,
    checked_polygon,
    valid_name,
)
from .settings import planner_from_mapping

TOP_KEYS = ("name", "system", "state_bounds", "workspace", "start", "goal", "planner",
            "state_names", "control_names", "state_units", "control_units", "control_bounds")
REQUIRED_TOP_KEYS = ("system", "state_bounds", "workspace", "start", "goal")
SIGNAL_KEYS = ("state_names", "control_names", "state_units", "control_units")
MATRIX_KEYS = ("A", "B", "c", "R")
BOUNDS_KEYS = ("lower", "upper")
TYPICAL = "typical"  # control_bounds: typical, or {typical: {options}}: the preset's limits
WORKSPACE_KEYS = ("position_indices", "obstacles")
SHAPE_KEYS = ("box", "polygon", "circle", "sphere")
BALL_KEYS = ("center", "radius")
GOAL_BALL_KEYS = ("center", "radius")
GOAL_BOX_KEYS = ("lower", "upper")


def problem_from_dict(data: object, source: str | None = None,
                      default_name: str | None = None) -> Problem:
    """Validate an already-parsed mapping (a problem file's content) and build the Problem.

    Parameters
    ----------
    data : mapping
        The document (problems/README.md describes every key). ``system`` may also be a
        `System` object, such as a preset.
    source : str, optional
        The file the data came from; every error names it.
    default_name : str, optional
        The name when the mapping has none (the loader passes the file stem); without either
        the problem is called "problem".

    Returns
    -------
    Problem

    Raises
    ------
    DfmtError
        One readable line naming the file and the field, e.g. ``p.yaml: goal.center has 3
        entries, the system has 4 states``.

    Examples
    --------
    >>> p = problem_from_dict({
    ...     "system": {"preset": "double_integrator", "dim": 2},
    ...     "state_bounds": {"lower": [0, 0, -1, -1], "upper": [1, 1, 1, 1]},
    ...     "workspace": {"position_indices": [0, 1], "obstacles": [{"box": [0.4, 0, 0.6, 0.5]}]},
    ...     "start": [0.1, 0.1, 0, 0], "goal": {"center": [0.9, 0.1, 0, 0], "radius": 0.05}})
    >>> p.system.state_names
    ('x', 'y', 'vx', 'vy')
    """
    try:
        return _build_problem(data, source, default_name)
    except DfmtError as err:
        raise err.located(source) from None


# ---- the document ------------------------------------------------------------------------------

def _build_problem(data: object, source: str | None, default_name: str | None) -> Problem:
    if not isinstance(data, Mapping):
        raise DfmtError(f"the top level must be a mapping (system: …, start: …), got "
                        f"{kind(data)}")
    check_keys(data, TOP_KEYS, None, required=REQUIRED_TOP_KEYS)
    name = _name(data.get("name"), default_name)
    system = data["system"] if isinstance(data["system"], System) else _system(data["system"],
                                                                                  name)
    labels = {key: data[key] for key in SIGNAL_KEYS if data.get(key) is not None}
    if labels:
        system = replace(system, **labels)  # validated by System, under the top-level keys
    n = system.n
    bounds = _state_bounds(data["state_bounds"], n)
    workspace = _workspace(data["workspace"], n)
    start = vector(data["start"], "start", n, _states(n))
    goal = _goal(data["goal"], n)
    planner = planner_from_mapping(data.get("planner"))
    controls = _control_bounds(data.get("control_bounds"), data["system"], system.m)
    # Problem checks what involves several parts: start and goal inside M and collision-free.
    return Problem(name=name, system=system, bounds=bounds, workspace=workspace, start=start,
                   goal=goal, planner=planner, source=source, control_bounds=controls)


def _name(value: object, default_name: str | None) -> object:
    """The name as written (Problem checks it), or the default: the file's stem."""
    if value is not None:
        return value
    if default_name is None:
        return "problem"
    if not valid_name(default_name):
        raise DfmtError(f"is not given, and the file name '{default_name}' cannot serve as "
                        f"one (letters, digits, '-', '_', '.' only, not starting with '.'); "
                        f"add a 'name:' line", field="name")
    return default_name


# ---- system ------------------------------------------------------------------------------------

def _system(value: object, name: object) -> System:
    mapping = as_mapping(value, "system")
    if "preset" in mapping:
        return _preset_system(mapping)
    check_keys(mapping, MATRIX_KEYS, "system", required=("A", "B"))
    A = matrix(mapping["A"], "system.A")
    # A single-input B may be written as a flat list (System reshapes it to a column).
    B = matrix(mapping["B"], "system.B", allow_vector=True)
    c = None if mapping.get("c") is None else vector(mapping["c"], "system.c")
    R_value = mapping.get("R")
    R: float | NDArray | None
    if R_value is None:
        R = None
    elif is_number(R_value):
        R = positive(R_value, "system.R")
    else:
        R = matrix(R_value, "system.R")
    try:
        return System(A, B, c, R, name=str(name))
    except DfmtError as err:
        raise err.located(None, "system") from None
    except (TypeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise DfmtError(f"cannot be built ({exc})", field="system") from None


def _preset_system(mapping: Mapping[Any, Any]) -> System:
    preset = mapping["preset"]
    if not isinstance(preset, str):
        raise DfmtError(f"must be a preset name (one of {', '.join(presets.PRESETS)}), got "
                        f"{kind(preset)}", field="system.preset")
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
    checked = number(value, field)
    # Keep integers integers: presets such as double_integrator(dim) index with them.
    return int(value) if isinstance(value, numbers.Integral) else checked  # type: ignore[arg-type]


# ---- state space, workspace, goal: parsed here, checked by their constructors (problem.py) --

def _states(n: int) -> str:
    return f"the system has {n} states"


def _state_bounds(value: object, n: int) -> StateBounds:
    mapping = as_mapping(value, "state_bounds")
    check_keys(mapping, BOUNDS_KEYS, "state_bounds", required=BOUNDS_KEYS)
    lower = vector(mapping["lower"], "state_bounds.lower", n, _states(n))
    upper = vector(mapping["upper"], "state_bounds.upper", n, _states(n))
    return StateBounds(lower=lower, upper=upper)


def _workspace(value: object, n: int) -> Workspace:
    mapping = as_mapping(value, "workspace")
    check_keys(mapping, WORKSPACE_KEYS, "workspace", required=("position_indices",))
    field = "workspace.position_indices"
    items = as_list(mapping["position_indices"], field, "a list of 1, 2 or 3 state indices")
    d = len(items)
    if d not in (1, 2, 3):
        raise DfmtError(f"has {d} entries, expected 1, 2 or 3 (a line, a plane or space)",
                        field=field)
    entries = mapping.get("obstacles")
    # `obstacles:` with nothing after it is YAML null: the same as no obstacles.
    shapes = [] if entries is None else as_list(entries, "workspace.obstacles",
                                                 "a list of obstacles")
    obstacles = tuple(_obstacle(item, f"workspace.obstacles[{i}]", d)
                      for i, item in enumerate(shapes))
    return Workspace(position_indices=tuple(items), obstacles=obstacles)


def _obstacle(value: object, field: str, d: int) -> Obstacle:
    mapping = as_mapping(value, field)
    check_keys(mapping, SHAPE_KEYS, field)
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


_BOX_LAYOUTS = {1: "[xmin, xmax]", 2: "[xmin, ymin, xmax, ymax]",
                3: "[xmin, ymin, zmin, xmax, ymax, zmax]"}


def _box(value: object, field: str, d: int) -> Box:
    numbers_ = vector(value, field, 2 * d,
                      f"a box in a {d}-D workspace needs {2 * d}: {_BOX_LAYOUTS[d]}")
    return checked_box(Box(lower=frozen(numbers_[:d]), upper=frozen(numbers_[d:])), field)


def _polygon(value: object, field: str, d: int) -> Polygon:
    if d != 2:
        raise DfmtError(f"is only allowed in a 2-D workspace, but position_indices has {d} "
                        f"entries (use box or sphere)", field=field)
    return checked_polygon(value, field)


def _ball(value: object, field: str, d: int) -> Ball:
    mapping = as_mapping(value, field)
    check_keys(mapping, BALL_KEYS, field, required=BALL_KEYS)
    center = vector(mapping["center"], f"{field}.center", d,
                     f"the workspace has {d} position coordinates")
    radius = positive(mapping["radius"], f"{field}.radius")
    return Ball(center=center, radius=radius)


def _goal(value: object, n: int) -> Goal:
    mapping = as_mapping(value, "goal")
    check_keys(mapping, GOAL_BALL_KEYS + GOAL_BOX_KEYS, "goal")
    is_ball = any(key in mapping for key in GOAL_BALL_KEYS)
    is_box = any(key in mapping for key in GOAL_BOX_KEYS)
    if is_ball == is_box:
        problem = "mixes" if is_ball else "has neither"
        raise DfmtError(f"{problem} the ball form {{center, radius}} and the box form "
                        f"{{lower, upper}}; use exactly one", field="goal")
    if is_ball:
        check_keys(mapping, GOAL_BALL_KEYS, "goal", required=GOAL_BALL_KEYS)
        return BallGoal(center=vector(mapping["center"], "goal.center", n, _states(n)),
                        radius=mapping["radius"])
    check_keys(mapping, GOAL_BOX_KEYS, "goal", required=GOAL_BOX_KEYS)
    return BoxGoal(lower=vector(mapping["lower"], "goal.lower", n, _states(n)),
                   upper=vector(mapping["upper"], "goal.upper", n, _states(n)))


def _control_bounds(value: object, system: object, m: int) -> ControlBounds | None:
    """{lower, upper} (m numbers each), or the preset's typical limits: `typical` or
    {typical: {option: value}} (presets.typical_limits), with the system's own parameters."""
    if value is None:
        return None
    field = "control_bounds"
    options: object = {}
    if isinstance(value, Mapping) and TYPICAL in value:
        check_keys(value, (TYPICAL,), field)
        options = {} if value[TYPICAL] is None else value[TYPICAL]
    elif isinstance(value, str) and value != TYPICAL:
        raise DfmtError(f"must be {{lower: […], upper: […]}} or '{TYPICAL}', got the string "
                        f"'{value}'{suggest(value, [TYPICAL])}", field=field)
    elif not isinstance(value, str):
        mapping = as_mapping(value, field)
        check_keys(mapping, BOUNDS_KEYS, field, required=BOUNDS_KEYS)
        return ControlBounds(lower=vector(mapping["lower"], f"{field}.lower", m, _controls(m)),
                             upper=vector(mapping["upper"], f"{field}.upper", m, _controls(m)))
    where = f"{field}.{TYPICAL}"
    if not isinstance(system, Mapping) or "preset" not in system:
        raise DfmtError(f"'{TYPICAL}' needs a preset system (system: {{preset: …}}); give "
                        f"lower and upper for explicit matrices (in Python: "
                        f"ControlBounds.typical(preset, …))", field=field)
    options = as_mapping(options, where)
    name = system["preset"]
    if name not in presets.LIMITS:  # a preset without typical limits (none yet)
        raise DfmtError(f"preset '{name}' has no typical limits; give lower and upper",
                        field=field)
    params = {k: v for k, v in system.items() if k != "preset"}
    for key, option in options.items():
        if key in params or key not in presets.limit_options(name):
            own = "is a parameter of the system (set it under system:)" if key in params \
                else f"is not an option of preset '{name}''s typical limits"
            allowed = presets.limit_options(name)
            raise DfmtError(f"{own}; the options are {', '.join(allowed)}"
                            f"{suggest(str(key), allowed)}", field=f"{where}.{key}")
        params[key] = _numeric_tree(option, f"{where}.{key}")
    try:
        return ControlBounds.typical(name, **params)
    except DfmtError as err:
        located = err.located(None, where if err.field in options else "system")
        raise located from None


def _controls(m: int) -> str:
    return f"the system has {m} control{'s' if m != 1 else ''}"


# ---- and back: a Problem as the plain data of a problem file --------------------------------

def _obstacle_record(obstacle: Obstacle) -> dict[str, Any]:
    if isinstance(obstacle, Box):
        return {"box": [*obstacle.lower.tolist(), *obstacle.upper.tolist()]}
    if isinstance(obstacle, Polygon):
        return {"polygon": np.asarray(obstacle.vertices).tolist()}
    return {"sphere" if obstacle.dim == 3 else "circle": {"center": obstacle.center.tolist(),
                                                          "radius": float(obstacle.radius)}}


def problem_to_dict(problem: Problem) -> dict[str, Any]:
    """The problem as a problem file's mapping (explicit matrices, every name and setting
    written out): `problem_from_dict` of it is the same problem."""
    s, goal = problem.system, problem.goal
    goal_record = ({"center": goal.center.tolist(), "radius": float(goal.radius)}
                   if isinstance(goal, BallGoal)
                   else {"lower": goal.lower.tolist(), "upper": goal.upper.tolist()})
    return {
        "name": problem.name,
        "system": {"A": s.A.tolist(), "B": s.B.tolist(), "c": s.c.tolist(), "R": s.R.tolist()},
        "state_names": list(s.state_names), "state_units": list(s.state_units),
        "control_names": list(s.control_names), "control_units": list(s.control_units),
        "state_bounds": {"lower": problem.bounds.lower.tolist(),
                         "upper": problem.bounds.upper.tolist()},
        "workspace": {"position_indices": list(problem.workspace.position_indices),
                      "obstacles": [_obstacle_record(o) for o in problem.workspace.obstacles]},
        "start": problem.start.tolist(),
        "goal": goal_record,
        "planner": problem.planner.record(),
        **({} if problem.control_bounds is None else {"control_bounds": {
            "lower": problem.control_bounds.lower.tolist(),
            "upper": problem.control_bounds.upper.tolist()}}),
    }
