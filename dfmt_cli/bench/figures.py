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
