"""The cost threshold r (r_N in Theorem IV.1) of Near⁺/Near⁻: theorem, explicit, or calibrated.

- theorem: r_N = (1+η)^{1/D̃} C_{Σ,M_free} (log N / N)^{1/D̃} (Theorem IV.1), with
  C_{Σ,M_free} = (C_μ⁻¹ D̃⁻¹ 6^{n+D/2} 2^{n/2} μ(M_free))^{1/D̃} and
  C_μ = ζ_n lim_{τ→0} √det G(τ) / τ^{D/2} (Remark IV.1, Lemma III.3), μ(M_free) from the
  rejection sampling. Very conservative.
- explicit: a number from the problem or the command line.
- calibrated (default): r = γ (log N / N)^{1/D̃}, the theorem's N-scaling, with γ chosen on the
  actual samples so that the mean forward-neighbour count is k₀ log N.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..dynamics.batched import equilibrated_cholesky
from ..dynamics.propagation import propagators
from ..dynamics.steering import FixedTauMap
from ..dynamics.system import System
from ..errors import DfmtError
from ..progress import Progress, silent
from ..threads import map_blocks
from ..world.settings import PlannerConfig
from .neighbours import near_forward

_CALIBRATION_SOURCES = 200
# e^{Aτ} grows like e^{ρ(A)τ}: over the longest connection (τ < r) this exponent must stay below
# MAX_GROWTH, or G(τ) and c(τ) lose float64's range (README, "Limits").
MAX_GROWTH = 100.0
# An unstable A (growth rate γ = max Re λ > 0) costs precision long before: G(τ)'s condition
# grows like e^{2γτ}, and c(τ) in float64 loses digits with it. Against 60-digit Van Loan, c's
# relative error at γτ = 10 is 2e-9 … 2e-7, at 15 5e-5 … 8e-4 (tests/planning/
# test_threshold_sampling.py), at 17 up to 0.2. Before this limit, the saddle with ω² = 6
# (velocities to ±3) at its calibrated r (γr = 26 at N = 300, 39 at N = 1000) found no plan,
# the latter after 146 s and every pair evaluated.
PRECISION_GROWTH = 10.0


@dataclass(frozen=True)
class CostThreshold:
    """The r used by Near⁺/Near⁻, how it was chosen, and the figures behind it."""

    value: float
    mode: str  # "calibrated" | "theorem" | "explicit" | "cache"
    details: dict[str, float] = field(default_factory=dict)

    def describe(self) -> str:
        extra = ", ".join(f"{k}={v:.4g}" for k, v in self.details.items()
                          if k != "cost_evaluations")
        return f"r = {self.value:.6g} ({self.mode}{': ' + extra if extra else ''})"


# Measured on problems/maze_di.yaml (DFMT*, τ*, 5 seeds, N = 1000 … 4000): at equal computation
# time k₀ = 8 with more samples reaches lower cost than FMT*'s constant 2^{D̃}e/D̃ = 29 with
# fewer (e.g. N = 4000, k₀ = 8: 7.06 in 2.5 s; N = 2000, k₀ = 16: 7.26 in 2.2 s; N = 2000,
# k₀ = 29: 7.21 in 3.9 s), while k₀ ≤ 4 is clearly worse. FMT*'s constant grows like 2^{D̃},
# which for the 3-D double integrator (D̃ = 9) would mean ~150 log N neighbours.
K0_CAP = 8.0


def fmt_k0(system: System) -> float:
    """FMT*'s k-nearest constant in the D̃-dimensional cost balls: 2^{D̃} e / D̃."""
    Dt = system.D_tilde
    return 2.0 ** Dt * math.e / Dt


def default_k0(system: System) -> float:
    """The default neighbour-count constant: FMT*'s, capped at the measured K0_CAP."""
    return min(fmt_k0(system), K0_CAP)


def unit_ball_volume(n: int) -> float:
    return math.exp(0.5 * n * math.log(math.pi) - math.lgamma(0.5 * n + 1.0))


def log_det_gramian(system: System, taus: NDArray) -> NDArray:
    """log det G(τ), accurate at small τ (staircase coordinates, equilibrated Cholesky)."""
    s, L = equilibrated_cholesky(propagators(system, taus, staircase=True).G)
    return 2.0 * np.log(np.einsum("kii->ki", L)).sum(axis=1) + 2.0 * np.log(s).sum(axis=1)


