"""Every compiled kernel agrees with the numpy form it replaced (kept as its oracle)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli import System, presets
from dfmt_cli.dynamics.double_integrator import (
    closed_form_tau_star,
    closed_form_tau_star_numpy,
)
from dfmt_cli.dynamics.global_search import (
    global_tau_star,
    global_tau_star_numpy,
    global_tau_star_under,
)
from dfmt_cli.dynamics.steering import Connections
from dfmt_cli.dynamics.trajectory import initial_costates, initial_costates_compiled

from ..helpers import precise_van_loan_cost, random_controllable, unstable_system, van_loan_cost

DOUBLE_INTEGRATORS = {
    "di1": presets.double_integrator(dim=1),
    "di2": presets.double_integrator(dim=2),
    "di3_gravity_R": presets.double_integrator(dim=3, gravity=9.81, r=0.5),
    "di2_drift_R": System(presets.double_integrator(dim=2).A, presets.double_integrator(dim=2).B,
                          c=[0.2, -0.1, 0.3, -1.0], R=[[1.5, 0.4], [0.4, 0.7]]),
}
# costs agree to 1e-12 where c(τ) itself is evaluated that accurately (Van Loan agrees too)
GENERAL = {
    "cw3": (presets.clohessy_wiltshire(dim=3), 1e-12),
    "quadrotor": (presets.quadrotor(), 1e-12),
    "random": (random_controllable(7), 1e-12),
    # e^{Aτ} grows like e^{1.5τ} here: at τ ≈ 4 the two forms' c(τ) differ by rounding
    # amplified ~1e5, and each is as far from Van Loan's (test below)
    "unstable": (unstable_system(), 1e-9),
}


def pairs(system, count, seed, scale=1.0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-scale, scale, (count, system.n)),
            rng.uniform(-scale, scale, (count, system.n)))


@pytest.mark.parametrize("name", sorted(DOUBLE_INTEGRATORS))
@pytest.mark.parametrize("tau_max", [np.inf, 3.0, 0.4])
def test_the_compiled_closed_form_equals_its_numpy_form(name, tau_max):
    s = DOUBLE_INTEGRATORS[name]
    x0, x1 = pairs(s, 20_000, seed=1)
    x1[:50] = x0[:50]  # identical states, and a few at rest
    x0[50:60, s.n // 2:] = x1[50:60, s.n // 2:] = 0.0
    d = s.n // 2
    x1[60:200, :d] = x0[60:200, :d]  # the same position (f₀ = 0), other velocities
    x1[200:400] = x0[200:400] * (1.0 + 1e-9)  # nearly the same state: tiny offsets, coasts
    t_jit, c_jit = closed_form_tau_star(s, x0, x1, tau_max)
    t_np, c_np = closed_form_tau_star_numpy(s, x0, x1, tau_max)
    assert np.allclose(c_jit, c_np, rtol=1e-12, atol=1e-300)
    assert np.allclose(t_jit, t_np, rtol=1e-12, atol=1e-300)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d=st.integers(1, 3), drift=st.sampled_from([0.0, 1.0, 5.0]),
       log_scale=st.floats(-3.0, 3.0), tau_max=st.sampled_from([np.inf, 0.05, 1.0, 20.0]))
def test_property_the_compiled_closed_form_equals_its_numpy_form(seed, d, drift, log_scale,
                                                                 tau_max):
    """Any drift, any R, states from 10⁻³ to 10³, and among them states a hair apart (where
    c can have two minima far below the coefficients' scale) and at the same position."""
    rng = np.random.default_rng(seed)
    base = presets.double_integrator(dim=d)
    M = rng.normal(size=(d, d))
    s = System(base.A, base.B, c=drift * rng.normal(size=2 * d), R=M @ M.T + 0.1 * np.eye(d))
    x0, x1 = rng.normal(size=(2, 600, 2 * d)) * 10.0**log_scale
    x1[:100] = x0[:100] + rng.normal(size=(100, 2 * d)) * 1e-9 * 10.0**log_scale
    x1[100:200, :d] = x0[100:200, :d]
    t_jit, c_jit = closed_form_tau_star(s, x0, x1, tau_max)
    t_np, c_np = closed_form_tau_star_numpy(s, x0, x1, tau_max)
    assert np.allclose(c_jit, c_np, rtol=1e-12, atol=1e-300)
    assert np.allclose(t_jit, t_np, rtol=1e-12, atol=1e-300)


def test_interleaved_newton_steps_are_those_of_each_pair_alone():
    """The block iteration of the compiled closed form gives every pair the bits its own
    Newton iteration gives, for pairs that stop within the branch-free sweeps, after them, and
    one whose last iterates cycle between two neighbouring floats until the step limit."""
    from dfmt_cli.dynamics.double_integrator_jit import _newton_interleaved, _root

    rng = np.random.default_rng(7)
    f4 = 1.0
    F0 = rng.uniform(0.01, 5.0, 400)
    F1 = rng.normal(0.0, 5.0, 400)
    F2 = rng.normal(0.0, 5.0, 400)
    starts = rng.choice([0.0, 1.0], 400) * 3.0 * (1.0 + np.abs(F1) + np.abs(F2) + F0)
    F0[0], F1[0], F2[0], starts[0] = 2.7577169427156667, -7.444121265273338, 6.617426252773621, 0.0
    T = starts.copy()
    todo = rng.permutation(400)[:350]
    _newton_interleaved(f4, F0, F1, F2, T, todo.copy(), todo.size)
    alone = [_root(f4, F0[k], F1[k], F2[k], starts[k], starts[k]) for k in todo]
    assert np.array_equal(T[todo], alone)
    untouched = np.setdiff1d(np.arange(400), todo)
    assert np.array_equal(T[untouched], starts[untouched])


@pytest.mark.parametrize("form", [closed_form_tau_star, closed_form_tau_star_numpy])
@pytest.mark.parametrize("offset", [1e-8, 1e-10])
def test_a_coast_of_picoseconds_is_found_when_it_is_the_cheapest_connection(form, offset):
    """Two states a hair apart on the line of the start's velocity: coasting takes
    Δp/v₀ ≈ 10⁻¹¹…10⁻¹³ s at almost no cost, and every other arrival time costs more than 10⁴.
    That early minimum is the second of three positive roots of g, a sliver far below the
    coefficients' scale (Δp cancels against v₀τ); both forms find it, and the cost they report
    is the precise cost of the τ they return (60-digit Van Loan, which shares nothing with
    them)."""
    s = System(presets.double_integrator(dim=1).A, presets.double_integrator(dim=1).B,
               R=[[1.8]])
    x0 = np.array([[-920.16891101, -1804.17699554]])
    x1 = x0 - offset * np.array([[1.0, 20.0]])
    coast = float((x1[0, 0] - x0[0, 0]) / x0[0, 1])
    tau, cost = form(s, x0, x1, np.inf)
    assert tau[0] == pytest.approx(coast, rel=1e-6)
    assert cost[0] == pytest.approx(precise_van_loan_cost(s, x0[0], x1[0], tau[0]), rel=1e-9)
    later = [precise_van_loan_cost(s, x0[0], x1[0], t) for t in np.geomspace(1e-9, 1e4, 27)]
    assert cost[0] < 0.1 < 1e4 < min(later)


@pytest.mark.parametrize("name", sorted(GENERAL))
def test_the_compiled_global_search_equals_its_numpy_form(name):
    s, tol = GENERAL[name]
    x0, x1 = pairs(s, 3000, seed=2)
    t_jit, c_jit = global_tau_star(s, x0, x1, 4.0)
    t_np, c_np = global_tau_star_numpy(s, x0, x1, 4.0)
    assert np.allclose(c_jit, c_np, rtol=tol, atol=0.0)
    # c is flat at its minimum: the two stop within Newton's tolerance of the same τ*
    assert np.allclose(t_jit, t_np, rtol=1e-4)
    if name == "unstable":  # both are as close to the textbook cost as to each other
        for k in np.argsort(-np.abs(c_jit - c_np))[:5]:
            ref = van_loan_cost(s, x0[k], x1[k], t_jit[k])
            assert c_jit[k] == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("tau_max", [20.0, 60.0])
def test_far_beyond_tau_star_the_basins_left_unrefined_hold_no_cheaper_time(tau_max):
    """An unstable system's grid far beyond τ* holds many basins (c's rounding, where e^{Aτ}
    is huge). The compiled search leaves those past the best cost so far unrefined
    (global_search_jit._beyond_the_best: c ≥ τ); the numpy form refines every one: the same
    minima, wherever c itself is accurate (τ* ≤ 4, as in the test above)."""
    from dfmt_cli.dynamics.global_search import grid_costs
    from dfmt_cli.dynamics.tau_table import cached_tau_table

    s = unstable_system()  # e^{Aτ} grows like e^{1.5τ}
    rng = np.random.default_rng(4)
    x0 = rng.uniform(-0.5, 0.5, (400, s.n))
    x1 = x0 + rng.normal(0.0, 0.1, x0.shape)
    t_jit, c_jit = global_tau_star(s, x0, x1, tau_max)
    t_np, c_np = global_tau_star_numpy(s, x0, x1, tau_max)
    accurate = t_np <= 4.0
    assert accurate.sum() >= 150
    table = cached_tau_table(s, tau_max * 1e-2, tau_max)
    C = grid_costs(table, x0[accurate], x1[accurate])
    pad = np.full((C.shape[0], 1), np.inf)
    basin = ((np.hstack([pad, C[:, :-1]]) >= C) & (np.hstack([C[:, 1:], pad]) >= C)
             & np.isfinite(C))
    beyond = basin & (np.r_[table.taus[0], table.taus[:-1]] > C.min(axis=1)[:, None])
    assert beyond.sum() > C.shape[0]  # the premise: more than one such basin a pair
    assert np.allclose(c_jit[accurate], c_np[accurate], rtol=1e-9, atol=0.0)
    assert np.allclose(t_jit[accurate], t_np[accurate], rtol=1e-4)


def test_a_later_basin_whose_time_is_under_an_earlier_basins_cost_is_still_refined():
    """The converse of the test above: Clohessy–Wiltshire pairs that coast (x₁ near x₀'s free
    motion at 4 … 7.5) have a first basin near half an orbit and a cheaper one near the coast,
    whose times lie below that first basin's cost, though not far below: those are refined
    (a rule that skipped basins whose time exceeds 0.8 of the best cost would miss them)."""
    from dfmt_cli.dynamics.global_search import grid_costs
    from dfmt_cli.dynamics.propagation import propagators
    from dfmt_cli.dynamics.tau_table import cached_tau_table

    s = presets.clohessy_wiltshire(dim=3)
    rng = np.random.default_rng(2)
    x0 = rng.uniform(-1, 1, (4000, s.n))
    free = propagators(s, rng.uniform(4.0, 7.5, 4000))
    x1 = (np.einsum("kij,kj->ki", free.Phi, x0) + free.k
          + rng.normal(0.0, 0.01, x0.shape))
    t_jit, c_jit = global_tau_star(s, x0, x1, 8.0)
    t_np, c_np = global_tau_star_numpy(s, x0, x1, 8.0)
    table = cached_tau_table(s, 8.0 * 1e-2, 8.0)
    C = grid_costs(table, x0, x1)
    interior = (C[:, 1:-1] <= C[:, :-2]) & (C[:, 1:-1] <= C[:, 2:])
    first = C[np.arange(C.shape[0]), 1 + np.argmax(interior, axis=1)]  # its grid cost
    near_it = (t_np > 0.8 * first) & (c_np < first * (1 - 1e-6))
    assert near_it.sum() >= 3  # the premise
    assert np.allclose(c_jit, c_np, rtol=1e-9, atol=0.0)
    assert np.allclose(t_jit, t_np, rtol=1e-4)


@pytest.mark.parametrize("name", sorted(GENERAL))
def test_the_near_search_finds_the_same_costs_as_the_pair_by_pair_search(name):
    """search_under shares each source's and each target's work between its pairs: the
    costs stay those of the numpy search, whatever the grouping of the pairs."""
    s, tol = GENERAL[name]
    x0, x1 = pairs(s, 60, seed=3, scale=0.6)
    src = np.repeat(np.arange(60), 60)
    dst = np.tile(np.arange(60), 60)
    r = 3.0
    t_near, c_near = global_tau_star_under(s, x0, x1, src, dst, r)
    t_all, c_all = global_tau_star_numpy(s, x0[src], x1[dst], r)
    assert np.array_equal(c_near < r, c_all < r)  # the same Near pairs
    assert np.allclose(c_near, c_all, rtol=max(tol, 1e-12))
    assert np.allclose(t_near, t_all, rtol=1e-6)
    shuffled = np.random.default_rng(0).permutation(60)  # other sources first: same values
    order = np.argsort(shuffled[src], kind="stable")
    t_again, c_again = global_tau_star_under(s, x0, x1, src[order], dst[order], r)
    assert np.array_equal(c_again, c_near[order]) and np.array_equal(t_again, t_near[order])


@pytest.mark.parametrize("name", ["cw3", "quadrotor", "unstable"])
def test_the_near_searchs_grid_costs_are_c_at_the_grid_times_and_at_the_probe(name):
    """search_under's grid (`_near_grid_costs`, from the targets' images by component) holds
    τ_g + ‖W_g x₁ − M_g x₀ − b_g‖² at every grid time (in numpy, to rounding) and, where the
    grid's top is a basin, at the probe time; that is c (Van Loan), where float64 Van Loan
    is itself accurate (τ ≥ r/10: G(τ) of the shortest times is far too ill-conditioned for
    it). Pairs across the box, so that for some c still falls at τ_max = r."""
    from dfmt_cli.dynamics.global_search import _NEAR_RANGE, near_target_images
    from dfmt_cli.dynamics.global_search_jit import _top_is_a_basin
    from dfmt_cli.dynamics.near_search_jit import _near_grid_costs
    from dfmt_cli.dynamics.search_layout import with_probe

    s, _ = GENERAL[name]
    x0, x1 = pairs(s, 12, seed=8)
    x0[6:] *= 5.0
    x1[6:] = -x0[6:]  # far across: c still falls at τ_max
    r = 1.5
    times, W, M, b = with_probe(s, r * _NEAR_RANGE, r)
    target_images = near_target_images(s, x1, r)
    K = times.size - 1
    probes = 0
    for k in range(x0.shape[0]):
        images = np.ascontiguousarray((M @ x0[k] + b).T)  # (n, K+1): the source's, by component
        U, C = np.zeros((s.n, K)), np.full(K + 1, np.nan)
        _near_grid_costs(target_images, k, images, times[:K], times, U, np.empty(K), C)
        u = W @ x1[k] - M @ x0[k] - b  # (K+1, n)
        assert np.allclose(U, u[:K].T, rtol=1e-12, atol=1e-12 * np.abs(u).max())
        grid = times + np.sum(u * u, axis=1)
        assert np.allclose(C[:K], grid[:K], rtol=1e-12, atol=0.0)
        top = _top_is_a_basin(C, K)
        if top:
            probes += 1
            assert C[K] == pytest.approx(grid[K], rel=1e-12)
        for g in [*range(0, K, 7), K - 1] + ([K] if top else []):
            if times[g] >= r / 10:
                assert C[g] == pytest.approx(van_loan_cost(s, x0[k], x1[k], times[g]), rel=1e-9)
    assert probes >= 3


COSTATE_SYSTEMS = {
    "di2": (presets.double_integrator(dim=2), 1e-13),
    "di2_drift_R": (DOUBLE_INTEGRATORS["di2_drift_R"], 1e-13),
    "cw3": (presets.clohessy_wiltshire(dim=3), 1e-12),
    "quadrotor": (presets.quadrotor(), 1e-11),
    # G(τ) of e^{1.5τ} growth is ill-conditioned at τ ≈ 5: the two solves (Cholesky here, LU
    # in numpy) differ by rounding times its condition number
    "unstable": (unstable_system(), 1e-8),
}


@pytest.mark.parametrize("name", sorted(COSTATE_SYSTEMS))
def test_the_compiled_initial_costates_equal_their_numpy_form(name):
    """λ(0) for the collision checker's rollouts: compiled and numpy agree over arrival times
    from 1e-3 to 5 (short ones test the series, long ones the doublings)."""
    s, tol = COSTATE_SYSTEMS[name]
    rng = np.random.default_rng(6)
    x0, x1 = pairs(s, 400, seed=6)
    tau = np.exp(rng.uniform(np.log(1e-3), np.log(5.0), 400))
    conns = Connections(x0, x1, tau, np.zeros(400))
    ref = initial_costates(s, conns)
    got = initial_costates_compiled(s, conns)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert np.all(np.abs(got - ref) <= tol * scale)
    alone = initial_costates_compiled(s, conns.subset(np.array([7])))  # batch-independent
    assert np.array_equal(alone[0], got[7])


def _two_chains() -> System:
    """Two 5-state chains of integrators, one with a damped link, and drift: a sparse
    10-state system whose A is not nilpotent."""
    A = np.diag(np.ones(9), 1)
    A[4, 5] = 0.0
    A[3, 3] = -0.4
    B = np.zeros((10, 2))
    B[4, 0] = B[9, 1] = 1.0
    return System(A, B, c=np.linspace(-0.2, 0.3, 10), R=np.diag([0.5, 2.0]), name="chains")


def _chain(n: int) -> System:
    """An n-state chain of integrators: for n = 20 the Taylor series at zero ends at t^18, so
    Φ's entries beyond the 18th superdiagonal appear only through the doublings' products
    (the pattern's closure)."""
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return System(np.diag(np.ones(n - 1), 1), B, name=f"chain{n}")


@pytest.mark.parametrize("system", [presets.quadrotor(), _two_chains()],
                         ids=["quadrotor", "two_chains"])
def test_the_costates_sparse_doublings_give_the_dense_doublings_bits(system):
    """The doublings may visit only the entries costate_pattern says can be nonzero: λ(0) is
    the same bits as with every entry visited, over arrival times of 0 to 6 doublings."""
    from dfmt_cli.dynamics.costates_jit import initial_costates as kernel
    from dfmt_cli.dynamics.propagation import series_at_zero
    from dfmt_cli.dynamics.trajectory import costate_pattern

    rng = np.random.default_rng(11)
    x0, x1 = rng.uniform(-1, 1, (2, 300, system.n))
    tau = np.exp(rng.uniform(np.log(1e-3), np.log(6.0), 300))
    Phi_p, k_p, G_p, theta = series_at_zero(system)
    pattern = costate_pattern(system)
    out = {}
    for sparse in (True, False):
        out[sparse] = np.empty((300, system.n))
        kernel(x0, x1, tau, np.ascontiguousarray(system.staircase.V), Phi_p, k_p, G_p,
               float(system.A_norm), float(theta), pattern, sparse, out[sparse])
    assert np.isfinite(out[False]).any()
    assert np.array_equal(out[True], out[False], equal_nan=True)


def test_the_costate_pattern_holds_every_entry_the_doublings_can_make_nonzero():
    """Closed under Φ ← Φ² and G̃ ← G̃ + Φ G̃ Φᵀ, including entries no Taylor coefficient has
    (a 20-state chain's series at zero ends at t^18)."""
    from dfmt_cli.dynamics.propagation import series_at_zero
    from dfmt_cli.dynamics.trajectory import costate_pattern

    system = _chain(20)
    pattern = costate_pattern(system)
    masks = np.zeros((4, 20, 20), dtype=bool)
    for p in range(4):
        for i in range(20):
            masks[p, i, pattern[p, i, 1:1 + pattern[p, i, 0]]] = True
    phi, g = masks[0].astype(int), masks[2].astype(int)
    assert np.array_equal(masks[1], masks[0].T)
    assert np.array_equal(masks[3], (phi @ g) > 0)
    assert not np.any(((phi @ phi) > 0) & ~masks[0])
    assert not np.any(((phi @ g @ phi.T) > 0) & ~masks[2])
    in_series = np.any(series_at_zero(system)[0] != 0, axis=0)
    assert np.any(masks[0] & ~in_series)  # what the closure adds
