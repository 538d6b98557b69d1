"""Problem files: valid YAML builds the right Problem; every mistake names its file and field."""

from __future__ import annotations

import copy
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from dfmt_cli import DfmtError
from dfmt_cli.formats import problem_yaml
from dfmt_cli.formats.problem_yaml import load_problem, problem_from_dict
from dfmt_cli.world.geometry import Ball, Box, Polygon
from dfmt_cli.world.problem import BallGoal, BoxGoal, Problem
from dfmt_cli.world.settings import PlannerConfig

DI2_A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]
DI2_B = [[0, 0], [0, 0], [1, 0], [0, 1]]

FULL: dict[str, Any] = {
    "name": "di2d-maze",
    "system": {"A": DI2_A, "B": DI2_B, "c": [0, 0, 0, -0.5], "R": [[2, 0], [0, 3]]},
    "state_bounds": {"lower": [0, 0, -1, -1], "upper": [1, 1, 1, 1]},
    "workspace": {
        "position_indices": [0, 1],
        "obstacles": [
            {"box": [0.0, 0.3, 0.6, 0.35]},
            {"polygon": [[0.7, 0.1], [0.9, 0.1], [0.8, 0.25]]},
            {"circle": {"center": [0.5, 0.8], "radius": 0.05}},
        ],
    },
    "start": [0.1, 0.1, 0, 0],
    "goal": {"center": [0.9, 0.9, 0, 0], "radius": 0.05},
    "planner": {
        "algorithm": "dprm", "connection": "fixed", "tau": 0.75, "samples": 500, "eta": 0.25,
        "cost_threshold": 1.5, "k0": 3.0, "seed": 7, "sampler": "halton",
        "collision_resolution": 0.01,
    },
}

MINIMAL: dict[str, Any] = {
    "system": {"A": DI2_A, "B": DI2_B},
    "state_bounds": {"lower": [0, 0, -1, -1], "upper": [1, 1, 1, 1]},
    "workspace": {"position_indices": [0, 1]},
    "start": [0.1, 0.1, 0, 0],
    "goal": {"center": [0.9, 0.9, 0, 0], "radius": 0.05},
}

DELETE = object()


