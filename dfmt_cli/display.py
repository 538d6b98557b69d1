"""What the CLI shows: the consoles, the progress display, and one summary per command.

Every string that comes from the user (paths, names, messages quoting their input) reaches
Rich through `escape`, so brackets in it are shown, never read as markup. Three modes
(`configure`): the normal tables; quiet (errors only); JSON (one object per command on
stdout, for scripts; errors as {"status": "error", "error": …} too).
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    ProgressColumn,
    SpinnerColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
)
from rich.progress import Progress as RichProgress
from rich.table import Table
from rich.text import Text

from . import compiling
from .clock import since_start
from .files import plain
from .planning.planners import connection_label, variant_label
from .planning.threshold import CostThreshold
from .progress import Progress, silent
from .provenance import server as served_by

console: Console
err_console: Console


def open_consoles() -> None:
    """The consoles of this process's standard output and error, as they are now (a command
    run by a server opens them again on its client's terminal: server.py)."""
    global console, err_console
    # Piped into a log (CI), Rich would assume 80 columns and cut table figures short with
    # "…"; lines are wide enough there, and their trailing padding is stripped (`emit`).
    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
    err_console = Console(stderr=True)


open_consoles()
_mode = {"quiet": False, "json": False}


def configure(*, quiet: bool = False, as_json: bool = False) -> None:
    """Choose what the commands print: the tables, errors only (quiet) or one JSON object."""
    _mode.update(quiet=quiet or as_json, json=as_json)


def emit(renderable: Any) -> None:
    """Print to stdout; off a terminal without the padding Rich puts after each cell."""
    if console.is_terminal:
        console.print(renderable)
        return
    with console.capture() as captured:
        console.print(renderable)
    text = "\n".join(line.rstrip() for line in captured.get().splitlines())
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def show(record: dict[str, Any]) -> bool:
    """In JSON mode print `record` (the command's summary) and return False; quiet: False;
    else True (the caller prints its tables)."""
    if _mode["json"]:
        sys.stdout.write(json.dumps(plain(record), allow_nan=False) + "\n")
        sys.stdout.flush()
    return not _mode["quiet"]


def error(message: str) -> None:
    if _mode["json"]:
        show({"status": "error", "error": message})
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)


class _Remaining(ProgressColumn):
    """The estimated time left, shown only while the work is countable."""

    def render(self, task: Task) -> Text:
        if task.total is None or task.time_remaining is None:
            return Text("")
        return Text(f"ETA {int(task.time_remaining) // 60}:{int(task.time_remaining) % 60:02d}",
                    style="progress.remaining")


@contextlib.contextmanager
def progress_display(description: str = "starting") -> Iterator[Progress]:
    """A transient progress line on stderr for the library's Progress callback: the message,
    and when the work is countable a bar, "done / total" and an ETA. Off a terminal (a log,
    a pipe) it would show nothing but leave an empty line before the command's output."""
    if _mode["quiet"] or not err_console.is_terminal:
        yield silent
        return
    columns = [SpinnerColumn(), TextColumn("{task.description}"), BarColumn(bar_width=24),
               TextColumn("{task.fields[count]}"), TimeElapsedColumn(), _Remaining()]
    shown = {"message": description, "compiling": False}

    def describe() -> str:  # what the line says it waits for (compiling.py)
        return escape(shown["message"] + (" · compiling kernels (once per install)"
                                           if shown["compiling"] else ""))

    with RichProgress(*columns, console=err_console, transient=True) as bar:
        task = bar.add_task(describe(), total=None, count="")

        def report(message: str, done: int | None = None, total: int | None = None) -> None:
            counted = done is not None and total is not None
            shown["message"] = message
            bar.update(task, description=describe(), total=total if counted else None,
                       completed=done if counted else 0,
                       count=f"{done:,}/{total:,}" if counted else "")

        def compiles(started: bool) -> None:
            shown["compiling"] = started
            bar.update(task, description=describe())

        with compiling.watching(compiles):
            yield report


