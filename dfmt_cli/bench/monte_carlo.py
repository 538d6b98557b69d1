"""`dfmt bench`: the paper's Monte Carlo comparison (Section VI, Fig. 1) as a product feature.

Every (variant, N, run) is one independent solve; run k uses seed base + k for every variant
and N, so comparisons are paired. Caches, when asked for, are built before any timing, one per
(N, seed, connection) and shared by DFMT* and DPRM*; their build time is reported separately
(the paper's cached curves exclude it). Jobs run in a local process pool (or on a Dask cluster);
results do not depend on how many ran at once, only the timings do, and every row records how
many workers ran at once. A solve that finds no path counts as a failure; one that crashes is
recorded with its error; neither loses the other rows.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import compiling
from ..errors import DfmtError
from ..planning.planners import variant_label
from ..progress import Progress, silent
from ..threads import thread_count
from ..values import suggest
from ..world.problem import Problem
from ..world.settings import ALGORITHMS, CONNECTIONS
from .memory import peak_rss_mb, reset_peak

# Every (algorithm, connection) pair of the settings is a variant: "dfmt-opt", "dprm-fixed", …;
# BDFMT*'s first-connection variants ("bdfmt-first-opt", …) fix its termination setting, so one
# bench compares both of its variants on the same samples.
_SHORT = {"optimal": "opt", "fixed": "fixed"}
VARIANTS = {f"{a}-{_SHORT[c]}": (a, c) for a in ALGORITHMS for c in CONNECTIONS}
VARIANT_SETTINGS = {f"bdfmt-first-{_SHORT[c]}": {"termination": "first"} for c in CONNECTIONS}
VARIANTS.update({name: ("bdfmt", c) for name, c in zip(VARIANT_SETTINGS, CONNECTIONS,
                                                       strict=True)})
QUICK = {"samples": (300, 600), "runs": 3}
# Caches of a bench live in <output folder>/.bench-caches-<random>/, removed when the bench
# ends however it ends; a folder left by a killed run is removed by the next run (report.py).
CACHE_DIR_PREFIX = ".bench-caches-"
PHASES = ("sampling", "cost_threshold", "neighbours", "cache_load", "collision_checks",
          "search", "verification", "refinement")
# termination: bdfmt's setting (blank for the other planners); collision_edges_checked counts
# the edges CollisionFree rolled out, look-ahead guesses included (collision_checks: those the
# search asked about); planner_cost is the cost of the path the planner found, before
# `refine: shortcut` or `optimize` (the same as cost without it)
RUN_COLUMNS = ["variant", "algorithm", "termination", "connection", "cache", "N", "run", "seed",
               "samples_used", "cost_threshold", "cost_threshold_mode", "success", "cost",
               "planner_cost", "duration", "control_energy", "time_total",
               *(f"time_{p}" for p in PHASES),
               "cost_evaluations", "collision_checks", "collision_edges_checked",
               "nodes_expanded", "tree_size", "peak_memory_mb", "workers", "threads", "error",
               "k0", "time_limit", "found_at", "batches", "time_compiling"]
ANYTIME = "+anytime"


def base_variant(name: str) -> str:
    """"dfmt-opt" of a row's variant name such as "dfmt-opt@k0=8+cache" or
    "bdfmt-first-opt+anytime+cache"."""
    return name.split("@")[0].split("+")[0]


def label(variant: str) -> str:
    """How a bench variant is named in tables and figures: "DFMT*, optimal τ* (cache)",
    "BDFMT* first connection, optimal τ*, k0 = 8", "DFMT*, optimal τ*, anytime"."""
    base = base_variant(variant)
    algorithm, connection = VARIANTS[base]
    planner, _, local = variant_label(algorithm, connection).partition(", ")
    first = " first connection" if base in VARIANT_SETTINGS else ""
    k0 = variant.split("@k0=")[1].split("+")[0] if "@k0=" in variant else None
    return (f"{planner}{first}, {local}" + (f", k0 = {k0}" if k0 else "")
            + (", anytime" if ANYTIME in variant else "")
            + (" (cache)" if variant.endswith("+cache") else ""))


@dataclass(frozen=True)
class Job:
    index: int
    variant: str
    cache: bool
    N: int
    run: int
    seed: int
    cache_path: str | None = None
    k0: float | None = None  # a point of the bench's k0 grid (None: the problem's)
    time_limit: float | None = None  # fixed N: the longest budget; anytime: its budget
    anytime: bool = False  # a time-limited anytime solve (N is then the cache's size)

    @property
    def label(self) -> str:
        return (self.variant + (f"@k0={self.k0:g}" if self.k0 is not None else "")
                + (ANYTIME if self.anytime else "") + ("+cache" if self.cache else ""))


@dataclass(frozen=True)
class BenchConfig:
    samples: tuple[int, ...]
    runs: int
    variants: tuple[str, ...]
    cache: bool
    workers: int
    seed: int = 0
    samples_fixed: tuple[int, ...] | None = None  # N for fixed-τ variants (default: samples)
    k0s: tuple[float | None, ...] = (None,)  # the k0 grid of the fixed-N solves
    time_limits: tuple[float, ...] | None = None  # budgets: every variant under each

    def sizes(self, variant: str) -> tuple[int, ...]:
        if VARIANTS[variant][1] == "fixed" and self.samples_fixed is not None:
            return self.samples_fixed
        return self.samples

    def jobs(self) -> list[Job]:
        """Every solve: each (N, cache, run), and in it every variant at each k0; the variants
        of one (N, cache, run) follow one another, so paired solves run back to back (a slow
        spell of a shared machine slows every variant of a pair alike). With budgets the
        fixed-N solves run once under the longest budget (a fixed N's plan does not depend on
        the budget, only whether it is found within it: bench/budgets.py), and one anytime
        solve per budget, cache and run follows, again the variants back to back."""
        sizes = {v: self.sizes(v) for v in self.variants}
        longest = max(self.time_limits) if self.time_limits else None
        caches = (False, True) if self.cache else (False,)
        out: list[Job] = []
        for N in dict.fromkeys(N for v in self.variants for N in sizes[v]):
            for cache in caches:
                for run in range(self.runs):
                    for variant in (v for v in self.variants if N in sizes[v]):
                        for k0 in self.k0s:
                            out.append(Job(len(out), variant, cache, N, run, self.seed + run,
                                           k0=k0, time_limit=longest))
        for limit in self.time_limits or ():
            for cache in caches:
                for run in range(self.runs):
                    for variant in self.variants:
                        out.append(Job(len(out), variant, cache, max(sizes[variant]), run,
                                       self.seed + run, time_limit=limit, anytime=True))
        return out


def parse_variants(text: str) -> tuple[str, ...]:
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    for v in names:
        if v not in VARIANTS:
            raise DfmtError(f"has an unknown variant '{v}' (known: {', '.join(VARIANTS)})"
                            f"{suggest(v, VARIANTS)}", field="--variants")
    if not names:
        raise DfmtError("must name at least one variant", field="--variants")
    return names


def parse_samples(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise DfmtError(f"must be a comma-separated list of integers, got '{text}'",
                        field="--samples") from None
    if not values or min(values) < 2:
        raise DfmtError("must list sample counts of at least 2", field="--samples")
    return values


# the (variant, cache) kinds of job this process has solved once untimed (run_job)
_warmed: set[tuple[str, bool]] = set()


def run_job(problem: Problem, job: Job, workers: int) -> dict[str, Any]:
    """One solve → one runs.csv row. Never raises: a crash becomes a row with its error.

    A process's first job of each variant, cached or not, is solved once untimed before it
    is timed, so that no timed solve pays for loading that variant's kernels (0.05–0.1 s), or
    on the first run after an install for compiling them (30 s); a time-limited job needs no
    such solve: the anytime solve loads its kernels before its clock starts."""
    kind = (job.variant, job.cache)
    if job.time_limit is None and kind not in _warmed:
        _warmed.add(kind)
        _solve_job(problem, job, workers)  # untimed: its row is dropped
    return _solve_job(problem, job, workers)


def _solve_job(problem: Problem, job: Job, workers: int) -> dict[str, Any]:
    from ..formats.cache_file import load_cache
    from ..planning.roadmap import roadmap_from_cache
    from ..planning.solver import solve

    algorithm, connection = VARIANTS[job.variant]
    row: dict[str, Any] = {c: "" for c in RUN_COLUMNS}
    row.update(variant=job.label, algorithm=algorithm, connection=connection,
               cache=job.cache, N=job.N, run=job.run, seed=job.seed, workers=workers,
               threads=thread_count(), success=False)
    reset_peak()
    compiled = compiling.seconds()
    t0 = time.perf_counter()
    row.update(k0="" if job.k0 is None else job.k0,
               time_limit="" if job.time_limit is None else job.time_limit)
    try:
        prob = problem.with_planner(algorithm=algorithm, connection=connection, samples=job.N,
                                    seed=job.seed, k0=job.k0, time_limit=job.time_limit,
                                    **VARIANT_SETTINGS.get(job.variant, {}))
        if algorithm == "bdfmt":
            row["termination"] = prob.planner.termination
        cache = load_cache(Path(job.cache_path)) if job.cache else None
        if job.time_limit is None:
            result = solve(prob, roadmap=None if cache is None
                           else roadmap_from_cache(prob, cache))
            row["time_total"] = time.perf_counter() - t0
        else:
            result = _within(prob, job, cache)
            row.update(time_total=result.anytime.elapsed, batches=result.counts["batches"])
            if result.solved:
                row["found_at"] = result.history[result.anytime.returned].found_at
            row["N"] = result.counts["samples"] if job.anytime else job.N
        for phase in PHASES:
            row[f"time_{phase}"] = result.timing.get(phase, 0.0)
        row.update(samples_used=result.counts["samples"],
                   cost_threshold=result.roadmap.threshold.value,
                   cost_threshold_mode=result.roadmap.threshold.mode, success=result.solved,
                   cost_evaluations=result.counts["cost_evaluations"],
                   collision_checks=result.counts["collision_checks"],
                   collision_edges_checked=result.counts["collision_edges_checked"],
                   nodes_expanded=result.counts["nodes_expanded"],
                   tree_size=result.counts["tree_size"])
        if result.solved:
            traj = result.trajectory
            row.update(cost=traj.cost, duration=traj.duration,
                       control_energy=traj.control_energy,
                       planner_cost=traj.cost if result.refinement is None
                       else result.refinement.cost_before)
        else:
            row["error"] = f"no path: {result.plan.reason}"
    except Exception as exc:  # a crash in one solve must not lose the others
        row["time_total"] = time.perf_counter() - t0
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row["error"] = (f"crashed: {type(exc).__name__}: {exc} "
                        f"({Path(last.filename).name}:{last.lineno})")
    row["peak_memory_mb"] = peak_rss_mb()
    # a worker's first solves after an install compile kernels, inside their times (compiling.py)
    row["time_compiling"] = compiling.seconds() - compiled
    return row


def _within(problem: Problem, job: Job, cache: Any) -> Any:
    """A budgeted solve: anytime, or the fixed N alone (one batch, abandoned at the
    deadline like any batch); a cached fixed N uses the cache's own threshold, as a cached
    solve does."""
    from ..planning.anytime import anytime_solve
    from ..planning.threshold import default_k0

    if job.anytime:
        return anytime_solve(problem, cache=cache)
    if cache is not None:
        problem = problem.with_planner(cost_threshold=cache.cost_threshold)
    elif problem.planner.k0 is None:  # the default calibrated threshold, not the tuned one
        problem = problem.with_planner(k0=default_k0(problem.system))
    return anytime_solve(problem, cache=cache, batches=(job.N,))


def _share_threads(threads: int) -> None:
    """A worker process's share of the cores for its compiled blocks (threads.py): workers ×
    threads stay within the cores, so parallel solves do not compete for them."""
    os.environ["DFMT_THREADS"] = str(threads)


def _run_job_tuple(args: tuple[Problem, Job, int]) -> dict[str, Any]:
    return run_job(*args)


def build_one_cache(args: tuple[Problem, int, int, str, str]) -> dict[str, Any]:
    from ..formats.cache_file import save_cache
    from ..planning.cache import build_cache

    problem, N, seed, connection, path = args
    cache = build_cache(problem.with_planner(samples=N, seed=seed, connection=connection))
    save_cache(cache, Path(path))
    return {"N": N, "seed": seed, "connection": connection, "path": path,
            "build_seconds": cache.meta["build_seconds"], "edges": cache.meta["edges"],
            "file_mb": Path(path).stat().st_size / 1e6, "cost_threshold": cache.cost_threshold}


def build_caches(problem: Problem, cfg: BenchConfig, directory: Path,
                 mapper: Callable = map) -> tuple[dict, list[dict]]:
    """One cache per (N, seed, connection) used by a cached job; all built before any timed
    solve starts (in parallel, like the solves)."""
    wanted = sorted({(j.N, j.seed, VARIANTS[j.variant][1]) for j in cfg.jobs() if j.cache})
    args = [(problem, N, seed, conn, str(directory / f"cache-{conn}-N{N}-seed{seed}.npz"))
            for N, seed, conn in wanted]
    rows = list(mapper(build_one_cache, args))
    paths = {(r["N"], r["seed"], r["connection"]): r["path"] for r in rows}
    return paths, rows


def execute(problem: Problem, cfg: BenchConfig, *, executor: str = "local",
            scheduler: str | None = None,
            on_result: Callable[[dict[str, Any]], None] | None = None,
            progress: Progress = silent,
            cache_dir: Path | None = None) -> tuple[list[dict], list[dict]]:
    """Run every job; returns (runs rows in job order, cache build rows). The caches are
    built in a temporary folder inside `cache_dir` (default: the system's), removed at the
    end."""
    threads = max(1, thread_count() // cfg.workers)
    pool = ProcessPoolExecutor(max_workers=cfg.workers, initializer=_share_threads,
                               initargs=(threads,)) if (
        executor == "local" and cfg.workers > 1) else None
    try:
        if cache_dir is not None:
            cache_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=CACHE_DIR_PREFIX, dir=cache_dir) as tmp:
            progress("building caches")
            mapper = pool.map if pool is not None else map
            if executor == "dask":
                mapper = lambda f, a: _dask_map(f, a, scheduler)  # noqa: E731
            paths, cache_rows = build_caches(problem, cfg, Path(tmp), mapper)
            jobs = [dataclasses.replace(j, cache_path=paths.get(
                        (j.N, j.seed, VARIANTS[j.variant][1]))) if j.cache else j
                    for j in cfg.jobs()]
            progress(f"{len(jobs)} solves on {cfg.workers} worker(s)", 0, len(jobs))
            args = [(problem, j, cfg.workers) for j in jobs]
            rows: list[dict | None] = [None] * len(jobs)
            message = f"{len(jobs)} solves on {cfg.workers} worker(s)"
            for done, (job, row) in enumerate(zip(jobs, mapper(_run_job_tuple, args),
                                                  strict=True), start=1):
                rows[job.index] = row
                progress(message, done, len(jobs))
                if on_result:
                    on_result(row)
    finally:
        if pool is not None:
            pool.shutdown()
    for r in cache_rows:
        r.pop("path", None)
    return [r for r in rows if r is not None], cache_rows


def check_dask(scheduler: str | None) -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise DfmtError("needs the optional extra: pip install 'dfmt[distributed]'",
                        field="--executor dask") from None
    if not scheduler:
        raise DfmtError("needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)",
                        field="--executor dask")


def _dask_map(func: Callable, args: list, scheduler: str | None) -> Iterable[Any]:
    """The same independent calls on an existing Dask cluster, results in submission order."""
    check_dask(scheduler)
    from distributed import Client

    with Client(scheduler, timeout="20s") as client:
        futures = client.map(func, args, pure=False)
        for fut in futures:
            yield fut.result()


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))
