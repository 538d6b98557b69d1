"""The `dfmt` command line: a thin layer that parses options, calls the library, prints, writes."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console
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


@app.command()
@user_errors
def solve(problem: str = typer.Argument(..., help="The problem file (YAML).")) -> None:
    """Plan a trajectory for a YAML problem with DFMT* or DPRM* (JSON + PNG outputs)."""
    _not_yet("dfmt solve")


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
