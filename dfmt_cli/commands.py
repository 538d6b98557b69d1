"""What each `dfmt` command does, as one library function per command: read the inputs, run,
write the results. The CLI only parses options into these calls and prints what they return.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from . import compiling
from .clock import since_start
from .errors import DfmtError
from .files import LOCK_NAME, default_output, exclusive, refuse_overwrite, remove_stale
from .formats.cache_file import load_cache, save_cache
from .formats.outputs import output_paths, write_outputs
from .formats.problem_yaml import load_problem
from .limits import max_memory as memory_limit
from .limits import require
from .planning.budget import check_run
from .planning.cache import NeighbourCache, build_cache
from .planning.solver import SolveResult, solve
from .progress import Progress, silent
from .world.problem import Problem
from .world.settings import BY_NAME, apply_overrides

_FILE_FIELDS = ("planner.", "system", "state_bounds", "workspace", "start", "goal")


def _in_file(path: Path, err: DfmtError, overrides: Mapping[str, object]) -> DfmtError:
    """An error about a field of the problem file, found while running, names the file, or
    the command-line option when the value came from one."""
    name = (err.field or "").removeprefix("planner.")
    if err.source is None and overrides.get(name) is not None and name in BY_NAME:
        return DfmtError(err.message, field=BY_NAME[name].option)
    if err.source is None and (err.field or "").startswith(_FILE_FIELDS):
        return err.located(str(path))
    return err


def problem_with(path: Path, overrides: Mapping[str, object]) -> Problem:
    """The problem file with command-line planner overrides (validated like the file)."""
    problem = load_problem(path)
    return replace(problem, planner=apply_overrides(problem.planner, overrides))


@dataclass(frozen=True)
class SolveOutcome:
    result: SolveResult
    paths: list[Path]


def solve_file(path: Path, overrides: Mapping[str, object], *, cache: Path | None = None,
               out: Path | None = None, force: bool = False, plot: bool = True,
               progress: Progress = silent, max_memory: str | None = None) -> SolveOutcome:
    """`dfmt solve`: plan for the problem file and write trajectory.json (and plot.png) to
    `out` (default outputs/<name>/); an earlier result is refused before any work unless
    `force`. A run that cannot fit `max_memory` (limits.py) is refused before it starts."""
    started = since_start()  # the interpreter and the imports, before any work
    compiled = compiling.seconds()  # a server's fork inherits its warm-up's
    limit = memory_limit(max_memory)
    problem = problem_with(path, overrides)
    loaded = since_start()
    from .jit import warm_up  # numba's own start-up, reported on its own

    warm_up()
    kernels = since_start() - loaded
    loads = compiling.loading_seconds()  # from here on, kernels loaded inside the phases
    if cache is None:
        try:
            check_run(problem, problem.planner.samples, limit)
        except DfmtError as err:
            raise _in_file(path, err, overrides) from None
    directory = out if out is not None else default_output(problem.name)
    paths = output_paths(directory, plot)
    # The lock is held from the overwrite check to the last rename (files.py).
    with exclusive(directory / LOCK_NAME, f"the result in {directory}"):
        remove_stale(paths)
        refuse_overwrite(paths, force)
        cached = load_cache(cache, max_bytes=limit) if cache is not None else None
        try:
            # with a time limit the budget starts here, once the inputs are read (solver.py)
            result = solve(problem, cache=cached, progress=progress, max_memory=limit)
        except DfmtError as err:
            raise _in_file(path, err, overrides) from None
        if result.anytime is not None and overrides.get("samples") is not None:
            result = replace(result, notes=(*result.notes, "--samples is not used with a time "
                                            "limit: the anytime solve grows N itself"))
        # the whole command as the clock saw it: start-up, then up to writing the results
        result.wall.update(startup=started, kernels=kernels, before_writing=since_start(),
                           compiling=compiling.seconds() - compiled,
                           loading=compiling.loading_seconds() - loads)
        return SolveOutcome(result, write_outputs(result, directory, plot=plot, force=True))


@dataclass(frozen=True)
class CacheReport:
    path: Path
    cache: NeighbourCache
    bytes: int
    compiling: float = 0.0  # seconds of the build spent compiling kernels (compiling.py)

    @property
    def samples(self) -> int:
        return self.cache.num_samples

    @property
    def edges(self) -> int:
        return int(self.cache.meta["edges"])


def build_cache_file(path: Path, overrides: Mapping[str, object], *, out: Path | None = None,
                     force: bool = False, progress: Progress = silent,
                     max_memory: str | None = None) -> CacheReport:
    """`dfmt cache build`: the obstacle-independent neighbour cache of the problem's system
    and state space, written to `out` (default outputs/<name>/cache-<connection>-N<N>-seed<S>
    .npz)."""
    compiled = compiling.seconds()
    limit = memory_limit(max_memory)
    problem = problem_with(path, overrides)
    cfg = problem.planner
    try:
        check_run(problem, cfg.samples, limit, what=f"a cache of N = {cfg.samples:,} samples")
    except DfmtError as err:
        raise _in_file(path, err, overrides) from None
    target = out if out is not None else default_output(
        problem.name, f"cache-{cfg.connection}-N{cfg.samples}-seed{cfg.seed}.npz")
    with exclusive(target.with_name(f".{target.name}.lock"), f"the cache {target}"):
        remove_stale([target])
        refuse_overwrite([target], force)
        try:
            cache = build_cache(problem, progress, max_memory=limit)
        except DfmtError as err:
            raise _in_file(path, err, overrides) from None
        progress(f"writing {target}")
        save_cache(cache, target)
        return CacheReport(target, cache, target.stat().st_size,
                           compiling.seconds() - compiled)


def read_cache(path: Path, max_memory: str | None = None) -> NeighbourCache:
    """`dfmt cache info`: the cache file, fully validated."""
    return load_cache(path, max_bytes=memory_limit(max_memory))


def _at_least(value: int, minimum: int, option: str) -> int:
    if value < minimum:
        raise DfmtError(f"must be at least {minimum}, got {value}", field=option)
    return value


# A local bench runs at most this many solves per core at once: more only adds contention.
MAX_WORKERS_PER_CORE = 4
# Peak memory of batched τ* per pair (measured ~560 bytes at 200 000 pairs), with a margin.
STEERING_BYTES_PER_PAIR = 1000


def bench_file(path: Path, overrides: Mapping[str, object], *, samples: str,
               samples_fixed: str | None, runs: int, variants: str, cache: bool,
               workers: int | None, seed: int, out: Path | None, force: bool, quick: bool,
               executor: str, scheduler: str | None,
               on_result: Callable[[dict[str, Any]], None] | None = None,
               progress: Progress = silent, max_memory: str | None = None,
               planner_arena: Path | None = None, time_limits: str | None = None,
               k0s: str | None = None) -> Any:
    """`dfmt bench`: the Monte Carlo comparison of the variants; returns the BenchOutcome.
    Every argument is checked before anything runs or is written: seeds, worker count (at most
    the number of solves and `MAX_WORKERS_PER_CORE` per core), and that `workers` solves of
    the largest N fit `max_memory` together. With `planner_arena`, the runs are also written
    as an OMPL benchmark database (bench/planner_arena.py). `time_limits` (seconds, comma-
    separated) runs every variant under each budget and adds the anytime solve
    (bench/budgets.py); `k0s` is a grid of k0 for the fixed-N solves."""
    from .bench.budgets import parse_floats
    from .bench.monte_carlo import (
        QUICK,
        VARIANTS,
        BenchConfig,
        check_dask,
        default_workers,
        parse_samples,
        parse_variants,
    )
    from .bench.report import run_bench

    limit = memory_limit(max_memory)
    problem = problem_with(path, overrides)
    if executor not in ("local", "dask"):
        raise DfmtError(f"must be 'local' or 'dask', got '{executor}'", field="--executor")
    n_runs = _at_least(QUICK["runs"] if quick else runs, 1, "--runs")
    _at_least(seed, 0, "--seed")
    if workers is not None:
        _at_least(workers, 1, "--workers")
    if executor == "dask":
        check_dask(scheduler)
    cfg = BenchConfig(
        samples=tuple(QUICK["samples"] if quick else parse_samples(samples)), runs=n_runs,
        variants=parse_variants(variants), cache=cache, workers=1, seed=seed,
        samples_fixed=None if quick or samples_fixed is None else parse_samples(samples_fixed),
        k0s=(None,) if k0s is None else parse_floats(k0s, "--k0s"),
        time_limits=None if time_limits is None else parse_floats(time_limits, "--time-limits"))
    jobs = len(cfg.jobs())
    cores = default_workers()
    if workers is not None and workers > jobs:
        raise DfmtError(f"is {workers}, but the bench has only {jobs} solves", field="--workers")
    if workers is not None and executor == "local" and workers > MAX_WORKERS_PER_CORE * cores:
        raise DfmtError(f"is {workers}, more than {MAX_WORKERS_PER_CORE} per core ({cores} "
                        f"core(s)): the solves would only compete", field="--workers")
    cfg = replace(cfg, workers=workers or min(cores, jobs))
    local = cfg.workers if executor == "local" else 1
    for variant in cfg.variants:
        connection = VARIANTS[variant][1]
        for N in cfg.sizes(variant):
            for k0 in cfg.k0s:
                check_run(problem.with_planner(samples=N, connection=connection, k0=k0), N,
                          limit, concurrent=local,
                          what=f"a {variant} solve with N = {N:,} samples")
    directory = out if out is not None else default_output(problem.name, "bench")
    return run_bench(problem, cfg, directory, force=force, executor=executor,
                     scheduler=scheduler, on_result=on_result, progress=progress,
                     planner_arena=planner_arena)


@dataclass(frozen=True)
class ExportReport:
    path: Path
    rows: int
    columns: tuple[str, ...]
    dt: float
    duration: float


def export_file(path: Path, *, fmt: str, dt: float, out: Path | None = None,
                force: bool = False) -> ExportReport:
    """`dfmt export`: the trajectory of a trajectory.json as a fixed-step CSV or .npz table,
    written next to it (trajectory.csv, trajectory.npz) unless `out` is given; an existing
    file is refused unless `force`."""
    from .formats.export import FORMATS, resample, write_table
    from .formats.trajectory_file import read_trajectory

    if fmt not in FORMATS:
        raise DfmtError(f"must be one of {', '.join(FORMATS)}, got '{fmt}'", field="--format")
    target = out if out is not None else Path(path).with_suffix(f".{fmt}")
    refuse_overwrite([target], force)
    record = read_trajectory(path)
    if record.trajectory is None:
        raise DfmtError("records a failed solve: there is no trajectory to export",
                        source=str(path))
    table = resample(record.trajectory, dt)
    write_table(table, target, fmt)
    return ExportReport(target, table.rows, table.names, dt, record.trajectory.duration)


def verify_file(path: Path, *, resolution: float | None = None,
                tolerance: float | None = None) -> Any:
    """`dfmt verify`: the independent re-check of a trajectory.json (dfmt_cli/verify.py)."""
    from .verify import TOLERANCE
    from .verify import verify_file as check

    return check(path, resolution=resolution,
                 tolerance=TOLERANCE if tolerance is None else tolerance)


def bench_cache_file(path: Path, *, samples: int, repeats: int, large: int | None,
                     max_memory: str | None = None) -> tuple[Problem, Any, Any]:
    """`dfmt bench-cache`: the cache's build cost and what it buys (and a large build)."""
    from .bench.cache_bench import run

    limit = memory_limit(max_memory)
    _at_least(samples, 2, "--samples")
    _at_least(repeats, 1, "--repeats")
    if large is not None:
        _at_least(large, 2, "--large")
    problem = load_problem(path)
    for N in (samples, large) if large else (samples,):
        check_run(problem.with_planner(samples=N), N, limit,
                  what=f"a cache bench with N = {N:,} samples")
    result = run(problem, samples, repeats=repeats)
    return problem, result, (run(problem, large, solve_too=False) if large else None)


def bench_steering(*, pairs: int, baseline_pairs: int, seed: int, quick: bool,
                   max_memory: str | None = None) -> list[Any]:
    """`dfmt bench-steering`: batched τ* throughput of each system against the baseline."""
    from .bench.steering_bench import default_cases, run_case

    limit = memory_limit(max_memory)
    _at_least(pairs, 1, "--pairs")
    _at_least(baseline_pairs, 1, "--baseline-pairs")
    _at_least(seed, 0, "--seed")
    if quick:
        pairs, baseline_pairs = min(pairs, 20_000), min(baseline_pairs, 30)
    require({"pairs": pairs * STEERING_BYTES_PER_PAIR}, limit, f"{pairs:,} pairs",
            "lower --pairs")
    return [run_case(case, pairs, baseline_pairs, seed) for case in default_cases()]


__all__ = ["bench_cache_file", "bench_file", "bench_steering", "build_cache_file",
           "export_file", "problem_with", "read_cache", "solve_file", "verify_file"]
