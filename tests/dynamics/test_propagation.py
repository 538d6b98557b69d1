"""e^{Aτ}, G(τ) (eqn G) and x̄(τ) (eqn xbar) agree with independent integration and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dfmt_cli import gramian, presets, propagators, zero_input_response
from dfmt_cli.dynamics.tau_table import build_tau_table, search_grid

from ..helpers import random_controllable, van_loan

TAUS = [0.05, 0.4, 1.0, 2.5]


def integrate_reference(system, x0, taus):
    """G, Φ and x̄ by solve_ivp on Ġ = AG + GAᵀ + BR⁻¹Bᵀ, Φ̇ = AΦ, x̄' = Ax̄ + c."""
    n = system.n
    A, Q, c = system.A, system.Q, system.c

    def rhs(_t, y):
        G = y[: n * n].reshape(n, n)
        Phi = y[n * n: 2 * n * n].reshape(n, n)
        xb = y[2 * n * n:]
        return np.concatenate([(A @ G + G @ A.T + Q).ravel(), (A @ Phi).ravel(), A @ xb + c])

    y0 = np.concatenate([np.zeros(n * n), np.eye(n).ravel(), x0])
    sol = solve_ivp(rhs, (0, max(taus)), y0, t_eval=taus, rtol=1e-12, atol=1e-14,
                    method="DOP853")
    Y = sol.y.T
    return (Y[:, : n * n].reshape(-1, n, n), Y[:, n * n: 2 * n * n].reshape(-1, n, n),
            Y[:, 2 * n * n:])


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def test_gramian_transition_and_zero_input_response_match_solve_ivp(any_system):
    x0 = np.linspace(-1, 1, any_system.n)
    G_ref, Phi_ref, xb_ref = integrate_reference(any_system, x0, TAUS)
    prop = propagators(any_system, TAUS)
    xb = zero_input_response(any_system, x0, TAUS)
    for k in range(len(TAUS)):
        assert rel(prop.G[k], G_ref[k]) < 1e-8
        assert rel(prop.Phi[k], Phi_ref[k]) < 1e-8
        assert rel(xb[k], xb_ref[k]) < 1e-8


def test_gramian_transition_and_drift_integral_match_van_loan_block_exponentials(any_system):
    s = any_system
    for tau in TAUS:
        Phi_vl, G_vl, k_vl = van_loan(s.A, s.B, s.c, s.R, tau)
        prop = propagators(s, [tau])
        assert rel(prop.G[0], G_vl) < 1e-11
        assert rel(prop.Phi[0], Phi_vl) < 1e-12
        if np.linalg.norm(k_vl) > 0:
            assert rel(prop.k[0], k_vl) < 1e-11


def test_staircase_coordinates_give_the_same_gramian(any_system):
    V = any_system.staircase.V
    for tau in TAUS:
        Gs = propagators(any_system, [tau], staircase=True).G[0]
        assert rel(V @ Gs @ V.T, gramian(any_system, [tau])[0]) < 1e-12


@pytest.mark.parametrize("tau", [1e-9, 1e-5, 1e-2, 1.0, 30.0, 1e4])
def test_double_integrator_gramian_is_exact_entrywise_at_every_scale(tau):
    s = presets.double_integrator(dim=1, gravity=2.0)
    exact = np.array([[tau**3 / 3, tau**2 / 2], [tau**2 / 2, tau]])
    G = gramian(s, [tau])[0]
    assert np.max(np.abs(G - exact) / exact) < 1e-14
    xb = zero_input_response(s, [0.3, -0.7], [tau])[0]
    # p + vτ − gτ²/2, v − gτ
    assert xb == pytest.approx([0.3 - 0.7 * tau - tau**2, -0.7 - 2.0 * tau], rel=1e-13, abs=1e-300)


