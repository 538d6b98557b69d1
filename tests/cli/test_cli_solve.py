"""`dfmt solve` end to end: the JSON is a verifiable, exactly feasible trajectory."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dfmt_cli import fixed_time_cost, tau_star
from dfmt_cli.cli import app
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.verify import verify_document as verify_trajectory_document

from ..oracles import check_plan

runner = CliRunner()
PROBLEMS = sorted(Path("problems").glob("*.yaml"))


def run(*args: str) -> object:
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def solve_json(tmp_path: Path, problem: Path, *extra: str) -> dict:
    out = tmp_path / "out"
    res = run("solve", problem, "--out", out, *extra)
    assert res.exit_code == 0, res.output
    return json.loads((out / "trajectory.json").read_text())


def check_trajectory(doc: dict, problem_path: Path) -> None:
    """Everything a user would verify before executing the trajectory: first the independent
    oracle (goal, dynamics, bounds, obstacles, cost), then that each segment is the steering
    core's optimal connection under the reported threshold and the samples are fine enough."""
    check_plan(doc, problem_path)
    problem = load_problem(problem_path)
    assert verify_trajectory_document(doc).ok, "dfmt verify disagrees with the oracle"
    s = problem.system
    assert doc["reason"] is None
    wp = np.array(doc["waypoints"])
    seg_tau = np.array([g["tau"] for g in doc["segments"]])
    seg_cost = np.array([g["cost"] for g in doc["segments"]])
    c_fixed = fixed_time_cost(s, wp[:-1], wp[1:], seg_tau)
    assert np.allclose(c_fixed, seg_cost, rtol=1e-9)
    planner = doc["problem"]["planner"]
    if planner["connection"] == "optimal":
        _, c_star = tau_star(s, wp[:-1], wp[1:], doc["cost_threshold"]["value"])
        assert np.all(seg_cost <= c_star * (1 + 1e-9) + 1e-12)
    else:
        assert np.allclose(seg_tau, planner["tau"])
    assert doc["control_energy"] == pytest.approx(doc["cost"] - doc["duration"], abs=1e-9)
    assert np.all(seg_cost < doc["cost_threshold"]["value"])
    assert doc["verification"]["collision_free"]
    t = np.array(doc["trajectory"]["t"])
    assert t[0] == 0 and t[-1] == pytest.approx(doc["duration"])
    assert np.diff(t).max() <= 0.01 * doc["duration"] * (1 + 1e-9)
    assert list(doc["trajectory"]) == ["t", *s.state_names, *s.control_names]
    assert all(len(column) == t.size for column in doc["trajectory"].values())


# Its control bounds reject most Near edges, so it plans with its own N (4000), not 1000.
OWN_SAMPLES = {"maze_di_limited"}


