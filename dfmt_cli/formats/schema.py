"""problems/schema.json: the JSON Schema of problem files, for editors with a YAML language
server (every shipped problem starts with `# yaml-language-server: $schema=schema.json`).

Generated from the declarations the loader checks against: the planner settings' validators
(world/settings.py, each carries its schema), the key lists and name rules of world/spec.py,
world/problem.py and values.py, and the presets' parameters. `python -m
dfmt_cli.formats.schema` writes it; a test regenerates it and compares, and checks that loader
and schema agree on good and bad files.

A schema cannot express everything the loader checks: lengths that depend on the system's n
and m (start, bounds, goal, control bounds), lower < upper, controllability, a symmetric
positive definite R, collisions, simple polygons, preset parameter ranges, finite numbers
(YAML's .nan) and integral floats such as 2000.0 (JSON Schema counts them as integers; the
loader refuses them).
"""

from __future__ import annotations

import inspect
import json
import sys
from pathlib import Path
from typing import Any

from ..dynamics.presets import LIMITS, PRESETS, limit_options
from ..values import RESERVED_NAMES, SIGNAL_NAME_MAX, UNIT_MAX
from ..world.problem import NAME_MAX, NAME_PATTERN
from ..world.settings import SETTINGS
from ..world.spec import (
    BALL_KEYS,
    BOUNDS_KEYS,
    GOAL_BALL_KEYS,
    GOAL_BOX_KEYS,
    MATRIX_KEYS,
    REQUIRED_TOP_KEYS,
    SHAPE_KEYS,
    SIGNAL_KEYS,
    TOP_KEYS,
    TYPICAL,
    WORKSPACE_KEYS,
)

PATH = Path("problems/schema.json")
_NUMBER = {"type": "number"}
_VECTOR = {"type": "array", "items": _NUMBER, "minItems": 1}
_MATRIX = {"type": "array", "items": _VECTOR, "minItems": 1}
_POSITIVE = {"type": "number", "exclusiveMinimum": 0}


def _closed(properties: dict[str, Any], required: tuple[str, ...] = (), **extra: Any) -> dict:
    """An object with exactly these keys (unknown keys rejected, as the loader does)."""
    out = {"type": "object", "properties": properties, "additionalProperties": False, **extra}
    if required:
        out["required"] = list(required)
    return out


def _system() -> dict[str, Any]:
    values = dict(zip(MATRIX_KEYS, (_MATRIX, {"anyOf": [_MATRIX, _VECTOR]},
                                    {"anyOf": [_VECTOR, {"type": "null"}]},
                                    {"anyOf": [_MATRIX, _POSITIVE, {"type": "null"}]}),
                      strict=True))
    explicit = _closed(values, ("A", "B"), title="explicit matrices: x' = A x + B u + c")
    tree = {"anyOf": [_NUMBER, _VECTOR, _MATRIX]}  # preset parameters: numbers or arrays
    presets = [_closed({"preset": {"const": name},
                        **{p: tree for p in inspect.signature(factory).parameters}},
                       ("preset",), title=f"preset {name}",
                       description=(inspect.getdoc(factory) or "").split("\n\n")[0])
               for name, factory in PRESETS.items()]
    return {"description": "The dynamics: explicit matrices or a preset.",
            "oneOf": [explicit, *presets]}


def _obstacle() -> dict[str, Any]:
    ball = _closed({"center": {**_VECTOR, "maxItems": 3}, "radius": _POSITIVE}, BALL_KEYS)
    shapes = {"box": {**_VECTOR, "description": "[xmin, (ymin, (zmin,)) xmax, (ymax, (zmax))]",
                      "anyOf": [{"minItems": k, "maxItems": k} for k in (2, 4, 6)]},
              "polygon": {"type": "array", "minItems": 3,
                          "items": {**_VECTOR, "minItems": 2, "maxItems": 2}},
              "circle": ball, "sphere": ball}
    assert set(shapes) == set(SHAPE_KEYS)
    return {"oneOf": [_closed({key: shapes[key]}, (key,)) for key in SHAPE_KEYS]}