def edited(base: dict[str, Any], path: str, value: object) -> dict[str, Any]:
    """A deep copy of `base` with the field at `path` (e.g. "workspace.obstacles[0].box") set
    to `value`, or removed when `value` is DELETE."""
    data = copy.deepcopy(base)
    parts = [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", path)]
    node: Any = data
    for part in parts[:-1]:
        node = node[part]
    if value is DELETE:
        del node[parts[-1]]
    else:
        node[parts[-1]] = value
    return data


def write(tmp_path: Path, content: dict[str, Any] | str, filename: str = "case.yaml") -> Path:
    path = tmp_path / filename
    text = content if isinstance(content, str) else yaml.safe_dump(content, sort_keys=False)
    path.write_text(text, encoding="utf-8")
    return path


def load_error(tmp_path: Path, content: dict[str, Any] | str) -> DfmtError:
    path = write(tmp_path, content)
    with pytest.raises(DfmtError) as info:
        load_problem(path)
    assert info.value.source == str(path)
    return info.value


def assert_error(err: DfmtError, field: str | None, phrase: str) -> None:
    assert err.field == field, str(err)
    assert phrase in err.message, str(err)
    assert str(err).startswith(f"{err.source}: ")


# ---- valid problems ----------------------------------------------------------------------------

def test_a_full_explicit_problem_loads_with_every_value(tmp_path):
    path = write(tmp_path, FULL)
    problem = load_problem(path)
    assert isinstance(problem, Problem)
    assert problem.name == "di2d-maze" and problem.source == str(path)
    s = problem.system
    assert np.array_equal(s.A, DI2_A) and np.array_equal(s.B, DI2_B)
    assert np.array_equal(s.c, [0, 0, 0, -0.5]) and np.array_equal(s.R, [[2, 0], [0, 3]])
    assert np.array_equal(problem.bounds.lower, [0, 0, -1, -1])
    assert np.array_equal(problem.bounds.upper, [1, 1, 1, 1])
    ws = problem.workspace
    assert ws.position_indices == (0, 1)
    box, poly, ball = ws.obstacles
    assert isinstance(box, Box) and isinstance(poly, Polygon) and isinstance(ball, Ball)
    assert np.array_equal(box.lower, [0.0, 0.3]) and np.array_equal(box.upper, [0.6, 0.35])
    assert np.array_equal(poly.vertices, [[0.7, 0.1], [0.9, 0.1], [0.8, 0.25]])
    assert np.array_equal(ball.center, [0.5, 0.8]) and ball.radius == 0.05
    assert np.array_equal(problem.start, [0.1, 0.1, 0, 0])
    assert isinstance(problem.goal, BallGoal)
    assert np.array_equal(problem.goal.center, [0.9, 0.9, 0, 0]) and problem.goal.radius == 0.05
    assert problem.planner == PlannerConfig(
        algorithm="dprm", connection="fixed", tau=0.75, samples=500, eta=0.25, cost_threshold=1.5,
        k0=3.0, seed=7, sampler="halton", collision_resolution=0.01)
    assert problem.collision_resolution == 0.01


def test_loaded_arrays_are_read_only_floats(tmp_path):
    problem = load_problem(write(tmp_path, FULL))
    arrays = [problem.start, problem.bounds.lower, problem.goal.center,
              problem.workspace.obstacles[0].lower, problem.workspace.obstacles[1].vertices]
    for arr in arrays:
        assert arr.dtype == float and not arr.flags.writeable
    assert isinstance(problem.planner.samples, int) and isinstance(problem.planner.tau, float)


def test_defaults_are_zero_drift_identity_weight_planner_defaults_and_the_file_stem(tmp_path):
    problem = load_problem(write(tmp_path, MINIMAL, "my-maze_v2.yaml"))
    assert problem.name == "my-maze_v2"
    assert np.array_equal(problem.system.c, np.zeros(4))
    assert np.array_equal(problem.system.R, np.eye(2))
    assert problem.planner == PlannerConfig()
    assert problem.workspace.obstacles == ()
    assert problem.collision_resolution == pytest.approx(np.sqrt(2) / 200)


def test_a_positive_number_for_R_means_r_times_identity(tmp_path):
    problem = load_problem(write(tmp_path, edited(MINIMAL, "system.R", 2.5)))
    assert np.array_equal(problem.system.R, 2.5 * np.eye(2))


def test_empty_obstacles_and_empty_planner_mean_none_and_defaults(tmp_path):
    text = yaml.safe_dump(MINIMAL) + "planner:\n"
    data = edited(yaml.safe_load(text), "workspace.obstacles", None)
    problem = load_problem(write(tmp_path, data))
    assert problem.workspace.obstacles == () and problem.planner == PlannerConfig()


def test_the_double_integrator_preset_loads(tmp_path):
    data = edited(MINIMAL, "system", {"preset": "double_integrator", "dim": 2, "r": 0.5})
    problem = load_problem(write(tmp_path, data))
    assert problem.system.n == 4 and problem.system.double_integrator_dim == 2
    assert np.array_equal(problem.system.R, 0.5 * np.eye(2))


def test_the_clohessy_wiltshire_preset_loads_in_3d_with_a_sphere_obstacle(tmp_path):
    data = {
        "system": {"preset": "clohessy_wiltshire", "mean_motion": 0.5, "dim": 3},
        "state_bounds": {"lower": [-1] * 6, "upper": [1] * 6},
        "workspace": {"position_indices": [0, 1, 2], "obstacles": [
            {"sphere": {"center": [0, 0, 0], "radius": 0.2}},
            {"box": [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]},
        ]},
        "start": [-0.8, 0, 0, 0, 0, 0],
        "goal": {"lower": [0.7, -0.1, -0.1, -0.1, -0.1, -0.1], "upper": [0.9, 0.1, 0.1, 0, 0, 0]},
    }
    problem = load_problem(write(tmp_path, data))
    assert problem.system.n == 6 and problem.system.A[3, 0] == pytest.approx(3 * 0.25)
    ball, box = problem.workspace.obstacles
    assert isinstance(ball, Ball) and ball.dim == 3 and isinstance(box, Box) and box.dim == 3
    assert isinstance(problem.goal, BoxGoal)
    assert np.array_equal(problem.goal.upper, [0.9, 0.1, 0.1, 0, 0, 0])


def test_the_quadrotor_preset_loads(tmp_path):
    data = {
        "system": {"preset": "quadrotor", "mass": 0.5},
        "state_bounds": {"lower": [-1] * 10, "upper": [1] * 10},
        "workspace": {"position_indices": [0, 1, 2]},
        "start": [0] * 10,
        "goal": {"center": [0.5, 0.5, 0.5] + [0] * 7, "radius": 0.1},
    }
    problem = load_problem(write(tmp_path, data))
    assert problem.system.n == 10 and problem.system.B[5, 0] == pytest.approx(2.0)


def test_problem_from_dict_uses_the_given_source_and_name_or_calls_it_problem():
    assert problem_from_dict(copy.deepcopy(MINIMAL)).name == "problem"
    assert problem_from_dict(MINIMAL, default_name="fallback").name == "fallback"
    assert problem_from_dict(FULL, default_name="fallback").name == "di2d-maze"
    with pytest.raises(DfmtError) as info:
        problem_from_dict(edited(MINIMAL, "start", [0.1, 0.1]), source="mem.yaml")
    assert info.value.source == "mem.yaml" and info.value.field == "start"
    with pytest.raises(DfmtError) as info:
        problem_from_dict(["not", "a", "mapping"])
    assert info.value.source is None and "top level must be a mapping" in info.value.message


# ---- the file ----------------------------------------------------------------------------------

def test_a_missing_file_is_reported_with_its_path(tmp_path):
    path = tmp_path / "absent.yaml"
    with pytest.raises(DfmtError) as info:
        load_problem(path)
    assert info.value.source == str(path) and "no such file" in str(info.value)


def test_a_directory_is_not_a_problem_file(tmp_path):
    with pytest.raises(DfmtError, match="is a directory") as info:
        load_problem(tmp_path)
    assert info.value.source == str(tmp_path)


@pytest.mark.parametrize(("error", "phrase"), [
    (PermissionError(13, "Permission denied"), "cannot read the file (permission denied)"),
    (OSError(5, "Input/output error"), "cannot read the file (Input/output error)"),
])
def test_an_unreadable_file_is_reported(tmp_path, monkeypatch, error, phrase):
    # Simulated, because permissions do not stop root (the tests may run as root in CI).
    path = write(tmp_path, MINIMAL)

    def refuse(*args: object, **kwargs: object) -> int:
        raise error

    monkeypatch.setattr(problem_yaml.os, "open", refuse)
    with pytest.raises(DfmtError) as info:
        load_problem(path)
    assert_error(info.value, None, phrase)


def test_non_utf8_bytes_are_reported(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(DfmtError, match="not UTF-8"):
        load_problem(path)


@pytest.mark.parametrize("text", ["", "\n# only a comment\n", "---\n"])
def test_an_empty_file_is_reported(tmp_path, text):
    assert_error(load_error(tmp_path, text), None, "the file is empty")


@pytest.mark.parametrize(("text", "kind"), [("- 1\n- 2\n", "a list"), ("42\n", "42"),
                                             ("just text\n", "the string")])
def test_the_top_level_must_be_a_mapping(tmp_path, text, kind):
    err = load_error(tmp_path, text)
    assert_error(err, None, "the top level must be a mapping")
    assert kind in err.message


def test_a_yaml_syntax_error_reports_line_and_column(tmp_path):
    err = load_error(tmp_path, "name: x\nsystem:\n  A: [[0, 1], [0, 0]\n  B: [[0], [1]]\n")
    assert_error(err, None, "invalid YAML at line 4, column")
    err = load_error(tmp_path, "name: x\n  bad: indent\n")
    assert_error(err, None, "at line 2, column 6")


def test_a_python_object_tag_is_rejected_and_nothing_executes(tmp_path, monkeypatch):
    marker = tmp_path / "pwned"
    calls: list[object] = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args) or 0)
    text = (f"name: !!python/object/apply:os.system ['touch {marker}']\n"
            + yaml.safe_dump(MINIMAL))
    err = load_error(tmp_path, text)
    assert_error(err, None, "invalid YAML at line 1, column 7: the tag "
                            "'!!python/object/apply:os.system' is not allowed")
    assert not marker.exists() and calls == []


