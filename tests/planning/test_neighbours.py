"""Near⁺/Near⁻: pruned neighbour sets equal brute-force all-pairs sets exactly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from dfmt_cli import System, presets
from dfmt_cli.dynamics.propagation import free_motion_bound
from dfmt_cli.planning.graph import NeighbourGraph
from dfmt_cli.planning.neighbours import all_pairs, concat, near_forward
from dfmt_cli.planning.time_slices import (
    _SEARCH_SUB_CENTRES,
    _SUB_CENTRES,
    slice_arrays,
    slices,
    time_slices,
)

from ..helpers import random_controllable, unstable_system

# system, state box, threshold r for τ* and for fixed τ, and that τ
CASES = {
    "di2": (presets.double_integrator(dim=2), [0, 0, -1, -1], [1, 1, 1, 1], (1.2, 3.6), 0.4),
    "di3_gravity": (presets.double_integrator(dim=3, gravity=1.0), [0] * 3 + [-1] * 3,
                    [1] * 6, (2.5, 5.0), 0.6),
    "cw2": (presets.clohessy_wiltshire(dim=2), [-1, -1, -0.5, -0.5], [1, 1, 0.5, 0.5],
            (2.0, 2.0), 0.8),
    "unstable": (unstable_system(), [-1] * 3, [1] * 3, (1.5, 8.0), 0.5),
    "random": (random_controllable(3, n=4, m=2), [-1] * 4, [1] * 4, (3.0, 6.0), 0.7),
    # nilpotent with drift (hover thrust): the radius keeps 4 of its 11 powers
    "quadrotor": (System(presets.quadrotor().A, presets.quadrotor().B, presets.quadrotor().c,
                         [[0.01, 0, 0], [0, 100, 0], [0, 0, 100]], name="quadrotor_room"),
                  [0, 0, 0, -2, -2, -1, -0.4, -0.4, -2, -2],
                  [5, 5, 3, 2, 2, 1, 0.4, 0.4, 2, 2], (4.0, 4.0), 2.0),
}


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("connection", ["optimal", "fixed"])
def test_pruned_neighbour_sets_equal_brute_force_all_pairs(name, connection):
    system, lo, hi, radii, tau = CASES[name]
    r = radii[connection == "fixed"]
    rng = np.random.default_rng(1)
    X = rng.uniform(lo, hi, (300, system.n))
    pruned = near_forward(system, X, X, r, connection=connection, tau=tau, same_set=True)
    brute = all_pairs(system, X, X, r, connection=connection, tau=tau, same_set=True)
    assert len(brute) > 250  # a meaningful number of true neighbours
    assert np.array_equal(pruned.src, brute.src) and np.array_equal(pruned.dst, brute.dst)
    assert np.array_equal(pruned.cost, brute.cost) and np.array_equal(pruned.tau, brute.tau)
    assert pruned.evaluated < brute.evaluated / 3  # and it is a real pruning
    assert np.all(pruned.cost < r)


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_fixed_tau_query_is_exact_no_wasted_cost_evaluations(name):
    """For a fixed τ, c(τ) < r is a Euclidean ball in whitened coordinates (module doc): the
    candidates are exactly the neighbours, every exact evaluation finds one."""
    system, lo, hi, (_, r), tau = CASES[name]
    X = np.random.default_rng(4).uniform(lo, hi, (300, system.n))
    pruned = near_forward(system, X, X, r, connection="fixed", tau=tau, same_set=True)
    assert len(pruned) == len(all_pairs(system, X, X, r, connection="fixed", tau=tau,
                                        same_set=True)) > 250
    assert pruned.evaluated == len(pruned)


@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_no_fixed_tau_connection_is_cheaper_than_its_duration(factor):
    """c(τ) = τ + control energy ≥ τ: with τ ≥ r no pair is a neighbour."""
    system, lo, hi, (_, r), _ = CASES["di2"]
    X = np.random.default_rng(5).uniform(lo, hi, (100, system.n))
    for pairs in (near_forward(system, X, X, r, connection="fixed", tau=factor * r),
                  all_pairs(system, X, X, r, connection="fixed", tau=factor * r)):
        assert len(pairs) == 0 and pairs.src.dtype == pairs.dst.dtype == np.int64
    # the search knows without a single exact cost; the brute force pays for every pair
    assert near_forward(system, X, X, r, connection="fixed", tau=factor * r).evaluated == 0
    assert all_pairs(system, X, X, r, connection="fixed", tau=factor * r).evaluated == 100 * 100
    g = NeighbourGraph.from_pairs(100, near_forward(system, X, X, r, connection="fixed",
                                                    tau=factor * r))
    assert g.num_edges == 0 and g.out_degree.tolist() == g.in_degree.tolist() == [0] * 100


@pytest.mark.parametrize("connection", ["optimal", "fixed"])
def test_one_or_no_source_or_target_is_the_same_search(connection):
    system, lo, hi, (r, r_fixed), tau = CASES["di2"]
    r = r_fixed if connection == "fixed" else r
    rng = np.random.default_rng(7)
    X = rng.uniform(lo, hi, (200, 4))
    for S, T in ((X[:1], X), (X, X[:1]), (X[:0], X), (X, X[:0])):
        a = near_forward(system, S, T, r, connection=connection, tau=tau)
        b = all_pairs(system, S, T, r, connection=connection, tau=tau)
        assert np.array_equal(a.src, b.src) and np.array_equal(a.dst, b.dst)
        assert np.array_equal(a.cost, b.cost) and np.array_equal(a.tau, b.tau)
        assert len(a) == 0 or min(S.shape[0], T.shape[0]) == 1
        assert a.evaluated == 0 or min(S.shape[0], T.shape[0]) == 1  # nothing to evaluate
    assert len(near_forward(system, X[:1], X, r, connection=connection, tau=tau)) > 3


def test_sources_and_targets_may_differ():
    system, lo, hi, (r, _), _ = CASES["di2"]
    rng = np.random.default_rng(2)
    S, T = rng.uniform(lo, hi, (40, 4)), rng.uniform(lo, hi, (500, 4))
    a = near_forward(system, S, T, r)
    b = all_pairs(system, S, T, r)
    assert np.array_equal(a.src, b.src) and np.array_equal(a.dst, b.dst)


@pytest.mark.parametrize("name", ["cw2", "quadrotor"])
def test_a_source_that_is_one_of_the_targets_is_never_paired_with_itself(name, monkeypatch):
    """own[i] names source i among the targets (the calibration's sources among all samples):
    that pair is left out before its cost is evaluated, and so is its search's descent (its
    bound below each table is 0), which builds a table for every level down to the floor."""
    from dfmt_cli.dynamics import global_search

    system, lo, hi, (r, _), _ = CASES[name]
    X = np.random.default_rng(5).uniform(lo, hi, (300, system.n))
    pick = np.arange(3, 300, 10)
    tables = []  # the lowest time of each table the searches take, cached or not
    layout = global_search.kernel_layout
    monkeypatch.setattr(global_search, "kernel_layout",
                        lambda s, tau_lo, tau_hi: tables.append(tau_lo) or layout(s, tau_lo,
                                                                                  tau_hi))
    got = near_forward(system, X[pick], X, r, own=pick)
    assert min(tables) >= r * 1e-4  # the Near search's one table (global_search._NEAR_RANGE)
    brute = all_pairs(system, X[pick], X, r)
    others = brute.dst != pick[brute.src]
    assert np.array_equal(got.src, brute.src[others]) and np.array_equal(got.dst,
                                                                          brute.dst[others])
    assert np.array_equal(got.cost, brute.cost[others])
    assert np.array_equal(got.tau, brute.tau[others])
    with_self = near_forward(system, X[pick], X, r)
    assert with_self.evaluated > got.evaluated
    assert np.array_equal(with_self.cost, brute.cost)  # with drift, few are under r
    assert min(tables) < r * 1e-4  # what leaving them out saves


def test_shifted_and_joined_pair_sets_keep_every_pair_and_count_every_evaluation():
    """How the start and goal join the samples (roadmap.py): their pairs renumbered and
    appended, and the exact evaluations summed (the solve reports them as cost_evaluations)."""
    system, lo, hi, (r, _), _ = CASES["di2"]
    rng = np.random.default_rng(6)
    S, T = rng.uniform(lo, hi, (30, 4)), rng.uniform(lo, hi, (40, 4))
    a, b = all_pairs(system, S, T, r), all_pairs(system, T, S, r)
    assert a.evaluated == b.evaluated == 30 * 40 and len(a) > 10 and len(b) > 10
    moved = a.shifted(100, 7)
    assert moved.evaluated == a.evaluated
    assert np.array_equal(moved.src, a.src + 100) and np.array_equal(moved.dst, a.dst + 7)
    both = concat([moved, b])
    assert both.evaluated == 2 * 30 * 40 and len(both) == len(a) + len(b)
    assert np.array_equal(both.src, np.concatenate([a.src + 100, b.src]))
    assert np.array_equal(both.cost, np.concatenate([a.cost, b.cost]))
    assert np.array_equal(both.tau, np.concatenate([a.tau, b.tau]))


def test_backward_lists_are_the_transpose_of_the_forward_lists():
    system, lo, hi, (r, _), _ = CASES["di2"]
    X = np.random.default_rng(3).uniform(lo, hi, (200, 4))
    g = NeighbourGraph.from_pairs(200, near_forward(system, X, X, r, same_set=True))
    fwd = {(i, int(j), float(c)) for i in range(200)
           for j, c in zip(g.indices[g.forward(i)], g.cost[g.forward(i)], strict=True)}
    bwd = {(int(i), j, float(c)) for j in range(200)
           for i, c in zip(g.bwd_indices[g.backward(j)], g.bwd_cost[g.backward(j)], strict=True)}
    assert fwd == bwd and len(fwd) == g.num_edges
    # each Near⁺ list sorted by target, each Near⁻ list by source (DFMT*'s tie rule reads them
    # in that order), and an edge id names the same edge both ways
    for i in range(200):
        assert np.all(np.diff(g.successors(i)) > 0)
        assert np.all(np.diff(g.bwd_indices[g.backward(i)]) > 0)
        e = g.bwd_edge[g.backward(i)]
        assert np.all(g.indices[e] == i) and np.array_equal(g.src[e], g.bwd_indices[g.backward(i)])
        assert np.array_equal(g.cost[e], g.bwd_cost[g.backward(i)])
    # drift makes the graph directed: some edge has no reverse
    assert any((j, i) not in {(a, b) for a, b, _ in fwd} for i, j, _ in fwd)


def test_the_time_slices_cover_zero_to_r_geometrically_towards_r():
    """time_slices(r, J, ratio): 0 = b₀ < b₁ < … < b_J = r with b_{j+1} = ratio · b_j."""
    b = time_slices(2.0, count=5, ratio=1.5)
    assert b.size == 6 and b[0] == 0.0 and b[-1] == 2.0
    assert b[1:] == pytest.approx(2.0 * 1.5 ** -np.arange(4.0, -1.0, -1.0), rel=1e-15)


@pytest.mark.parametrize("name", ["quadrotor", "di2", "cw2", "unstable"])
def test_each_sub_centres_reach_is_the_full_free_motion_bound_and_holds(name):
    """The candidate search's radius term per sub-centre m (reach, reach_tail) is
    propagation.free_motion_bound with every term of the series, a nilpotent A's vanishing
    powers skipped (the quadrotor keeps 4 of 11), and bounds ‖W_b(x̄(m + δ) − x̄(m))‖ for
    |δ| ≤ h, computed here from the augmented matrix exponential."""
    system = CASES[name][0]
    n, r = system.n, 2.0
    first, WPhi, _, _, reach, tail, W = slice_arrays(system, r)
    if name == "quadrotor":
        assert reach.shape[1] == 4  # A⁴ = 0
    sl = slices(system, r)
    count = int(first[1])  # sub-centres per slice
    assert first[-1] == count * len(sl) == WPhi.shape[0]
    assert count == (_SEARCH_SUB_CENTRES if system.double_integrator_dim is None
                     else _SUB_CENTRES)
    x = np.random.default_rng(6).uniform(-1, 1, (20, n))
    z = x @ system.A.T + system.c
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n], augmented[:n, n] = system.A, system.c
    for j in range(0, len(sl), 7):
        for q in range(count):
            s = first[j] + q
            h = sl[j].half_width
            m = sl[j].a + (2 * q + 1) * h
            radius = np.linalg.norm(np.einsum("pij,xj->xpi", reach[s], z), axis=2).sum(axis=1)
            radius += tail[s] * np.linalg.norm(z, axis=1)
            assert np.allclose(radius, free_motion_bound(system, WPhi[s], z, h), rtol=1e-12,
                               atol=0.0)
            at_m = scipy.linalg.expm(augmented * m)
            for delta in np.linspace(-h, h, 9):
                flow = scipy.linalg.expm(augmented * (m + delta))
                moved = x @ (flow - at_m)[:n, :n].T + (flow - at_m)[:n, n]
                assert np.all(np.linalg.norm(moved @ W[j].T, axis=1) <= radius * (1 + 1e-9))
