"""The `dfmt` command line: a thin layer that parses options, calls the library, prints, writes."""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from .errors import DfmtError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Optimal kinodynamic planning (DFMT*, DPRM*) for linear affine systems with drift.",
)
cache_app = typer.Typer(no_args_is_help=True,
                        help="Obstacle-independent neighbour caches: build and inspect.")
app.add_typer(cache_app, name="cache")

# Piped into a log (CI), Rich would assume 80 columns and cut table figures short with "…".
console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True)


def user_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's own errors (and file-system refusals) into one readable line on
    stderr and exit code 2."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DfmtError as exc:
            message = str(exc)
        except OSError as exc:  # e.g. an output directory that cannot be written
            where = f"{exc.filename}: " if exc.filename else ""
            message = f"{where}{exc.strerror or exc}"
        err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False,
                          soft_wrap=True)
        raise typer.Exit(code=2)

    return wrapper


def _radius_option(value: str | None) -> float | str | None:
    if value is None:
        return None
    if value in ("theorem", "default", "calibrated"):
        return value
    try:
        r = float(value)
    except ValueError:
        raise DfmtError(f"must be a positive number, 'theorem' or 'default', got '{value}'",
                        field="--radius") from None
    if not r > 0 or not np.isfinite(r):
        raise DfmtError(f"must be positive, got {value}", field="--radius")
    return r


def _positive(value: float | None, name: str) -> float | None:
    if value is not None and not value > 0:
        raise DfmtError(f"must be positive, got {value}", field=name)
    return value


@app.command()
@user_errors
def solve(
    problem: Path = typer.Argument(..., help="The problem file (YAML, see problems/README.md)."),
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Output directory [default: outputs/<problem name>]."),
    force: bool = typer.Option(False, "--force", help="Overwrite an earlier result in --out."),
    algorithm: str | None = typer.Option(None, help="dfmt | dprm"),
    connection: str | None = typer.Option(None, help="optimal (τ*) | fixed"),
    tau: float | None = typer.Option(None, help="Arrival time of every edge (connection fixed)."),
    samples: int | None = typer.Option(None, "--samples", "-n", help="Number of samples N."),
    seed: int | None = typer.Option(None, help="Random seed of the sampler."),
    sampler: str | None = typer.Option(None, help="uniform | halton"),
    radius: str | None = typer.Option(
        None, help="Cost threshold r: a number, 'theorem' (r_N of Theorem IV.1) or 'default' "
                   "(calibrated: mean forward-neighbour count k0·log N)."),
    eta: float | None = typer.Option(None, help="η of the theorem's r_N."),
    k0: float | None = typer.Option(None, help="Neighbour-count constant of the default radius."),
    collision_resolution: float | None = typer.Option(
        None, help="Largest position step between collision checks along an edge."),
    cache: Path | None = typer.Option(None, help="A neighbour cache from `dfmt cache build`."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write plot.png."),
) -> None:
    """Plan a trajectory with DFMT* or DPRM*; write trajectory.json and plot.png.

    Every planner field of the problem file can be overridden here. The result directory is
    outputs/<problem name>/ unless --out is given; an existing result is never overwritten
    without --force.
    """
    from .output import refuse_overwrite, result_document, write_json
    from .problem_io import load_problem
    from .solve import solve as run_solve

    prob = load_problem(problem)
    r = _radius_option(radius)
    changes = dict(algorithm=algorithm, connection=connection, tau=_positive(tau, "--tau"),
                   samples=samples, seed=seed, sampler=sampler, eta=eta,
                   k0=_positive(k0, "--k0"),
                   collision_resolution=_positive(collision_resolution,
                                                  "--collision-resolution"))
    prob = validated_overrides(prob, changes, r)
    out_dir = out if out is not None else Path("outputs") / prob.name
    targets = [out_dir / "trajectory.json"] + ([out_dir / "plot.png"] if plot else [])
    refuse_overwrite(targets, force)
    roadmap = None
    if cache is not None:
        from .cache import roadmap_from_cache

        roadmap, _ = roadmap_from_cache(cache, prob)
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err_console, transient=True) as progress:
        task = progress.add_task("starting", total=None)
        result = run_solve(prob, roadmap=roadmap,
                           progress=lambda msg: progress.update(task, description=msg))
    write_json(targets[0], result_document(result))
    if plot:
        from .plot import render

        render(result, targets[1])
    print_summary(result, targets)
    if not result.solved:
        raise typer.Exit(code=1)


