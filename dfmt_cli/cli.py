"""The `dfmt` command line: parse the options, call one library function (commands.py), print
(display.py). Planner options are not written here: `planner_options` derives them from the
settings declaration (world/settings.py); `command` (cli_support.py) gives every command its
help, an example, -q/--quiet, --json and the one-line error handling."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from . import cli_server, commands, display, display_bench
from .cli_support import add_options, choices, command, keyword, run_command_line, show_version
from .world.settings import settings_for

app = typer.Typer(no_args_is_help=True)
cache_app = typer.Typer(no_args_is_help=True,
                        help="Obstacle-independent neighbour caches: build and inspect.")
app.add_typer(cache_app, name="cache")
app.add_typer(cli_server.server_app, name="server")


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=show_version, is_eager=True,
                                       help="Show the version and exit.")) -> None:
    """Optimal kinodynamic planning (DFMT*, DPRM*) for linear affine systems with drift."""


def planner_options(command: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Give a command one option per planner setting it offers; the function receives them
    as one mapping, `overrides` (setting name → value, None where not given). Enumerated
    settings are choices; every option's help shows its default."""

    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        params = [keyword(s.name, (choices(s.name, s.choices) if s.choices else s.option_type)
                          | None,
                           typer.Option(None, *s.option_names, help=s.help,
                                        metavar=None if s.choices else s.metavar,
                                        show_default=s.shown_default,
                                        rich_help_panel="Planner settings"))
                  for s in settings_for(command)]
        return add_options(func, params,
                            lambda taken, args, kwargs: func(*args, overrides=taken, **kwargs))

    return decorate


TABLE_FORMATS = choices("format", ("csv", "npz"))
EXECUTORS = choices("executor", ("local", "dask"))
PROBLEM = typer.Argument(..., help="The problem file (YAML, see problems/README.md).")
FORCE = typer.Option(False, "--force", help="Overwrite an earlier result.")
MAX_MEMORY = typer.Option(None, "--max-memory", metavar="SIZE", show_default="what this process "
                          "can get", help="Refuse a run whose memory estimate exceeds SIZE (2G, "
                                          "800M, …).")

OUT_DIRECTORY = typer.Option(None, "--out", "-o", help="Output directory.",
                             show_default="outputs/<problem name>")
TIME_LIMITS = typer.Option(None, help="Comma-separated time budgets (s): every variant under "
                           "each, and the self-tuning anytime solve.", show_default="none")
K0S = typer.Option(None, "--k0s", help="k0 grid of the fixed-N solves: 4,8,16", show_default="none")


@command(app, "solve", "dfmt solve problems/maze_di.yaml --samples 4000 --out outputs/maze_4000")
@planner_options("solve")
def solve_command(
    problem: Path = PROBLEM,
    out: Path | None = OUT_DIRECTORY,
    force: bool = FORCE,
    cache: Path | None = typer.Option(None, help="A neighbour cache from `dfmt cache build`.",
                                      show_default="none"),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write plot.png and timeseries.png."),
    max_memory: str | None = MAX_MEMORY,
    *, overrides: dict[str, Any],
) -> None:
    """Plan a trajectory with DFMT*, DPRM* or BDFMT*; write trajectory.json, plot.png and
    timeseries.png.

    Every planner setting of the problem file can be overridden here. The result directory is
    outputs/<problem name>/ unless --out is given; an existing result is never overwritten
    without --force. Exit code 1: no path found (the summary says what was reached and what
    to try).
    """
    with display.progress_display() as progress:
        outcome = commands.solve_file(problem, overrides, cache=cache, out=out, force=force,
                                      plot=plot, progress=progress, max_memory=max_memory)
    display.solve_summary(outcome.result, outcome.paths)
    if not outcome.result.solved:
        raise typer.Exit(code=1)


@command(app, "verify", "dfmt verify outputs/maze_di/trajectory.json")
def verify_command(
    trajectory: Path = typer.Argument(..., help="A trajectory.json (from anywhere)."),
    resolution: float | None = typer.Option(
        None, help="Largest position step of the bound and obstacle checks.",
        show_default="the file's collision resolution / 10"),
    tolerance: float | None = typer.Option(
        None, help="Relative tolerance of the state, control and cost comparisons.",
        show_default="1e-6"),
) -> None:
    """Re-check a trajectory.json on its own, sharing no code with the planner: integrate its
    controls with solve_ivp; check segment ends and costs, bounds and obstacles finely, the
    samples and the reported cost.

    Exit code 0: every check passed; 1: one line per failed check; 2: an unreadable file.
    """
    verdict = commands.verify_file(trajectory, resolution=resolution, tolerance=tolerance)
    display.verify_summary(verdict, trajectory)
    if not verdict.ok:
        raise typer.Exit(code=1)


@command(app, "export", "dfmt export outputs/maze_di/trajectory.json --format csv --dt 0.01")
def export_command(
    trajectory: Path = typer.Argument(..., help="A trajectory.json of a solved problem."),
    fmt: TABLE_FORMATS = typer.Option("csv", "--format", "-f", help="Table format."),
    dt: float = typer.Option(0.01, help="Time step of the rows (seconds)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Output file.",
                                    show_default="next to the trajectory: trajectory.<format>"),
    force: bool = FORCE,
) -> None:
    """Write the trajectory as a fixed-step table t, <states>, <controls> (CSV or .npz), each
    row computed by the steering core (not interpolated), the last at the end time."""
    display.export_summary(commands.export_file(trajectory, fmt=fmt, dt=dt, out=out,
                                                force=force))


