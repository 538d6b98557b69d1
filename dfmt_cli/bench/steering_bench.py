"""Throughput of batched τ* against a naive per-pair scipy.optimize.minimize_scalar baseline.

Both are measured in the same run on the same pairs; the baseline evaluates c(τ) the textbook
way (Van Loan block exponential, then a linear solve) inside a bounded scalar minimisation,
one pair at a time, which is what a hand-written kinodynamic planner typically does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from ..dynamics import presets
from ..dynamics.reference import van_loan_cost_function
from ..dynamics.steering import tau_star
from ..dynamics.system import System


@dataclass(frozen=True)
class SteeringCase:
    label: str
    system: System
    lower: NDArray
    upper: NDArray
    tau_max: float


@dataclass(frozen=True)
class SteeringResult:
    label: str
    n: int
    method: str
    pairs: int
    batched_pairs_per_s: float
    baseline_pairs: int
    baseline_pairs_per_s: float
    ratio: float
    baseline_worse: float  # fraction of pairs where the local baseline missed the global minimum
    max_gap: float  # max over pairs of (ours − baseline) cost, ≤ 0 up to rounding


def default_cases() -> list[SteeringCase]:
    di = presets.double_integrator(dim=2)
    cw = presets.clohessy_wiltshire(mean_motion=1.0, dim=3)
    quad = presets.quadrotor()
    return [
        SteeringCase("double integrator 2-D (closed form)", di,
                     np.array([0, 0, -1, -1.0]), np.array([1, 1, 1, 1.0]), tau_max=4.0),
        SteeringCase("Clohessy-Wiltshire 3-D (general)", cw,
                     np.array([-1, -1, -1, -0.5, -0.5, -0.5]),
                     np.array([1, 1, 1, 0.5, 0.5, 0.5]), tau_max=4.0),
        SteeringCase("quadrotor 10-state (general)", quad,
                     np.array([0, 0, 0, -1, -1, -1, -0.3, -0.3, -1, -1.0]),
                     np.array([1, 1, 1, 1, 1, 1, 0.3, 0.3, 1, 1.0]), tau_max=4.0),
    ]


def run_case(case: SteeringCase, pairs: int, baseline_pairs: int, seed: int,
             repeats: int = 3) -> SteeringResult:
    rng = np.random.default_rng(seed)
    n = case.system.n
    x0 = rng.uniform(case.lower, case.upper, (pairs, n))
    x1 = rng.uniform(case.lower, case.upper, (pairs, n))
    tau_star(case.system, x0[:16], x1[:16], case.tau_max)  # build per-system tables once
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, costs = tau_star(case.system, x0, x1, case.tau_max)
        times.append(time.perf_counter() - t0)
    batched = pairs / float(np.median(times))
    s = case.system
    cost_fn = van_loan_cost_function(s.A, s.B, s.c, s.R)
    nb = min(baseline_pairs, pairs)

    def baseline(i: int) -> float:
        return minimize_scalar(cost_fn, bounds=(1e-3 * case.tau_max, case.tau_max),
                               method="bounded", args=(x0[i], x1[i]),
                               options={"xatol": 1e-10 * case.tau_max}).fun

    baseline(0)  # scipy's first-call set-up is not a per-pair cost (like the tables above)
    t0 = time.perf_counter()
    base = np.array([baseline(i) for i in range(nb)])
    naive = nb / (time.perf_counter() - t0)
    gap = costs[:nb] - base
    method = "closed form" if case.system.double_integrator_dim else "grid + Newton"
    return SteeringResult(label=case.label, n=n, method=method, pairs=pairs,
                          batched_pairs_per_s=batched, baseline_pairs=nb,
                          baseline_pairs_per_s=naive, ratio=batched / naive,
                          baseline_worse=float(np.mean(gap < -1e-9 * np.abs(base))),
                          max_gap=float(gap.max()))