def compiled_note(seconds: float) -> str:
    """What a command says of the seconds it spent compiling kernels (compiling.py); nothing
    when it only loaded them."""
    if seconds < 0.005:
        return ""
    return (f"{seconds:.2f}s of it compiling kernels (the first run after an install or upgrade: "
            f"later runs load them)")


def loaded_note(wall: dict[str, float]) -> str:
    """What the wall line says of the seconds the solve's phases spent loading compiled
    kernels from the cache (compiling.py; on a first run, writing them to it too); nothing
    when the process had them already (a server's fork, a second solve)."""
    seconds = wall.get("loading", 0.0)
    if seconds < 0.005:
        return ""
    what = "loading and caching" if wall.get("compiling", 0.0) >= 0.005 else "loading"
    return f" ({seconds:.2f}s of it {what} compiled kernels, in the phases that first use them)"


def _table() -> Table:
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    return table


def solve_record(result: Any, paths: list[Path]) -> dict[str, Any]:
    """The one-object summary of `dfmt solve --json`."""
    plan, traj, th = result.plan, result.trajectory, result.roadmap.threshold
    record = {"problem": result.problem.name, "status": plan.status, "reason": plan.reason or None,
              "cost": traj.cost if traj is not None else None,
              "duration": traj.duration if traj is not None else None,
              "control_energy": traj.control_energy if traj is not None else None,
              "segments": plan.path.size - 1 if plan.solved else 0,
              "cost_threshold": th.value, "cost_threshold_mode": th.mode,
              "counts": result.counts, "seconds": sum(result.timing.values()),
              "compiling_seconds": result.wall.get("compiling", 0.0),
              "loading_seconds": result.wall.get("loading", 0.0),
              "outputs": [str(p) for p in paths]}
    if result.verification is not None:
        record["collision_free_at_finer_resolution"] = result.verification.collision_free
        if result.verification.within_control_bounds is not None:
            record["within_control_bounds"] = result.verification.within_control_bounds
    if result.closest is not None:
        c = result.closest
        record["closest"] = {"state": c.state.tolist(), "distance_to_goal": c.distance}
        record["hints"] = result.hints()
    if result.refinement is not None:
        record["refinement"] = result.refinement.record()
    if result.anytime is not None:
        record["anytime"] = result.anytime.record()
        record["history"] = [b.record() for b in result.history]
    return record


def _control_ranges(problem: Any, v: Any) -> str:
    """u's range per channel along the path, and the bounds when there are any."""
    s, cb = problem.system, problem.control_bounds
    parts = []
    for j, name in enumerate(s.control_names):
        unit = f" {s.control_units[j]}" if s.control_units[j] else ""
        text = f"{name} in [{v.control_min[j]:.4g}, {v.control_max[j]:.4g}]{unit}"
        if cb is not None:
            text += f" (bounds [{cb.lower[j]:.4g}, {cb.upper[j]:.4g}])"
        parts.append(text)
    return "; ".join(parts) + ("" if v.control_exact else " (sampled: A is not nilpotent)")