def validated_overrides(prob, changes: dict, radius: float | str | None):
    """Apply command-line overrides through the same validation as the problem file."""
    from .problem_io import validate_planner

    planner = dict(vars(prob.planner))
    planner.update({k: v for k, v in changes.items() if v is not None})
    if radius is not None:
        planner["radius"] = None if radius in ("default", "calibrated") else radius
    return dataclasses.replace(prob, planner=validate_planner(planner, source="command line"))


def print_summary(result, targets: list[Path]) -> None:
    cfg = result.config
    plan = result.plan
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    alg = "DFMT*" if cfg.algorithm == "dfmt" else "DPRM*"
    conn = "optimal τ*" if cfg.connection == "optimal" else f"fixed τ = {cfg.tau:g}"
    table.add_row("problem", f"{result.problem.name} ({result.problem.system.describe()})")
    table.add_row("planner", f"{alg}, {conn}, N = {result.counts['samples']}, "
                             f"{cfg.sampler} samples, seed {cfg.seed}")
    table.add_row("threshold", result.roadmap.threshold.describe())
    if plan.solved:
        traj = result.trajectory
        table.add_row("status", "[green]solved[/]")
        table.add_row("cost", f"{traj.cost:.6g}  (duration {traj.duration:.6g} + control energy "
                              f"{traj.control_energy:.6g}), {plan.path.size - 1} segments")
        v = result.verification
        table.add_row("verified", f"{'collision-free' if v.collision_free else '[red]COLLISION[/]'}"
                                  f" at resolution {v.resolution:.3g}")
    else:
        table.add_row("status", f"[red]failed[/]: {plan.reason}")
    t = result.timing
    table.add_row("time", ", ".join(f"{k} {v:.3f}s" for k, v in t.items())
                  + f"  (total {sum(t.values()):.3f}s)")
    c = result.counts
    table.add_row("counts", f"{c['edges']:,} edges, {c['cost_evaluations']:,} cost evaluations, "
                            f"{c['collision_checks']:,} collision checks, tree {c['tree_size']:,}"
                            f" nodes")
    for note in result.notes:
        table.add_row("note", note)
    table.add_row("wrote", ", ".join(str(p) for p in targets))
    console.print(table)


@cache_app.command("build")
@user_errors
def cache_build(
    problem: Path = typer.Argument(..., help="The problem file (YAML): its system and bounds."),
    samples: int | None = typer.Option(None, "--samples", "-n",
                                       help="Number of samples N over the whole state space."),
    seed: int | None = typer.Option(None, help="Random seed of the sampler."),
    sampler: str | None = typer.Option(None, help="uniform | halton"),
    connection: str | None = typer.Option(None, help="optimal (τ*) | fixed"),
    tau: float | None = typer.Option(None, help="Arrival time of every edge (connection fixed)."),
    radius: str | None = typer.Option(
        None, help="Cost threshold: a number, 'theorem' or 'default' (calibrated)."),
    eta: float | None = typer.Option(None, help="η of the theorem's r_N."),
    k0: float | None = typer.Option(None, help="Neighbour-count constant of the default radius."),
    out: Path | None = typer.Option(
        None, "--out", "-o",
        help="Cache file [default: outputs/<name>/cache-<connection>-N<N>-seed<S>.npz]."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing cache file."),
) -> None:
    """Precompute the obstacle-independent neighbour cache for a problem's system and bounds.

    The N samples cover the whole state space (no obstacle checks), so one cache serves every
    obstacle set with the same system and bounds: `dfmt solve PROBLEM --cache FILE`.
    """
    from .cache import build_cache
    from .output import refuse_overwrite
    from .problem_io import load_problem

    prob = load_problem(problem)
    changes = dict(samples=samples, seed=seed, sampler=sampler, connection=connection,
                   tau=_positive(tau, "--tau"), eta=eta, k0=_positive(k0, "--k0"))
    prob = validated_overrides(prob, changes, _radius_option(radius))
    cfg = prob.planner
    path = out if out is not None else (Path("outputs") / prob.name /
                                        f"cache-{cfg.connection}-N{cfg.samples}-seed{cfg.seed}"
                                        ".npz")
    refuse_overwrite([path], force)
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err_console, transient=True) as progress:
        task = progress.add_task("starting", total=None)
        report = build_cache(prob, cfg, path,
                             progress=lambda msg: progress.update(task, description=msg))
    console.print(f"wrote {report.path}: {report.samples:,} samples, {report.edges:,} edges "
                  f"(mean {report.edges / report.samples:.1f} per sample), "
                  f"{report.bytes / 1e6:.1f} MB ({report.bytes / report.samples * 1000 / 1e6:.2f}"
                  f" MB per 1000 samples), built in {report.seconds:.2f} s; "
                  f"{report.threshold.describe()}", highlight=False)


