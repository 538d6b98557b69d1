"""The Python API: problems built in code are validated like problem files (same messages,
lists accepted), every public name is documented with examples that run, and the README's
example works as written."""

from __future__ import annotations

import doctest
import inspect
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

import dfmt_cli as dfmt
from dfmt_cli.world.spec import problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
MAZE = yaml.safe_load((ROOT / "problems/maze_di.yaml").read_text())


def built(**changes):
    """The maze built in code, with some parts replaced."""
    parts = dict(name="maze", system=dfmt.presets.double_integrator(2),
                 bounds=dfmt.StateBounds([0, 0, -1, -1], [1, 1, 1, 1]),
                 workspace=dfmt.Workspace([0, 1], [dfmt.Box([0.0, 0.3], [0.6, 0.35])]),
                 start=[0.1, 0.1, 0, 0], goal=dfmt.BallGoal([0.9, 0.9, 0, 0], 0.05))
    parts.update(changes)
    return dfmt.Problem(**parts)


def from_file(**changes) -> str:
    """The loader's message for the maze file with top-level keys replaced."""
    with pytest.raises(dfmt.DfmtError) as info:
        problem_from_dict({**MAZE, **changes})
    return str(info.value)


def test_a_problem_in_code_accepts_lists_and_equals_the_file():
    p = built()
    assert isinstance(p.start, np.ndarray) and p.workspace.position_indices == (0, 1)
    assert p.bounds.volume == 4.0 and p.planner.samples == 2000
    assert dfmt.solve(p.with_planner(samples=300)).solved


@pytest.mark.parametrize(("changes", "file_changes"), [
    ({"start": [0.3, 0.32, 0, 0]}, {"start": [0.3, 0.32, 0, 0]}),
    ({"start": [0.3, 1.5, 0, 0]}, {"start": [0.3, 1.5, 0, 0]}),
    ({"start": [0.1, 0.1, 0]}, {"start": [0.1, 0.1, 0]}),
    ({"goal": dfmt.BallGoal([0.3, 0.32, 0, 0], 0.01)},
     {"goal": {"center": [0.3, 0.32, 0, 0], "radius": 0.01}}),
    ({"goal": dfmt.BallGoal([0.9, 1.9, 0, 0], 0.01)},
     {"goal": {"center": [0.9, 1.9, 0, 0], "radius": 0.01}}),
])
def test_start_and_goal_mistakes_read_as_the_loader_writes_them(changes, file_changes):
    with pytest.raises(dfmt.DfmtError) as info:
        built(**changes)
    message = from_file(**file_changes)
    assert str(info.value) == message
    assert str(info.value).split()[0] in ("start", "goal", "goal.center")


def test_each_part_checks_itself_with_the_files_field_names():
    cases = [
        (lambda: dfmt.StateBounds([0, 1], [1, 0]), "state_bounds must have lower < upper"),
        (lambda: dfmt.StateBounds([0, "a"], [1, 1]), "state_bounds.lower[1] must be a number"),
        (lambda: dfmt.BallGoal([0, 0], -1), "goal.radius must be positive"),
        (lambda: dfmt.BoxGoal([1, 0], [0, 0]), "goal must have lower ≤ upper"),
        (lambda: dfmt.Workspace([0, 0]), "workspace.position_indices must be distinct"),
        (lambda: dfmt.Workspace([0, 1], [dfmt.Box([0.5, 0], [0.4, 1])]),
         "workspace.obstacles[0] must have xmin < xmax"),
        (lambda: dfmt.Workspace([0, 1], [dfmt.Box([0, 0, 0], [1, 1, 1])]),
         "workspace.obstacles[0] is 3-D, but the workspace is 2-D"),
        (lambda: dfmt.Workspace([0, 1, 2], [dfmt.Polygon([[0, 0], [1, 0], [0, 1]])]),
         "only allowed in a 2-D workspace"),
        (lambda: dfmt.Workspace([0, 1], ["box"]), "must be a Box, Ball or Polygon"),
        (lambda: built(planner={"sampels": 10}), "planner.sampels is an unknown key"),
        (lambda: built(name="../x"), "name '../x' is not usable"),
        (lambda: dfmt.System([[0, 1], [0, 0]], [0, 1], state_names=["x"]),
         "state_names has 1 entries, the system has 2 states"),
        (lambda: dfmt.System([[0, 1], [0, 0]], [0, 1], state_names=["t", "v"]),
         "state_names[0] is 't'"),
        (lambda: dfmt.System([[0, 1], [0, 0]], [0, 1], state_names=["x", "u0"]),
         "control_names has 'u0', which is also a state name"),
    ]
    for make, words in cases:
        with pytest.raises(dfmt.DfmtError) as info:
            make()
        assert words in str(info.value), str(info.value)


def test_names_in_a_file_reach_the_system_and_are_checked_like_the_rest():
    p = problem_from_dict({**MAZE, "state_units": ["m", "m", "m/s", "m/s"]})
    assert p.system.state_names == ("x", "y", "vx", "vy")
    assert p.system.state_units == ("m", "m", "m/s", "m/s")
    message = from_file(control_names=["ax", "x"])
    assert "control_names has 'x', which is also a state name" in message


def documented():
    for name in dfmt.__all__:
        obj = getattr(dfmt, name)
        if not inspect.ismodule(obj) and name != "__version__":
            yield name, obj


@pytest.mark.parametrize(("name", "obj"), list(documented()), ids=[n for n, _ in documented()])
def test_every_public_name_has_a_numpydoc_docstring_whose_examples_run(name, obj,
                                                                        monkeypatch, tmp_path):
    doc = inspect.getdoc(obj) or ""
    assert re.search(r"^(Parameters|Attributes)\n-+$", doc, re.M), f"{name}: no Parameters"
    assert re.search(r"^Examples\n-+$", doc, re.M), f"{name}: no Examples"
    if callable(obj) and not inspect.isclass(obj):
        assert re.search(r"^Returns\n-+$", doc, re.M), f"{name}: no Returns"
        for p in inspect.signature(obj).parameters:
            assert re.search(rf"\b{p}\b", doc.split("Returns")[0]), f"{name}: {p} undocumented"
    monkeypatch.chdir(ROOT)
    tests = doctest.DocTestFinder(recurse=False).find(obj, name,
                                                      globs=vars(inspect.getmodule(obj)))
    assert tests and tests[0].examples
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in tests:
        runner.run(test)
    assert runner.failures == 0, f"{name}: its Examples fail"


def readme_block(marker: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(rf"<!-- {marker}:begin[^>]*-->\n```python\n(.*?)```\n<!-- {marker}:end",
                      text, re.S)
    assert block, f"README.md has no {marker} block"
    return block.group(1)


def test_the_readme_api_example_runs_as_written(tmp_path, capsys):
    os.chdir(tmp_path)
    try:
        exec(compile(readme_block("api-example"), "README.md", "exec"), {})
    finally:
        os.chdir(ROOT)
    printed = capsys.readouterr().out
    assert "start lies in collision" in printed and printed.startswith("cost ")
    assert sorted(p.name for p in (tmp_path / "outputs" / "pillar").iterdir()) == [
        "plot.png", "timeseries.png", "trajectory.json"]


def test_the_dfmt_0_1_module_paths_still_import_and_leave_the_api_alone():
    import dfmt_cli.solve  # noqa: F401  (a module path; `dfmt_cli.solve` stays the function)
    from dfmt_cli.problem_io import load_problem
    from dfmt_cli.solve import solve

    assert dfmt.solve is solve and dfmt.load_problem is load_problem and callable(dfmt.solve)
