"""`dfmt bench` with the bidirectional variants, and the paired ratios that follow from its rows."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dfmt_cli.bench.ratios import main, paired_ratios, read_runs
from dfmt_cli.cli import app

MAZE = Path("problems/maze_di.yaml")
runner = CliRunner()


def bench(out: Path, *extra: str) -> Path:
    res = runner.invoke(app, ["bench", str(MAZE), "--samples", "150,300", "--runs", "2",
                              "--workers", "1", "--out", str(out), *extra],
                        catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out / "runs.csv"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    best = bench(tmp / "best", "--variants", "dfmt-opt,bdfmt-opt,dprm-opt,bdfmt-first-opt")
    first = bench(tmp / "first", "--variants", "bdfmt-opt", "--termination", "first")
    return best, first


def test_bench_rows_of_the_bidirectional_variant(runs):
    best, first = runs
    with best.open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["variant"] for r in rows} == {"dfmt-opt", "bdfmt-opt", "dprm-opt",
                                            "bdfmt-first-opt"}
    # paired solves run back to back: each (N, run) lists its variants together
    assert [r["variant"] for r in rows[:4]] == ["dfmt-opt", "bdfmt-opt", "dprm-opt",
                                                "bdfmt-first-opt"]
    assert len({(r["N"], r["seed"]) for r in rows[:4]}) == 1
    for r in rows:
        expected = {"bdfmt-opt": "best", "bdfmt-first-opt": "first"}.get(r["variant"], "")
        assert r["termination"] == expected
        assert int(r["collision_edges_checked"]) >= int(r["collision_checks"]) > 0
        assert int(r["tree_size"]) > 1
    with first.open() as fh:
        assert {r["termination"] for r in csv.DictReader(fh)} == {"first"}
    assert (best.parent / "cost_vs_time.png").read_bytes()[:4] == b"\x89PNG"


def test_ratios_are_paired_by_seed_and_follow_from_the_rows(runs, tmp_path, capsys):
    rows = read_runs(runs)
    records = paired_ratios(rows)
    assert {(r["planner"], r["N"]) for r in records} == {
        (p, n) for p in ("bdfmt/best", "bdfmt/first", "dprm") for n in (150, 300)}
    for rec in records:
        algorithm, _, termination = rec["planner"].partition("/")
        mine = {r["seed"]: r for r in rows if r["algorithm"] == algorithm
                and r["termination"] == termination and int(r["N"]) == rec["N"]}
        base = {r["seed"]: r for r in rows if r["algorithm"] == "dfmt" and int(r["N"]) == rec["N"]}
        dprm = {r["seed"]: r for r in rows if r["algorithm"] == "dprm" and int(r["N"]) == rec["N"]}
        seeds = [s for s in mine if mine[s]["success"] == base[s]["success"] == "True"]
        assert rec["pairs"] == len(seeds) > 0

        def total(group, *columns):
            return sum(float(group[s][c]) for s in seeds for c in columns)  # noqa: B023

        assert rec["checks_ratio"] == pytest.approx(total(base, "collision_checks")
                                                    / total(mine, "collision_checks"))
        assert rec["expanded_ratio"] == pytest.approx(total(base, "nodes_expanded")
                                                      / total(mine, "nodes_expanded"))
        seconds = ("time_search", "time_collision_checks")
        assert rec["time_ratio"] == pytest.approx(total(base, *seconds) / total(mine, *seconds))
        assert rec["cost_mean"] == pytest.approx(total(mine, "cost") / len(seeds))
        assert rec["baseline_cost_mean"] == pytest.approx(total(base, "cost") / len(seeds))
        assert rec["dprm_cost_mean"] == pytest.approx(total(dprm, "cost") / len(seeds))
        differs = [abs(float(mine[s]["cost"]) / float(base[s]["cost"]) - 1) > 1e-9
                   for s in seeds]
        assert rec["differs_from_baseline"] == pytest.approx(sum(differs) / len(seeds))
        if rec["planner"] == "dprm":
            assert rec["differs_from_dprm"] == 0.0
    out = tmp_path / "ratios.csv"
    assert main([str(p) for p in runs] + ["--out", str(out)]) == 0
    assert "checks ×" in capsys.readouterr().out
    with out.open() as fh:
        assert len(list(csv.DictReader(fh))) == len(records)
    assert main([str(p) for p in runs] + ["--out", str(out)]) == 2  # never overwrites silently
    assert "already exist" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.csv")]) == 2


def test_anytime_rows_and_other_k0_cells_are_not_paired_with_the_plain_solves(runs):
    rows = read_runs(runs)
    plain = paired_ratios(rows)
    dfmt = [r for r in rows if r["algorithm"] == "dfmt"]
    extra = [{**r, "variant": r["variant"] + "+anytime", "cost": "1.0"} for r in dfmt]
    extra += [{**r, "variant": r["variant"] + "@k0=4", "k0": "4", "cost": "1.0"} for r in dfmt]
    assert json.dumps(paired_ratios(rows + extra)) == json.dumps(plain)