def _control_bounds() -> dict[str, Any]:
    options = sorted({o for name in LIMITS for o in limit_options(name)})
    typical = {"anyOf": [_closed({o: _POSITIVE for o in options}), {"type": "null"}],
               "description": "options of the preset's typical limits: " + "; ".join(
                   f"{name}: {', '.join(limit_options(name))}" for name in LIMITS)}
    return {"description": "actuator limits lower ≤ u(t) ≤ upper (m numbers each, lower < "
                           "upper), checked along every edge; or the preset's typical limits",
            "oneOf": [_closed({key: _VECTOR for key in BOUNDS_KEYS}, BOUNDS_KEYS),
                      {"const": TYPICAL}, _closed({TYPICAL: typical}, (TYPICAL,))]}


def _signals(what: str) -> dict[str, Any]:
    names = {"type": "array", "uniqueItems": True, "minItems": 1,
             "items": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$",
                       "maxLength": SIGNAL_NAME_MAX, "not": {"enum": list(RESERVED_NAMES)}},
             "description": f"names of the {what} (columns of exported tables, plot labels)"}
    units = {"type": "array", "items": {"type": "string", "maxLength": UNIT_MAX},
             "description": f"units of the {what} ('' for unknown)"}
    return {"names": names, "units": units}


def problem_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a problem file."""
    planner = {s.name: s.schema for s in SETTINGS}
    planner.update({alias: {**s.schema, "deprecated": True, "description": f"old name of "
                            f"{s.name}"} for s in SETTINGS for alias in s.aliases})
    states, controls = _signals("states"), _signals("controls")
    properties = {
        "name": {"type": "string", "pattern": f"^{NAME_PATTERN.pattern}$", "maxLength": NAME_MAX,
                 "description": "used as the output directory name"},
        "system": _system(),
        "state_bounds": _closed({key: _VECTOR for key in BOUNDS_KEYS}, BOUNDS_KEYS,
                                description="the state space M, a box in all n coordinates"),
        "workspace": _closed({"position_indices": {
                                  "type": "array", "items": {"type": "integer", "minimum": 0},
                                  "minItems": 1, "maxItems": 3, "uniqueItems": True},
                              "obstacles": {"anyOf": [{"type": "array",
                                                       "items": {"$ref": "#/$defs/obstacle"}},
                                                      {"type": "null"}]}},
                             ("position_indices",)),
        "start": {**_VECTOR, "description": "x_init, inside state_bounds and collision-free"},
        "goal": {"oneOf": [_closed({"center": _VECTOR, "radius": _POSITIVE}, GOAL_BALL_KEYS),
                           _closed({"lower": _VECTOR, "upper": _VECTOR}, GOAL_BOX_KEYS)]},
        "planner": {"anyOf": [_closed(planner), {"type": "null"}],
                    "description": "planner settings, all optional"},
        "state_names": states["names"], "state_units": states["units"],
        "control_names": controls["names"], "control_units": controls["units"],
        "control_bounds": _control_bounds(),
    }
    assert set(properties) == set(TOP_KEYS) and set(SIGNAL_KEYS) <= set(properties)
    assert set(WORKSPACE_KEYS) == set(properties["workspace"]["properties"])
    properties = {key: properties[key] for key in TOP_KEYS}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "dfmt problem file",
            "description": "A planning problem for dfmt (problems/README.md). Generated by "
                           "`python -m dfmt_cli.formats.schema`; do not edit.",
            **_closed(properties, REQUIRED_TOP_KEYS), "$defs": {"obstacle": _obstacle()}}


def schema_text() -> str:
    """problems/schema.json's content."""
    return json.dumps(problem_schema(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else PATH
    target.write_text(schema_text(), encoding="utf-8")
    print(f"wrote {target}")