def solve_summary(result: Any, paths: list[Path]) -> None:
    if not show(solve_record(result, paths)):
        return
    cfg = result.config
    plan = result.plan
    table = _table()
    table.add_row("problem", escape(f"{result.problem.name} ({result.problem.system.describe()})"))
    table.add_row("planner", f"{variant_label(cfg.algorithm, cfg.connection, cfg.tau)}, "
                             f"N = {result.counts['samples']}, {cfg.sampler} samples, "
                             f"seed {cfg.seed}")
    table.add_row("threshold", result.roadmap.threshold.describe())
    if result.anytime is not None:  # what a time-limited solve did, batch by batch
        for i, line in enumerate(result.anytime.describe()):
            table.add_row("" if i else "anytime", escape(line))
    if plan.solved:
        traj = result.trajectory
        table.add_row("status", "[green]solved[/]")
        table.add_row("cost", f"{traj.cost:.6g}  (duration {traj.duration:.6g} + control energy "
                              f"{traj.control_energy:.6g}), {plan.path.size - 1} segments")
        v = result.verification
        within = {None: "", True: ", within the control bounds",
                  False: ", [red]OUTSIDE THE CONTROL BOUNDS[/]"}[v.within_control_bounds]
        table.add_row("verified", f"{'collision-free' if v.collision_free else '[red]COLLISION[/]'}"
                                  f" at resolution {v.resolution:.3g}{within}")
        table.add_row("controls", escape(_control_ranges(result.problem, v)))
        if (ref := result.refinement) is not None:
            d = ref.descent
            table.add_row(ref.method, f"{ref.cost_before:.6g} → {ref.total:.6g} "
                          f"({100 * (ref.total / ref.cost_before - 1):+.2f}%): "
                          + (f"{ref.moved} waypoints moved in {d.sweeps} sweeps, " if d else "")
                          + f"{ref.segments_before} → {ref.keep.size - 1} segments, "
                          f"{ref.shortcut.checked} of {ref.shortcut.tried} shortcuts checked")
    else:
        table.add_row("status", f"[red]failed[/]: no path found ({escape(plan.reason)})")
        c = result.closest
        names = result.problem.system.state_names
        state = ", ".join(f"{k} = {v:.3g}" for k, v in zip(names, c.state, strict=True))
        table.add_row("reached", escape(f"{plan.tree_size:,} of {result.counts['nodes']:,} nodes;"
                                        f" the closest to the goal is {c.distance:.3g} from it "
                                        f"({state})"))
        for hint in result.hints():
            table.add_row("try", escape(hint))
    t = result.timing
    table.add_row("time", ", ".join(f"{k} {v:.3f}s" for k, v in t.items())
                  + f"  (total {sum(t.values()):.3f}s)")
    if result.wall:
        run = result.anytime
        solving = f"the solve{loaded_note(result.wall)}" if run is None else (
            f"loading this problem's kernels {run.warm_up:.2f}s, planning {run.elapsed:.2f}s "
            f"(limit {run.time_limit:g}s)")
        served = served_by()
        start = (f"start-up and imports {result.wall['startup']:.2f}s" if served is None else
                 f"start-up {result.wall['startup']:.2f}s (run by dfmt server {served})")
        compiled = compiled_note(result.wall.get("compiling", 0.0))
        table.add_row("wall", f"{since_start():.2f}s for the whole command: {start}, "
                              f"numba's start-up {result.wall['kernels']:.2f}s, then "
                              f"{solving}, then writing "
                              f"{since_start() - result.wall['before_writing']:.2f}s"
                              + (f"; {compiled}" if compiled else ""))
    c = result.counts
    table.add_row("counts", f"{c['edges']:,} edges, {c['cost_evaluations']:,} cost evaluations, "
                            f"{c['collision_checks']:,} collision checks, tree {c['tree_size']:,}"
                            f" nodes")
    if result.problem.control_bounds is not None:
        table.add_row("rejected", f"of {c['collision_edges_checked']:,} edges checked: "
                                  f"{c['control_rejected_edges']:,} by the control bounds, "
                                  f"{c['collision_rejected_edges']:,} by obstacles or the state "
                                  f"bounds")
    for note in result.notes:
        table.add_row("note", escape(note))
    table.add_row("wrote", escape(", ".join(str(p) for p in paths)))
    emit(table)


def export_summary(report: Any) -> None:
    record = {"status": "exported", "path": str(report.path), "rows": report.rows,
              "columns": list(report.columns), "dt": report.dt, "duration": report.duration}
    if show(record):
        emit(escape(f"wrote {report.path}: {report.rows:,} rows every {report.dt:g} s over "
                     f"{report.duration:.6g} s (and the end time), columns "
                     f"{', '.join(report.columns)}"))


