"""`dfmt bench --time-limits`: every variant under each budget, as OMPL's benchmark runs every
planner with a time limit, and the self-tuning anytime solve as a variant of its own.

A fixed-N solve's plan does not depend on the budget, only whether it is complete before the
deadline: each (variant, N, k0, run) is solved once under the longest budget and counts as a
success under every budget T with found_at ≤ T (the time from the start of planning to the
verified plan), and as a failure under the others, like a solve stopped at T. Anytime solves
depend on their budget and run once per budget.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import DfmtError
from .monte_carlo import ANYTIME, base_variant
from .summary import mean_se

BUDGET_COLUMNS = ["variant", "kind", "N", "k0", "budget", "runs", "successes", "success_rate",
                  "cost_mean", "cost_se", "found_at_mean", "N_mean", "best_fixed"]


def parse_floats(text: str, option: str, *, positive: bool = True) -> tuple[float, ...]:
    """A comma-separated list of numbers (budgets in seconds, k0 values)."""
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise DfmtError(f"must be a comma-separated list of numbers, got '{text}'",
                        field=option) from None
    if not values or (positive and min(values) <= 0) or not all(map(math.isfinite, values)):
        raise DfmtError("must list positive finite numbers", field=option)
    return tuple(sorted(set(values)))


def _ok(row: dict[str, Any], budget: float) -> bool:
    """Whether a row's solve found its path within `budget` seconds."""
    return str(row["success"]) == "True" and row["found_at"] != "" and \
        float(row["found_at"]) <= budget


def budget_summary(rows: list[dict[str, Any]], budgets: tuple[float, ...]) -> list[dict]:
    """Per (variant, N, k0) or anytime variant, per budget: success rate, cost of the
    successes (mean ± SE), when the returned path was found; the best fixed (N, k0) of each
    variant and budget (lowest mean cost among those that succeeded in every run) is marked."""
    groups: dict[tuple[str, int | None], list[dict]] = {}
    for r in rows:
        anytime = ANYTIME in r["variant"]
        groups.setdefault((r["variant"], None if anytime else int(r["N"])), []).append(r)
    out = []
    for (variant, N), rs in groups.items():
        for budget in budgets:
            mine = [r for r in rs if N is not None or float(r["time_limit"]) == budget]
            if not mine:
                continue
            ok = [r for r in mine if _ok(r, budget)]
            cost_mean, cost_se = mean_se([float(r["cost"]) for r in ok])
            found = [float(r["found_at"]) for r in ok]
            out.append({
                "variant": variant, "kind": "fixed" if N is not None else "anytime",
                "N": "" if N is None else N, "k0": mine[0]["k0"], "budget": budget,
                "runs": len(mine), "successes": len(ok), "success_rate": len(ok) / len(mine),
                "cost_mean": cost_mean, "cost_se": cost_se,
                "found_at_mean": float(np.mean(found)) if found else math.nan,
                "N_mean": float(np.mean([int(r["N"]) for r in ok])) if ok else math.nan,
                "best_fixed": False})
    for cells in _by(out, lambda s: (base_variant(s["variant"]), "+cache" in s["variant"],
                                     s["budget"])).values():
        full = [s for s in cells if s["kind"] == "fixed" and s["success_rate"] == 1.0]
        if full:
            min(full, key=lambda s: s["cost_mean"])["best_fixed"] = True
    return out


def _by(items: list[dict], key: Any) -> dict[Any, list[dict]]:
    out: dict[Any, list[dict]] = {}
    for item in items:
        out.setdefault(key(item), []).append(item)
    return out


def comparison(summary: list[dict]) -> list[dict]:
    """Per anytime variant and budget: its cost and success next to the best fixed (N, k0)'s
    under the same budget (what `dfmt bench` prints)."""
    best = {(base_variant(s["variant"]), "+cache" in s["variant"], s["budget"]): s
            for s in summary if s["best_fixed"]}
    out = []
    for s in summary:
        if s["kind"] != "anytime":
            continue
        b = best.get((base_variant(s["variant"]), "+cache" in s["variant"], s["budget"]))
        out.append({"variant": s["variant"], "budget": s["budget"], "anytime": s, "best": b,
                    "difference": s["cost_mean"] - b["cost_mean"] if b else math.nan})
    return out