def small_time_det_constant(system: System) -> float:
    """lim_{τ→0} det G(τ) / τ^D (Lemma III.3), by evaluation at decreasing τ until it settles."""
    scale = 1.0 / max(system.A_norm, 1.0)
    taus = scale * 10.0 ** -np.arange(3, 12, dtype=float)
    vals = log_det_gramian(system, taus) - system.D * np.log(taus)
    for k in range(1, vals.size):
        if abs(vals[k] - vals[k - 1]) < 1e-7:
            return float(math.exp(vals[k]))
    return float(math.exp(vals[-1]))


def theorem_threshold(system: System, N: int, eta: float, free_volume: float) -> CostThreshold:
    """r_N of Theorem IV.1, exactly as stated."""
    n, D, Dt = system.n, system.D, system.D_tilde
    C_mu = unit_ball_volume(n) * math.sqrt(small_time_det_constant(system))
    C = (6.0 ** (n + D / 2) * 2.0 ** (n / 2) * free_volume / (C_mu * Dt)) ** (1 / Dt)
    r = (1 + eta) ** (1 / Dt) * C * (math.log(N) / N) ** (1 / Dt)
    return CostThreshold(r, "theorem", {"eta": eta, "C_mu": C_mu, "C_sigma_Mfree": C,
                                        "mu_Mfree": free_volume, "N": N, "D_tilde": Dt})


def _ellipsoid_count(system: System, r: ArrayLike, N: int, free_volume: float) -> NDArray:
    """Expected Near⁺ count from the largest fixed-τ ellipsoid inside R⁺(x, r), for each r: a
    lower bound of the reachable set's volume, so the count it predicts is reached at a
    smaller r."""
    r = np.atleast_1d(np.asarray(r, dtype=float))
    taus = r[:, None] * np.linspace(0.02, 0.98, 49)[None, :]
    log_det = log_det_gramian(system, taus.ravel()).reshape(taus.shape)
    vol = unit_ball_volume(system.n) * ((r[:, None] - taus) ** (system.n / 2)) * np.exp(
        0.5 * log_det)
    return N * vol.max(axis=1) / free_volume


def _ellipsoid_scale(system: System, N: int, free_volume: float, count: float,
                     r_max: float) -> float:
    """An r (≤ r_max) within 5 % above the one at which `_ellipsoid_count` reaches `count`: the
    scale of the fixed-τ bound's grid of τ (steps of 1.4×), so a factor of 2 brackets it and
    a grid of 17 within the bracket narrows it: its first point that reaches the count."""
    def reaches(r: float) -> bool:
        return bool(_ellipsoid_count(system, r, N, free_volume)[0] >= count)

    lo = hi = 1.0
    top = reaches(hi)  # whether hi reaches the count
    if top:
        while lo > 1e-9 and reaches(lo):
            hi, lo = lo, lo / 2.0
    else:
        while hi < r_max and not top:
            lo, hi = hi, min(2.0 * hi, r_max)
            top = reaches(hi)
    grid = np.geomspace(lo, hi, 17)  # its ends are lo and hi exactly
    return float(grid[_first_reaching(reaches, grid)]) if top else hi


def _first_reaching(reaches: Callable[[float], bool], grid: NDArray) -> int:
    """The first index of an increasing grid whose point reaches the count, its last one
    reaching: by bisection, as the count increases with r (each of its terms, r(1 − s) and
    det G(rs), does), 5 evaluations of 49 Gramians where the whole grid took 17."""
    below, above = -1, grid.size - 1  # reaches(grid[above]); not known at below
    while above - below > 1:
        middle = (below + above) // 2
        if reaches(float(grid[middle])):
            above = middle
        else:
            below = middle
    return above