def test_a_yaml_alias_to_a_python_name_tag_is_rejected(tmp_path):
    err = load_error(tmp_path, "name: !!python/name:os.getcwd ''\n" + yaml.safe_dump(MINIMAL))
    assert_error(err, None, "not allowed")


# ---- unknown and missing keys ------------------------------------------------------------------

@pytest.mark.parametrize(
    ("path", "field", "suggestion"),
    [
        ("nmae", "nmae", "name"),
        ("system.RR", "system.RR", "R"),
        ("state_bounds.lowr", "state_bounds.lowr", "lower"),
        ("workspace.obstacle", "workspace.obstacle", "obstacles"),
        ("goal.raduis", "goal.raduis", "radius"),
        ("planner.sampels", "planner.sampels", "samples"),
    ],
)
def test_an_unknown_key_is_named_with_the_closest_valid_key(tmp_path, path, field, suggestion):
    err = load_error(tmp_path, edited(FULL, path, 1))
    assert_error(err, field, f"is an unknown key; did you mean '{suggestion}'?")


def test_unknown_keys_in_an_obstacle_and_a_circle_are_named(tmp_path):
    err = load_error(tmp_path, edited(FULL, "workspace.obstacles[0]", {"bx": [0, 0, 1, 1]}))
    assert_error(err, "workspace.obstacles[0].bx", "did you mean 'box'?")
    circle = {"circle": {"centre": [0.5, 0.5], "radius": 0.1}}
    err = load_error(tmp_path, edited(FULL, "workspace.obstacles[2]", circle))
    assert_error(err, "workspace.obstacles[2].circle.centre", "did you mean 'center'?")


