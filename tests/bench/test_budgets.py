"""`dfmt bench --time-limits`: every variant under each budget, the anytime solve as a variant of
its own, budget statistics that follow from the rows, and the figures."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dfmt_cli import load_problem, solve
from dfmt_cli.bench.budgets import budget_summary, comparison
from dfmt_cli.cli import app

MAZE = Path("problems/maze_di.yaml")
runner = CliRunner()
BUDGETS = (0.5, 2.0)


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("budgets") / "b"
    arena = out.parent / "arena.db"
    res = runner.invoke(app, ["bench", str(MAZE), "--samples", "150,300", "--k0s", "6,8",
                              "--time-limits", "2,0.5", "--runs", "2", "--variants", "dfmt-opt",
                              "--workers", "1", "--out", str(out), "--planner-arena",
                              str(arena)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    with (out / "budgets.csv").open() as fh:
        budgets = list(csv.DictReader(fh))
    return out, rows, budgets, res.output, arena


def test_fixed_cells_run_once_under_the_longest_budget_and_anytime_once_per_budget(bench):
    out, rows, _, output, _ = bench
    fixed = [r for r in rows if "+anytime" not in r["variant"]]
    anytime = [r for r in rows if r["variant"] == "dfmt-opt+anytime"]
    assert len(fixed) == 2 * 2 * 2 and len(anytime) == 2 * 2
    assert {r["variant"] for r in fixed} == {"dfmt-opt@k0=6", "dfmt-opt@k0=8"}
    assert {float(r["time_limit"]) for r in fixed} == {2.0}
    assert sorted(float(r["time_limit"]) for r in anytime) == [0.5, 0.5, 2.0, 2.0]
    for r in anytime:
        if r["success"] == "True":
            assert float(r["found_at"]) <= float(r["time_limit"]) and int(r["batches"]) >= 1
    for name in ("cost_vs_budget.png", "success_vs_budget.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "anytime solve against the best fixed" in output


def test_a_fixed_cell_plans_what_a_plain_solve_plans(bench):
    _, rows, _, _, _ = bench
    r = next(r for r in rows if r["variant"] == "dfmt-opt@k0=8" and r["N"] == "300")
    plain = solve(load_problem(MAZE).with_planner(samples=300, k0=8.0, seed=int(r["seed"])))
    assert float(r["cost"]) == plain.trajectory.cost
    assert float(r["cost_threshold"]) == plain.roadmap.threshold.value


def test_budget_statistics_follow_from_the_rows(bench):
    _, rows, budgets, _, _ = bench
    assert len(budgets) == (2 * 2 + 1) * len(BUDGETS)  # cells and the anytime variant
    for s in budgets:
        budget = float(s["budget"])
        if s["kind"] == "fixed":
            group = [r for r in rows if r["variant"] == s["variant"] and r["N"] == s["N"]]
        else:
            group = [r for r in rows if r["variant"] == s["variant"]
                     and float(r["time_limit"]) == budget]
        ok = [r for r in group if r["success"] == "True" and float(r["found_at"]) <= budget]
        assert int(s["runs"]) == len(group) and int(s["successes"]) == len(ok)
        if ok:
            assert float(s["cost_mean"]) == pytest.approx(np.mean([float(r["cost"]) for r in ok]))
    for budget in BUDGETS:
        cells = [s for s in budgets if s["kind"] == "fixed" and float(s["budget"]) == budget
                 and float(s["success_rate"]) == 1.0]
        marked = [s for s in budgets if s["best_fixed"] == "True"
                  and float(s["budget"]) == budget]
        if cells:
            assert len(marked) == 1
            assert float(marked[0]["cost_mean"]) == min(float(s["cost_mean"]) for s in cells)


def test_a_longer_budget_never_counts_fewer_fixed_successes():
    rows = [{"variant": "dfmt-opt", "N": 100, "k0": "", "time_limit": 5.0, "success": "True",
             "found_at": t, "cost": c} for t, c in ((0.3, 9.0), (1.5, 8.0), (4.0, 7.0))]
    rows.append({"variant": "dfmt-opt+anytime", "N": 700, "k0": "", "time_limit": 1.0,
                 "success": "True", "found_at": 0.9, "cost": 7.5})
    summary = budget_summary(rows, (1.0, 5.0))
    fixed = {s["budget"]: s for s in summary if s["kind"] == "fixed"}
    assert fixed[1.0]["successes"] == 1 and fixed[5.0]["successes"] == 3
    assert fixed[5.0]["best_fixed"] and not fixed[1.0]["best_fixed"]  # 1/3 is not every run
    [one] = comparison(summary)
    assert one["budget"] == 1.0 and one["best"] is None and math.isnan(one["difference"])


def test_the_planner_arena_database_names_anytime_configurations_by_budget(bench):
    *_, arena = bench
    with sqlite3.connect(arena) as db:
        names = {n for (n,) in db.execute("SELECT name FROM plannerConfigs")}
        limit = db.execute("SELECT timelimit FROM experiments").fetchone()[0]
        settings = dict(db.execute("SELECT name, settings FROM plannerConfigs"))
    db.close()
    assert {"control_dfmt-opt+anytime_T0.5", "control_dfmt-opt+anytime_T2"} <= names
    assert "control_dfmt-opt@k0=6_N150" in names and limit == 2.0
    assert "time_limit = 0.5;" in settings["control_dfmt-opt+anytime_T0.5"]


@pytest.mark.parametrize("args,words", [(["--time-limits", "0,1"], "--time-limits"),
                                        (["--time-limits", "1,soon"], "comma-separated"),
                                        (["--k0s", "8,-1"], "--k0s")])
def test_bad_budget_options_are_one_line_and_exit_code_2(tmp_path, args, words):
    res = runner.invoke(app, ["bench", str(MAZE), "--out", str(tmp_path / "b"), *args])
    assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output


def test_summary_json_records_the_budgets(bench):
    out, *_ = bench
    doc = json.loads((out / "summary.json").read_text())
    assert doc["time_limits"] == [0.5, 2.0] and doc["k0s"] == [6.0, 8.0] and doc["budgets"]
