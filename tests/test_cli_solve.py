"""`dfmt solve` end to end: the JSON is a verifiable, exactly feasible trajectory."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dfmt_cli import Connections, fixed_time_cost, sample_connections, tau_star
from dfmt_cli.cli import app
from dfmt_cli.collision import CollisionChecker
from dfmt_cli.problem_io import load_problem

runner = CliRunner()
PROBLEMS = sorted(Path("problems").glob("*.yaml"))


def run(*args: str) -> object:
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def solve_json(tmp_path: Path, problem: Path, *extra: str) -> dict:
    out = tmp_path / "out"
    res = run("solve", problem, "--out", out, *extra)
    assert res.exit_code == 0, res.output
    return json.loads((out / "trajectory.json").read_text())


def check_trajectory(doc: dict, problem_path: Path, fine: int = 10) -> None:
    """Everything a user would verify before executing the trajectory."""
    problem = load_problem(problem_path)
    s = problem.system
    assert doc["status"] == "solved" and doc["reason"] is None
    wp = np.array(doc["waypoints"])
    seg_tau = np.array([g["tau"] for g in doc["segments"]])
    seg_cost = np.array([g["cost"] for g in doc["segments"]])
    assert np.allclose(wp[0], problem.start)  # starts at the start
    assert problem.goal.contains(wp[-1])[0]  # ends in the goal region
    # each segment is the steering core's optimal connection with the reported τ and cost
    c_fixed = fixed_time_cost(s, wp[:-1], wp[1:], seg_tau)
    assert np.allclose(c_fixed, seg_cost, rtol=1e-9)
    if doc["planner"]["connection"] == "optimal":
        _, c_star = tau_star(s, wp[:-1], wp[1:], doc["planner"]["radius"])
        assert np.all(seg_cost <= c_star * (1 + 1e-9) + 1e-12)
    else:
        assert np.allclose(seg_tau, doc["planner"]["tau"])
    assert doc["cost"] == pytest.approx(seg_cost.sum(), rel=1e-12)
    assert doc["duration"] == pytest.approx(seg_tau.sum(), rel=1e-12)
    assert doc["control_energy"] == pytest.approx(doc["cost"] - doc["duration"], abs=1e-9)
    assert np.all(seg_cost < doc["planner"]["radius"])
    # the whole continuous trajectory is inside M and collision-free at 10× finer resolution
    conns = Connections(wp[:-1], wp[1:], seg_tau, seg_cost)
    res = doc["planner"]["collision_resolution"] / fine
    checker = CollisionChecker(s, problem.bounds, problem.workspace, res)
    assert checker.edges_free(conns).all()
    assert doc["verification"]["collision_free"]
    # the sampled trajectory is the closed form, at most 1 % of the duration apart
    t = np.array(doc["trajectory"]["t"])
    x = np.array(doc["trajectory"]["x"])
    u = np.array(doc["trajectory"]["u"])
    assert t[0] == 0 and t[-1] == pytest.approx(doc["duration"])
    assert np.diff(t).max() <= 0.01 * doc["duration"] * (1 + 1e-9)
    assert x.shape == (t.size, s.n) and u.shape == (t.size, s.m)
    starts = np.array([g["start_time"] for g in doc["segments"]])
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    for j in range(len(starts)):
        sel = k == j
        X, U = sample_connections(s, Connections(wp[j:j + 1], wp[j + 1:j + 2], seg_tau[j:j + 1],
                                                 seg_cost[j:j + 1]),
                                  (t[sel] - starts[j]) / seg_tau[j])
        assert np.allclose(X[0], x[sel], atol=1e-8) and np.allclose(U[0], u[sel], atol=1e-6)
    assert problem.bounds.contains(x).all() and not problem.workspace.in_collision(x).any()


@pytest.mark.parametrize("problem", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_every_shipped_problem_solves_with_a_verifiable_trajectory(tmp_path, problem):
    doc = solve_json(tmp_path, problem, "--samples", "1000", "--no-plot")
    check_trajectory(doc, problem)
    assert doc["counts"]["collision_checks"] > 0 and doc["timing"]["neighbours"] > 0


@pytest.mark.parametrize("extra", [["--algorithm", "dprm"], ["--connection", "fixed"],
                                   ["--algorithm", "dprm", "--connection", "fixed"],
                                   ["--sampler", "halton"], ["--radius", "2.0"]],
                         ids=["dprm", "dfmt-fixed", "dprm-fixed", "halton", "explicit-radius"])
def test_variants_from_the_command_line(tmp_path, extra):
    doc = solve_json(tmp_path, Path("problems/maze_di.yaml"), "--samples", "1500", "--no-plot",
                     *extra)
    check_trajectory(doc, Path("problems/maze_di.yaml"))
    planner = doc["planner"]
    if "--radius" in extra:
        assert planner["radius"] == 2.0 and planner["radius_mode"] == "explicit"
    else:
        assert planner["radius_mode"] == "calibrated"


def test_theorem_radius_from_the_command_line(tmp_path):
    doc = solve_json(tmp_path, Path("problems/maze_di.yaml"), "--samples", "300", "--no-plot",
                     "--radius", "theorem")
    assert doc["planner"]["radius_mode"] == "theorem"
    assert doc["planner"]["radius_details"]["C_mu"] > 0
    check_trajectory(doc, Path("problems/maze_di.yaml"))


def test_outputs_go_to_outputs_problem_name_and_are_never_silently_overwritten(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    problem = Path(__file__).resolve().parents[1] / "problems" / "maze_di.yaml"
    first = run("solve", problem, "--samples", "500")
    assert first.exit_code == 0, first.output
    out = tmp_path / "outputs" / "maze_di"
    png = (out / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    before = (out / "trajectory.json").read_text()
    again = run("solve", problem, "--samples", "600")
    assert again.exit_code == 2 and "already exist" in again.output and "--force" in again.output
    assert (out / "trajectory.json").read_text() == before
    forced = run("solve", problem, "--samples", "600", "--force")
    assert forced.exit_code == 0
    assert json.loads((out / "trajectory.json").read_text())["planner"]["samples"] == 600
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
    assert doc["planner"]["algorithm"] == "dprm" and doc["planner"]["connection"] == "optimal"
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
            assert fmt["planner"]["radius"] == prm["planner"]["radius"]
            assert fmt["cost"] >= prm["cost"] * (1 - 1e-12)
            costs.append(fmt["cost"])
        medians.append(float(np.median(costs)))
    assert medians[0] > medians[1] > medians[2]
