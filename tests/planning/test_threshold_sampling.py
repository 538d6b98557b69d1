"""SampleFree and the three cost-threshold modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli import System, presets
from dfmt_cli.formats.problem_yaml import load_problem
from dfmt_cli.planning.neighbours import all_pairs
from dfmt_cli.planning.sampling import draw_candidates, sample_free
from dfmt_cli.planning.threshold import (
    calibrated_threshold,
    default_k0,
    fmt_k0,
    small_time_det_constant,
    theorem_threshold,
    unit_ball_volume,
)

MAZE = "problems/maze_di.yaml"


def test_free_samples_are_the_collision_free_members_of_the_candidate_stream():
    problem = load_problem(MAZE)
    free = sample_free(problem, 1500, seed=3, sampler="uniform")
    cand = draw_candidates(problem.bounds, "uniform", 3, free.drawn)
    keep = ~problem.workspace.in_collision(cand)
    assert np.array_equal(cand[keep], free.states)
    assert keep[-1]  # the last candidate drawn is the last sample kept
    assert not problem.workspace.in_collision(free.states).any()
    assert problem.bounds.contains(free.states).all()


@pytest.mark.parametrize("sampler", ["uniform", "halton"])
def test_sampling_is_deterministic_and_estimates_the_free_volume(sampler):
    problem = load_problem(MAZE)
    a = sample_free(problem, 4000, seed=1, sampler=sampler)
    b = sample_free(problem, 4000, seed=1, sampler=sampler)
    assert np.array_equal(a.states, b.states)
    assert not np.array_equal(a.states, sample_free(problem, 4000, 2, sampler).states)
    # obstacles cover 0.6·0.05 + 0.6·0.05 + 0.05·0.2 = 0.07 of the unit square
    assert a.free_volume == pytest.approx(4 * 0.93, rel=0.02)


def test_theorem_constant_matches_the_double_integrator_closed_form():
    # 1-D: det G(τ) = τ⁴/12, D = 4, so lim det G / τ^D = 1/12; ζ₂ = π.
    s = presets.double_integrator(dim=1)
    assert small_time_det_constant(s) == pytest.approx(1 / 12, rel=1e-6)
    r = theorem_threshold(s, 1000, eta=0.5, free_volume=4.0)
    C_mu = math.pi * math.sqrt(1 / 12)
    C = (6 ** (2 + 2) * 2 ** 1 * 4.0 / (C_mu * 3)) ** (1 / 3)
    assert r.value == pytest.approx(1.5 ** (1 / 3) * C * (math.log(1000) / 1000) ** (1 / 3))
    assert r.details["C_mu"] == pytest.approx(C_mu)
    # it shrinks with N like (log N / N)^{1/D̃}
    assert theorem_threshold(s, 8000, 0.5, 4.0).value < r.value
    # 2-D: the constant factorises per axis
    assert small_time_det_constant(presets.double_integrator(dim=2)) == pytest.approx(1 / 144,
                                                                                      rel=1e-6)
    assert unit_ball_volume(3) == pytest.approx(4 / 3 * math.pi)


def test_the_theorem_threshold_is_very_conservative_on_the_maze():
    """At N = 2000, r_N is about a whole path's cost (≈ 7): most samples are neighbours."""
    problem = load_problem(MAZE)
    free = sample_free(problem, 2000, 0, "uniform")
    r = theorem_threshold(problem.system, 2000, 0.5, free.free_volume)
    # Theorem IV.1 by hand: n = 4, D = 8, D̃ = 6, det G(τ) = τ⁸/144 so C_μ = ζ₄/12 = π²/24, and
    # μ(M_free) = 4 · (1 − 3 · 0.03 − 0.01) from the maze's three boxes (the rejection estimate
    # is within 2 %, hence 0.4 % in r)
    mu = 4.0 * (1 - 0.6 * 0.05 - 0.6 * 0.05 - 0.05 * 0.2)
    C = (6.0 ** 8 * 2.0 ** 2 * mu / (math.pi ** 2 / 24 * 6)) ** (1 / 6)
    by_hand = 1.5 ** (1 / 6) * C * (math.log(2000) / 2000) ** (1 / 6)
    assert r.value == pytest.approx(by_hand, rel=0.004)
    assert r.details["C_mu"] == pytest.approx(math.pi ** 2 / 24, rel=1e-6)
    pick = free.states[::40]
    pairs = all_pairs(problem.system, pick, free.states, r.value)
    assert len(pairs) / (pick.shape[0] * 2000) > 0.5