def verify_summary(verdict: Any, path: Path) -> None:
    record = {"path": str(path), "status": "verified" if verdict.ok else "failed",
              "checks": verdict.checks, "failed": [str(f) for f in verdict.findings],
              "segments": verdict.segments, "reported_cost": verdict.reported_cost,
              "integrated_cost": verdict.integrated_cost, "resolution": verdict.resolution,
              "worst": verdict.worst}
    if not show(record):
        return
    for finding in verdict.findings:
        emit(f"[red]FAILED[/] {escape(str(finding))}")
    if verdict.ok:
        w = verdict.worst
        emit(escape(
            f"verified {path}: {verdict.checks} checks passed over {verdict.segments} segments "
            f"(solve_ivp, bounds and obstacles every {verdict.resolution:.3g} in position); "
            f"cost {verdict.integrated_cost:.9g} integrated, {verdict.reported_cost:.9g} "
            f"reported; largest relative deviations: end states {w.get('end_state', 0):.1e}, "
            f"samples {max(w.get('sample_state', 0), w.get('sample_control', 0)):.1e}"
            + (f", control range {w['control_range']:.1e}" if "control_range" in w else "")
            + ("; within the control bounds" if "control_excess" in w else "")))
    else:
        emit(escape(f"{path}: {len(verdict.findings)} of {verdict.checks} checks failed"))


def cache_built(report: Any) -> None:
    meta = report.cache.meta
    n = report.samples
    if not show({"status": "built", "path": str(report.path), "samples": n,
                  "edges": report.edges, "bytes": report.bytes,
                  "build_seconds": meta["build_seconds"], "compiling_seconds": report.compiling,
                  "cost_threshold": report.cache.cost_threshold, "threshold": meta["threshold"]}):
        return
    emit(escape(
        f"wrote {report.path}: {n:,} samples, {report.edges:,} edges (mean "
        f"{report.edges / n:.1f} per sample), {report.bytes / 1e6:.1f} MB "
        f"({report.bytes / n * 1000 / 1e6:.2f} MB per 1000 samples), built in "
        f"{meta['build_seconds']:.2f} s"
        + (f" ({compiled_note(report.compiling)})" if compiled_note(report.compiling) else "")
        + f"; {CostThreshold(report.cache.cost_threshold, **meta['threshold']).describe()}"))


def cache_info(cache: Any, path: Path) -> None:
    meta, deps = cache.meta, cache.deps
    N = cache.num_samples
    if not show({"path": str(path), "bytes": path.stat().st_size, **meta}):
        return
    table = _table()
    A = np.asarray(deps["A"])
    table.add_row("file", escape(f"{path} ({path.stat().st_size / 1e6:.2f} MB), format "
                                 f"{meta['format']} version {meta['version']}, intact"))
    table.add_row("system", escape(f"{meta.get('system_name', '?')}: n = {A.shape[0]}, "
                                   f"m = {np.asarray(deps['B']).shape[1]}"))
    for key in ("A", "B", "c", "R"):
        table.add_row(f"  {key}", np.array2string(np.asarray(deps[key]), precision=4,
                                                  max_line_width=200).replace("\n", " "))
    table.add_row("state bounds", f"lower {deps['lower']}, upper {deps['upper']}")
    table.add_row("samples", escape(f"N = {N:,} over M ({deps['sampler']}, seed {deps['seed']})"))
    table.add_row("connection", connection_label(deps["connection"], deps["tau"]))
    th = meta["threshold"]
    details = ", ".join(f"{k}={v:.4g}" for k, v in th.get("details", {}).items())
    extra = f": {details}" if details else ""
    table.add_row("threshold", escape(f"r = {deps['r']:.6g} ({th['mode']}{extra})"))
    table.add_row("edges", f"{meta['edges']:,} (mean {meta['edges'] / max(N, 1):.1f} per sample)")
    table.add_row("built", escape(f"in {meta['build_seconds']:.2f} s by dfmt "
                                  f"{meta['dfmt_version']}"))
    table.add_row("fingerprint", escape(str(meta["fingerprint"])))
    emit(table)
