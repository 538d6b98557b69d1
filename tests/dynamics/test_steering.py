"""The 2BVP solution (Section III-A): controls, states, costs and τ*, checked independently."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson, solve_ivp
from scipy.interpolate import CubicSpline

from dfmt_cli import (
    DfmtError,
    System,
    chain,
    fixed_time_cost,
    presets,
    rollout,
    sample_connections,
    steer,
    tau_star,
    zero_input_response,
)
from dfmt_cli.dynamics.global_search import global_tau_star as general_tau_star
from dfmt_cli.dynamics.steering import FixedTauMap
from dfmt_cli.dynamics.trajectory import initial_costates

from ..helpers import (
    precise_van_loan_cost,
    random_controllable,
    unstable_system,
    van_loan_cost,
)

TAU_MAX = 4.0


def pairs_for(system, count, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-scale, scale, (count, system.n)),
            rng.uniform(-scale, scale, (count, system.n)))


@pytest.mark.parametrize("fixed", [False, True], ids=["tau_star", "fixed_tau"])
def test_returned_controls_drive_the_dynamics_to_the_goal_along_the_returned_states(any_system,
                                                                                    fixed):
    x0, x1 = pairs_for(any_system, 2, seed=3, scale=0.5)
    conns = steer(any_system, x0, x1, tau=0.8 if fixed else None, tau_max=TAU_MAX)
    f = np.linspace(0.0, 1.0, 4001)
    X, U = sample_connections(any_system, conns, f)
    A, B, c, R = any_system.A, any_system.B, any_system.c, any_system.R
    for i in range(len(conns)):
        tau = conns.tau[i]
        t = f * tau
        u = CubicSpline(t, U[i])
        sol = solve_ivp(lambda s, x, u=u: A @ x + B @ u(s) + c, (0, tau), x0[i], t_eval=t,
                        rtol=1e-12, atol=1e-12, method="DOP853")
        scale = 1.0 + np.abs(sol.y).max()
        assert np.abs(sol.y[:, -1] - x1[i]).max() < 1e-6 * scale  # reaches x₁ at τ
        assert np.abs(sol.y.T - X[i]).max() < 1e-6 * scale  # along the returned x(t)
        assert np.allclose(X[i, 0], x0[i], atol=1e-12) and np.allclose(X[i, -1], x1[i], atol=1e-8)
        running = 1.0 + np.einsum("ti,ij,tj->t", U[i], R, U[i])
        assert simpson(running, x=t) == pytest.approx(conns.cost[i], rel=1e-8)  # ∫ 1 + uᵀRu


def test_fixed_time_cost_matches_the_textbook_formula(any_system):
    x0, x1 = pairs_for(any_system, 20, seed=1)
    for tau in (0.3, 1.0, 2.2):
        ours = fixed_time_cost(any_system, x0, x1, tau)
        ref = [van_loan_cost(any_system, a, b, tau) for a, b in zip(x0, x1, strict=True)]
        assert ours == pytest.approx(ref, rel=1e-9)


def test_fixed_time_cost_accepts_one_tau_per_pair():
    s = presets.clohessy_wiltshire()
    x0, x1 = pairs_for(s, 4)
    taus = np.array([0.5, 1.0, 0.5, 2.0])
    each = [fixed_time_cost(s, x0[i:i + 1], x1[i:i + 1], taus[i])[0] for i in range(4)]
    assert fixed_time_cost(s, x0, x1, taus) == pytest.approx(each, rel=1e-12)


def test_tau_star_is_a_global_minimiser_no_grid_time_does_better(any_system):
    x0, x1 = pairs_for(any_system, 60, seed=2)
    taus, costs = tau_star(any_system, x0, x1, TAU_MAX)
    grid = np.geomspace(1e-4, TAU_MAX, 6000)
    for i in range(0, 60, 3):
        c_grid = fixed_time_cost(any_system, np.repeat(x0[i:i + 1], grid.size, 0),
                                 np.repeat(x1[i:i + 1], grid.size, 0), grid)
        assert costs[i] <= c_grid.min() * (1 + 1e-10)
        assert 0 < taus[i] <= TAU_MAX
        # and the reported cost is the cost at the reported time
        assert costs[i] == pytest.approx(van_loan_cost(any_system, x0[i], x1[i], taus[i]),
                                         rel=1e-8)


def test_one_dimensional_double_integrator_unit_value():
    """Webb & van den Berg: (0, 0) → (1, 1) with R = 1 has τ* = √7 − 1."""
    s = presets.double_integrator(dim=1)
    tau, cost = tau_star(s, [[0.0, 0.0]], [[1.0, 1.0]])
    assert tau[0] == pytest.approx(np.sqrt(7) - 1, rel=1e-14)
    t = tau[0]
    assert cost[0] == pytest.approx(t + 12 / t**3 - 12 / t**2 + 4 / t, rel=1e-14)


@pytest.mark.parametrize("system", [presets.double_integrator(dim=2),
                                    presets.double_integrator(dim=3, gravity=9.81, r=0.5),
                                    System(presets.double_integrator(dim=2).A,
                                           presets.double_integrator(dim=2).B,
                                           c=[0.2, -0.1, 0.3, -1.0], R=[[1.5, 0.4], [0.4, 0.7]])],
                         ids=["di2", "di3_gravity", "di2_drift_R"])
def test_double_integrator_closed_form_equals_the_general_global_search(system):
    x0, x1 = pairs_for(system, 3000, seed=4)
    t_cf, c_cf = tau_star(system, x0, x1, 20.0)
    t_gen, c_gen = general_tau_star(system, x0, x1, 20.0)
    assert c_cf == pytest.approx(c_gen, rel=1e-10)
    assert np.all(c_cf <= c_gen * (1 + 1e-12))
    assert t_cf == pytest.approx(t_gen, rel=1e-5)  # c is flat at its minimum


def test_double_integrator_stationarity_polynomial_may_have_two_local_minima():
    """A pair whose c(τ) has two basins, the global one being the narrow, earlier one."""
    s = presets.double_integrator(dim=2)
    x0 = np.array([[-0.21138689, -0.0998878, 0.49938652, 0.4145532]])
    x1 = np.array([[-0.11153377, 0.11062053, -0.34563706, 0.7692114]])
    tau, cost = tau_star(s, x0, x1)
    grid = np.geomspace(1e-3, 10, 200000)
    c = fixed_time_cost(s, np.repeat(x0, grid.size, 0), np.repeat(x1, grid.size, 0), grid)
    assert cost[0] <= c.min() * (1 + 1e-12)
    assert tau[0] == pytest.approx(grid[c.argmin()], rel=1e-3)


def test_cost_time_breakdown_lemma_IV_2_for_small_cost_pairs(any_system):
    """τ*/c* ≥ 1/3 as x₁ → x₀ (the setting of Lemma IV.2's proof), at equilibria x₀."""
    A, c = any_system.A, any_system.c
    x_eq, *_ = np.linalg.lstsq(A, -c, rcond=None)
    if np.linalg.norm(A @ x_eq + c) > 1e-9:
        pytest.skip("no equilibrium: every state drifts")
    rng = np.random.default_rng(5)
    for eps in (1e-6, 1e-8):
        x0 = np.repeat(x_eq[None], 300, axis=0)
        x1 = x0 + eps * rng.standard_normal(x0.shape)
        taus, costs = tau_star(any_system, x0, x1, 1.0)
        assert costs.max() < 0.1
        assert np.all(taus / costs >= 1 / 3)


def test_lemma_IV_2_is_not_uniform_near_the_drift():
    """Small cost does not imply τ*/c* ≥ 1/3: a target just off the coasting trajectory of a
    moving state is reached at τ* ≈ the coasting time, with most of the (small) cost spent on
    a direction that is expensive at that short τ. The planner never relies on the bound."""
    s = presets.double_integrator(dim=2)
    x0 = np.array([[0.0, 0.0, 1.0, 0.0]])
    for t0, dy in ((1e-3, 1e-6), (1e-5, 1e-10)):
        x1 = zero_input_response(s, x0[0], [t0]) + np.array([0.0, dy, 0.0, 0.0])
        tau, cost = tau_star(s, x0, x1)
        assert cost[0] < 0.05 and tau[0] / cost[0] < 0.1


def test_identical_equilibrium_states_connect_at_zero_cost():
    s = presets.double_integrator(dim=2)
    tau, cost = tau_star(s, np.zeros((1, 4)), np.zeros((1, 4)))
    assert tau[0] == 0.0 and cost[0] == 0.0


def test_a_pair_gets_bit_identical_results_in_any_batch(any_system):
    """Determinism the cache relies on: batching never changes a pair's τ* or cost."""
    x0, x1 = pairs_for(any_system, 500, seed=6)
    t_all, c_all = tau_star(any_system, x0, x1, TAU_MAX)
    for sl in (slice(0, 1), slice(7, 9), slice(100, 357), slice(499, 500)):
        t, c = tau_star(any_system, x0[sl], x1[sl], TAU_MAX)
        assert np.array_equal(t, t_all[sl]) and np.array_equal(c, c_all[sl])
    perm = np.random.default_rng(0).permutation(500)
    t, c = tau_star(any_system, x0[perm], x1[perm], TAU_MAX)
    assert np.array_equal(t, t_all[perm]) and np.array_equal(c, c_all[perm])
    f_all = fixed_time_cost(any_system, x0, x1, 0.7)
    assert np.array_equal(fixed_time_cost(any_system, x0[3:4], x1[3:4], 0.7), f_all[3:4])


def test_general_systems_need_a_search_bound():
    s = presets.clohessy_wiltshire()
    with pytest.raises(ValueError, match="tau_max"):
        tau_star(s, np.zeros((1, 6)), np.ones((1, 6)))


def test_rollout_steps_along_the_closed_form_trajectory(any_system):
    x0, x1 = pairs_for(any_system, 5, seed=8, scale=0.5)
    conns = steer(any_system, x0, x1, tau_max=TAU_MAX)
    steps = np.array([4, 10, 33, 64, 100])
    states = rollout(any_system, conns, steps)
    assert states.shape == (5, 101, any_system.n)
    for i in range(5):
        f = np.arange(steps[i] + 1) / steps[i]
        one = conns.subset(slice(i, i + 1))
        X, _ = sample_connections(any_system, one, f)
        scale = 1.0 + np.abs(X).max()
        assert np.abs(states[i, : steps[i] + 1] - X[0]).max() < 1e-8 * scale


def test_chain_concatenates_connections_and_samples_every_waypoint():
    s = presets.double_integrator(dim=2, gravity=0.5)
    wp = np.array([[0, 0, 0, 0], [0.5, 0.2, 0.3, 0.0], [1, 1, 0, 0.0]])
    traj = chain(s, wp)
    t, x, _ = traj.sample(0.01 * traj.duration)
    assert np.all(np.diff(t) <= 0.01 * traj.duration + 1e-12)
    for k, start in enumerate(np.concatenate([traj.segment_starts, [traj.duration]])):
        j = np.argmin(np.abs(t - start))
        assert t[j] == pytest.approx(start) and np.allclose(x[j], wp[k], atol=1e-9)
    assert traj.cost == pytest.approx(traj.costs.sum())
    assert traj.control_energy == pytest.approx(traj.cost - traj.duration)
    fixed = chain(s, wp, tau=0.7)
    assert np.allclose(fixed.taus, 0.7) and fixed.cost >= traj.cost


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 4), m=st.integers(1, 2))
@example(seed=80, n=4, m=1).via("cond G(τ*) = 4·10⁹: float64's Van Loan is 8·10⁻⁸ off")
@example(seed=252, n=4, m=1).via("cond G(τ*) = 4·10¹⁸ at an interior τ* = 0.118")
def test_property_tau_star_never_loses_to_a_grid_for_random_systems(seed, n, m):
    try:
        s = random_controllable(seed, n=n, m=m)
    except DfmtError as err:  # an uncontrollable draw: probability zero, never seen
        assert "controllable" in str(err)
        assume(False)
    x0, x1 = pairs_for(s, 4, seed=seed)
    taus, costs = tau_star(s, x0, x1, 3.0)
    grid = np.geomspace(1e-3, 3.0, 3000)
    for i in range(4):
        c = fixed_time_cost(s, np.repeat(x0[i:i + 1], grid.size, 0),
                            np.repeat(x1[i:i + 1], grid.size, 0), grid)
        assert costs[i] <= c.min() * (1 + 1e-9)
        # a real connection: τ* in (0, 3] and the cost is the Van Loan cost at that τ, in 60
        # digits: one-input draws reach cond G(τ) ~ 10¹⁸, where float64's Van Loan is off by up
        # to 10⁻⁵ while the planner stays within 2·10⁻¹⁰ (tests/helpers.py)
        assert 0 < taus[i] <= 3.0 and costs[i] > taus[i]
        assert costs[i] == pytest.approx(precise_van_loan_cost(s, x0[i], x1[i], taus[i]),
                                         rel=1e-8)