@cache_app.command("info")
@user_errors
def cache_info(path: Path = typer.Argument(..., help="A cache file (.npz).")) -> None:
    """Show what a neighbour cache holds (and check that it is intact)."""
    from .cache import load_cache

    cache = load_cache(path)
    meta, deps = cache.meta, cache.deps
    N = int(deps["N"])
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    A = np.asarray(deps["A"])
    table.add_row("file", f"{path} ({path.stat().st_size / 1e6:.2f} MB), format "
                          f"{meta['format']} version {meta['version']}, intact")
    table.add_row("system", f"{meta.get('system_name', '?')}: n = {A.shape[0]}, "
                            f"m = {np.asarray(deps['B']).shape[1]}")
    for key in ("A", "B", "c", "R"):
        table.add_row(f"  {key}", np.array2string(np.asarray(deps[key]), precision=4,
                                                  max_line_width=200).replace("\n", " "))
    table.add_row("state bounds", f"lower {deps['lower']}, upper {deps['upper']}")
    table.add_row("samples", f"N = {N:,} over M ({deps['sampler']}, seed {deps['seed']})")
    variant = ("optimal τ*" if deps["connection"] == "optimal"
               else f"fixed τ = {deps['tau']:g}")
    table.add_row("connection", variant)
    th = meta["threshold"]
    details = ", ".join(f"{k}={v:.4g}" for k, v in th.get("details", {}).items())
    extra = f": {details}" if details else ""
    table.add_row("threshold", f"r = {deps['r']:.6g} ({th['mode']}{extra})")
    table.add_row("edges", f"{meta['edges']:,} (mean {meta['edges'] / max(N, 1):.1f} per sample)")
    table.add_row("built", f"in {meta['build_seconds']:.2f} s by dfmt {meta['dfmt_version']}")
    table.add_row("fingerprint", meta["fingerprint"])
    console.print(table)


