"""What the bench commands print (`dfmt bench`, `bench-cache`, `bench-steering`): their
tables, or their summary as one JSON object (display.py's modes)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from rich.markup import escape
from rich.table import Table

from . import display


def _pm(mean: float, se: float, digits: int = 4) -> str:
    if np.isnan(mean):
        return "–"
    return f"{mean:.{digits}g} ± {se:.2g}" if not np.isnan(se) else f"{mean:.{digits}g}"


def bench_summary(outcome: Any) -> None:
    cfg = outcome.config
    compiled = [r["time_compiling"] for r in outcome.rows if r["time_compiling"] > 0]
    if not display.show({"problem": outcome.problem, "directory": str(outcome.directory),
                  "rows": len(outcome.rows), "crashed": len(outcome.crashed),
                  "compiling_seconds": sum(compiled),
                  "wall_seconds": outcome.wall_seconds, "summary": outcome.summary,
                  "budgets": outcome.budgets,
                  "planner_arena": str(outcome.planner_arena) if outcome.planner_arena else None}):
        return
    table = Table(title=escape(f"{outcome.problem}: {cfg.runs} runs per (variant, N), "
                               f"{cfg.workers} worker(s) at once, {outcome.wall_seconds:.1f} s "
                               f"wall"))
    for col in ("variant", "N", "success", "cost (mean ± SE)", "time s (mean ± SE)",
                "median s", "cache build s"):
        table.add_column(col, justify="left" if col == "variant" else "right")
    for s in outcome.summary:
        build = s["cache_build_seconds_mean"]
        table.add_row(s["variant"], str(s["N"]), f"{s['successes']}/{s['runs']}",
                      _pm(s["cost_mean"], s["cost_se"]), _pm(s["time_mean"], s["time_se"], 3),
                      f"{s['time_median']:.3f}", "" if np.isnan(build) else f"{build:.2f}")
    display.emit(table)
    if outcome.budgets:
        _budget_table(outcome)
    for r in outcome.crashed[:5]:
        display.err_console.print(f"[red]crash[/] {r['variant']} N={r['N']} run {r['run']}: "
                          f"{escape(str(r['error']))}")
    if sum(compiled) >= 0.005:  # the first run after an install or upgrade (compiling.py)
        display.emit(escape(f"note: {len(compiled)} of the {len(outcome.rows)} solves compiled "
                            f"kernels ({sum(compiled):.2f} s in all, runs.csv time_compiling), "
                            f"and their times include it: run the bench again for the times "
                            f"of compiled code"))
    arena = f"; Planner Arena database {outcome.planner_arena}" if outcome.planner_arena else ""
    display.emit(escape(f"wrote {len(outcome.rows)} rows to {outcome.directory / 'runs.csv'}, "
                 f"summaries and figures in {outcome.directory}{arena}"))


def _budget_table(outcome: Any) -> None:
    """Per budget: the anytime solve next to the best fixed (N, k0) under the same budget."""
    from .bench.budgets import comparison

    table = Table(title="under a time budget: the anytime solve against the best fixed "
                        "(N, k0) that succeeded in every run")
    for col in ("variant", "budget s", "anytime success", "anytime cost", "N reached",
                "best fixed (N, k0)", "its cost", "anytime − best"):
        table.add_column(col, justify="left" if col == "variant" else "right")
    for c in comparison(outcome.budgets):
        a, b = c["anytime"], c["best"]
        table.add_row(escape(c["variant"]), f"{c['budget']:g}",
                      f"{a['successes']}/{a['runs']}", _pm(a["cost_mean"], a["cost_se"]),
                      "" if np.isnan(a["N_mean"]) else f"{a['N_mean']:.0f}",
                      f"{b['N']}, {b['k0'] or 'default'}" if b else "none",
                      _pm(b["cost_mean"], b["cost_se"]) if b else "",
                      "" if np.isnan(c["difference"]) else f"{c['difference']:+.3f}")
    display.emit(table)


def bench_cache_summary(problem: Any, res: Any, big: Any) -> None:
    if not display.show({"problem": problem.name, "cache": dataclasses.asdict(res),
                  "large": dataclasses.asdict(big) if big is not None else None}):
        return
    table = Table(title=escape(f"neighbour cache on {problem.name} ({problem.planner.algorithm}, "
                               f"{problem.planner.connection})"))
    for col in ("N", "edges", "build s", "file MB", "MB / 1000 samples", "peak RSS MB",
                "uncached solve s", "cached solve s", "ratio"):
        table.add_column(col, justify="right")
    table.add_row(f"{res.samples:,}", f"{res.edges:,}", f"{res.build_seconds:.2f}",
                  f"{res.file_mb:.1f}", f"{res.mb_per_1000:.2f}",
                  f"{res.peak_after_solves_mb:.0f}", f"{res.uncached_seconds:.3f}",
                  f"{res.cached_seconds:.3f}", f"{res.ratio:.1f}×")
    if big is not None:
        table.add_row(f"{big.samples:,}", f"{big.edges:,}", f"{big.build_seconds:.2f}",
                      f"{big.file_mb:.1f}", f"{big.mb_per_1000:.2f}",
                      f"{big.peak_after_build_mb:.0f}", "", "", "")
    display.emit(table)
    same = "identical" if res.same_cost else "DIFFERENT"
    display.emit(f"like for like: the cached solve ({res.cached_seconds:.3f} s, incl. "
                  f"{res.cached_load_seconds:.3f} s loading) against the uncached solve on the "
                  f"same {res.free_samples:,} collision-free samples and threshold "
                  f"({res.uncached_seconds:.3f} s): {res.ratio:.1f}×, {same} cost "
                  f"{res.cost:.6g}")
    display.emit(f"as a user would run it without the cache: `dfmt solve --samples "
                  f"{res.samples}` ({res.samples:,} collision-free samples, its own threshold) "
                  f"{res.user_seconds:.3f} s, cost {res.user_cost:.6g}: {res.user_ratio:.1f}×")


def steering_summary(results: list[Any]) -> None:
    if not display.show({"results": [dataclasses.asdict(r) for r in results]}):
        return
    table = Table(title="batched τ* throughput (pairs/s), baseline measured in the same run")
    for col in ("system", "n", "method", "batched", "baseline", "ratio", "baseline missed"):
        table.add_column(col, justify="right" if col not in ("system", "method") else "left")
    for res in results:
        table.add_row(res.label, str(res.n), res.method, f"{res.batched_pairs_per_s:,.0f}",
                      f"{res.baseline_pairs_per_s:,.0f}", f"{res.ratio:,.0f}×",
                      f"{100 * res.baseline_worse:.1f}% of {res.baseline_pairs}")
    display.emit(table)
    display.emit("'baseline missed': pairs where the local minimize_scalar search returned a "
                  "higher cost than the global τ* search.")
