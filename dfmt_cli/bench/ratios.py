"""Paired ratios from `dfmt bench` runs: each planner against a baseline on the same samples.

    python -m dfmt_cli.bench.ratios RUNS.csv [RUNS.csv …] [--baseline dfmt] [--out FILE.csv]

Run k of a bench uses seed base + k for every variant, so rows with the same (connection,
cache, N, seed, k0) searched the same samples and threshold: they are compared pair by pair
(the anytime solves of `--time-limits` grew their own N and are left out). Several
runs.csv files may be given (e.g. one bench with `--termination best` and one with
`--termination first`); a planner is its algorithm plus bdfmt's termination, and a row already
read from an earlier file wins over a repeat. Per (planner, connection, cache, N), over the
pairs where both solves succeeded:

- `expanded_ratio`, `checks_ratio`, `time_ratio`: the baseline's total nodes expanded,
  collision checks (edges the search asked about) and search + collision-check seconds over
  the planner's (> 1: the planner does less);
- `cost_mean` and `baseline_cost_mean`, `dprm_cost_mean` (when DPRM* ran on the same seeds);
- `differs_from_baseline`, `differs_from_dprm`: the fraction of pairs whose costs differ by more
  than 1e-9 relative, and `mean_rel_diff_*`, `max_rel_diff_*`: (cost − other) / other.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DfmtError
from ..files import refuse_overwrite, write_csv

SAME = 1e-9  # costs closer than this (relative) count as equal
COLUMNS = ["planner", "baseline", "connection", "cache", "N", "pairs", "successes",
           "baseline_successes", "expanded_ratio", "checks_ratio", "time_ratio", "cost_mean",
           "baseline_cost_mean", "dprm_cost_mean", "differs_from_baseline",
           "mean_rel_diff_baseline", "max_rel_diff_baseline", "differs_from_dprm",
           "mean_rel_diff_dprm", "max_rel_diff_dprm"]


def read_runs(paths: Iterable[Path]) -> list[dict[str, str]]:
    """The rows of several runs.csv files, a repeated (planner, connection, cache, N, seed)
    kept from the first file that has it."""
    rows: dict[tuple, dict[str, str]] = {}
    for path in paths:
        with Path(path).open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                rows.setdefault((planner_of(row), *_pair_key(row)), row)
    return list(rows.values())


def planner_of(row: dict[str, str]) -> str:
    """"dfmt", "dprm", "bdfmt/best", "bdfmt/first"."""
    term = row.get("termination", "")
    return f"{row['algorithm']}/{term}" if term else row["algorithm"]


def _pair_key(row: dict[str, str]) -> tuple[str, str, int, int, str]:
    # k0: the cells of a bench's --k0s grid have other thresholds, so only equal k0 pair up
    return row["connection"], row["cache"], int(row["N"]), int(row["seed"]), row.get("k0", "")


def _ok(row: dict[str, str] | None) -> bool:
    return row is not None and row["success"] == "True"


def _work(row: dict[str, str]) -> tuple[float, float, float]:
    seconds = float(row["time_search"]) + float(row["time_collision_checks"])
    return float(row["nodes_expanded"]), float(row["collision_checks"]), seconds


def _diffs(cost: np.ndarray, other: np.ndarray) -> tuple[float, float, float]:
    if not cost.size:
        return math.nan, math.nan, math.nan
    rel = (cost - other) / other
    return (float(np.mean(np.abs(rel) > SAME)), float(rel.mean()),
            float(rel[np.argmax(np.abs(rel))]))


def paired_ratios(rows: Sequence[dict[str, str]], baseline: str = "dfmt") -> list[dict[str, Any]]:
    """One record per (planner ≠ baseline, connection, cache, N) (module docstring)."""
    by_planner: dict[str, dict[tuple, dict[str, str]]] = {}
    for row in rows:  # an anytime solve (bench --time-limits) grew its own N: never paired
        if not str(row.get("error", "")).startswith("crashed") and \
                "+anytime" not in row.get("variant", ""):
            by_planner.setdefault(planner_of(row), {})[_pair_key(row)] = row
    base = by_planner.get(baseline, {})
    dprm = by_planner.get("dprm", {})
    groups: dict[tuple, list[tuple]] = {}
    for planner, runs in by_planner.items():
        if planner == baseline:
            continue
        for key, row in runs.items():
            groups.setdefault((planner, *key[:3]), []).append((row, base.get(key),
                                                                dprm.get(key)))
    out = []
    for (planner, connection, cache, N), triples in sorted(groups.items()):
        pairs = [(r, b, d) for r, b, d in triples if _ok(r) and _ok(b)]
        work = np.array([[_work(r), _work(b)] for r, b, _ in pairs]).reshape(-1, 2, 3)
        total = work.sum(axis=0)  # [planner, baseline] × [expanded, checks, seconds]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = total[1] / total[0] if pairs else np.full(3, math.nan)
        cost = np.array([float(r["cost"]) for r, _, _ in pairs])
        base_cost = np.array([float(b["cost"]) for _, b, _ in pairs])
        with_dprm = [(float(r["cost"]), float(d["cost"])) for r, _, d in pairs if _ok(d)]
        c_d = np.array(with_dprm).reshape(-1, 2)
        db, dd = _diffs(cost, base_cost), _diffs(c_d[:, 0], c_d[:, 1])
        out.append({
            "planner": planner, "baseline": baseline, "connection": connection, "cache": cache,
            "N": N, "pairs": len(pairs), "successes": sum(_ok(r) for r, _, _ in triples),
            "baseline_successes": sum(_ok(b) for _, b, _ in triples),
            "expanded_ratio": float(ratio[0]), "checks_ratio": float(ratio[1]),
            "time_ratio": float(ratio[2]),
            "cost_mean": float(cost.mean()) if pairs else math.nan,
            "baseline_cost_mean": float(base_cost.mean()) if pairs else math.nan,
            "dprm_cost_mean": float(c_d[:, 1].mean()) if len(c_d) else math.nan,
            "differs_from_baseline": db[0], "mean_rel_diff_baseline": db[1],
            "max_rel_diff_baseline": db[2], "differs_from_dprm": dd[0],
            "mean_rel_diff_dprm": dd[1], "max_rel_diff_dprm": dd[2]})
    return out


def format_table(records: Sequence[dict[str, Any]]) -> str:
    """The records as aligned plain text (what `python -m` prints)."""
    head = ["planner", "conn", "cache", "N", "pairs", "expanded ×", "checks ×", "time ×",
            "cost", "baseline", "dprm", "≠ base", "Δ base", "≠ dprm", "Δ dprm"]
    lines = [head]
    for r in records:
        lines.append([r["planner"], r["connection"], "yes" if r["cache"] == "True" else "no",
                      str(r["N"]), str(r["pairs"]),
                      *(f"{r[k]:.2f}" for k in ("expanded_ratio", "checks_ratio", "time_ratio")),
                      *(f"{r[k]:.4f}" for k in ("cost_mean", "baseline_cost_mean",
                                                "dprm_cost_mean")),
                      f"{r['differs_from_baseline']:.0%}", f"{r['mean_rel_diff_baseline']:+.2%}",
                      f"{r['differs_from_dprm']:.0%}", f"{r['mean_rel_diff_dprm']:+.2%}"])
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) if i else c.ljust(w)
                               for i, (c, w) in enumerate(zip(row, widths, strict=True)))
                     for row in lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dfmt_cli.bench.ratios",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="runs.csv files of dfmt bench")
    parser.add_argument("--baseline", default="dfmt",
                        help="the planner the others are compared with (default: dfmt)")
    parser.add_argument("--out", type=Path, help="also write the records to this CSV file")
    parser.add_argument("--force", action="store_true", help="overwrite --out")
    args = parser.parse_args(argv)
    try:
        if args.out is not None:
            refuse_overwrite([args.out], args.force)
        records = paired_ratios(read_runs(args.runs), args.baseline)
    except (OSError, KeyError, ValueError, DfmtError) as exc:  # one readable line, exit 2
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_table(records))
    if args.out is not None:
        write_csv(args.out, records, COLUMNS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