@pytest.mark.parametrize("problem", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_every_shipped_problem_solves_with_a_verifiable_trajectory(tmp_path, problem):
    N = load_problem(problem).planner.samples if problem.stem in OWN_SAMPLES else 1000
    doc = solve_json(tmp_path, problem, "--samples", str(N), "--no-plot")
    check_trajectory(doc, problem)
    counts = doc["counts"]
    # every path edge was checked; the tree holds the path; N samples plus the start (and the
    # goal's centre, when it is free)
    assert counts["collision_checks"] >= len(doc["segments"])
    assert counts["tree_size"] >= len(doc["waypoints"])
    assert counts["samples"] == N and counts["nodes"] in (N + 1, N + 2)


@pytest.mark.parametrize("extra", [["--algorithm", "dprm"], ["--connection", "fixed"],
                                   ["--algorithm", "dprm", "--connection", "fixed"],
                                   ["--sampler", "halton"], ["--radius", "2.0"]],
                         ids=["dprm", "dfmt-fixed", "dprm-fixed", "halton", "explicit-radius"])
def test_variants_from_the_command_line(tmp_path, extra):
    doc = solve_json(tmp_path, Path("problems/maze_di.yaml"), "--samples", "1500", "--no-plot",
                     *extra)
    check_trajectory(doc, Path("problems/maze_di.yaml"))
    threshold = doc["cost_threshold"]
    if "--radius" in extra:
        assert doc["problem"]["planner"]["cost_threshold"] == 2.0
        assert threshold["value"] == 2.0 and threshold["mode"] == "explicit"
    else:
        assert doc["problem"]["planner"]["cost_threshold"] is None
        assert threshold["mode"] == "calibrated"


def test_theorem_threshold_from_the_command_line(tmp_path):
    doc = solve_json(tmp_path, Path("problems/maze_di.yaml"), "--samples", "300", "--no-plot",
                     "--radius", "theorem")
    assert doc["cost_threshold"]["mode"] == "theorem"
    assert doc["cost_threshold"]["details"]["C_mu"] == pytest.approx(np.pi ** 2 / 24, rel=1e-6)
    check_trajectory(doc, Path("problems/maze_di.yaml"))


def test_outputs_go_to_outputs_problem_name_and_are_never_silently_overwritten(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    problem = Path(__file__).resolve().parents[2] / "problems" / "maze_di.yaml"
    first = run("solve", problem, "--samples", "500")
    assert first.exit_code == 0, first.output
    out = tmp_path / "outputs" / "maze_di"
    check_plan(json.loads((out / "trajectory.json").read_text()), problem)
    png = (out / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    before = (out / "trajectory.json").read_text()
    again = run("solve", problem, "--samples", "600")
    assert again.exit_code == 2 and "already exist" in again.output and "--force" in again.output
    assert (out / "trajectory.json").read_text() == before
    forced = run("solve", problem, "--samples", "600", "--force")
    assert forced.exit_code == 0
    assert json.loads((out / "trajectory.json").read_text())["problem"]["planner"]["samples"] == 600
    assert not list(out.glob(".*.tmp"))  # no temporary files left behind


@pytest.mark.parametrize(("yaml_text", "words"), [
    (None, "no such file"),
    ("name: x\nsystem: [1, 2\n", "invalid YAML at line"),
    ("name: x\nsystem: {preset: double_integrator, dim: 2}\n"
     "state_bounds: {lower: [0,0,-1,-1], upper: [1,1,1,1]}\n"
     "workspace: {position_indices: [0, 1], obstacles: [{box: [0, 0, 0.5, 0.5]}]}\n"
     "start: [0.1, 0.1, 0, 0]\ngoal: {center: [0.9, 0.9, 0, 0], radius: 0.05}\n",
     "start"),
])
def test_bad_input_is_one_readable_line_and_exit_code_2(tmp_path, yaml_text, words):
    path = tmp_path / "p.yaml"
    if yaml_text is not None:
        path.write_text(yaml_text)
    res = runner.invoke(app, ["solve", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert words in res.output and "Traceback" not in res.output
    assert str(path) in res.output


def test_bad_command_line_values_are_rejected_like_bad_file_values(tmp_path):
    for args, words in ((["--samples", "1"], "samples"), (["--algorithm", "rrt"], "algorithm"),
                        (["--radius", "-3"], "--radius"), (["--tau", "0"], "--tau")):
        res = runner.invoke(app, ["solve", "problems/maze_di.yaml", "--out",
                                  str(tmp_path / "o"), *args])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output


def test_obstacle_free_cost_is_never_below_the_exact_optimum_and_within_5_percent(tmp_path):
    path = Path("problems/free_di2.yaml")
    problem = load_problem(path)
    _, exact = tau_star(problem.system, problem.start[None], problem.goal.representative[None])
    doc = solve_json(tmp_path, path, "--samples", "2000", "--no-plot")
    assert doc["problem"]["planner"]["algorithm"] == "dprm"
    assert doc["problem"]["planner"]["connection"] == "optimal"
    assert exact[0] * (1 - 1e-12) <= doc["cost"] <= 1.05 * exact[0]


def test_maze_cost_falls_with_n_and_dfmt_never_beats_dprm_on_the_same_samples(tmp_path):
    path = Path("problems/maze_di.yaml")
    medians = []
    for n in (300, 1000, 3000):
        costs = []
        for seed in range(5):
            fmt = solve_json(tmp_path / f"f{n}-{seed}", path, "--samples", str(n), "--seed",
                             str(seed), "--no-plot")
            prm = solve_json(tmp_path / f"p{n}-{seed}", path, "--samples", str(n), "--seed",
                             str(seed), "--no-plot", "--algorithm", "dprm")
            assert fmt["cost_threshold"]["value"] == prm["cost_threshold"]["value"]
            check_plan(fmt, path)
            check_plan(prm, path)
            assert fmt["cost"] >= prm["cost"] * (1 - 1e-12)
            costs.append(fmt["cost"])
        medians.append(float(np.median(costs)))
    assert medians[0] > medians[1] > medians[2]


WALLED = """\
name: walled
system: {preset: double_integrator, dim: 2}
state_bounds: {lower: [0, 0, -1, -1], upper: [1, 1, 1, 1]}
workspace:
  position_indices: [0, 1]
  obstacles:            # with the state bounds, these close off the goal's corner
    - box: [0.7, 0.7, 1.0, 0.75]
    - box: [0.7, 0.7, 0.75, 1.0]
start: [0.1, 0.1, 0, 0]
goal: {center: [0.9, 0.9, 0, 0], radius: 0.05}
"""


@pytest.mark.parametrize("algorithm", ["dfmt", "bdfmt"])
@pytest.mark.parametrize(("case", "start"), [
    ("walled-off goal", "[0.1, 0.1, 0, 0]"),
    # on the lower x bound moving outwards at the lowest speed: every edge leaves M at once
    ("start leaving the state bounds", "[0.0, 0.5, -1.0, 0]"),
])
def test_a_problem_without_a_path_fails_with_exit_1_a_reason_and_no_cost(tmp_path, case, start,
                                                                          algorithm):
    problem = tmp_path / "p.yaml"
    problem.write_text(WALLED.replace("start: [0.1, 0.1, 0, 0]", f"start: {start}"))
    out = tmp_path / "out"
    res = run("solve", problem, "--out", out, "--samples", "600", "--algorithm", algorithm)
    assert res.exit_code == 1, res.output
    assert "failed" in res.output and "Traceback" not in res.output
    doc = json.loads((out / "trajectory.json").read_text())
    assert doc["status"] == "failed" and isinstance(doc["reason"], str) and doc["reason"]
    assert doc.get("cost") is None and doc.get("duration") is None
    assert doc["waypoints"] == [] and doc["segments"] == [] and "verification" not in doc
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "trajectory.json"]
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if algorithm == "bdfmt":
        assert "trees met" in doc["reason"]
        # the backward tree grew from the goal region even where the forward one could not start
        assert doc["counts"]["tree_size"] > 1
    elif case.startswith("start"):
        assert doc["counts"]["tree_size"] == 1  # not a single edge from the start was feasible
    else:
        # the tree grew, yet nothing it reached lies in (or beyond) the walls' corner
        assert doc["counts"]["tree_size"] > 100
