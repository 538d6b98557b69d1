"""Where the compiled search starts a basin's Newton iteration (hermite_jit): c′ and c″ from the
grid's whitening are the exact derivatives, and the Hermite polynomial's minimum is the one a
plain numpy fit finds, and close enough to τ* that one evaluation there suffices."""

from __future__ import annotations

import numpy as np
import pytest

from dfmt_cli import System, presets
from dfmt_cli.dynamics.batched import rows_matmul
from dfmt_cli.dynamics.global_search import (
    _RANGE,
    _Anchor,
    _refine,
    global_tau_star,
    global_tau_star_numpy,
    grid_costs,
)
from dfmt_cli.dynamics.hermite_jit import centre_derivatives, falling, hermite_start, top_slope
from dfmt_cli.dynamics.search_layout import kernel_layout, with_probe
from dfmt_cli.dynamics.tau_table import cached_tau_table, probe_time

from ..helpers import random_controllable, unstable_system

SYSTEMS = {
    "cw3": presets.clohessy_wiltshire(dim=3),
    "quadrotor": presets.quadrotor(),
    "random": random_controllable(7),
    "unstable": unstable_system(),
}
TAU_MAX = 4.0


class _Basins:
    """The interior grid basins of random pairs, with everything the compiled start takes for
    each, built from the numpy search's own pieces (tau_table, global_search)."""

    def __init__(self, s: System, count: int, seed: int):
        rng = np.random.default_rng(seed)
        self.x0, self.x1 = rng.uniform(-1, 1, (2, count, s.n))
        self.table = cached_tau_table(s, TAU_MAX * _RANGE, TAU_MAX)
        self.lay = kernel_layout(s, TAU_MAX * _RANGE, TAU_MAX)
        self.C = grid_costs(self.table, self.x0, self.x1)
        C = self.C
        K = C.shape[1]
        inner = (C[:, 1:-1] <= C[:, :-2]) & (C[:, 1:-1] <= C[:, 2:]) & np.isfinite(C[:, 1:-1])
        self.pair, a = np.nonzero(inner)
        self.a = a + 1
        assert self.pair.size > count // 4 and (self.a < K - 1).all()
        self.system = s

    def kernel_inputs(self, k: int, a: int | None = None) -> tuple:
        """U, vec, series and scratch for basin k's pair at its grid point (or a), as
        global_search_jit lays them out."""
        s, t, lay = self.system, self.table, self.lay
        p, a = self.pair[k], self.a[k] if a is None else a
        x0, x1 = self.x0[p], self.x1[p]
        U = np.ascontiguousarray((t.W @ x1 - t.M @ x0 - t.b).T)  # (n, K)
        st = s.staircase
        x0s, x1s = st.V.T @ x0, st.V.T @ x1
        vec = np.zeros((11, s.n))
        vec[7] = 1.0
        vec[8], vec[9], vec[10] = x0s, x1s, st.A @ x1s + st.c
        m = lay.packed.shape[1]
        series = np.zeros((t.taus.size, t.terms + 1, m + s.n))
        series[:, :, :m] = lay.G_packed
        series[a, :, m:] = t.Phi_series[:, a] @ x0s + t.k_series[:, a]
        return U, vec, series, np.zeros((3, s.n))

    def anchor(self, k: int, g: int) -> tuple[float, float, float]:
        """c, c′, c″ at grid point g from the numpy search's evaluation (series and Cholesky)."""
        V = self.system.staircase.V
        p = self.pair[k]
        an = _Anchor(self.table, g, rows_matmul(self.x0[p:p + 1], V),
                     rows_matmul(self.x1[p:p + 1], V))
        c, d1, d2 = an.evaluate(np.array([0]), np.zeros(1))
        return float(c[0]), float(d1[0]), float(d2[0])


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def basins(request) -> _Basins:
    return _Basins(SYSTEMS[request.param], 400, seed=4)


def _compiled_derivatives(b: _Basins, k: int) -> tuple[float, float]:
    U, vec, series, scratch = b.kernel_inputs(k)
    lay = b.lay
    return centre_derivatives(lay.Ws, lay.G_rate, U, int(b.a[k]), series, lay.Qs, lay.rows,
                              vec, scratch)


def _compiled_start(b: _Basins, k: int) -> float:
    U, vec, series, scratch = b.kernel_inputs(k)
    lay, a = b.lay, int(b.a[k])
    d1, d2 = centre_derivatives(lay.Ws, lay.G_rate, U, a, series, lay.Qs, lay.rows, vec,
                                scratch)
    C = b.C[b.pair[k]]
    return hermite_start(lay.taus, a, C[a - 1], C[a], C[a + 1], d1, d2, U, lay.Ws,
                         lay.hermite, lay.Qs, lay.rows, vec, scratch)