@pytest.mark.parametrize("connection", ["optimal", "fixed"])
def test_calibrated_threshold_gives_the_target_mean_neighbour_count(connection):
    problem = load_problem(MAZE)
    pts = sample_free(problem, 800, 0, "uniform").states
    k0 = 6.0
    th = calibrated_threshold(problem.system, pts, connection=connection, tau=0.5, k0=k0,
                           free_volume=3.72)
    # measured on a tenth of the samples (50 … 200), evenly spaced
    assert th.details["calibration_sources"] == 80
    pick = np.unique(np.linspace(0, 799, 80).round().astype(int))
    pairs = all_pairs(problem.system, pts[pick], pts, th.value + 1e-12, connection=connection,
                      tau=0.5)
    own = pairs.dst == pick[pairs.src]
    mean = np.count_nonzero((pairs.cost < th.value) & ~own) / pick.size
    assert mean == pytest.approx(k0 * math.log(800), abs=1.0 / pick.size + 1e-9)
    assert th.details["gamma"] == pytest.approx(
        th.value / (math.log(800) / 800) ** (1 / problem.system.D_tilde))


@pytest.mark.parametrize("name", ["maze_di", "cw_rendezvous"])
def test_an_explicit_thresholds_measured_degree_is_its_probes_mean_near_count(name):
    """The memory estimate's mean Near⁺ count at an explicit r (budget.measured_degree): of
    PROBE_SOURCES evenly spaced samples, each one's pair with itself left out."""
    from dfmt_cli.planning.budget import PROBE_SOURCES, measured_degree

    problem = load_problem(f"problems/{name}.yaml")
    pts = sample_free(problem, 600, 3, "uniform").states
    pick = np.unique(np.linspace(0, 599, PROBE_SOURCES).round().astype(int))
    r = 2.0
    brute = all_pairs(problem.system, pts[pick], pts, r)
    others = brute.dst != pick[brute.src]
    assert np.count_nonzero(~others) > 0  # some sample's loop to itself is under r
    assert measured_degree(problem.system, pts, r, "optimal", 0.5) == pytest.approx(
        np.count_nonzero(others) / pick.size, abs=1e-12)


@pytest.mark.parametrize(("system", "rate", "words"), [
    (presets.double_integrator(2), 0.0, "ρ(A) = 0 sets no limit on r but the supported 1e+06"),
    (presets.clohessy_wiltshire(dim=3, mean_motion=2.0), 0.0,  # an oscillator: range alone
     "ρ(A) = 2 limits r to 50, where e^(ρ(A) r) = e^100"),
    (System(np.array([[0, 1], [2.25, 0]]), np.array([[0], [1]])), 1.5,
     "(max Re λ = 1.5) limits r to 6.67, where G(r)'s condition e^(2 max Re λ r) = e^20"),
])
def test_the_drifts_limit_on_r_is_named_for_every_kind_of_system(system, rate, words):
    """The note every growth refusal carries (threshold._growth_note), and the growth rate
    behind it: max Re λ, 0 for nilpotent and oscillating A."""
    from dfmt_cli.planning.threshold import _growth_note

    assert system.growth_rate == pytest.approx(rate, abs=0.0)
    assert words in _growth_note(system)