@app.command()
@user_errors
def bench(
    problem: Path = typer.Argument(..., help="The problem file (YAML)."),
    samples: str = typer.Option("500,1000,2000,4000", help="Comma-separated sample counts N."),
    samples_fixed: str | None = typer.Option(
        None, help="Sample counts for the fixed-τ variants [default: --samples]."),
    runs: int = typer.Option(50, help="Independent solves per (variant, N)."),
    variants: str = typer.Option("dfmt-opt,dfmt-fixed,dprm-opt,dprm-fixed",
                                 help="Comma-separated: dfmt-opt, dfmt-fixed, dprm-opt, "
                                      "dprm-fixed."),
    cache: bool = typer.Option(False, "--cache/--no-cache",
                               help="Also run every variant with a neighbour cache (built "
                                    "before timing; build time reported separately)."),
    workers: int | None = typer.Option(None, help="Parallel solves [default: number of cores]."),
    seed: int = typer.Option(0, help="Seed of run 0 (run k uses seed + k, for every variant)."),
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Output directory [default: outputs/<name>/bench]."),
    force: bool = typer.Option(False, "--force", help="Overwrite earlier bench results."),
    quick: bool = typer.Option(False, "--quick",
                               help="A small preset (N = 300, 600; 3 runs): a smoke run."),
    executor: str = typer.Option("local", help="local (process pool) | dask"),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (--executor dask)."),
) -> None:
    """Monte Carlo comparison of DFMT*/DPRM* variants: cost vs time, success rate vs N.

    Writes runs.csv (one row per solve), summary.csv/summary.json (per variant and N),
    caches.csv (cache builds), cost_vs_time.png, success_vs_n.png and cost_vs_n.png.
    """
    from .bench import (
        QUICK,
        RUN_COLUMNS,
        BenchConfig,
        check_dask,
        default_workers,
        execute,
        parse_samples,
        parse_variants,
        summarise,
        write_csv,
        write_json,
    )
    from .bench_plots import plot_all
    from .output import refuse_overwrite
    from .problem_io import load_problem

    prob = load_problem(problem)
    if executor not in ("local", "dask"):
        raise DfmtError(f"must be 'local' or 'dask', got '{executor}'", field="--executor")
    n_values = QUICK["samples"] if quick else parse_samples(samples)
    n_runs = QUICK["runs"] if quick else runs
    if n_runs < 1:
        raise DfmtError(f"must be at least 1, got {n_runs}", field="--runs")
    if workers is not None and workers < 1:
        raise DfmtError(f"must be at least 1, got {workers}", field="--workers")
    if executor == "dask":
        check_dask(scheduler)
    fixed_values = (None if quick or samples_fixed is None else parse_samples(samples_fixed))
    cfg = BenchConfig(samples=tuple(n_values), runs=n_runs, variants=parse_variants(variants),
                      cache=cache, workers=workers or default_workers(), seed=seed,
                      samples_fixed=fixed_values)
    out_dir = out if out is not None else Path("outputs") / prob.name / "bench"
    names = ["runs.csv", "summary.csv", "summary.json", "caches.csv", "cost_vs_time.png",
             "success_vs_n.png", "cost_vs_n.png"]
    refuse_overwrite([out_dir / n for n in names], force)
    jobs = cfg.jobs()
    t0 = time.perf_counter()
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                  console=err_console, transient=True) as progress:
        task = progress.add_task(f"{len(jobs)} solves on {cfg.workers} worker(s)",
                                 total=len(jobs))
        rows, cache_rows = execute(
            prob, cfg, executor=executor, scheduler=scheduler,
            on_result=lambda row: progress.advance(task),
            progress=lambda msg: progress.update(task, description=msg))
    wall = time.perf_counter() - t0
    summary = summarise(rows, cache_rows)
    write_csv(out_dir / "runs.csv", rows, RUN_COLUMNS)
    cols = list(summary[0].keys()) if summary else []
    write_csv(out_dir / "summary.csv", summary, cols)
    write_csv(out_dir / "caches.csv", cache_rows,
              ["N", "seed", "connection", "build_seconds", "edges", "file_mb", "r"])
    write_json(out_dir / "summary.json", {
        "problem": prob.name, "source": prob.source, "samples": list(cfg.samples),
        "samples_fixed": list(cfg.samples_fixed or cfg.samples),
        "runs": cfg.runs, "variants": list(cfg.variants), "cache": cfg.cache,
        "workers": cfg.workers, "executor": executor, "seed": cfg.seed,
        "wall_seconds": wall, "summary": summary, "cache_builds": cache_rows})
    plot_all(summary, out_dir, prob.name)
    table = Table(title=f"{prob.name}: {cfg.runs} runs per (variant, N), {cfg.workers} "
                        f"worker(s) at once, {wall:.1f} s wall")
    for col in ("variant", "N", "success", "cost (mean ± SE)", "time s (mean ± SE)",
                "median s", "cache build s"):
        table.add_column(col, justify="left" if col == "variant" else "right")
    for srow in summary:
        table.add_row(srow["variant"], str(srow["N"]),
                      f"{srow['successes']}/{srow['runs']}",
                      _pm(srow["cost_mean"], srow["cost_se"]),
                      _pm(srow["time_mean"], srow["time_se"], 3),
                      f"{srow['time_median']:.3f}",
                      "" if np.isnan(srow["cache_build_seconds_mean"])
                      else f"{srow['cache_build_seconds_mean']:.2f}")
    console.print(table)
    crashed = [r for r in rows if str(r["error"]).startswith("crashed")]
    for r in crashed[:5]:
        err_console.print(f"[red]crash[/] {r['variant']} N={r['N']} run {r['run']}: {r['error']}")
    console.print(f"wrote {len(rows)} rows to {out_dir / 'runs.csv'}, summaries and figures in "
                  f"{out_dir}")
    if crashed:
        raise typer.Exit(code=1)