def _fixed_tau_bound(system: System, points: NDArray, pick: NDArray, rank: int,
                     scale: float, targets: NDArray | None = None) -> float:
    """An r below which at least rank + 1 of the pairs (points[pick] → points[targets], without
    self pairs; all points by default) have c* < r: the (rank+1)-th smallest of min_j c(τ_j)
    over a grid of times around `scale` (c* ≤ c(τ) for every τ), inflated against
    rounding."""
    from .neighbours_jit import fixed_tau_upper

    targets = np.arange(points.shape[0]) if targets is None else targets
    taus, sources, images = [], [], []
    times = np.geomspace(scale * 1e-3, scale * 30.0, 32)
    for t, fmap in zip(times, FixedTauMap.build_many(system, times), strict=True):
        if fmap is None:  # G(τ) singular in floats at this τ
            continue
        taus.append(t)
        sources.append(fmap.source(points[pick]))
        images.append(fmap.target(points[targets]))
    if not taus:
        return math.inf
    upper = np.empty((pick.size, targets.size))
    source_images, grid = np.array(sources), np.array(taus)
    target_images = np.ascontiguousarray(np.array(images).transpose(0, 2, 1))  # (J, n, T)

    def rows(sl: slice) -> None:  # each row on its own: blocks of rows on the threads
        fixed_tau_upper(np.ascontiguousarray(source_images[:, sl]), target_images, grid,
                        upper[sl])

    map_blocks(rows, [slice(s, s + 16) for s in range(0, pick.size, 16)])
    upper[pick[:, None] == targets[None, :]] = np.inf
    flat = upper.ravel()
    return float(np.partition(flat, rank)[rank]) * (1.0 + 1e-9) if rank < flat.size else math.inf


