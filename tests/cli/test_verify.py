"""`dfmt verify`: a trajectory.json re-checked on its own. A good file passes; every kind of
tampering a file can suffer is caught with one line naming what is wrong; an unreadable file
is exit code 2. The checker shares no code with the planner."""

from __future__ import annotations

import ast
import copy
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dfmt_cli.cli import app

from ..oracles import sampled

runner = CliRunner()


def verify(doc: dict, tmp_path: Path, name: str = "t.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return runner.invoke(app, ["verify", str(path)], catch_exceptions=False)


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> dict[str, dict]:
    """Solved files of a nilpotent (maze) and an unstable (saddle, with a polygon) system."""
    out = {}
    for name in ("maze_di", "unstable_saddle"):
        directory = tmp_path_factory.mktemp(name)
        res = runner.invoke(app, ["solve", f"problems/{name}.yaml", "--samples", "800",
                                  "--no-plot", "--out", str(directory)], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        out[name] = json.loads((directory / "trajectory.json").read_text())
    return out


@pytest.mark.parametrize("name", ["maze_di", "unstable_saddle"])
def test_an_untouched_file_passes_every_check(solved, tmp_path, name):
    res = verify(solved[name], tmp_path)
    assert res.exit_code == 0, res.output
    assert "verified" in res.output and "checks passed" in res.output
    summary = runner.invoke(app, ["verify", str(tmp_path / "t.json"), "--json"])
    record = json.loads(summary.output)
    assert record["status"] == "verified" and record["failed"] == []
    assert record["integrated_cost"] == pytest.approx(solved[name]["cost"], rel=1e-9)
    assert record["checks"] > 10 * len(solved[name]["segments"])


def _move_waypoint(doc):
    doc["waypoints"][2][0] += 0.01


def _scale_controls(doc):
    for name in doc["problem"]["control_names"]:
        doc["trajectory"][name] = [1.1 * u for u in doc["trajectory"][name]]


def _shorten_tau(doc):
    doc["segments"][1]["tau"] *= 0.9


def _obstacle_on_the_path(doc):
    t, x, _ = sampled(doc)
    mid = x[len(t) // 2, :2]
    doc["problem"]["workspace"]["obstacles"].append(
        {"box": [mid[0] - 0.01, mid[1] - 0.01, mid[0] + 0.01, mid[1] + 0.01]})


def _wrong_cost(doc):
    doc["cost"] *= 0.99


def _wrong_segment_cost(doc):
    doc["segments"][0]["cost"] += 0.01


def _tight_bounds(doc):
    _, x, _ = sampled(doc)
    i = 2  # vx: the start and goal are at rest, the path is not
    doc["problem"]["state_bounds"]["upper"][i] = 0.9 * float(np.abs(x[:, i]).max())
    doc["problem"]["state_bounds"]["lower"][i] = -0.9 * float(np.abs(x[:, i]).max())


def _tight_control_bounds(doc):
    """Bounds the returned control passes (90 % of its peak on the first channel)."""
    _, _, u = sampled(doc)
    m = u.shape[1]
    peak = float(np.abs(u[:, 0]).max())
    doc["problem"]["control_bounds"] = {"lower": [-0.9 * peak] + [-1e6] * (m - 1),
                                        "upper": [0.9 * peak] + [1e6] * (m - 1)}


def _wrong_peak(doc):
    doc["controls"]["peak_abs"][0] *= 0.97


def _moved_start(doc):
    doc["problem"]["start"][1] += 0.02


def _moved_goal(doc):
    doc["problem"]["goal"]["center"][0] -= 0.3


def _state_sample(doc):
    names = doc["problem"]["state_names"]
    doc["trajectory"][names[0]][5] += 0.01


@pytest.mark.parametrize(("tamper", "words"), [
    (_move_waypoint, "segment 1: ends"),
    (_scale_controls, "u(t) differs"),
    (_shorten_tau, "segment 1: ends"),
    (_obstacle_on_the_path, "meets problem.workspace.obstacles["),
    (_wrong_cost, "cost: the file says"),
    (_wrong_segment_cost, "segment 0: costs"),
    (_tight_bounds, "leaves the state bounds"),
    (_tight_control_bounds, "breaks the control bounds"),
    (_wrong_peak, "controls: the file says peak_abs"),
    (_moved_start, "start: the path starts at"),
    (_moved_goal, "goal: the path ends at"),
    (_state_sample, "x(t) differs"),
], ids=lambda v: v.__name__.strip("_") if callable(v) else "")
@pytest.mark.parametrize("name", ["maze_di", "unstable_saddle"])
def test_every_kind_of_tampering_is_caught_with_one_line_naming_it(solved, tmp_path, name,
                                                                    tamper, words):
    doc = copy.deepcopy(solved[name])
    tamper(doc)
    res = verify(doc, tmp_path)
    assert res.exit_code == 1, res.output
    failed = [line for line in res.output.splitlines() if line.startswith("FAILED ")]
    assert any(words in line for line in failed), res.output
    assert "Traceback" not in res.output and "checks failed" in res.output


def test_a_failed_solve_is_not_a_verified_trajectory(tmp_path):
    problem = tmp_path / "p.yaml"
    problem.write_text(Path("problems/free_di2.yaml").read_text().replace(
        "state_bounds: {lower: [0, 0, -1, -1], upper: [1, 1, 1, 1]}",
        "state_bounds: {lower: [0, 0, -0.001, -0.001], upper: [1, 1, 0.001, 0.001]}"))
    out = tmp_path / "o"
    assert runner.invoke(app, ["solve", str(problem), "--samples", "200", "--no-plot", "--out",
                               str(out)]).exit_code == 1
    res = runner.invoke(app, ["verify", str(out / "trajectory.json")])
    assert res.exit_code == 1 and "status: the file records no path" in res.output


@pytest.mark.parametrize(("edit", "words"), [
    (lambda doc: doc.pop("format"), "is not a dfmt trajectory file"),
    (lambda doc: doc["segments"][0].pop("costate"), "segments[0].costate"),
    (lambda doc: doc["problem"]["system"].update(A=[[1, 2], [3]]), "problem.system.A"),
    (lambda doc: doc["waypoints"].pop(), "segments"),
    (lambda doc: doc["problem"].update(control_bounds={"lower": [1, 1], "upper": [-1, 1]}),
     "problem.control_bounds must have lower < upper"),
    (lambda doc: doc["problem"].update(control_bounds={"lower": [-1], "upper": [1]}),
     "problem.control_bounds.lower"),
])
def test_a_file_that_is_not_a_readable_trajectory_is_exit_code_2(solved, tmp_path, edit, words):
    doc = copy.deepcopy(solved["maze_di"])
    edit(doc)
    res = verify(doc, tmp_path)
    assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output
    (tmp_path / "bad.json").write_text("{not json")
    res = runner.invoke(app, ["verify", str(tmp_path / "bad.json")])
    assert res.exit_code == 2 and "cannot be read as JSON" in res.output


def test_the_checker_imports_nothing_of_the_planner():
    """dfmt_cli/verify/ may use dfmt's error type and its own modules, and otherwise only
    the standard library, numpy, scipy and shapely."""
    modules = sorted(Path("dfmt_cli/verify").glob("*.py"))
    assert len(modules) >= 3
    own = {f".{m.stem}" for m in modules}
    for module in modules:
        imported = set()
        for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                imported.add(("." * node.level) + (node.module or ""))
            elif isinstance(node, ast.Import):
                imported.update(a.name for a in node.names)
        relative = {m for m in imported if m.startswith(".") or m.startswith("dfmt")}
        assert relative <= own | {"..errors"}, (module, relative)
        assert {m.split(".")[0] for m in imported - relative} <= {
            "__future__", "json", "math", "os", "stat", "dataclasses", "pathlib", "typing", "numpy",
            "shapely", "scipy"}, module