def test_an_unknown_key_without_a_close_match_lists_the_allowed_ones(tmp_path):
    err = load_error(tmp_path, edited(FULL, "zzz", 1))
    assert_error(err, "zzz", "is an unknown key (allowed here: name, system,")


@pytest.mark.parametrize("path", ["system", "state_bounds", "workspace", "start", "goal",
                                  "workspace.position_indices", "state_bounds.upper",
                                  "system.B", "goal.radius"])
def test_a_missing_required_key_is_named(tmp_path, path):
    assert_error(load_error(tmp_path, edited(FULL, path, DELETE)), path, "is missing")


@pytest.mark.parametrize("path", ["system", "state_bounds", "workspace", "goal", "planner",
                                  "workspace.obstacles[0]", "workspace.obstacles[2].circle"])
def test_a_section_that_is_not_a_mapping_is_named(tmp_path, path):
    assert_error(load_error(tmp_path, edited(FULL, path, [1, 2])), path, "must be a mapping")


# ---- numbers -----------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("path", "value", "field", "phrase"),
    [
        ("start", [0.1, True, 0, 0], "start[1]", "must be a number, got the boolean true"),
        ("start", [0.1, "0.1", 0, 0], "start[1]", "write numbers without quotes"),
        ("start", [0.1, [0.1], 0, 0], "start[1]", "must be a number, got a list"),
        ("start", [0.1, None, 0, 0], "start[1]", "got null"),
        ("start", 0.1, "start", "must be a list of 4 numbers, got 0.1"),
        ("goal.center", [0.9, 0.9, float("nan"), 0], "goal.center[2]", "finite"),
        ("state_bounds.upper", [1, 1, float("inf"), 1], "state_bounds.upper[2]", "finite"),
        ("goal.radius", "1e-3", "goal.radius", "write 1.0e-3"),
        ("goal.radius", False, "goal.radius", "got the boolean false"),
        ("system.A", [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, True], [0, 0, 0, 0]],
         "system.A[2][3]", "must be a number"),
        ("system.A", "zero", "system.A", "must be a matrix"),
        ("system.A", [[0, 0, 1, 0], [0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], "system.A[1]",
         "must be rectangular"),
        ("system.c", [0, 0, 0, "x"], "system.c[3]", "must be a number"),
        ("system.R", True, "system.R", "must be a matrix"),
        ("planner.tau", "fast", "planner.tau", "must be a number, got the string 'fast'"),
        ("planner.eta", float("inf"), "planner.eta", "finite"),
    ],
)
def test_numbers_reject_booleans_strings_wrong_shapes_and_non_finite_values(
        tmp_path, path, value, field, phrase):
    assert_error(load_error(tmp_path, edited(FULL, path, value)), field, phrase)


def test_yaml_yes_and_dot_nan_are_not_numbers(tmp_path):
    text = yaml.safe_dump(edited(FULL, "start", DELETE)) + "start: [0.1, yes, 0, 0]\n"
    assert_error(load_error(tmp_path, text), "start[1]", "the boolean true")
    text = yaml.safe_dump(edited(FULL, "goal", DELETE)) + "goal: {center: [.nan, 0.9, 0, 0], " \
        "radius: 0.1}\n"
    assert_error(load_error(tmp_path, text), "goal.center[0]", "finite number, got nan")


