"""The control range along a connection (dynamics/control_range.py) and its compiled kernel
(planning/control_jit.control_ranges), judged by a dense evaluation of the optimal control
that shares no code with them: λ(0) from the Van Loan reference and scipy's expm, then
λ(t) = e^{−Aᵀt} λ(0) at 10⁵ + 1 equally spaced times per edge (scipy step matrices, see
`dense_range`), u(t) = R⁻¹Bᵀλ(t).

The target: no edge is accepted whose dense extreme passes a bound by more than 1e-9; for
nilpotent A the range is exact (equal to the dense one to 1e-9); for any other A it encloses
the dense range, and rejects a dense-feasible edge only within its stated slack of a bound.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from dfmt_cli import System, presets, steer
from dfmt_cli.dynamics import control_range as cr
from dfmt_cli.dynamics.control_range import (
    control_polynomial,
    control_range,
    controls_within,
    polynomial_range,
)
from dfmt_cli.dynamics.trajectory import initial_costates
from dfmt_cli.planning.collision import CollisionChecker
from dfmt_cli.planning.control_jit import control_ranges
from dfmt_cli.world.problem import ControlBounds, StateBounds, Workspace

from ..helpers import random_controllable, van_loan

DENSE = 100_000  # steps per edge of the dense check
BLOCK = 400  # DENSE / BLOCK blocks of BLOCK steps
TOL = 1e-9


def quadruple_integrator() -> System:
    """x'''' = u: u(t) is a cubic; two chained so the cascade meets degree 3 and 1."""
    A = np.diag([1.0, 1.0, 1.0], k=1)
    B = np.array([[0.0], [0.0], [0.0], [1.0]])
    return System(A, B, c=[0.0, 0.0, 0.0, -0.3], R=[[0.7]], name="chain4")


def sextuple_integrator() -> System:
    """A chain of six integrators: u(t) of degree 5, so np.roots and the bisection meet."""
    A = np.diag(np.ones(5), k=1)
    B = np.zeros((6, 1))
    B[5, 0] = 1.0
    return System(A, B, R=[[1.0]], name="chain6")


CASES = {  # system, τ search bound, state scale of the random pairs
    "double_integrator": (lambda: presets.double_integrator(2, gravity=0.5), 6.0, 1.0),
    "quadrotor": (lambda: presets.quadrotor(), 6.0, 0.5),
    "chain4": (quadruple_integrator, 6.0, 1.0),
    "chain6": (sextuple_integrator, 6.0, 1.0),
    "clohessy_wiltshire": (lambda: presets.clohessy_wiltshire(dim=3), 6.0, 1.0),
    "random_general": (lambda: random_controllable(11, n=5, m=2), 4.0, 1.0),
}


def edges(system: System, tau_max: float, scale: float, count: int = 80, seed: int = 3):
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-scale, scale, (count, system.n))
    x1 = rng.uniform(-scale, scale, (count, system.n))
    return steer(system, x0, x1, tau_max=tau_max)


def dense_range(system: System, conns) -> tuple[np.ndarray, ...]:
    """min and max of u over DENSE + 1 equally spaced times per edge, and u(0), u(τ),
    independently of dfmt's steering: λ(0) from Van Loan, then λ at the times of each block of
    BLOCK steps from the block's first one by the powers of one step matrix (scipy's expm),
    and from block to block by expm of the block's span."""
    A, B, c, R = system.A, system.B, system.c, system.R
    gain = np.linalg.solve(R, B.T)
    lam, powers, jump = [], [], []
    for x0, x1, tau in zip(conns.x0, conns.x1, conns.tau, strict=True):
        Phi, G, k = van_loan(A, B, c, R, tau)
        d = np.linalg.solve(G, x1 - Phi @ x0 - k)
        lam.append(expm(A.T * tau) @ d)  # λ(0) = e^{Aᵀτ} d
        step = expm(-A.T * tau / DENSE)
        block = [np.eye(A.shape[0])]
        for _ in range(BLOCK - 1):
            block.append(step @ block[-1])
        powers.append(block)
        jump.append(expm(-A.T * tau * BLOCK / DENSE))
    lam, powers, jump = np.array(lam), np.array(powers), np.array(jump)
    u0 = lam @ gain.T
    lo, hi = u0.copy(), u0.copy()
    for _ in range(DENSE // BLOCK):
        u = np.einsum("pbij,pj->pbi", powers, lam) @ gain.T  # (P, BLOCK, m)
        np.minimum(lo, u.min(axis=1), out=lo)
        np.maximum(hi, u.max(axis=1), out=hi)
        lam = np.einsum("pij,pj->pi", jump, lam)
    u1 = lam @ gain.T  # t = τ
    return np.minimum(lo, u1), np.maximum(hi, u1), u0, u1


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    make, tau_max, scale = CASES[request.param]
    system = make()
    conns = edges(system, tau_max, scale)
    lam0 = initial_costates(system, conns)
    dense = dense_range(system, conns)
    lo, hi, exact = control_range(system, lam0, conns.tau)
    # bounds at the 15th and 85th percentiles: a good share of the edges breaks each one
    lower, upper = np.quantile(lo, 0.15, axis=0), np.quantile(hi, 0.85, axis=0)
    return request.param, system, conns, lam0, dense, (lo, hi, exact), (lower, upper)


def test_no_edge_is_accepted_whose_dense_control_passes_a_bound(case):
    name, system, conns, lam0, (lo_d, hi_d, _, _), _, (lower, upper) = case
    checker = CollisionChecker(system, StateBounds([-1e6] * system.n, [1e6] * system.n),
                               Workspace([0]), 1.0, controls=ControlBounds(lower, upper))
    accepted = checker.control_verdicts(lam0, conns.tau)
    scale = 1.0 + np.abs(np.concatenate([lo_d, hi_d])).max()
    over = np.maximum(lower - lo_d, hi_d - upper).max(axis=1)
    assert np.all(over[accepted] <= TOL * scale), name
    assert 0.1 < accepted.mean() < 0.9  # the bounds are live: both verdicts occur
    assert checker.stats.control_rejected == int((~accepted).sum())


def test_the_range_is_exact_for_nilpotent_a_and_encloses_the_dense_range_otherwise(case):
    name, system, conns, lam0, (lo_d, hi_d, _, _), (lo, hi, exact), (lower, upper) = case
    scale = 1.0 + np.abs(np.concatenate([lo_d, hi_d])).max()
    within, b_lo, b_hi = controls_within(system, lam0, conns.tau, lower, upper)
    dense_ok = np.all((lo_d >= lower) & (hi_d <= upper), axis=1)
    if system.is_nilpotent:
        assert exact and control_polynomial(system) is not None
        assert np.abs(lo - lo_d).max() <= TOL * scale, name  # exact, not sampled
        assert np.abs(hi - hi_d).max() <= TOL * scale, name
        margin = np.minimum(np.abs(lo_d - lower), np.abs(hi_d - upper)).min(axis=1)
        decided = margin > TOL * scale  # the verdict is the dense one away from a tie
        assert np.array_equal(within[decided], dense_ok[decided])
        return
    assert not exact
    assert np.all(b_lo <= lo_d + TOL * scale) and np.all(b_hi >= hi_d - TOL * scale)
    # rejected though feasible: only where the enclosure's slack reaches a bound
    spurious = ~within & dense_ok
    assert spurious.mean() <= 0.05, name
    gap = np.maximum(lo_d - b_lo, b_hi - hi_d).max(axis=1)
    near = np.minimum(lo_d - lower, upper - hi_d).min(axis=1)
    assert np.all(near[spurious] <= gap[spurious])
    assert np.all(~within[~dense_ok])  # and every infeasible edge is rejected


def test_the_compiled_kernel_equals_its_numpy_form(case):
    name, system, conns, lam0, _, _, (lower, upper) = case
    within, lo, hi = controls_within(system, lam0, conns.tau, lower, upper)
    checker = CollisionChecker(system, StateBounds([-1e6] * system.n, [1e6] * system.n),
                               Workspace([0]), 1.0, controls=ControlBounds(lower, upper))
    assert np.array_equal(checker.control_verdicts(lam0, conns.tau), within), name
    assert np.array_equal(checker.control_verdicts_numpy(lam0, conns.tau), within)
    poly = control_polynomial(system)
    a_norm, mu, curvature, gain_norm = cr.general_constants(system)
    out = np.zeros(len(conns), dtype=bool)
    k_lo, k_hi = np.empty_like(lo), np.empty_like(hi)
    control_ranges(lam0, conns.tau, poly if poly is not None else np.zeros((0, system.m,
                                                                           system.n)),
                   poly is not None, cr.control_gain(system), np.ascontiguousarray(-system.A.T),
                   a_norm, mu, curvature, gain_norm, lower, upper, cr.ROUNDING,
                   cr.SAMPLES_PER_NORM, cr.REFINEMENTS, cr.MAX_STEPS, out, k_lo, k_hi)
    scale = 1.0 + np.abs(np.concatenate([lo, hi])).max()
    assert np.abs(k_lo - lo).max() <= 1e-12 * scale and np.abs(k_hi - hi).max() <= 1e-12 * scale


def test_the_compiled_range_the_verification_reports_equals_its_numpy_form(case):
    name, system, conns, lam0, _, (lo, hi, exact), _ = case
    checker = CollisionChecker(system, StateBounds([-1e6] * system.n, [1e6] * system.n),
                               Workspace([0]), 1.0)
    k_lo, k_hi, k_exact = checker.control_range(lam0, conns.tau)
    scale = 1.0 + np.abs(np.concatenate([lo, hi])).max()
    assert k_exact == exact, name
    assert np.abs(k_lo - lo).max() <= 1e-12 * scale and np.abs(k_hi - hi).max() <= 1e-12 * scale


def test_extremes_between_the_ends_are_caught_and_the_double_integrator_has_none(case):
    """Edges whose control peaks strictly inside (0, τ): none for the double integrator (u is
    affine in t), some for the others. With a bound between the ends' value and that peak the
    edge is rejected; with bounds a hair outside its dense range (1e-7) a nilpotent system's
    exact check accepts it."""
    name, system, conns, lam0, (lo_d, hi_d, u0, u1), _, _ = case
    scale = 1.0 + np.abs(np.concatenate([lo_d, hi_d])).max()
    ends_hi = np.maximum(u0, u1)
    rise = hi_d - ends_hi  # how far the peak of each channel lies above its ends
    inner = np.flatnonzero(rise.max(axis=1) > 1e-3 * scale)
    if name == "double_integrator":
        assert np.abs(np.minimum(u0, u1) - lo_d).max() <= TOL * scale
        assert np.abs(ends_hi - hi_d).max() <= TOL * scale
        return
    assert inner.size >= 3, name
    wide = np.full(system.m, 1e9)
    checker = CollisionChecker(system, StateBounds([-1e6] * system.n, [1e6] * system.n),
                               Workspace([0]), 1.0)
    for e in inner:
        j = int(np.argmax(rise[e]))
        upper = wide.copy()
        upper[j] = 0.5 * (ends_hi[e, j] + hi_d[e, j])
        one = slice(e, e + 1)
        assert not controls_within(system, lam0[one], conns.tau[one], -wide, upper)[0][0]
        checker.controls = ControlBounds(-wide, upper)
        assert not checker.control_verdicts(lam0[one], conns.tau[one])[0]
        if system.is_nilpotent:
            tight = ControlBounds(lo_d[e] - 1e-7 * scale, hi_d[e] + 1e-7 * scale)
            checker.controls = tight
            assert checker.control_verdicts(lam0[one], conns.tau[one])[0]


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_polynomial_ranges_equal_a_dense_evaluation(degree):
    """The exact range contains every dense value and exceeds the dense extremes by no more
    than the grid's reach (h²/8 · |u″| ≈ 1e-8 here)."""
    rng = np.random.default_rng(degree)
    coeffs = rng.standard_normal((60, 2, degree + 1))
    tau = rng.uniform(0.1, 3.0, 60)
    lo, hi = polynomial_range(coeffs, tau)
    t = np.linspace(0.0, 1.0, 100_001)[None, :] * tau[:, None]
    for j in range(2):
        u = np.zeros_like(t)
        for i in range(degree, -1, -1):  # Horner, written out
            u = u * t + coeffs[:, j, i, None]
        assert np.all(lo[:, j] <= u.min(axis=1) + 1e-12)
        assert np.all(hi[:, j] >= u.max(axis=1) - 1e-12)
        assert np.all(u.min(axis=1) - lo[:, j] <= 1e-7)
        assert np.all(hi[:, j] - u.max(axis=1) <= 1e-7)