@pytest.mark.parametrize("name", ["unstable_saddle", "helper"])
def test_within_the_precision_limit_c_keeps_its_digits_and_beyond_it_loses_them(name):
    """threshold.PRECISION_GROWTH: an unstable A's c(τ) in float64, against Van Loan in 60
    digits, is good to 1e-6 at the longest connection max_threshold allows (γτ = 10), and off
    by more than 1e-5 at 1.5 times it (G(τ)'s condition e^{2γτ})."""
    from dfmt_cli.dynamics.steering import FixedTauMap
    from dfmt_cli.planning.threshold import PRECISION_GROWTH, max_threshold

    from ..helpers import precise_van_loan_cost, unstable_system

    s = (load_problem("problems/unstable_saddle.yaml").system if name != "helper"
         else unstable_system())
    assert max_threshold(s) == pytest.approx(PRECISION_GROWTH / s.growth_rate)
    rng = np.random.default_rng(0)
    x0, x1 = rng.uniform(-0.5, 0.5, (2, 3, s.n))

    def error(tau):
        fmap = FixedTauMap.build(s, tau)
        d = fmap.target(x1) - fmap.source(x0)
        c = tau + np.einsum("ij,ij->i", d, d)
        exact = np.array([precise_van_loan_cost(s, a, b, tau)
                          for a, b in zip(x0, x1, strict=True)])
        return np.max(np.abs(c - exact) / exact)

    assert error(max_threshold(s)) < 1e-6  # 2e-9 and 2e-7 measured
    assert error(1.5 * max_threshold(s)) > 1e-5  # 5e-5 and 8e-4


def test_default_k0_is_fmt_star_constant_in_the_cost_ball_dimension_capped_at_8():
    assert fmt_k0(presets.double_integrator(dim=2)) == pytest.approx(2**6 * math.e / 6)
    assert default_k0(presets.double_integrator(dim=2)) == 8.0
    one = presets.double_integrator(dim=1)  # D̃ = 3: 8e/3 < 8
    assert default_k0(one) == pytest.approx(8 * math.e / 3)


@pytest.mark.parametrize("system", [presets.double_integrator(2), presets.clohessy_wiltshire(),
                                    presets.double_integrator(1)])
@pytest.mark.parametrize("count", [5.0, 120.0, 3000.0])
def test_the_ellipsoid_scale_is_within_five_percent_above_the_ellipsoid_count_crossing(system,
                                                                                       count):
    """The calibration's τ-grid scale: the count is reached there, and not 5 % below it (each
    count checked on its own, unbatched)."""
    from dfmt_cli.planning.threshold import _ellipsoid_count, _ellipsoid_scale, max_threshold

    r_max = max_threshold(system)
    r = _ellipsoid_scale(system, 2000, 3.7, count, r_max)
    assert r <= r_max
    assert _ellipsoid_count(system, [r], 2000, 3.7)[0] >= count
    assert _ellipsoid_count(system, [r / 1.05], 2000, 3.7)[0] < count


@settings(max_examples=200, deadline=None)
@given(lo=st.floats(1e-9, 1e3), crossing=st.floats(0.0, 1.0))
def test_the_bisection_finds_the_first_grid_point_a_linear_scan_finds(lo, crossing):
    """On the ellipsoid scale's grid of 17 (hi reaching the count), `_first_reaching` returns
    the scan's first reaching point for any count that increases with r, in at most 5
    evaluations; the linear scan is the oracle."""
    from dfmt_cli.planning.threshold import _first_reaching

    grid = np.geomspace(lo, 2 * lo, 17)
    threshold = lo * 2.0 ** crossing  # reaches(r) ⟺ r ≥ threshold: increasing, hi reaches
    asked: list[float] = []

    def reaches(r: float) -> bool:
        asked.append(r)
        return r >= threshold

    assert _first_reaching(reaches, grid) == np.flatnonzero(grid >= threshold)[0]
    assert len(asked) <= 5