def _pm(mean: float, se: float, digits: int = 4) -> str:
    if np.isnan(mean):
        return "–"
    return f"{mean:.{digits}g} ± {se:.2g}" if not np.isnan(se) else f"{mean:.{digits}g}"


@app.command("bench-cache")
@user_errors
def bench_cache(
    problem: Path = typer.Argument(..., help="The problem file (YAML)."),
    samples: int = typer.Option(6000, "--samples", "-n", help="Cache size N."),
    repeats: int = typer.Option(3, help="Solves per variant (the best time is reported)."),
    large: int | None = typer.Option(None, help="Also build (only) a cache of this size."),
) -> None:
    """Cache build time and size, and solve time with vs without the cache (same run)."""
    from .bench_cache import run
    from .problem_io import load_problem

    prob = load_problem(problem)
    res = run(prob, samples, repeats=repeats)
    table = Table(title=f"neighbour cache on {prob.name} ({prob.planner.algorithm}, "
                        f"{prob.planner.connection})")
    for col in ("N", "edges", "build s", "file MB", "MB / 1000 samples", "peak RSS MB",
                "uncached solve s", "cached solve s", "ratio"):
        table.add_column(col, justify="right")
    table.add_row(f"{res.samples:,}", f"{res.edges:,}", f"{res.build_seconds:.2f}",
                  f"{res.file_mb:.1f}", f"{res.mb_per_1000:.2f}",
                  f"{res.peak_after_solves_mb:.0f}", f"{res.uncached_seconds:.3f}",
                  f"{res.cached_seconds:.3f}", f"{res.ratio:.1f}×")
    if large:
        big = run(prob, large, solve_too=False)
        table.add_row(f"{big.samples:,}", f"{big.edges:,}", f"{big.build_seconds:.2f}",
                      f"{big.file_mb:.1f}", f"{big.mb_per_1000:.2f}",
                      f"{big.peak_after_build_mb:.0f}", "", "", "")
    console.print(table)
    same = "identical" if res.same_cost else "DIFFERENT"
    console.print(f"like for like: the cached solve ({res.cached_seconds:.3f} s, incl. "
                  f"{res.cached_load_seconds:.3f} s loading) against the uncached solve on the "
                  f"same {res.free_samples:,} collision-free samples and threshold "
                  f"({res.uncached_seconds:.3f} s): {res.ratio:.1f}×, {same} cost "
                  f"{res.cost:.6g}", highlight=False)
    console.print(f"as a user would run it without the cache: `dfmt solve --samples "
                  f"{res.samples}` ({res.samples:,} collision-free samples, its own threshold) "
                  f"{res.user_seconds:.3f} s, cost {res.user_cost:.6g}: {res.user_ratio:.1f}×",
                  highlight=False)


@app.command("bench-steering")
@user_errors
def bench_steering(
    pairs: int = typer.Option(200_000, help="Pairs per batched τ* call."),
    baseline_pairs: int = typer.Option(200, help="Pairs for the per-pair baseline."),
    seed: int = typer.Option(0, help="Random seed for the pairs."),
    quick: bool = typer.Option(False, "--quick", help="Small sizes (a smoke run)."),
) -> None:
    """Throughput of batched τ* vs a naive per-pair minimize_scalar baseline, same run."""
    from .bench_steering import default_cases, run_case

    if quick:
        pairs, baseline_pairs = min(pairs, 20_000), min(baseline_pairs, 30)
    table = Table(title="batched τ* throughput (pairs/s), baseline measured in the same run")
    for col in ("system", "n", "method", "batched", "baseline", "ratio", "baseline missed"):
        table.add_column(col, justify="right" if col not in ("system", "method") else "left")
    for case in default_cases():
        res = run_case(case, pairs, baseline_pairs, seed)
        table.add_row(res.label, str(res.n), res.method, f"{res.batched_pairs_per_s:,.0f}",
                      f"{res.baseline_pairs_per_s:,.0f}", f"{res.ratio:,.0f}×",
                      f"{100 * res.baseline_worse:.1f}% of {res.baseline_pairs}")
    console.print(table)
    console.print("'baseline missed': pairs where the local minimize_scalar search returned a "
                  "higher cost than the global τ* search.")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
