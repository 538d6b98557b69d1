"""problems/schema.json is generated from the loader's declarations, every shipped problem
points editors at it and validates, and the loader and the schema agree on what is wrong."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from dfmt_cli import DfmtError
from dfmt_cli.formats.schema import schema_text
from dfmt_cli.world.spec import problem_from_dict

SHIPPED = sorted(Path("problems").glob("*.yaml"))
VALIDATOR = jsonschema.Draft202012Validator(json.loads(Path("problems/schema.json").read_text()))
MAZE = yaml.safe_load(Path("problems/maze_di.yaml").read_text())


def test_the_shipped_schema_is_the_generated_one():
    jsonschema.Draft202012Validator.check_schema(json.loads(schema_text()))
    assert Path("problems/schema.json").read_text(encoding="utf-8") == schema_text(), (
        "problems/schema.json is stale: run python -m dfmt_cli.formats.schema")


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_problem_names_the_schema_and_validates(path):
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == "# yaml-language-server: $schema=schema.json"
    assert list(VALIDATOR.iter_errors(yaml.safe_load(text))) == []


def edited(path: str, value: object, base: dict = MAZE) -> dict:
    """`base` with the dotted `path` set to `value` (a key ending in '-' is deleted)."""
    doc = copy.deepcopy(base)
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if last.endswith("-"):
        del node[last[:-1]]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


GOOD = [
    edited("planner", None),
    edited("workspace.obstacles", None),
    edited("planner.radius-", None),
    edited("planner.cost_threshold", "theorem", edited("planner.radius-", None)),
    edited("system", {"preset": "double_integrator", "dim": 2, "gravity": 1.0}),
    edited("goal", {"lower": [0.85, 0.85, -0.1, -0.1], "upper": [0.95, 0.95, 0.1, 0.1]}),
    edited("workspace.obstacles", [{"polygon": [[0.7, 0.1], [0.9, 0.1], [0.8, 0.25]]},
                                   {"circle": {"center": [0.5, 0.8], "radius": 0.05}}]),
    edited("state_units", ["m", "m", "m/s", "m/s"]),
    edited("control_bounds", {"lower": [-0.8, -1.0], "upper": [0.8, 1.0]}),
    edited("control_bounds", "typical", edited("system", {"preset": "double_integrator"})),
    edited("control_bounds", {"typical": {"max_acceleration": 2.0}},
           edited("system", {"preset": "double_integrator"})),
]
BAD = [
    edited("colour", "red"),
    edited("start-", None),
    edited("start", "0.1, 0.1, 0, 0"),
    edited("name", "../escape"),
    edited("system.D", [[1]]),
    edited("system.R", True),
    edited("system", {"preset": "double_integrator", "dimension": 2}),
    edited("system", {"preset": "unicycle"}),
    edited("planner.sampels", 100),
    edited("planner.algorithm", "rrt"),
    edited("planner.samples", 1),
    edited("planner.samples", "2000"),
    edited("planner.seed", -1),
    edited("planner.tau", 0),
    edited("planner.eta", -0.5),
    edited("planner.sampler", "sobol"),
    edited("planner.radius", "theorm"),
    edited("goal.radius", -0.05),
    edited("goal.lower", [0, 0, 0, 0]),
    edited("workspace.position_indices", [0, 0]),
    edited("workspace.position_indices", [0, 1, 2, 3]),
    edited("workspace.obstacles.0", {"box": [0, 0, 1, 1], "circle": {"center": [0, 0],
                                                                     "radius": 1}}),
    edited("workspace.obstacles.0", {"box": [0, 0.3, 0.6]}),
    edited("workspace.obstacles.0", {"polygon": [[0, 0], [1, 1]]}),
    edited("workspace.obstacles.0", {"circle": {"center": [0.5, 0.5]}}),
    edited("workspace.obstacles.0", {"cube": [0, 0, 1, 1]}),
    edited("state_names", ["x", "y", "vx", "x"]),
    edited("state_names", ["t", "y", "vx", "vy"]),
    edited("state_names", ["x", "y", "v x", "vy"]),
    edited("control_names", "ax"),
    edited("control_bounds", {"lower": [-1, -1]}),
    edited("control_bounds", {"lower": [-1, -1], "upper": [1, 1], "max": 2}),
    edited("control_bounds", "typcal", edited("system", {"preset": "double_integrator"})),
    edited("control_bounds", {"typical": {"max_acceleration": -1.0}},
           edited("system", {"preset": "double_integrator"})),
    edited("control_bounds", {"typical": {"max_acc": 1.0}},
           edited("system", {"preset": "double_integrator"})),
]


@pytest.mark.parametrize("doc", GOOD, ids=range(len(GOOD)))
def test_loader_and_schema_accept_the_same_good_files(doc):
    problem_from_dict(doc)
    assert list(VALIDATOR.iter_errors(doc)) == []


@pytest.mark.parametrize("doc", BAD, ids=range(len(BAD)))
def test_loader_and_schema_reject_the_same_bad_files(doc):
    with pytest.raises(DfmtError):
        problem_from_dict(doc)
    assert list(VALIDATOR.iter_errors(doc)), "the schema accepts what the loader refuses"
