"""The bench's summary statistics: per (variant, N), the runs, success rate, and mean ±
standard error of the cost (over successes) and of the time, recomputed from runs.csv's rows
(tests/bench/test_bench.py checks them against the rows)."""

from __future__ import annotations

import math

import numpy as np

from .monte_carlo import ANYTIME


def mean_se(values: list[float]) -> tuple[float, float]:
    """Mean and standard error of the mean (NaN where undefined)."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return math.nan, math.nan
    se = float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else math.nan
    return float(a.mean()), se


def summarise(rows: list[dict], cache_rows: list[dict]) -> list[dict]:
    """Per (variant, N): runs, success rate, mean ± SE of cost (successes) and of time."""
    groups: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        if ANYTIME not in r["variant"]:  # anytime solves have no N of their own (budgets.py)
            groups.setdefault((r["variant"], int(r["N"])), []).append(r)
    builds: dict[tuple[int, str], list[float]] = {}
    for c in cache_rows:
        builds.setdefault((int(c["N"]), c["connection"]), []).append(float(c["build_seconds"]))
    out = []
    for (variant, N), rs in groups.items():
        ok = [r for r in rs if str(r["success"]) == "True"]
        cost_mean, cost_se = mean_se([float(r["cost"]) for r in ok])
        times = [float(r["time_total"]) for r in rs if r["time_total"] != ""]
        time_mean, time_se = mean_se(times)
        crashed = sum(1 for r in rs if str(r["error"]).startswith("crashed"))
        connection = rs[0]["connection"]
        build = builds.get((N, connection), []) if variant.endswith("+cache") else []
        out.append({
            "variant": variant, "N": N, "runs": len(rs), "successes": len(ok),
            "success_rate": len(ok) / len(rs), "crashes": crashed,
            "cost_mean": cost_mean, "cost_se": cost_se,
            "cost_median": float(np.median([float(r["cost"]) for r in ok])) if ok else math.nan,
            "time_mean": time_mean, "time_se": time_se,
            "time_median": float(np.median(times)) if times else math.nan,
            "cache_build_seconds_mean": float(np.mean(build)) if build else math.nan,
            "workers": int(rs[0]["workers"]),
        })
    order = {v: i for i, v in enumerate(dict.fromkeys(r["variant"] for r in rows))}
    if not out:
        return out
    return sorted(out, key=lambda s: (order[s["variant"]], s["N"]))
