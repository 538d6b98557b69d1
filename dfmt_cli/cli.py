"""The `dfmt` command line: parse the options, call one library function (commands.py), print
(display.py). Planner options are not written here: `planner_options` derives them from the
settings declaration (world/settings.py)."""

from __future__ import annotations

import functools
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from . import commands, display
from .errors import DfmtError
from .world.settings import settings_for

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Optimal kinodynamic planning (DFMT*, DPRM*) for linear affine systems with drift.",
)
cache_app = typer.Typer(no_args_is_help=True,
                        help="Obstacle-independent neighbour caches: build and inspect.")
app.add_typer(cache_app, name="cache")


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
        display.error(message)
        raise typer.Exit(code=2)

    return wrapper


def planner_options(command: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Give a command one option per planner setting it offers; the function receives them
    as one mapping, `overrides` (setting name → value, None where not given)."""
    settings = settings_for(command)

    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            overrides = {s.name: kwargs.pop(s.name) for s in settings}
            return func(*args, overrides=overrides, **kwargs)

        own = [p for p in inspect.signature(func).parameters.values() if p.name != "overrides"]
        extra = [inspect.Parameter(s.name, inspect.Parameter.KEYWORD_ONLY,
                                   annotation=s.option_type | None,
                                   default=typer.Option(None, *s.option_names, help=s.help,
                                                        metavar=s.metavar, show_default=False,
                                                        rich_help_panel="Planner settings"))
                 for s in settings]
        wrapper.__signature__ = inspect.Signature(own + extra)  # type: ignore[attr-defined]
        wrapper.__annotations__ = {p.name: p.annotation for p in own + extra}
        del wrapper.__wrapped__  # typer must read the new signature, not the original's
        return wrapper

    return decorate


PROBLEM = typer.Argument(..., help="The problem file (YAML, see problems/README.md).")
FORCE = typer.Option(False, "--force", help="Overwrite an earlier result.")


@app.command("solve")
@user_errors
@planner_options("solve")
def solve_command(
    problem: Path = PROBLEM,
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Output directory [default: outputs/<problem name>]."),
    force: bool = FORCE,
    cache: Path | None = typer.Option(None, help="A neighbour cache from `dfmt cache build`."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write plot.png."),
    *, overrides: dict[str, Any],
) -> None:
    """Plan a trajectory with DFMT*, DPRM* or BDFMT*; write trajectory.json and plot.png.

    Every planner setting of the problem file can be overridden here. The result directory is
    outputs/<problem name>/ unless --out is given; an existing result is never overwritten
    without --force.
    """
    with display.progress_display() as progress:
        outcome = commands.solve_file(problem, overrides, cache=cache, out=out, force=force,
                                      plot=plot, progress=progress)
    display.solve_summary(outcome.result, outcome.paths)
    if not outcome.result.solved:
        raise typer.Exit(code=1)


@cache_app.command("build")
@user_errors
@planner_options("cache build")
def cache_build_command(
    problem: Path = typer.Argument(..., help="The problem file (YAML): its system and bounds."),
    out: Path | None = typer.Option(
        None, "--out", "-o",
        help="Cache file [default: outputs/<name>/cache-<connection>-N<N>-seed<S>.npz]."),
    force: bool = FORCE,
    *, overrides: dict[str, Any],
) -> None:
    """Precompute the obstacle-independent neighbour cache for a problem's system and bounds.

    The N samples cover the whole state space (no obstacle checks), so one cache serves every
    obstacle set with the same system and bounds: `dfmt solve PROBLEM --cache FILE`.
    """
    with display.progress_display() as progress:
        report = commands.build_cache_file(problem, overrides, out=out, force=force,
                                           progress=progress)
    display.cache_built(report)


@cache_app.command("info")
@user_errors
def cache_info_command(path: Path = typer.Argument(..., help="A cache file (.npz).")) -> None:
    """Show what a neighbour cache holds (and check that it is intact)."""
    display.cache_info(commands.read_cache(path), path)


@app.command("bench")
@user_errors
@planner_options("bench")
def bench_command(
    problem: Path = PROBLEM,
    samples: str = typer.Option("500,1000,2000,4000", help="Comma-separated sample counts N."),
    samples_fixed: str | None = typer.Option(
        None, help="Sample counts for the fixed-τ variants [default: --samples]."),
    runs: int = typer.Option(50, help="Independent solves per (variant, N)."),
    variants: str = typer.Option("dfmt-opt,dfmt-fixed,dprm-opt,dprm-fixed",
                                 help="Comma-separated: dfmt-opt, dfmt-fixed, dprm-opt, "
                                      "dprm-fixed, bdfmt-opt, bdfmt-fixed, bdfmt-first-opt, "
                                      "bdfmt-first-fixed."),
    cache: bool = typer.Option(False, "--cache/--no-cache",
                               help="Also run every variant with a neighbour cache (built "
                                    "before timing; build time reported separately)."),
    workers: int | None = typer.Option(None, help="Parallel solves [default: number of cores]."),
    seed: int = typer.Option(0, help="Seed of run 0 (run k uses seed + k, for every variant)."),
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Output directory [default: outputs/<name>/bench]."),
    force: bool = FORCE,
    quick: bool = typer.Option(False, "--quick",
                               help="A small preset (N = 300, 600; 3 runs): a smoke run."),
    executor: str = typer.Option("local", help="local (process pool) | dask"),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (--executor dask)."),
    *, overrides: dict[str, Any],
) -> None:
    """Monte Carlo comparison of DFMT*/DPRM*/BDFMT* variants: cost vs time, success vs N.

    Writes runs.csv (one row per solve), summary.csv/summary.json (per variant and N),
    caches.csv (cache builds), cost_vs_time.png, success_vs_n.png and cost_vs_n.png. The
    planner settings given here apply to every variant.
    """
    with display.progress_display(description="building caches") as progress:
        outcome = commands.bench_file(
            problem, overrides, samples=samples, samples_fixed=samples_fixed, runs=runs,
            variants=variants, cache=cache, workers=workers, seed=seed, out=out, force=force,
            quick=quick, executor=executor, scheduler=scheduler, progress=progress)
    display.bench_summary(outcome)
    if outcome.crashed:
        raise typer.Exit(code=1)


@app.command("bench-cache")
@user_errors
def bench_cache_command(
    problem: Path = PROBLEM,
    samples: int = typer.Option(6000, "--samples", "-n", help="Cache size N."),
    repeats: int = typer.Option(3, help="Solves per variant (the best time is reported)."),
    large: int | None = typer.Option(None, help="Also build (only) a cache of this size."),
) -> None:
    """Cache build time and size, and solve time with vs without the cache (same run)."""
    display.bench_cache_summary(*commands.bench_cache_file(problem, samples=samples,
                                                           repeats=repeats, large=large))


@app.command("bench-steering")
@user_errors
def bench_steering_command(
    pairs: int = typer.Option(200_000, help="Pairs per batched τ* call."),
    baseline_pairs: int = typer.Option(200, help="Pairs for the per-pair baseline."),
    seed: int = typer.Option(0, help="Random seed for the pairs."),
    quick: bool = typer.Option(False, "--quick", help="Small sizes (a smoke run)."),
) -> None:
    """Throughput of batched τ* vs a naive per-pair minimize_scalar baseline, same run."""
    display.steering_summary(commands.bench_steering(pairs=pairs, baseline_pairs=baseline_pairs,
                                                     seed=seed, quick=quick))


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
