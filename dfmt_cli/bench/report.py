"""`dfmt bench` end to end: run the Monte Carlo jobs and write runs.csv, summary.csv,
summary.json, caches.csv and the figures into one output directory."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..files import (
    LOCK_NAME,
    all_or_nothing,
    exclusive,
    refuse_overwrite,
    remove_stale,
    write_csv,
    write_json,
)
from ..progress import Progress, silent
from ..provenance import provenance
from ..world.problem import Problem
from .budgets import BUDGET_COLUMNS, budget_summary
from .monte_carlo import CACHE_DIR_PREFIX, RUN_COLUMNS, BenchConfig, execute
from .planner_arena import write_planner_arena
from .summary import summarise

FILES = ("runs.csv", "summary.csv", "summary.json", "caches.csv", "cost_vs_time.png",
         "success_vs_n.png", "cost_vs_n.png")
BUDGET_FILES = ("budgets.csv", "cost_vs_budget.png", "success_vs_budget.png")
CACHE_COLUMNS = ["N", "seed", "connection", "build_seconds", "edges", "file_mb",
                 "cost_threshold"]


@dataclass(frozen=True)
class BenchOutcome:
    problem: str
    config: BenchConfig
    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    cache_rows: list[dict[str, Any]]
    wall_seconds: float
    directory: Path
    planner_arena: Path | None = None
    budgets: list[dict[str, Any]] = field(default_factory=list)  # with --time-limits

    @property
    def crashed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if str(r["error"]).startswith("crashed")]


def run_bench(problem: Problem, cfg: BenchConfig, directory: Path, *, force: bool = False,
              executor: str = "local", scheduler: str | None = None,
              on_result: Callable[[dict[str, Any]], None] | None = None,
              progress: Progress = silent, planner_arena: Path | None = None) -> BenchOutcome:
    """Run every (variant, N, run) solve of `cfg` on `problem` and write the bench files (and,
    with `planner_arena`, the runs as an OMPL benchmark database for Planner Arena)."""
    from .figures import plot_all, plot_budgets  # matplotlib only here

    targets = [directory / name for name in FILES + (BUDGET_FILES if cfg.time_limits else ())]
    extra = [planner_arena] if planner_arena is not None else []
    with exclusive(directory / LOCK_NAME, f"the bench result in {directory}"):
        remove_stale(targets)
        for stale in directory.glob(f"{CACHE_DIR_PREFIX}*"):  # a killed run's caches
            shutil.rmtree(stale, ignore_errors=True)
        refuse_overwrite(targets + extra, force)
        t0 = time.perf_counter()
        rows, cache_rows = execute(problem, cfg, executor=executor, scheduler=scheduler,
                                   on_result=on_result, progress=progress,
                                   cache_dir=directory)
        wall = time.perf_counter() - t0
        summary = summarise(rows, cache_rows)
        budgets = budget_summary(rows, cfg.time_limits) if cfg.time_limits else []
        with all_or_nothing():  # every bench file, or none
            write_csv(directory / "runs.csv", rows, RUN_COLUMNS)
            write_csv(directory / "summary.csv", summary, list(summary[0]) if summary else [])
            write_csv(directory / "caches.csv", cache_rows, CACHE_COLUMNS)
            write_json(directory / "summary.json", {
                "created": provenance(), "problem": problem.name, "source": problem.source,
                "samples": list(cfg.samples),
                "samples_fixed": list(cfg.samples_fixed or cfg.samples), "runs": cfg.runs,
                "variants": list(cfg.variants), "cache": cfg.cache, "workers": cfg.workers,
                "k0s": list(cfg.k0s), "time_limits": list(cfg.time_limits or ()),
                "budgets": budgets,
                "executor": executor, "seed": cfg.seed, "planner": problem.planner.record(),
                "wall_seconds": wall, "summary": summary, "cache_builds": cache_rows})
            plot_all(summary, directory, problem.name)
            if cfg.time_limits:
                write_csv(directory / "budgets.csv", budgets, BUDGET_COLUMNS)
                plot_budgets(budgets, directory, problem.name)
            if planner_arena is not None:
                write_planner_arena(planner_arena, problem, cfg, rows, wall)
        return BenchOutcome(problem.name, cfg, rows, summary, cache_rows, wall, directory,
                            planner_arena, budgets)
