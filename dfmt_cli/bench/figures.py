"""The bench figures: cost vs time (the paper's Fig. 1 top), success rate vs N, cost vs N."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..files import atomic_write
from .monte_carlo import label

_STYLES = {"dfmt-opt": ("tab:blue", "o"), "dfmt-fixed": ("tab:orange", "s"),
           "dprm-opt": ("tab:green", "^"), "dprm-fixed": ("tab:red", "D"),
           "bdfmt-opt": ("tab:purple", "v"), "bdfmt-fixed": ("tab:brown", "P"),
           "bdfmt-first-opt": ("tab:pink", "<"), "bdfmt-first-fixed": ("tab:olive", ">")}


def _style(variant: str) -> dict:
    base = variant.replace("+cache", "")
    color, marker = _STYLES.get(base, ("0.3", "x"))
    cached = variant.endswith("+cache")
    return dict(color=color, marker=marker, linestyle="--" if cached else "-",
                markerfacecolor="white" if cached else color)


def _by_variant(summary: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for s in summary:
        out.setdefault(s["variant"], []).append(s)
    for rows in out.values():
        rows.sort(key=lambda s: s["N"])
    return out


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))


def _nan(x) -> float:
    return math.nan if x is None or x == "" else float(x)


def plot_all(summary: list[dict], directory: Path, title: str) -> list[Path]:
    groups = _by_variant(summary)
    workers = summary[0]["workers"] if summary else 1
    paths = []

    fig = Figure(figsize=(8, 6))
    ax = fig.subplots()
    for variant, rows in groups.items():
        t = np.array([_nan(r["time_mean"]) for r in rows])
        c = np.array([_nan(r["cost_mean"]) for r in rows])
        ax.errorbar(t, c, xerr=[_nan(r["time_se"]) for r in rows],
                    yerr=[_nan(r["cost_se"]) for r in rows], capsize=3, label=label(variant),
                    **_style(variant))
        for r, x, y in zip(rows, t, c, strict=True):
            if np.isfinite(x) and np.isfinite(y):
                ax.annotate(f"{r['N']}", (x, y), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color=_style(variant)["color"])
    ax.set_xscale("log")
    ax.set_xlabel(f"computation time per solve [s] ({workers} worker(s) at once; mean ± 1 SE)")
    ax.set_ylabel("solution cost (successful runs; mean ± 1 SE)")
    ax.set_title(f"{title}: cost vs time (labels: N)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(directory / "cost_vs_time.png")
    _save(fig, paths[-1])

    for key, ylabel, name in (("success_rate", "success rate", "success_vs_n.png"),
                              ("cost_mean", "solution cost (mean ± 1 SE)", "cost_vs_n.png")):
        fig = Figure(figsize=(8, 5))
        ax = fig.subplots()
        for variant, rows in groups.items():
            n = [r["N"] for r in rows]
            y = [_nan(r[key]) for r in rows]
            err = [_nan(r["cost_se"]) for r in rows] if key == "cost_mean" else None
            ax.errorbar(n, y, yerr=err, capsize=3, label=label(variant), **_style(variant))
        ax.set_xscale("log")
        ax.set_xlabel("number of samples N")
        ax.set_ylabel(ylabel)
        if key == "success_rate":
            ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"{title}: {ylabel.split(' (')[0]} vs N")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(directory / name)
        _save(fig, paths[-1])
    return paths


_SIZE_COLOURS = ("tab:purple", "tab:green", "tab:orange", "tab:red", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan", "tab:gray")
_K0_MARKERS = ("o", "s", "^", "D", "v", "P")


def plot_budgets(summary: list[dict], directory: Path, title: str) -> list[Path]:
    """cost_vs_budget.png and success_vs_budget.png (bench/budgets.py): one panel per planner
    variant; each fixed (N, k0) a thin line (colour: N, dashes and markers: k0; in the cost
    panel only under the budgets where every run finished), the best fixed cell under each
    budget a dashed black line, the anytime solve a thick line of its own (mean ± 1 SE)."""
    from matplotlib.ticker import NullFormatter

    from .budgets import _by
    from .monte_carlo import base_variant

    panels = _by(summary, lambda s: base_variant(s["variant"]) + (
        "+cache" if "+cache" in s["variant"] else ""))
    sizes = sorted({s["N"] for s in summary if s["kind"] == "fixed"})
    k0s = sorted({str(s["k0"]) for s in summary if s["kind"] == "fixed"},
                 key=lambda k: float(k or 0))
    dashes = [(0, ()), (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)), (0, (2, 3))]
    paths = []
    for key, ylabel, name in (
            ("cost_mean", "solution cost (mean ± 1 SE over the runs that succeeded)",
             "cost_vs_budget.png"),
            ("success_rate", "success rate (path found within the budget)",
             "success_vs_budget.png")):
        cost = key == "cost_mean"
        fig = Figure(figsize=(7.5 * len(panels) + 3, 6))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, (panel, cells) in zip(axes, panels.items(), strict=True):
            for (_, N), rows in _by([c for c in cells if c["kind"] == "fixed"],
                                    lambda c: (c["variant"], c["N"])).items():
                k0 = str(rows[0]["k0"])
                rows = sorted((r for r in rows if not cost or r["success_rate"] == 1.0),
                              key=lambda r: r["budget"])
                if not rows:
                    continue  # no budget in which every run finished
                j = k0s.index(k0)
                ax.plot([r["budget"] for r in rows], [_nan(r[key]) for r in rows],
                        color=_SIZE_COLOURS[sizes.index(N) % len(_SIZE_COLOURS)], alpha=0.7,
                        lw=1.2, marker=_K0_MARKERS[j % len(_K0_MARKERS)], markersize=4,
                        linestyle=dashes[j % len(dashes)],
                        label=f"N = {N}" + (f", k0 = {float(k0):g}" if k0 else ""))
            best = sorted([c for c in cells if c["best_fixed"]], key=lambda c: c["budget"])
            if best and cost:
                ax.plot([b["budget"] for b in best], [b["cost_mean"] for b in best], "k--",
                        marker="s", lw=1.5, label="best fixed (N, k0) under the budget")
            for variant, rows in _by([c for c in cells if c["kind"] == "anytime"],
                                     lambda c: c["variant"]).items():
                rows.sort(key=lambda r: r["budget"])
                x, y = [r["budget"] for r in rows], [_nan(r[key]) for r in rows]
                ax.errorbar(x, y, yerr=[_nan(r["cost_se"]) for r in rows] if cost else None,
                            color=_style(base_variant(variant))["color"], lw=3, marker="o",
                            capsize=3, label=label(variant) + ", self-tuning", zorder=5)
                for r, xi, yi in zip(rows, x, y, strict=True):
                    if cost and np.isfinite(yi) and np.isfinite(_nan(r["N_mean"])):
                        ax.annotate(f"N≈{r['N_mean']:.0f}", (xi, yi), textcoords="offset points",
                                    xytext=(6, 6), fontsize=7)
            ax.set_xscale("log")
            budgets = sorted({c["budget"] for c in cells})
            ax.set_xticks(budgets, [f"{b:g}" for b in budgets])
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("time budget per solve [s] (from the start of planning)")
            ax.set_ylabel(ylabel)
            if not cost:
                ax.set_ylim(-0.05, 1.05)
            ax.set_title(f"{title}: {label(panel)}" + (
                "\n(fixed N: only budgets where every run finished)" if cost else ""),
                fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
        paths.append(directory / name)
        _save(fig, paths[-1])
    return paths