@command(cache_app, "build", "dfmt cache build problems/maze_di.yaml --samples 6000")
@planner_options("cache build")
def cache_build_command(
    problem: Path = typer.Argument(..., help="The problem file (YAML): its system and bounds."),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Cache file.",
        show_default="outputs/<name>/cache-<connection>-N<N>-seed<S>.npz"),
    force: bool = FORCE,
    max_memory: str | None = MAX_MEMORY,
    *, overrides: dict[str, Any],
) -> None:
    """Precompute the obstacle-independent neighbour cache for a problem's system and bounds.

    The N samples cover the whole state space (no obstacle checks), so one cache serves every
    obstacle set with the same system and bounds: `dfmt solve PROBLEM --cache FILE`.
    """
    with display.progress_display() as progress:
        report = commands.build_cache_file(problem, overrides, out=out, force=force,
                                           progress=progress, max_memory=max_memory)
    display.cache_built(report)


@command(cache_app, "info", "dfmt cache info outputs/maze_di/cache-optimal-N6000-seed0.npz")
def cache_info_command(path: Path = typer.Argument(..., help="A cache file (.npz)."),
                       max_memory: str | None = MAX_MEMORY) -> None:
    """Show what a neighbour cache holds (and check that it is intact)."""
    display.cache_info(commands.read_cache(path, max_memory), path)


@command(app, "bench", "dfmt bench problems/maze_di.yaml --quick --planner-arena maze.db")
@planner_options("bench")
def bench_command(
    problem: Path = PROBLEM,
    samples: str = typer.Option("500,1000,2000,4000", help="Comma-separated sample counts N."),
    samples_fixed: str | None = typer.Option(
        None, help="Sample counts for the fixed-τ variants.", show_default="--samples"),
    runs: int = typer.Option(50, help="Independent solves per (variant, N)."),
    variants: str = typer.Option("dfmt-opt,dfmt-fixed,dprm-opt,dprm-fixed",
                                 help="Comma-separated: dfmt-opt, dfmt-fixed, dprm-opt, "
                                      "dprm-fixed, bdfmt-opt, bdfmt-fixed, bdfmt-first-opt, "
                                      "bdfmt-first-fixed."),
    cache: bool = typer.Option(False, "--cache/--no-cache",
                               help="Also run every variant with a neighbour cache (built "
                                    "before timing; build time reported separately)."),
    workers: int | None = typer.Option(None, help="Parallel solves.",
                                       show_default="the number of cores"),
    seed: int = typer.Option(0, help="Seed of run 0 (run k uses seed + k, for every variant)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Output directory.",
                                    show_default="outputs/<problem name>/bench"),
    force: bool = FORCE,
    quick: bool = typer.Option(False, "--quick",
                               help="A small preset (N = 300, 600; 3 runs): a smoke run."),
    executor: EXECUTORS = typer.Option(
        "local", help="local: a process pool; dask: an existing Dask cluster."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (--executor dask).",
                                         show_default="none"),
    planner_arena: Path | None = typer.Option(
        None, help="Also write the runs as an OMPL benchmark database (SQLite) for Planner "
                   "Arena.", show_default="none"),
    max_memory: str | None = MAX_MEMORY,
    time_limits: str | None = TIME_LIMITS, k0s: str | None = K0S,
    *, overrides: dict[str, Any],
) -> None:
    """Monte Carlo comparison of DFMT*/DPRM*/BDFMT* variants: cost vs time, success vs N.

    Writes runs.csv (one row per solve), summary.csv/summary.json (per variant and N),
    caches.csv (cache builds), cost_vs_time.png, success_vs_n.png, cost_vs_n.png (and with
    --time-limits budgets.csv, cost_vs_budget.png, success_vs_budget.png). The planner settings
    given here apply to every variant.
    """
    with display.progress_display(description="building caches") as progress:
        outcome = commands.bench_file(
            problem, overrides, samples=samples, samples_fixed=samples_fixed, runs=runs,
            variants=variants, cache=cache, workers=workers, seed=seed, out=out, force=force,
            quick=quick, executor=executor, scheduler=scheduler, progress=progress,
            planner_arena=planner_arena, max_memory=max_memory, time_limits=time_limits, k0s=k0s)
    display_bench.bench_summary(outcome)
    if outcome.crashed:
        raise typer.Exit(code=1)


@command(app, "bench-cache", "dfmt bench-cache problems/maze_di.yaml --samples 6000")
def bench_cache_command(
    problem: Path = PROBLEM,
    samples: int = typer.Option(6000, "--samples", "-n", help="Cache size N."),
    repeats: int = typer.Option(3, help="Solves per variant (the best time is reported)."),
    large: int | None = typer.Option(None, help="Also build (only) a cache of this size.",
                                     show_default="none"),
    max_memory: str | None = MAX_MEMORY,
) -> None:
    """Cache build time and size, and solve time with vs without the cache (same run)."""
    display_bench.bench_cache_summary(*commands.bench_cache_file(
        problem, samples=samples, repeats=repeats, large=large, max_memory=max_memory))


@command(app, "bench-steering", "dfmt bench-steering --pairs 1000000 --baseline-pairs 100")
def bench_steering_command(
    pairs: int = typer.Option(200_000, help="Pairs per batched τ* call."),
    baseline_pairs: int = typer.Option(200, help="Pairs for the per-pair baseline."),
    seed: int = typer.Option(0, help="Random seed for the pairs."),
    quick: bool = typer.Option(False, "--quick", help="Small sizes (a smoke run)."),
    max_memory: str | None = MAX_MEMORY,
) -> None:
    """Throughput of batched τ* vs a naive per-pair minimize_scalar baseline, same run."""
    display_bench.steering_summary(commands.bench_steering(
        pairs=pairs, baseline_pairs=baseline_pairs, seed=seed, quick=quick,
        max_memory=max_memory))


def main() -> None:
    run_command_line(app)


if __name__ == "__main__":
    main()
