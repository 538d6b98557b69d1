"""`dfmt bench`: one row per solve, summaries that follow from the rows, parallel = serial."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dfmt_cli.bench import monte_carlo as bench
from dfmt_cli.bench.monte_carlo import BenchConfig, execute
from dfmt_cli.bench.summary import summarise
from dfmt_cli.cli import app
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.threads import thread_count

MAZE = Path("problems/maze_di.yaml")
runner = CliRunner()
TIMING = {c for c in bench.RUN_COLUMNS if c.startswith("time_")} | {"peak_memory_mb",
                                                                   "workers", "threads"}


def run_bench(out: Path, *extra: str):
    res = runner.invoke(app, ["bench", str(MAZE), "--samples", "120,250", "--runs", "2",
                              "--variants", "dfmt-opt,dprm-fixed", "--out", str(out), *extra],
                        catch_exceptions=False)
    assert res.exit_code == 0, res.output
    with (out / "runs.csv").open() as fh:
        return list(csv.DictReader(fh)), res.output


def test_one_row_per_solve_and_summaries_recomputed_from_the_rows(tmp_path):
    rows, output = run_bench(tmp_path / "b", "--cache", "--workers", "1")
    assert len(rows) == 2 * 2 * 2 * 2  # N × variants × (uncached, cached) × runs
    assert {r["variant"] for r in rows} == {"dfmt-opt", "dfmt-opt+cache", "dprm-fixed",
                                            "dprm-fixed+cache"}
    # paired seeds: run k has the same seed in every variant and N
    assert {(r["run"], r["seed"]) for r in rows} == {("0", "0"), ("1", "1")}
    with (tmp_path / "b" / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert len(summary) == 8
    for s in summary:
        group = [r for r in rows if r["variant"] == s["variant"] and r["N"] == s["N"]]
        ok = [float(r["cost"]) for r in group if r["success"] == "True"]
        assert int(s["runs"]) == len(group) and int(s["successes"]) == len(ok)
        assert float(s["success_rate"]) == pytest.approx(len(ok) / len(group))
        if ok:
            assert float(s["cost_mean"]) == pytest.approx(np.mean(ok))
            if len(ok) > 1:
                assert float(s["cost_se"]) == pytest.approx(np.std(ok, ddof=1) / math.sqrt(len(ok)))
        times = [float(r["time_total"]) for r in group]
        assert float(s["time_mean"]) == pytest.approx(np.mean(times))
        assert float(s["time_median"]) == pytest.approx(np.median(times))
    summary_json = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary_json["workers"] == 1 and summary_json["cache_builds"]
    cached = [s for s in summary if s["variant"].endswith("+cache")]
    assert all(float(s["cache_build_seconds_mean"]) > 0 for s in cached)
    for name in ("cost_vs_time.png", "success_vs_n.png", "cost_vs_n.png"):
        data = (tmp_path / "b" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "dfmt-opt" in output and "success" in output


def test_two_workers_give_the_same_results_as_one(tmp_path):
    one, _ = run_bench(tmp_path / "one", "--workers", "1")
    two, _ = run_bench(tmp_path / "two", "--workers", "2")
    assert len(one) == len(two) == 8
    for a, b in zip(one, two, strict=True):
        assert {k: v for k, v in a.items() if k not in TIMING} == \
               {k: v for k, v in b.items() if k not in TIMING}
    assert {r["workers"] for r in two} == {"2"}
    # the workers share the cores: each solve's compiled blocks run on its share of them
    cores = thread_count()
    assert {r["threads"] for r in one} == {str(cores)}
    assert {r["threads"] for r in two} == {str(max(1, cores // 2))}


def test_failures_count_in_the_success_rate_and_crashes_keep_the_other_rows(monkeypatch):
    problem = load_problem(MAZE)
    import dfmt_cli.planning.solver as solve_module

    original = solve_module.solve

    def flaky(prob, **kw):
        if prob.planner.seed == 1 and prob.planner.algorithm == "dprm":
            raise RuntimeError("injected failure")
        return original(prob, **kw)

    monkeypatch.setattr(solve_module, "solve", flaky)
    cfg = BenchConfig(samples=(6, 200), runs=2, variants=("dfmt-opt", "dprm-opt"), cache=False,
                      workers=1)
    rows, _ = execute(problem, cfg)
    assert len(rows) == 8
    crashed = [r for r in rows if r["error"].startswith("crashed")]
    assert len(crashed) == 2 and all("injected failure" in r["error"] for r in crashed)
    assert all(r["success"] is False for r in crashed)
    tiny = [r for r in rows if r["N"] == 6 and not r["error"].startswith("crashed")]
    assert any(r["success"] is False and r["error"].startswith("no path") for r in tiny)
    summary = {(s["variant"], s["N"]): s for s in summarise(rows, [])}
    assert summary[("dprm-opt", 200)]["crashes"] == 1
    assert summary[("dfmt-opt", 6)]["success_rate"] < 1.0
    assert summary[("dfmt-opt", 200)]["success_rate"] == 1.0


def test_bench_refuses_to_overwrite_and_validates_its_options(tmp_path):
    run_bench(tmp_path / "b")
    again = runner.invoke(app, ["bench", str(MAZE), "--quick", "--out", str(tmp_path / "b")])
    assert again.exit_code == 2 and "already exist" in again.output
    for args, words in ((["--variants", "dfmt-opt,rrt"], "unknown variant 'rrt'"),
                        (["--samples", "10,x"], "comma-separated"),
                        (["--runs", "0"], "--runs"),
                        (["--executor", "slurm"], "--executor")):
        res = runner.invoke(app, ["bench", str(MAZE), "--out", str(tmp_path / "c"), *args])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output


def test_dask_executor_gathers_the_same_rows(tmp_path):
    if os.environ.get("DFMT_REQUIRE_DASK"):  # CI's second step: skipping would hide a failure
        import distributed
    else:
        distributed = pytest.importorskip("distributed",
                                          reason="needs pip install 'dfmt[distributed]'")
    problem = load_problem(MAZE)
    cfg = BenchConfig(samples=(150,), runs=2, variants=("dfmt-opt", "dfmt-fixed"), cache=True,
                      workers=1)
    local, _ = execute(problem, cfg)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote, _ = execute(problem, cfg, executor="dask", scheduler=cluster.scheduler_address)
    assert len(local) == len(remote) == 8
    for a, b in zip(local, remote, strict=True):
        assert {k: v for k, v in a.items() if k not in TIMING} == \
               {k: v for k, v in b.items() if k not in TIMING}


def test_planner_arena_database_holds_every_run_in_ompls_schema(tmp_path):
    import sqlite3

    db_path = tmp_path / "arena.db"
    rows, output = run_bench(tmp_path / "b", "--workers", "1", "--planner-arena", str(db_path))
    assert str(db_path) in output
    db = sqlite3.connect(db_path)
    columns = {table: [c[1] for c in db.execute(f"PRAGMA table_info({table})")]
               for table in ("experiments", "plannerConfigs", "runs", "enums", "progress")}
    assert columns["experiments"] == ["id", "name", "totaltime", "timelimit", "memorylimit",
                                      "runcount", "version", "hostname", "cpuinfo", "date",
                                      "seed", "setup"]
    assert columns["plannerConfigs"] == ["id", "name", "settings"]
    assert columns["runs"][:3] == ["id", "experimentid", "plannerid"]
    assert {"time", "solved", "best_cost", "status", "memory"} <= set(columns["runs"])
    types = {c[1]: c[2] for c in db.execute("PRAGMA table_info(runs)")}
    assert types["solved"] == "BOOLEAN" and types["status"] == "ENUM"
    assert types["time"] == types["best_cost"] == "REAL"
    name, runcount, version, setup = db.execute(
        "SELECT name, runcount, version, setup FROM experiments").fetchone()
    assert (name, runcount) == ("maze_di", 2) and version.startswith("dfmt ")
    assert json.loads(setup)["problem"]["name"] == "maze_di"
    planners = dict(db.execute("SELECT name, id FROM plannerConfigs"))
    assert set(planners) == {f"control_{v}_N{n}" for v in ("dfmt-opt", "dprm-fixed")
                             for n in (120, 250)}
    exact = db.execute("SELECT value FROM enums WHERE name = 'status' AND description = "
                       "'Exact solution'").fetchone()[0]
    runs = db.execute("SELECT plannerConfigs.name, runs.seed, runs.time, runs.solved, "
                      "runs.best_cost, runs.status FROM runs JOIN plannerConfigs ON "
                      "runs.plannerid = plannerConfigs.id").fetchall()
    assert len(runs) == len(rows) == 8
    by_key = {(f"control_{r['variant']}_N{r['N']}", int(r["seed"])): r for r in rows}
    for planner, seed, time, solved, best_cost, status in runs:
        row = by_key[(planner, seed)]
        assert time == pytest.approx(float(row["time_total"]))
        assert bool(solved) == (row["success"] == "True") == (status == exact)
        assert (best_cost is None) == (row["cost"] == "")
        if best_cost is not None:
            assert best_cost == float(row["cost"])
    assert db.execute("SELECT COUNT(*) FROM progress").fetchone()[0] == 0
    db.close()


def test_with_refine_each_row_records_the_planners_cost_and_the_shortcut_one(tmp_path):
    raw, _ = run_bench(tmp_path / "raw", "--workers", "1")
    short, _ = run_bench(tmp_path / "short", "--workers", "1", "--refine", "shortcut")
    assert len(raw) == len(short)
    for a, b in zip(raw, short, strict=True):
        assert (a["variant"], a["N"], a["seed"]) == (b["variant"], b["N"], b["seed"])
        assert a["success"] == b["success"]
        if a["success"] == "True":
            assert a["planner_cost"] == a["cost"] == b["planner_cost"]  # the same plans
            assert float(b["cost"]) <= float(b["planner_cost"])
    assert any(float(b["cost"]) < float(b["planner_cost"]) for b in short
               if b["success"] == "True")
    record = json.loads((tmp_path / "short" / "summary.json").read_text())
    assert record["planner"]["refine"] == "shortcut"


def _compiling_on(calls_that_compile: set[int], monkeypatch) -> list[int]:
    """solve() made to compile a kernel never compiled before on the given calls (0-based),
    as the first solves after an install do; returns the list that counts the calls."""
    from numba import njit

    import dfmt_cli.jit  # noqa: F401  (counts compilations from now on, as in a worker)
    from dfmt_cli.planning import solver

    real_solve, calls = solver.solve, []

    def solve(*args, **kwargs):
        if len(calls) in calls_that_compile:
            @njit(cache=False)
            def fresh(x):
                return x + 1.0

            fresh(1.0)
        calls.append(1)
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(solver, "solve", solve)
    return calls


def test_no_timed_solve_pays_for_compiling_or_loading_kernels(tmp_path, monkeypatch):
    """A process solves its first job of each variant once untimed: the compiling (or the
    first loading) of that variant's kernels happens there, not in a timed solve."""
    monkeypatch.setattr(bench, "_warmed", set())  # as in a new worker process
    calls = _compiling_on({0}, monkeypatch)
    rows, output = run_bench(tmp_path / "b", "--workers", "1")
    assert len(calls) == len(rows) + 2  # one untimed solve per variant (dfmt-opt, dprm-fixed)
    assert [float(r["time_compiling"]) for r in rows] == [0.0] * len(rows)
    assert "compiled kernels" not in output


def test_timed_solves_that_compile_kernels_say_so(tmp_path, monkeypatch):
    """Should a timed solve still compile (a kernel no earlier solve needed), runs.csv says
    how long (time_compiling) and the summary names it, so nobody mistakes it for the
    planner's speed."""
    run_bench(tmp_path / "warm", "--workers", "1")  # every kernel it needs, compiled or loaded
    rows_per_bench = 8  # N × variants × runs
    _compiling_on({rows_per_bench - 1}, monkeypatch)  # the last solve of the bench
    rows, output = run_bench(tmp_path / "b", "--workers", "1")
    compiled = [float(r["time_compiling"]) for r in rows]
    assert len(rows) == rows_per_bench and compiled[-1] > 0 and compiled[:-1] == [0.0] * 7
    assert f"1 of the {len(rows)} solves compiled kernels" in " ".join(output.split())
