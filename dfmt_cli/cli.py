"""The `dfmt` command line: a thin layer that parses options, calls the library, prints, writes."""

from __future__ import annotations

import dataclasses
import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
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

console = Console()
err_console = Console(stderr=True)


def user_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's own errors into one readable line on stderr and exit code 2."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DfmtError as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(code=2) from None

    return wrapper


def _not_yet(what: str) -> None:
    err_console.print(f"[yellow]{what} is not yet available in this version.[/]")
    raise typer.Exit(code=2)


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

        roadmap, message = roadmap_from_cache(cache, prob)
        console.print(message)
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
def cache_build(problem: str = typer.Argument(..., help="The problem file (YAML).")) -> None:
    """Precompute the obstacle-independent neighbour sets and costs for a problem's system."""
    _not_yet("dfmt cache build")


@cache_app.command("info")
@user_errors
def cache_info(path: str = typer.Argument(..., help="A cache file.")) -> None:
    """Show what a neighbour cache holds."""
    _not_yet("dfmt cache info")


@app.command()
@user_errors
def bench(problem: str = typer.Argument(..., help="The problem file (YAML).")) -> None:
    """Monte Carlo comparison of DFMT*/DPRM* variants (cost vs time, success vs N)."""
    _not_yet("dfmt bench")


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