def calibrated_threshold(system: System, points: NDArray, *, connection: str, tau: float,
                      k0: float, free_volume: float,
                      progress: Progress = silent) -> CostThreshold:
    """r with mean forward-neighbour count k₀ log N over (a subset of) the actual samples."""
    N = points.shape[0]
    target = k0 * math.log(N)
    # a tenth of the samples, 50 … 200: below N = 2000 the calibration stays a tenth of the
    # Near search it calibrates (the high-dimensional quadrotor solves reliably at N = 1000)
    m = min(N, _CALIBRATION_SOURCES, max(_CALIBRATION_SOURCES // 4, N // 10))
    pick = np.unique(np.linspace(0, N - 1, m).round().astype(int))
    m = pick.size
    rank = min(round(target * m), m * (N - 1) - 1)
    evaluations = 0
    if connection == "fixed":
        fmap = FixedTauMap.build(system, tau)
        diff = fmap.target(points)[None, :, :] - fmap.source(points[pick])[:, None, :]
        costs = tau + np.einsum("ijk,ijk->ij", diff, diff)
        costs[np.arange(m), pick] = np.inf
        pooled = np.sort(costs.ravel())
        evaluations = costs.size
    else:
        r_max = max_threshold(system)
        hi = _ellipsoid_scale(system, N, free_volume, 2 * target, r_max)
        # a first guess that usually holds just enough pairs: the same order statistic of the
        # fixed-τ bounds on an evenly spaced quarter of the targets, 10 % beyond the rank
        # (cheap; usually enough, not a guarantee)
        subset = np.unique(np.linspace(0, N - 1, max(2, N // 4)).round().astype(np.int64))
        share = min(round(1.1 * rank * subset.size / N), pick.size * subset.size - 1)
        r_guess = min(_fixed_tau_bound(system, points, pick, share, hi, subset), r_max)

        def report(message: str, done: int | None = None, total: int | None = None) -> None:
            progress(f"calibrating the cost threshold: {message}", done, total)

        for attempt in range(2):
            pairs = near_forward(system, points[pick], points, r_guess, own=pick,
                                 progress=report)
            evaluations += pairs.evaluated
            pooled = np.sort(pairs.cost)
            if pooled.size > rank or r_guess >= r_max or attempt:
                break
            # too few pairs: the (rank+1)-th smallest of the fixed-τ costs, each ≥ its pair's
            # c*, is a threshold that holds enough pairs for certain (one more search)
            r_guess = min(_fixed_tau_bound(system, points, pick, rank, r_guess), r_max)
        if pooled.size <= rank:
            raise DfmtError(f"cannot be calibrated: even at r = {r_guess:.3g} the samples have "
                            f"fewer than {target:.3g} forward neighbours on average (the "
                            f"system's costs are out of scale with its state space, or its drift "
                            f"grows too fast: {_growth_note(system)})",
                            field="planner.cost_threshold")
    value = float(pooled[rank])
    gamma = value / (math.log(N) / N) ** (1 / system.D_tilde)
    return CostThreshold(value, "calibrated", {"k0": k0, "target_mean_neighbours": target,
                                               "gamma": gamma, "calibration_sources": m,
                                               "cost_evaluations": evaluations})


def choose_threshold(system: System, config: PlannerConfig, points: NDArray,
                     free_volume: float, progress: Progress = silent) -> CostThreshold:
    """The cost threshold the planner settings ask for, on these samples, inside the numerical
    domain: r (and a fixed τ) at most `max_threshold` (README, "Limits")."""
    k0 = config.k0 if config.k0 is not None else default_k0(system)
    if config.cost_threshold is None and k0 * math.log(points.shape[0]) < 1:
        raise DfmtError(f"is {k0:.3g}: k0·log N = {k0 * math.log(points.shape[0]):.3g} forward "
                        f"neighbours on average is less than one, so no roadmap could connect",
                        field="planner.k0")
    if config.connection == "fixed":
        _check_growth(system, config.tau, "planner.tau", "tau")
    try:
        th = _threshold(system, config, points, free_volume, k0, progress)
    except ValueError as exc:  # FixedTauMap: G(τ) not positive definite in float64
        raise DfmtError(f"cannot be used: {exc}".replace(": the arrival time is too short", ""),
                        field="planner.tau") from None
    culprit = ("planner.cost_threshold" if th.mode == "explicit" else "planner.tau"
               if config.connection == "fixed" else "system.A" if system.spectral_radius > 0
               else "state_bounds")
    _check_growth(system, th.value, culprit, f"the cost threshold r ({th.mode})")
    if config.connection == "fixed" and th.value <= config.tau:
        raise DfmtError(f"is {th.value:.4g} ({th.mode}), which does not exceed tau = "
                        f"{config.tau:g}: no fixed-τ connection is that cheap",
                        field="planner.cost_threshold")
    return th


def max_threshold(system: System) -> float:
    """The largest r (or τ) inside the domain: ρ(A) r ≤ MAX_GROWTH, γ(A) r ≤
    PRECISION_GROWTH, and r ≤ 1e6."""
    from ..world.settings import TIME_RANGE

    return min([TIME_RANGE[1], *_growth_limits(system).values()])


def _growth_limits(system: System) -> dict[str, float]:
    """The limits on r the drift sets: float64's range (ρ) and c(τ)'s precision (γ)."""
    rho, gamma = system.spectral_radius, system.growth_rate
    limits = {"range": MAX_GROWTH / rho} if rho > 0 else {}
    if gamma > 0:
        limits["precision"] = PRECISION_GROWTH / gamma
    return limits


def _growth_note(system: System) -> str:
    limits = _growth_limits(system)
    if not limits:  # nilpotent A: no growth
        return f"ρ(A) = 0 sets no limit on r but the supported {max_threshold(system):.3g}"
    if limits.get("precision", math.inf) <= limits["range"]:  # γ > 0 implies ρ > 0
        return (f"A's growth rate (max Re λ = {system.growth_rate:.3g}) limits r to "
                f"{limits['precision']:.3g}, where G(r)'s condition e^(2 max Re λ r) = "
                f"e^{2 * PRECISION_GROWTH:g} leaves c(τ) about 7 of float64's 16 digits")
    return (f"ρ(A) = {system.spectral_radius:.3g} limits r to {max_threshold(system):.3g}, "
            f"where e^(ρ(A) r) = e^{MAX_GROWTH:g}")


def _check_growth(system: System, value: float, field: str, what: str) -> None:
    if value > max_threshold(system) * (1 + 1e-12):
        raise DfmtError(f"gives {what} = {value:.3g}, but connections that long are outside "
                        f"the numerical domain ({_growth_note(system)}); rescale time or the "
                        f"state space", field=field)


def _threshold(system: System, config: PlannerConfig, points: NDArray, free_volume: float,
               k0: float, progress: Progress) -> CostThreshold:
    if isinstance(config.cost_threshold, float):
        th = CostThreshold(config.cost_threshold, "explicit")
    elif config.cost_threshold == "theorem":
        th = theorem_threshold(system, points.shape[0], config.eta, free_volume)
    else:
        th = calibrated_threshold(system, points, connection=config.connection, tau=config.tau,
                               k0=k0, free_volume=free_volume, progress=progress)
    return th