def test_rollouts_are_bit_identical_in_any_batch(any_system):
    """What lets a planner batch and speculate collision checks: an edge's samples (hence its
    verdict) never depend on the other edges of the call."""
    x0, x1 = pairs_for(any_system, 60, seed=9, scale=0.5)
    conns = steer(any_system, x0, x1, tau_max=TAU_MAX)
    steps = np.random.default_rng(1).integers(1, 70, 60)
    lam_all = initial_costates(any_system, conns)
    full = rollout(any_system, conns, steps)
    for idx in (np.arange(1), np.arange(7, 9), np.arange(3, 60, 4),
                np.random.default_rng(2).permutation(60)):
        sub = conns.subset(idx)
        assert np.array_equal(initial_costates(any_system, sub), lam_all[idx])
        part = rollout(any_system, sub, steps[idx])
        for k, i in enumerate(idx):  # rows up to each edge's own steps
            assert np.array_equal(part[k, : steps[i] + 1], full[i, : steps[i] + 1])


def test_rollout_rows_beyond_an_edges_own_steps_hold_its_final_state(any_system):
    x0, x1 = pairs_for(any_system, 6, seed=10, scale=0.5)
    conns = steer(any_system, x0, x1, tau_max=TAU_MAX)
    steps = np.array([3, 8, 20, 20, 41, 64])
    states = rollout(any_system, conns, steps)
    for i, s in enumerate(steps):
        scale = 1.0 + np.abs(states[i]).max()
        assert np.abs(states[i, s] - x1[i]).max() < 1e-8 * scale
        assert np.abs(states[i, s:] - states[i, s]).max() < 1e-12 * scale