@pytest.mark.parametrize(
    ("path", "value", "phrase"),
    [
        ("planner.samples", 2000.0, "must be an integer, got 2000.0"),
        ("planner.samples", True, "must be an integer, got the boolean true"),
        ("planner.samples", 1, "must be at least 2, got 1"),
        ("planner.seed", -1, "must be at least 0, got -1"),
        ("planner.seed", 0.5, "must be an integer"),
    ],
)
def test_counts_and_seeds_must_be_integers_in_range(tmp_path, path, value, phrase):
    assert_error(load_error(tmp_path, edited(FULL, path, value)), path, phrase)


# ---- dimensions and bounds ---------------------------------------------------------------------

@pytest.mark.parametrize("path", ["state_bounds.lower", "state_bounds.upper", "start",
                                  "goal.center"])
def test_a_state_vector_with_the_wrong_length_names_the_field(tmp_path, path):
    err = load_error(tmp_path, edited(FULL, path, [0.5, 0.5, 0]))
    assert_error(err, path, "has 3 entries, the system has 4 states")


def test_goal_box_corners_with_the_wrong_length_name_the_field(tmp_path):
    goal = {"lower": [0.8, 0.8, 0, 0, 0], "upper": [0.9, 0.9, 0, 0]}
    err = load_error(tmp_path, edited(FULL, "goal", goal))
    assert_error(err, "goal.lower", "has 5 entries, the system has 4 states")


def test_the_dimension_comes_from_a_preset_too(tmp_path):
    data = edited(MINIMAL, "system", {"preset": "double_integrator", "dim": 3})
    err = load_error(tmp_path, data)
    assert_error(err, "state_bounds.lower", "has 4 entries, the system has 6 states")


@pytest.mark.parametrize("upper", [[1, 1, -1, 1], [1, 1, -2, 1]])
def test_state_bounds_need_lower_below_upper_and_name_the_coordinate(tmp_path, upper):
    err = load_error(tmp_path, edited(FULL, "state_bounds.upper", upper))
    assert_error(err, "state_bounds", "coordinate 2 has lower -1")


# ---- workspace ---------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("value", "field", "phrase"),
    [
        ([], "workspace.position_indices", "has 0 entries, expected 1, 2 or 3"),
        ([0, 1, 2, 3], "workspace.position_indices", "has 4 entries, expected 1, 2 or 3"),
        ([1, 1], "workspace.position_indices", "must be distinct"),
        ([0, 4], "workspace.position_indices[1]", "is 4, outside 0 … 3"),
        ([-1, 0], "workspace.position_indices[0]", "outside 0 … 3"),
        ([0, 1.0], "workspace.position_indices[1]", "must be an integer"),
        ([0, True], "workspace.position_indices[1]", "must be an integer"),
        ("0,1", "workspace.position_indices", "must be a list"),
    ],
)
def test_position_indices_are_one_to_three_distinct_state_indices(tmp_path, value, field, phrase):
    err = load_error(tmp_path, edited(FULL, "workspace.position_indices", value))
    assert_error(err, field, phrase)