def test_triple_integrator_gramian_keeps_relative_precision_where_it_is_nearly_singular():
    s = presets.System([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [[0], [0], [1]])
    tau = 1e-4  # eigenvalues span τ to τ⁵: condition number ~1e16
    t = tau
    exact = np.array([[t**5 / 20, t**4 / 8, t**3 / 6], [t**4 / 8, t**3 / 3, t**2 / 2],
                      [t**3 / 6, t**2 / 2, t]])
    G = gramian(s, [tau])[0]
    assert np.max(np.abs(G - exact) / exact) < 1e-13


def test_double_integrator_gramian_eigenvalues_scale_as_lemma_III_1():
    """λ_i(G(τ)) = Θ(τ^{2e_i+1}) with e = (0, 1) for each axis: slopes 1 and 3 in log–log."""
    s = presets.double_integrator(dim=2)
    taus = np.geomspace(1e-6, 1e-2, 9)
    eig = np.array([np.linalg.eigvalsh(G) for G in gramian(s, taus)])  # ascending: λ_n … λ_1
    slopes = np.polyfit(np.log(taus), np.log(eig), 1)[0]
    expected = sorted((2 * e + 1 for e in s.controllability_exponents), reverse=True)
    assert slopes == pytest.approx(expected, abs=1e-3)
    # and det G(τ) = Θ(τ^D) (Lemma III.3)
    dets = np.prod(eig, axis=1)
    assert np.polyfit(np.log(taus), np.log(dets), 1)[0] == pytest.approx(s.D, abs=1e-3)


def test_small_time_gramian_of_a_general_system_is_positive_definite_in_staircase_coordinates():
    """Original coordinates cannot even represent G(τ) as SPD at τ = 1e-3 for this system
    (condition number > 1e16); the staircase basis can, with eigenvalue slopes of Lemma III.1."""
    s = random_controllable(1, n=6, m=2)
    assert s.controllability_indices == (3, 3)
    taus = np.geomspace(1e-5, 1e-3, 5)
    Gs = propagators(s, taus, staircase=True).G
    eig = np.array([np.linalg.eigvalsh(G) for G in Gs])
    assert np.all(eig > 0)
    slopes = np.polyfit(np.log(taus), np.log(eig), 1)[0]
    assert slopes == pytest.approx([5, 5, 3, 3, 1, 1], abs=0.05)


def test_tau_table_taylor_series_reproduces_the_exact_values_between_grid_points(any_system):
    table = build_tau_table(any_system, search_grid(any_system, 0.01, 3.0))
    K = table.taus.size
    rng = np.random.default_rng(0)
    for a in rng.choice(np.arange(1, K - 1), size=5, replace=False):
        for tau in (table.taus[a - 1], 0.5 * (table.taus[a] + table.taus[a + 1]),
                    table.taus[a + 1]):
            delta = tau - table.taus[a]
            p = delta ** np.arange(table.terms + 1)
            G = np.tensordot(p, table.G_series[:, a], axes=(0, 0))
            Phi = np.tensordot(p, table.Phi_series[:, a], axes=(0, 0))
            k = p @ table.k_series[:, a]
            exact = propagators(any_system, [tau], staircase=True)
            assert rel(G, exact.G[0]) < 1e-11
            assert rel(Phi, exact.Phi[0]) < 1e-11
            if np.linalg.norm(exact.k[0]) > 0:
                assert rel(k, exact.k[0]) < 1e-11


def test_tau_table_gramian_series_are_symmetric_to_the_bit(any_system):
    # the compiled τ* search sums only their lower triangles (refine_jit._evaluate) and
    # mirrors them: that is the same numbers as the full sums only if this holds exactly
    G = build_tau_table(any_system, search_grid(any_system, 1e-3, 2.0)).G_series
    assert np.array_equal(G, G.swapaxes(-1, -2))


def test_tau_table_gramian_series_stay_symmetric_when_the_products_round_unevenly(monkeypatch):
    # a BLAS may round A G and G Aᵀ differently; here the series' input is made uneven
    from dfmt_cli.dynamics import tau_table

    system = presets.clohessy_wiltshire(dim=2)
    exact = tau_table.coefficients

    def uneven(s, staircase):
        A, Q, c = exact(s, staircase)
        Q = Q.copy()
        Q[-1, -2] += 1e-12 * np.abs(Q).max()
        return A, Q, c

    monkeypatch.setattr(tau_table, "coefficients", uneven)
    G = build_tau_table(system, search_grid(system, 1e-3, 2.0)).G_series
    assert np.array_equal(G, G.swapaxes(-1, -2))


@pytest.mark.parametrize("system", [presets.quadrotor(), presets.double_integrator(dim=3)],
                         ids=["quadrotor", "di3"])
def test_a_nilpotent_systems_series_end_where_their_terms_become_exact_zeros(system):
    """build_tau_table stops the Taylor recursion once G's, Φ's and k's terms are all exact
    zeros: the table is, bit for bit, the one every one of the 40 terms gives, and here it
    keeps every nonzero term."""
    from dfmt_cli.dynamics.propagation import coefficients

    taus = search_grid(system, 1e-3, 2.0)
    table = build_tau_table(system, taus)
    prop = propagators(system, taus, staircase=True)
    A, Q, c = coefficients(system, staircase=True)
    G, F, k = [prop.G, A @ prop.G + prop.G @ A.T + Q], [prop.Phi, A @ prop.Phi], [prop.k,
                                                                                   prop.Phi @ c]
    for p in range(1, 40):
        G.append((A @ G[p] + G[p] @ A.T) / (p + 1))
        F.append((A @ F[p]) / (p + 1))
        k.append((k[p] @ A.T) / (p + 1))
    G = 0.5 * (np.array(G) + np.array(G).swapaxes(-1, -2))
    T = table.terms
    assert np.array_equal(table.G_series, G[:T + 1])
    assert np.array_equal(table.Phi_series, np.array(F)[:T + 1])
    assert np.array_equal(table.k_series, np.array(k)[:T + 1])
    for series in (G, F, k):
        assert not np.array(series)[T + 1:].any()


def test_propagators_reject_negative_times():
    with pytest.raises(ValueError):
        propagators(presets.double_integrator(), [-1.0])
    assert math.isfinite(float(gramian(presets.double_integrator(), [0.0])[0].sum()))