@pytest.mark.parametrize("system", [presets.quadrotor(), presets.double_integrator(2),
                                    presets.clohessy_wiltshire(dim=3), unstable_system()],
                         ids=lambda s: s.name)
def test_fixed_tau_maps_built_together_are_those_built_alone(system):
    """One batched call of the propagators (the calibration's 32 times) gives each map the
    same bits as `build` at that time alone, None where G(τ) is singular in floats, and the
    cost each map prices is the Van Loan cost at its τ."""
    taus = np.geomspace(1e-3, 300.0, 32)
    together = FixedTauMap.build_many(system, taus)
    x0, x1 = np.random.default_rng(8).uniform(-1, 1, (2, 3, system.n))
    for tau, fmap in zip(taus, together, strict=True):
        try:
            alone = FixedTauMap.build(system, float(tau))
        except ValueError:
            assert fmap is None
            continue
        assert fmap.tau == alone.tau
        for a, b in ((fmap.W, alone.W), (fmap.M, alone.M), (fmap.b, alone.b)):
            assert np.array_equal(a, b)
        # where float64's Van Loan keeps its digits: G well conditioned, e^{Aτ} not huge
        if 0.1 < tau < 20.0 and system.spectral_radius * tau < 5.0:
            ref = [van_loan_cost(system, x0[k], x1[k], tau) for k in range(3)]
            rtol = 1e-9 * np.exp(system.spectral_radius * tau)
            assert np.allclose(fmap.cost(x0, x1), ref, rtol=max(rtol, 1e-9))
    assert (system.spectral_radius > 1.0) == any(f is None for f in together)
    with pytest.raises(ValueError, match="must be positive"):
        FixedTauMap.build_many(system, [1.0, 0.0])
