"""The threshold of each anytime batch (planning/tuning.py): calibration on the pairs already
known, the self-tuning rule's moves and bounds, and its asymptotic growth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dfmt_cli import load_problem
from dfmt_cli.planning.anytime import anytime_solve
from dfmt_cli.planning.neighbours import near_forward
from dfmt_cli.planning.sampling import sample_free
from dfmt_cli.planning.threshold import default_k0, theorem_threshold
from dfmt_cli.planning.tuning import (
    AO_SAMPLES,
    Explicit,
    Observation,
    Rule,
    SelfTuning,
    Theorem,
    ao_factor,
    degree_threshold,
    rule_for,
)

MAZE = Path("problems/maze_di.yaml")


def test_calibrating_on_a_quarter_of_the_samples_gives_the_asked_mean_degree_on_all():
    problem = load_problem(MAZE)
    s = sample_free(problem, 2000, 0, "uniform")
    known = near_forward(problem.system, s.states[:500], s.states[:500], 2.6, same_set=True)
    r = degree_threshold(known.cost, 500, 2000, 8.0)
    every = near_forward(problem.system, s.states, s.states, r, same_set=True)
    assert len(every) / 2000 == pytest.approx(8.0 * math.log(2000), rel=0.1)
    assert degree_threshold(known.cost, 500, 2000, 8.0 * 500) is None  # beyond r = 2.6


def obs(N, cost, probe, best=None):
    return Observation(N, 8.0, cost if best is None else best, cost, probe)


def test_the_self_tuning_rule_trades_neighbours_for_samples_by_what_it_saw():
    problem = load_problem(MAZE)
    base = default_k0(problem.system)
    rule = SelfTuning(problem)
    assert rule.k_for(1000) == base
    # no path yet: the next batch keeps the threshold (wider in neighbours per sample)
    unsolved = [Observation(250, base, math.inf, math.inf)]
    assert rule.holds(unsolved)
    costs = np.linspace(0.1, 3.0, 20_000)
    th = rule.next(1000, 3.0, costs, 250, None, unsolved)
    assert th.value == 3.0 and th.details["k0"] > base
    rule.advance(unsolved)
    assert rule.k == base
    # halving the neighbours lost 0.2; the last doubling of N gained 0.25, so the next one is
    # predicted to gain half that, 0.125: more neighbours
    seen = [obs(250, 8.5, 8.6), obs(1000, 8.0, 8.2)]
    rule.advance(seen)
    assert rule.k == pytest.approx(base * 2)
    # now halving lost 0.04 while the next doubling is predicted to gain 0.1 / 2: fewer
    seen.append(obs(4000, 7.8, 7.84))
    rule.advance(seen)
    assert rule.k == pytest.approx(base)
    # halving lost 0.03, more than the 0.05 / 2 predicted: more, by the last gain alone (the
    # earlier, larger gains no longer count)
    seen.append(obs(16000, 7.7, 7.73))
    rule.advance(seen)
    assert rule.k == pytest.approx(base * 2)
    seen.append(obs(64000, 7.6, 7.6))  # halving lost nothing: fewer
    rule.advance(seen)
    assert rule.k == pytest.approx(base)
    seen.append(obs(256000, 7.5, 7.5))  # never below the default k₀ (measured: fewer lose)
    rule.advance(seen)
    assert rule.k == pytest.approx(rule.k_min) == pytest.approx(base)
    for _ in range(10):  # nor beyond four times it
        seen.append(obs(seen[-1].N * 4, seen[-1].cost - 0.01, seen[-1].cost + 1.0))
        rule.advance(seen)
    assert rule.k == pytest.approx(rule.k_max) == pytest.approx(4 * base)


def test_a_batch_no_cheaper_than_an_earlier_one_sets_k_to_its_maximum_without_a_probe():
    problem = load_problem(MAZE)
    base = default_k0(problem.system)
    rule = SelfTuning(problem)
    seen = [obs(250, 7.6, math.inf), obs(1000, 7.9, math.inf, best=7.6)]  # more samples lost
    rule.advance(seen)
    assert rule.k == pytest.approx(rule.k_max) == pytest.approx(4 * base)
    seen.append(obs(4000, 7.5, 7.52))  # a gain, and halving cost little: fewer neighbours
    rule.advance(seen)
    assert rule.k == pytest.approx(rule.k_max / 2)
    seen.append(obs(16000, 7.5, 7.45, best=7.5))  # equal to the best: nothing gained
    rule.advance(seen)
    assert rule.k == pytest.approx(rule.k_max)
    rule = SelfTuning(problem)
    rule.advance([obs(250, 7.6, math.inf), obs(1000, 7.5, math.inf)])  # a gain, no probe
    assert rule.k == base


def test_beyond_a_million_samples_the_neighbour_count_grows_like_log_squared():
    assert ao_factor(1000) == ao_factor(AO_SAMPLES) == 1.0
    Ns = np.array([1e7, 1e9, 1e12, 1e15])
    degree = np.array([8.0 * ao_factor(int(N)) * math.log(N) for N in Ns])
    np.testing.assert_allclose(degree, 8.0 * np.log(Ns) ** 2 / math.log(AO_SAMPLES))
    # so k = degree / log N is unbounded, and r = γ (k log N / N)^(1/D̃) eventually exceeds
    # Theorem IV.1's r_N, whose neighbour count is a constant times log N


def test_the_settings_choose_the_rule():
    problem = load_problem(MAZE)
    assert isinstance(rule_for(problem.with_planner(cost_threshold=2.0)), Explicit)
    assert isinstance(rule_for(problem.with_planner(cost_threshold="theorem")), Theorem)
    chosen = rule_for(problem.with_planner(k0=5.0))
    assert type(chosen) is Rule and chosen.k_for(10_000) == 5.0
    assert isinstance(rule_for(problem), SelfTuning)


def test_an_explicit_threshold_is_the_same_in_every_batch():
    problem = load_problem(MAZE).with_planner(cost_threshold=2.2, time_limit=600.0)
    result = anytime_solve(problem, batches=(200, 400))
    assert [b.r for b in result.history] == [2.2, 2.2]
    assert result.roadmap.threshold.mode == "explicit"


def test_the_theorem_threshold_follows_r_n_and_never_grows():
    problem = load_problem(MAZE).with_planner(cost_threshold="theorem", time_limit=600.0)
    result = anytime_solve(problem, batches=(60, 120))
    first, second = result.history
    assert first.r > second.r
    s = sample_free(problem, 120, 0, "uniform")
    assert second.r == theorem_threshold(problem.system, 120, problem.planner.eta,
                                         s.free_volume).value


def test_a_given_k0_keeps_its_mean_degree_in_every_batch():
    problem = load_problem(MAZE).with_planner(k0=6.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(300, 1200, 4000))
    for b in result.history:
        # sample edges ≈ k0 log N per sample; the start's and goal's own add a few per cent
        assert b.edges / b.N == pytest.approx(6.0 * math.log(b.N), rel=0.15)
        assert b.k0 == 6.0