def test_the_grid_derivatives_are_the_evaluations_derivatives(basins):
    """c′ and c″ at a basin's grid point through W̃ (a triangular product, no factorisation)
    equal the numpy search's, from G̃'s series and an equilibrated Cholesky factor."""
    for k in range(0, basins.pair.size, max(1, basins.pair.size // 40)):
        d1, d2 = _compiled_derivatives(basins, k)
        _, e1, e2 = basins.anchor(k, int(basins.a[k]))
        scale = abs(e2) * (basins.table.taus[basins.a[k]])  # c′ is near 0 in a basin
        assert d1 == pytest.approx(e1, abs=1e-9 * scale + 1e-12)
        assert d2 == pytest.approx(e2, rel=1e-8)


def test_c_falls_at_the_top_of_the_range_only_where_the_exact_slope_says_so(basins):
    """`falling` lets a basin at τ_max end on c alone: it holds only where the evaluated c′ is
    negative, and for nearly every pair whose c′ is clearly so."""
    K = basins.table.taus.size
    decided = clear = 0
    for k in range(0, basins.pair.size, max(1, basins.pair.size // 60)):
        U, vec, _, scratch = basins.kernel_inputs(k, K - 1)
        lay = basins.lay
        d1, size = top_slope(lay.Ws, U, K - 1, lay.Qs, lay.rows, vec, scratch)
        _, exact, _ = basins.anchor(k, K - 1)
        if falling(d1, size):
            assert exact < 0.0
            decided += 1
        clear += exact < -1e-6 * size
    assert decided >= 0.99 * clear
    assert clear > 0 or basins.system is SYSTEMS["quadrotor"]  # its τ* lie below τ_max


def test_the_probe_prices_the_top_basins_trial_point_as_the_evaluation_does(basins):
    """The grid's extra column (search_layout.with_probe) is c at the first trial point of a
    basin at τ_max: the same number as refine's evaluation from the Taylor series there, so
    the search can end such a basin without that evaluation."""
    times, W, M, b = with_probe(basins.system, TAU_MAX * _RANGE, TAU_MAX)
    K = basins.table.taus.size
    assert times.size == K + 1 and np.array_equal(times[:K], basins.table.taus)
    V = basins.system.staircase.V
    x0, x1 = basins.x0[:50], basins.x1[:50]
    u = x1 @ W[K].T - x0 @ M[K].T - b[K]
    probe = times[K] + np.einsum("pi,pi->p", u, u)
    anchor = _Anchor(basins.table, K - 1, rows_matmul(x0, V), rows_matmul(x1, V))
    evaluated, _, _ = anchor.evaluate(np.arange(50), np.full(50, times[K] - times[K - 1]))
    # e^{Aτ} of the unstable system grows like e^{1.4τ}: near τ = 4 both forms' c carry
    # rounding amplified ~1e5 (test_kernels.GENERAL)
    rtol = 1e-9 if basins.system is SYSTEMS["unstable"] else 1e-11
    assert np.allclose(probe, evaluated, rtol=rtol, atol=0.0)


# A Clohessy–Wiltshire pair (found by a seeded search of 10⁶ pairs) whose grid's top point is a
# basin where c still falls, while c dips 7·10⁻⁴ lower within the last grid step.
_DIP_TAU_MAX = 7.191071941909865
_DIP_X0 = [-1.920796390547089, 0.11449125449412989, 28.437923068115083, 12.08961446835631,
           -12.062241052500283, 27.243484492295963]
_DIP_X1 = [6.742037616672356, -6.107675771643638, 2.1918654303713083, 23.031354844751277,
           -17.603744103492676, 3.1360727962824697]


def test_a_top_basin_whose_probe_is_cheaper_is_refined_not_ended_at_tau_max():
    """c falling at τ_max ends a top basin there only when the probe is no cheaper: a dip
    within the last grid step is refined like any basin, and its τ* is the numpy search's."""
    s = SYSTEMS["cw3"]
    x0, x1 = np.array([_DIP_X0]), np.array([_DIP_X1])
    table = cached_tau_table(s, _DIP_TAU_MAX * _RANGE, _DIP_TAU_MAX)
    K = table.taus.size
    C = grid_costs(table, x0, x1)[0]
    V = s.staircase.V
    anchor = _Anchor(table, K - 1, rows_matmul(x0, V), rows_matmul(x1, V))
    _, slope, _ = anchor.evaluate(np.array([0]), np.zeros(1))
    trial = probe_time(table.taus) - table.taus[-1]
    probe, _, _ = anchor.evaluate(np.array([0]), np.array([trial]))
    assert C[K - 2] >= C[K - 1] and slope[0] < 0.0 and probe[0] < C[K - 1]  # the case itself
    tau, cost = global_tau_star(s, x0, x1, _DIP_TAU_MAX)
    tau_np, cost_np = global_tau_star_numpy(s, x0, x1, _DIP_TAU_MAX)
    assert table.taus[K - 2] < tau[0] < table.taus[K - 1]
    assert cost[0] < (1 - 5e-4) * C[K - 1]
    assert cost[0] == pytest.approx(cost_np[0], rel=1e-12)
    assert tau[0] == pytest.approx(tau_np[0], rel=1e-6)


def test_the_start_is_the_minimum_of_the_hermite_polynomial_a_numpy_fit_finds(basins):
    """The degree-6 polynomial with the basin's three values and slopes and its centre's
    curvature, solved for all seven coefficients by numpy, has its minimum where the compiled
    start is (the compiled form solves a 4×4 system for the top four)."""
    taus = basins.table.taus
    compared = 0
    for k in range(0, basins.pair.size, max(1, basins.pair.size // 40)):
        a = int(basins.a[k])
        t = taus[a - 1:a + 2] - taus[a]
        vals = [basins.anchor(k, g) for g in (a - 1, a, a + 1)]
        rows, rhs = [], []
        for tg, (c, d1, _) in zip(t, vals, strict=True):
            rows.append(tg ** np.arange(7))
            rhs.append(c)
            rows.append(np.r_[0.0, np.arange(1, 7) * tg ** np.arange(6)])
            rhs.append(d1)
        rows.append(np.r_[0.0, 0.0, 2.0, np.zeros(4)])
        rhs.append(vals[1][2])
        coef = np.linalg.solve(np.array(rows), np.array(rhs))
        slope = np.polynomial.Polynomial(coef).deriv()
        roots = slope.roots()
        real = roots[(np.abs(roots.imag) < 1e-9) & (roots.real > t[0]) & (roots.real < t[2])]
        minima = [r.real for r in real if slope.deriv()(r.real) > 0]
        start = _compiled_start(basins, k)
        if not minima:
            continue
        best = min(minima, key=lambda r: np.polynomial.Polynomial(coef)(r))
        assert start == pytest.approx(best, abs=1e-7 * taus[a])
        compared += 1
    assert compared >= 30


def test_the_start_lands_close_enough_to_tau_star_for_one_evaluation(basins):
    """What the speed rests on: the start is a thousand times closer to the τ* the numpy
    search refines than the parabola's vertex it replaces (10⁻³ … 10⁻² away), within 3·10⁻⁵
    (relative) in 99 % of the basins and, for bench-steering's systems, within refine's Newton
    tolerance (10⁻⁵) in 98 %: one exact evaluation there then takes the last Newton step."""
    taus = basins.table.taus
    errors, vertex = [], []
    for k in range(basins.pair.size):
        a = int(basins.a[k])
        p = basins.pair[k]
        V = basins.system.staircase.V
        grid = basins.C[p:p + 1, a - 1:a + 2]
        tau, _ = _refine(basins.table, a, rows_matmul(basins.x0[p:p + 1], V),
                         rows_matmul(basins.x1[p:p + 1], V), grid)
        if not taus[a - 1] < tau[0] < taus[a + 1]:
            continue  # the basin's minimum is a grid point's neighbour: nothing to start from
        errors.append(abs(taus[a] + _compiled_start(basins, k) - tau[0]) / tau[0])
        t = taus[a - 1:a + 2]
        c = grid[0]
        num = (t[1] - t[0]) ** 2 * (c[1] - c[2]) - (t[1] - t[2]) ** 2 * (c[1] - c[0])
        den = (t[1] - t[0]) * (c[1] - c[2]) - (t[1] - t[2]) * (c[1] - c[0])
        vertex.append(abs(t[1] - 0.5 * num / den - tau[0]) / tau[0])
    errors, vertex = np.array(errors), np.array(vertex)
    assert errors.size > 50
    assert 1000 * np.median(errors) < np.median(vertex)
    assert np.quantile(errors, 0.99) < 3e-5
    if basins.system.name in (SYSTEMS["cw3"].name, SYSTEMS["quadrotor"].name):
        assert np.mean(errors < 1e-5) >= 0.98
