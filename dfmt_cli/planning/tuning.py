"""The cost threshold of each anytime batch (planning/anytime.py): the rules the settings choose.

Every rule gives r_k ≤ r_{k−1}: a batch keeps the pairs found before by filtering them
(planning/incremental.py), so the threshold may shrink but never grow.

- explicit r: the same r in every batch;
- theorem: r_N of Theorem IV.1 for each N_k (never above the previous batch's);
- calibrated (a `k0` but no `cost_threshold`): a mean of k₀ log N_k forward neighbours in every
  batch, the first batch calibrated like a one-shot solve, the later ones on the pairs already
  known, which needs no steering (`degree_threshold`);
- self-tuning (neither): the neighbour-count constant k of each batch is chosen from what the
  batches so far observed (`SelfTuning`; the rule is stated in the top-level README).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..progress import Progress, silent
from ..world.problem import Problem
from .sampling import SampleSet
from .threshold import CostThreshold, choose_threshold, default_k0, theorem_threshold


def degree_threshold(costs: NDArray, known: int, N: int, k0: float) -> float | None:
    """r with a mean of k₀ log N forward neighbours among N samples, from the c* < r_known of
    every pair among `known` ≤ N samples of the same distribution (all pairs below the
    threshold they were found with): a pair of the N samples is a Near pair with the same
    probability, so the count among `known` samples is scaled by (known − 1)/(N − 1).
    None when that r would exceed the threshold the costs were found with."""
    rank = round(k0 * math.log(N) * known * (known - 1) / max(N - 1, 1))
    if rank >= costs.size:
        return None
    return float(np.partition(costs, rank)[rank])


@dataclass(frozen=True)
class Observation:
    """What a finished batch tells the rule."""

    N: int
    k0: float  # the batch's neighbour-count constant (mean degree / log N, as targeted)
    best_cost: float  # the cheapest path so far (inf when none)
    cost: float  # this batch's path cost (inf when none)
    probe_cost: float = math.inf  # the same samples' path at half the neighbour count


class Rule:
    """A threshold per batch; `first` for batch 0, then `next` after each observation."""

    mode = "calibrated"
    probes = False  # whether the batches should also plan at half the neighbour count

    def __init__(self, problem: Problem, k0: float) -> None:
        self.problem = problem
        self.k0 = k0

    def first(self, samples: SampleSet, progress: Progress) -> CostThreshold:
        config = self.problem.planner.with_overrides(k0=self.k0)
        th = choose_threshold(self.problem.system, config, samples.states,
                              samples.free_volume, progress)
        return CostThreshold(th.value, self.mode, {**th.details, "k0": self.k0})

    def advance(self, seen: list[Observation]) -> None:
        """Learn from the batches so far (`seen`, the last one just finished)."""

    def k_for(self, N: int) -> float:
        """The neighbour-count constant of the next batch, of N samples."""
        return self.k0

    def next(self, N: int, r_old: float, costs: NDArray, known: int, samples: SampleSet,
             seen: list[Observation]) -> CostThreshold:
        """Batch k ≥ 1 (or a cached batch 0): calibrated on the known pairs' costs `costs`
        (every pair among the first `known` samples below `r_old`)."""
        k0 = self.k_for(N)
        r = None if self.holds(seen) else degree_threshold(costs, known, N, k0)
        if r is None:  # held: as wide as the pairs known allow
            r = r_old
            k0 = costs.size * (N - 1) / (known * max(known - 1, 1)) / math.log(N)
        gamma = r / (math.log(N) / N) ** (1 / self.problem.system.D_tilde)
        return CostThreshold(r, self.mode, {"k0": k0, "target_mean_neighbours": k0 * math.log(N),
                                            "gamma": gamma})

    def holds(self, seen: list[Observation]) -> bool:
        """Whether the next batch keeps the last threshold whatever its N."""
        return False


class Explicit(Rule):
    mode = "explicit"

    def first(self, samples: SampleSet, progress: Progress) -> CostThreshold:
        return CostThreshold(float(self.problem.planner.cost_threshold), self.mode)

    def next(self, N, r_old, costs, known, samples, seen) -> CostThreshold:
        return self.first(samples, silent)


class Theorem(Rule):
    mode = "theorem"

    def first(self, samples: SampleSet, progress: Progress) -> CostThreshold:
        return choose_threshold(self.problem.system, self.problem.planner, samples.states,
                                samples.free_volume, progress)

    def next(self, N, r_old, costs, known, samples, seen) -> CostThreshold:
        cfg = self.problem.planner
        th = theorem_threshold(self.problem.system, N, cfg.eta, samples.free_volume)
        return CostThreshold(min(th.value, r_old), self.mode, th.details)


# The self-tuning rule's constants (README, "Anytime planning"):
TUNE_STEP = 2.0  # k moves by this factor per probe: from k₀ to its bound 4 k₀ in two
# What the next doubling of N is predicted to gain, as a share of the last batch-to-batch gain
# per doubling: the gains shrink as the cost converges (the grids' k₀ = 8 columns: the maze
# gained 0.20 per doubling from N = 1000 to 4000, then 0.075 to 16 000), and the gain from
# the very first batches (250 → 1000) overstated the samples' worth the most (README)
GAIN_DECAY = 0.5
# Below this N the probe cost 10–30 % of a batch (its search is mostly per-call overhead) and
# its comparison was too lumpy to steer k (measured on the maze)
PROBE_SAMPLES = 2000
AO_SAMPLES = 1_000_000  # beyond this N the neighbour count grows like log² N (README)


class SelfTuning(Rule):
    """k per batch from a paired probe (README, "Anytime planning"): a solved batch of at
    least `PROBE_SAMPLES` samples, after an earlier solved one, also plans on its own samples
    at half the neighbour count; when halving the neighbours lost less than the next doubling
    of N is predicted to gain (`GAIN_DECAY` times the last doubling's gain), neighbours are
    traded for samples (k ÷ 2), otherwise the other way (k × 2), within [k_min, k_max]. A
    solved batch no cheaper than an earlier one sets k to k_max without a probe. Until a
    first path is found the threshold is held."""

    mode = "tuned"
    probes = True

    # k's start and bounds, in units of the default k₀: below it, the maze's costs were worse
    # at equal time (README, "Cost threshold"); up to 4× (32 there, about FMT*'s 2^D̃e/D̃ = 29)
    START, LOW, HIGH = 1.0, 1.0, 4.0

    def __init__(self, problem: Problem) -> None:
        base = default_k0(problem.system)
        self.k_min, self.k_max = self.LOW * base, self.HIGH * base
        super().__init__(problem, self.START * base)
        self.k = self.k0

    def k_for(self, N: int) -> float:
        return self.k * ao_factor(N)

    def holds(self, seen: list[Observation]) -> bool:
        return bool(seen) and not math.isfinite(seen[-1].best_cost)  # no path yet

    def advance(self, seen: list[Observation]) -> None:
        last = seen[-1] if seen else None
        if last is None or not math.isfinite(last.cost):
            return
        solved = [o for o in seen if math.isfinite(o.cost)]
        if len(solved) < 2:
            return  # nothing to compare: k stays
        if last.cost >= min(o.cost for o in solved[:-1]):
            # more samples gained nothing at this k: neighbours are missing, not samples
            # (di3_gravity's 2-segment paths need r ≈ 3.7; a doubling of k was too slow)
            self.k = self.k_max
            return
        if not math.isfinite(last.probe_cost):
            return  # no probe: k stays
        a = solved[-2]
        gain = (a.cost - last.cost) / math.log2(last.N / a.N)  # per doubling, batch to batch
        gain_samples = GAIN_DECAY * gain  # of the next doubling of N, predicted
        loss_neighbours = last.probe_cost - last.cost  # of halving k at this N
        self.k *= TUNE_STEP if loss_neighbours > gain_samples else 1 / TUNE_STEP
        self.k = min(max(self.k, self.k_min), self.k_max)


def ao_factor(N: int) -> float:
    """1 up to `AO_SAMPLES`, then log N / log AO_SAMPLES: the neighbour count k log N grows
    like log² N from there, so r_N eventually exceeds Theorem IV.1's r_N (README)."""
    return max(1.0, math.log(N) / math.log(AO_SAMPLES))


def rule_for(problem: Problem) -> Rule:
    """The threshold rule the planner settings ask for (module docstring)."""
    cfg = problem.planner
    if isinstance(cfg.cost_threshold, float):
        return Explicit(problem, 0.0)
    if cfg.cost_threshold == "theorem":
        return Theorem(problem, 0.0)
    if cfg.k0 is not None:
        return Rule(problem, cfg.k0)
    return SelfTuning(problem)