@pytest.mark.parametrize(
    ("obstacle", "field", "phrase"),
    [
        ({"box": [0, 0, 1]}, ".box", "has 3 entries, a box in a 2-D workspace needs 4"),
        ({"box": [0.2, 0.5, 0.4, 0.5]}, ".box", "must have ymin < ymax"),
        ({"box": [0.4, 0.5, 0.2, 0.6]}, ".box", "must have xmin < xmax"),
        ({"polygon": [[0, 0], [1, 0]]}, ".polygon", "has 2 vertices, a polygon needs at least 3"),
        ({"polygon": [[0, 0], [1, 0], [1]]}, ".polygon[2]", "has 1 entries, a vertex is [x, y]"),
        ({"polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}, ".polygon", "is not a simple polygon"),
        ({"circle": {"center": [0.5, 0.5, 0], "radius": 0.1}}, ".circle.center",
         "has 3 entries, the workspace has 2 position coordinates"),
        ({"circle": {"center": [0.5, 0.5], "radius": 0}}, ".circle.radius", "must be positive"),
        ({"sphere": {"center": [0.5, 0.5], "radius": -1}}, ".sphere.radius", "must be positive"),
        ({"circle": {"center": [0.5, 0.5]}}, ".circle.radius", "is missing"),
        ({"box": [0, 0, 0.1, 0.1], "circle": {"center": [0.5, 0.5], "radius": 0.1}}, "",
         "exactly one shape key (box, polygon, circle or sphere), got box and circle"),
        ({}, "", "exactly one shape key (box, polygon, circle or sphere), got none"),
    ],
)
def test_obstacles_are_validated_shape_by_shape(tmp_path, obstacle, field, phrase):
    err = load_error(tmp_path, edited(FULL, "workspace.obstacles[1]", obstacle))
    assert_error(err, "workspace.obstacles[1]" + field, phrase)


@pytest.mark.parametrize("vertices", [[[0.7, 0.1], [0.9, 0.1], [0.7, 0.1]],
                                      [[0, 0], [0.5, 0], [1, 0]],
                                      [[0, 0], [1, 0], [1, 0], [0, 0]]])
def test_polygons_with_collinear_or_repeated_vertices_have_zero_area(tmp_path, vertices):
    err = load_error(tmp_path, edited(FULL, "workspace.obstacles[1]", {"polygon": vertices}))
    assert_error(err, "workspace.obstacles[1].polygon", "has zero area")


def test_polygons_are_only_allowed_in_a_planar_workspace(tmp_path):
    data = edited(FULL, "system", {"preset": "double_integrator", "dim": 3})
    data.update(state_bounds={"lower": [0, 0, 0, -1, -1, -1], "upper": [1] * 6},
                start=[0.1] * 3 + [0] * 3, goal={"center": [0.9] * 3 + [0] * 3, "radius": 0.1})
    data["workspace"] = {"position_indices": [0, 1, 2],
                         "obstacles": [{"polygon": [[0, 0], [1, 0], [0, 1]]}]}
    err = load_error(tmp_path, data)
    assert_error(err, "workspace.obstacles[0].polygon", "only allowed in a 2-D workspace")


def test_obstacles_must_be_a_list(tmp_path):
    err = load_error(tmp_path, edited(FULL, "workspace.obstacles", {"box": [0, 0, 1, 1]}))
    assert_error(err, "workspace.obstacles", "must be a list of obstacles")


# ---- start and goal ----------------------------------------------------------------------------

def test_a_start_outside_the_state_bounds_names_the_coordinate(tmp_path):
    err = load_error(tmp_path, edited(FULL, "start", [0.1, 0.1, 0, 1.5]))
    assert_error(err, "start", "lies outside state_bounds: coordinate 3 is 1.5, not in [-1, 1]")


def test_a_start_on_the_state_bounds_is_allowed(tmp_path):
    assert np.array_equal(load_problem(write(tmp_path, edited(FULL, "start", [0, 0, 1, -1])))
                          .start, [0, 0, 1, -1])


@pytest.mark.parametrize(("position", "index"), [([0.3, 0.32], 0), ([0.6, 0.35], 0),
                                                 ([0.8, 0.15], 1), ([0.54, 0.8], 2)])
def test_a_start_inside_or_touching_an_obstacle_names_the_obstacle(tmp_path, position, index):
    err = load_error(tmp_path, edited(FULL, "start", [*position, 0, 0]))
    assert_error(err, "start", f"lies in collision: its position touches or is inside obstacle "
                               f"workspace.obstacles[{index}]")


@pytest.mark.parametrize(("radius", "phrase"), [(0, "must be positive, got 0"),
                                                (-0.1, "must be positive")])
def test_a_goal_radius_must_be_positive(tmp_path, radius, phrase):
    assert_error(load_error(tmp_path, edited(FULL, "goal.radius", radius)), "goal.radius", phrase)


def test_a_ball_goal_centre_must_lie_in_the_state_bounds(tmp_path):
    err = load_error(tmp_path, edited(FULL, "goal.center", [1.2, 0.9, 0, 0]))
    assert_error(err, "goal.center", "lies outside state_bounds: coordinate 0 is 1.2")


def test_a_goal_box_needs_lower_at_most_upper(tmp_path):
    goal = {"lower": [0.8, 0.8, 0.1, 0], "upper": [0.9, 0.9, 0, 0]}
    err = load_error(tmp_path, edited(FULL, "goal", goal))
    assert_error(err, "goal", "coordinate 2 has lower 0.1 > upper 0")


def test_a_goal_box_must_lie_inside_the_state_bounds(tmp_path):
    goal = {"lower": [0.8, 0.8, 0, 0], "upper": [1.1, 0.9, 0, 0]}
    err = load_error(tmp_path, edited(FULL, "goal", goal))
    assert_error(err, "goal.upper", "lies outside state_bounds: coordinate 0 is 1.1")


@pytest.mark.parametrize("goal", [{"center": [0.9, 0.9, 0, 0], "lower": [0, 0, 0, 0]}, {}])
def test_a_goal_is_either_a_ball_or_a_box(tmp_path, goal):
    assert_error(load_error(tmp_path, edited(FULL, "goal", goal)), "goal",
                 "the ball form {center, radius} and the box form {lower, upper}")


@pytest.mark.parametrize("goal", [
    {"center": [0.5, 0.5, 0, 0], "radius": 0.05},
    {"lower": [0.45, 0.45, 0, 0], "upper": [0.55, 0.55, 0.1, 0.1]},
])
def test_a_goal_entirely_inside_obstacles_is_rejected(tmp_path, goal):
    data = edited(FULL, "goal", goal)
    data["workspace"]["obstacles"].append({"box": [0.4, 0.4, 0.6, 0.6]})
    assert_error(load_error(tmp_path, data), "goal", "lies entirely inside obstacles")


def test_a_goal_whose_centre_is_covered_but_part_is_free_is_accepted(tmp_path):
    data = edited(FULL, "goal", {"center": [0.5, 0.5, 0, 0], "radius": 0.2})
    data["workspace"]["obstacles"].append({"circle": {"center": [0.5, 0.5], "radius": 0.1}})
    assert isinstance(load_problem(write(tmp_path, data)).goal, BallGoal)


def test_a_goal_ball_sticking_out_of_the_bounds_is_judged_on_its_inside_part(tmp_path):
    # The centre sits on the boundary x = 1 in a box; only points with x ≤ 1 count, and they
    # are all covered, so the free half outside the state space does not rescue it.
    data = edited(FULL, "goal", {"center": [1.0, 0.5, 0, 0], "radius": 0.05})
    data["workspace"]["obstacles"].append({"box": [0.9, 0.4, 1.2, 0.6]})
    assert_error(load_error(tmp_path, data), "goal", "lies entirely inside obstacles")


# ---- planner -----------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("key", "value", "phrase"),
    [
        ("algorithm", "dfmtt", "must be one of dfmt, dprm, bdfmt, got the string 'dfmtt'; did "
                               "you mean 'dfmt'?"),
        ("algorithm", 1, "must be one of dfmt, dprm, bdfmt, got 1"),
        ("termination", "frist", "must be one of best, first, got the string 'frist'; did you "
                                 "mean 'first'?"),
        ("connection", "optimum", "did you mean 'optimal'?"),
        ("sampler", "Halton", "did you mean 'halton'?"),
        ("tau", 0, "must be positive, got 0"),
        ("eta", -0.1, "must be at least 0, got -0.1"),
        ("cost_threshold", "theorm", "must be null, 'theorem' or a positive number, got the "
                                     "string 'theorm'; did you mean 'theorem'?"),
        ("cost_threshold", -1.0, "must be positive"),
        ("cost_threshold", [1], "must be null, 'theorem' or a positive number, got a list"),
        ("cost_threshold", "1.5", "must be null, 'theorem' or a positive number, got the string"),
        ("cost_threshold", "default", "must be null, 'theorem' or a positive number"),
        ("k0", 0, "must be positive"),
        ("collision_resolution", -0.01, "must be positive"),
    ],
)
def test_planner_settings_are_checked(tmp_path, key, value, phrase):
    err = load_error(tmp_path, edited(FULL, f"planner.{key}", value))
    assert_error(err, f"planner.{key}", phrase)


@pytest.mark.parametrize(("threshold", "k0", "resolution"),
                         [(None, None, None), ("theorem", 2, 1), (0.3, 1.5, 0.02)])
def test_cost_threshold_k0_and_resolution_accept_null_and_their_other_forms(
        tmp_path, threshold, k0, resolution):
    data = edited(FULL, "planner", {"cost_threshold": threshold, "k0": k0,
                                    "collision_resolution": resolution, "eta": 0})
    planner = load_problem(write(tmp_path, data)).planner
    assert (planner.cost_threshold, planner.k0, planner.collision_resolution) == (
        threshold, k0, resolution)
    assert planner.eta == 0


def test_the_cost_threshold_is_still_read_under_its_old_name_radius(tmp_path):
    data = edited(FULL, "planner", {"radius": 0.7})
    assert load_problem(write(tmp_path, data)).planner.cost_threshold == 0.7
    err = load_error(tmp_path, edited(FULL, "planner", {"radius": -2.0}))
    assert_error(err, "planner.radius", "must be positive")
    both = edited(FULL, "planner", {"radius": 0.7, "cost_threshold": 0.8})
    assert_error(load_error(tmp_path, both), "planner.cost_threshold", "given twice")


# ---- name --------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["my maze", ".hidden", "a/b", "..", "", "x" * 101, "ümlaut"])
def test_a_name_must_be_usable_as_a_directory_name(tmp_path, name):
    assert_error(load_error(tmp_path, edited(FULL, "name", name)), "name",
                 "is not usable as a directory name")


def test_a_name_must_be_a_string(tmp_path):
    assert_error(load_error(tmp_path, edited(FULL, "name", 12)), "name", "must be a string")


def test_dotted_names_are_fine(tmp_path):
    assert load_problem(write(tmp_path, edited(FULL, "name", "maze.v1_2-b"))).name == "maze.v1_2-b"


def test_a_file_stem_that_is_not_a_valid_name_asks_for_a_name(tmp_path):
    path = write(tmp_path, MINIMAL, "my maze.yaml")
    with pytest.raises(DfmtError) as info:
        load_problem(path)
    assert_error(info.value, "name", "add a 'name:' line")


# ---- system errors are located under `system` ---------------------------------------------------

@pytest.mark.parametrize(
    ("system", "field", "phrase"),
    [
        ({"A": DI2_A, "B": DI2_B, "R": [[1, 0], [0, -1]]}, "system.R", "positive definite"),
        ({"A": DI2_A, "B": DI2_B, "R": -2}, "system.R", "must be positive"),
        ({"A": DI2_A, "B": DI2_B, "c": [0, 0, 0]}, "system.c", "has 3 entries, the system has 4"),
        ({"A": DI2_A, "B": [[0], [0], [1], [0]]}, "system.B", "controllable"),
        ({"A": [[0, 1], [0, 0], [0, 0]], "B": DI2_B}, "system.A", "square"),
        ({"preset": "double_integrater"}, "system.preset", "did you mean 'double_integrator'?"),
        ({"preset": ["double_integrator"]}, "system.preset", "must be a preset name"),
        ({"preset": "double_integrator", "dimm": 2}, "system.dimm", "did you mean 'dim'?"),
        ({"preset": "double_integrator", "dim": 4}, "system.dim", "must be 1, 2 or 3"),
        ({"preset": "double_integrator", "dim": True}, "system.dim", "got the boolean true"),
        ({"preset": "double_integrator", "r": "big"}, "system.r", "must be a number"),
        ({"preset": "double_integrator", "r": -1}, "system.r", "positive definite"),
        ({"preset": "clohessy_wiltshire", "mean_motion": 0, "dim": 2}, "system.mean_motion",
         "must be positive"),
    ],
)
def test_system_errors_are_located_under_system(tmp_path, system, field, phrase):
    assert_error(load_error(tmp_path, edited(MINIMAL, "system", system)), field, phrase)


def test_a_single_input_B_may_be_a_flat_list(tmp_path):
    data = edited(MINIMAL, "system", {"A": [[0, 1], [0, 0]], "B": [0, 1]})
    data.update(state_bounds={"lower": [0, -1], "upper": [1, 1]}, start=[0.1, 0],
                goal={"center": [0.9, 0], "radius": 0.1})
    data["workspace"] = {"position_indices": [0, 1]}
    assert load_problem(write(tmp_path, data)).system.B.shape == (2, 1)


def test_error_text_reads_file_field_predicate(tmp_path):
    err = load_error(tmp_path, edited(FULL, "goal.center", [0.9, 0.9, 0]))
    assert str(err) == f"{err.source}: goal.center has 3 entries, the system has 4 states"
