"""Closed forms for the d-dimensional double integrator with any drift c and any SPD R.

State x = (p, v) ∈ R^{2d}, A = [[0, I], [0, 0]], B = [[0], [I]], c = (c_p, c_v). Then
    G(τ) = [[τ³/3, τ²/2], [τ²/2, τ]] ⊗ R⁻¹,   G(τ)⁻¹ = [[12/τ³, −6/τ²], [−6/τ², 4/τ]] ⊗ R,
    e(τ) = x₁ − x̄(τ):  e_p = Δp − (v₀ + c_p)τ − c_v τ²/2,   e_v = Δv − c_v τ,
and the fixed-time cost (eqn optc) is the sum of squares (no cancellation)
    c(τ) = τ + (‖2√3 e_p/τ − √3 e_v‖²_R + ‖e_v‖²_R) / τ.
Multiplying out, τ³ c(τ) = f(τ) = Σ_{s=0}^{4} f_s τ^s, so c'(τ) = 0 is the quartic
    g(τ) = f₄τ⁴ − f₂τ² − 2f₁τ − 3f₀ = 0,   f₄ = 1 + ‖c_v‖²_R > 0,  f₀ = 12‖Δp‖²_R ≥ 0
(Webb & van den Berg's polynomial for c = 0, R = I). Every local minimum of c is a root of g
where g increases. With f₀ > 0, g(0) < 0, so g has one or three positive roots, and the minima
are the largest and, with three, the smallest: Descartes' rule and the quartic's discriminant
tell which, and Newton's method, started where it converges monotonically (g is concave below
its inflection √(f₂/6f₄), convex above), finds them without a safeguard. With f₀ = 0 the roots
of g′ (a depressed cubic, closed form) bound the one minimum.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..threads import map_blocks, pair_blocks
from .batched import indexed_pairs, rowdot, rows_matmul
from .system import System

_SQRT3 = np.sqrt(3.0)
_PAIR_BLOCK = 65_536


class DoubleIntegratorPairs:
    """Per-pair polynomial coefficients of e_p(τ) and e_v(τ), in R-whitened coordinates."""

    def __init__(self, system: System, x0: NDArray, x1: NDArray):
        d = system.double_integrator_dim
        assert d is not None, "not a double integrator"
        L = np.linalg.cholesky(system.R)  # ⟨a, b⟩_R = (Lᵀa)·(Lᵀb)
        cp, cv = system.c[:d] @ L, system.c[d:] @ L
        # differences before L: exact for close states (Sterbenz), where e_p can cancel
        self.a0 = rows_matmul(x1[:, :d] - x0[:, :d], L)  # e_p = a0 + a1 τ + a2 τ²
        self.a1 = -(rows_matmul(x0[:, d:], L) + cp)
        self.a2 = np.broadcast_to(-0.5 * cv, self.a0.shape)
        self.b0 = rows_matmul(x1[:, d:] - x0[:, d:], L)  # e_v = b0 + b1 τ
        self.b1 = np.broadcast_to(-cv, self.a0.shape)
        self.f4 = 1.0 + float(cv @ cv)

    def cost(self, tau: NDArray) -> NDArray:
        """c(τ) for per-pair τ > 0 (eqn optc, sum-of-squares form)."""
        t = tau[:, None]
        ep = self.a0 + t * (self.a1 + t * self.a2)
        ev = self.b0 + t * self.b1
        z = (2.0 * _SQRT3) * ep / t - _SQRT3 * ev
        return tau + (rowdot(z, z) + rowdot(ev, ev)) / tau

    def stationarity_coefficients(self) -> tuple[NDArray, NDArray, NDArray]:
        """(f₀, f₁, f₂) of g(τ) = f₄τ⁴ − f₂τ² − 2f₁τ − 3f₀."""
        a0, a1, a2, b0, b1 = self.a0, self.a1, self.a2, self.b0, self.b1
        f0 = 12.0 * rowdot(a0, a0)
        f1 = 24.0 * rowdot(a0, a1) - 12.0 * rowdot(a0, b0)
        f2 = (12.0 * (rowdot(a1, a1) + 2.0 * rowdot(a0, a2))
              - 12.0 * (rowdot(a0, b1) + rowdot(a1, b0)) + 4.0 * rowdot(b0, b0))
        return f0, f1, f2


def _cubic_largest_root(p: NDArray, q: NDArray) -> NDArray:
    """The largest real root of t³ + p t + q = 0: trigonometric with three real roots,
    Cardano's non-cancelling term with one."""
    three = -(4.0 * p**3 + 27.0 * q**2) > 0  # discriminant > 0, implies p < 0
    s3 = np.empty_like(p)
    if three.any():
        pt, qt = p[three], q[three]
        m = 2.0 * np.sqrt(-pt / 3.0)
        s3[three] = m * np.cos(np.arccos(np.clip(3.0 * qt / (pt * m), -1.0, 1.0)) / 3.0)
    one = ~three
    if one.any():
        po, qo = p[one], q[one]
        D = np.sqrt(np.maximum(qo**2 / 4.0 + po**3 / 27.0, 0.0))
        u = -np.sign(qo) * np.cbrt(np.abs(qo) / 2.0 + D)
        with np.errstate(divide="ignore", invalid="ignore"):
            s3[one] = np.where(u != 0.0, u - po / (3.0 * u), 0.0)
    return s3


def _g(f4: float, f0: NDArray, f1: NDArray, f2: NDArray, t: NDArray) -> NDArray:
    """g(τ) = f₄τ⁴ − f₂τ² − 2f₁τ − 3f₀."""
    return ((f4 * t * t - f2) * t - 2.0 * f1) * t - 3.0 * f0


def _three_positive_roots(f4: float, f0: NDArray, f1: NDArray, f2: NDArray) -> NDArray:
    """Whether g has three positive roots (c two local minima), where f₀ > 0: Descartes' rule
    of signs allows it only with f₂ > 0 > f₁, and then it holds iff all four roots are real,
    i.e. the discriminant of f₄τ⁴ + cτ² + dτ + e (c = −f₂, d = −2f₁, e = −3f₀) is positive."""
    c, d, e = -f2, -2.0 * f1, -3.0 * f0
    disc = (256.0 * f4**3 * e**3 - 128.0 * f4**2 * c**2 * e**2 + 144.0 * f4**2 * c * d**2 * e
            - 27.0 * f4**2 * d**4 + 16.0 * f4 * c**4 * e - 4.0 * f4 * c**3 * d**2)
    return (f2 > 0.0) & (f1 < 0.0) & (disc > 0.0)


def _root_on_increasing_interval(f4: float, f0: NDArray, f1: NDArray, f2: NDArray,
                                 lo: NDArray, hi: NDArray) -> NDArray:
    """The root of g on (lo, hi), where g increases and g(lo) < 0 ≤ g(hi), by Newton's method.

    g'' = 12f₄τ² − 2f₂ changes sign once on (0, ∞), at τᵢ = √(f₂/6f₄): g is concave below it
    and convex above. Newton's iteration is monotone from the left on a concave increasing
    function and from the right on a convex one, so start on the side where the root's part of
    the interval has that shape; then no iterate overshoots and no safeguard is needed.
    """
    m = np.clip(np.sqrt(np.maximum(f2, 0.0) / (6.0 * f4)), lo, hi)
    return _newton(f4, f0, f1, f2, np.where(_g(f4, f0, f1, f2, m) <= 0.0, hi, lo))


def _newton(f4: float, f0: NDArray, f1: NDArray, f2: NDArray, t: NDArray) -> NDArray:
    """Newton's iteration on g from t (a side where it converges monotonically), each pair
    until its step is below rounding."""
    t = np.array(t, dtype=float)
    out = t.copy()
    idx = np.arange(t.size)
    F0, F1, F2 = f0, f1, f2
    for _ in range(200):
        gt = ((f4 * t * t - F2) * t - 2.0 * F1) * t - 3.0 * F0
        dgt = (4.0 * f4 * t * t - 2.0 * F2) * t - 2.0 * F1
        with np.errstate(divide="ignore", invalid="ignore"):
            t_new = t - gt / dgt
        finite = np.isfinite(t_new)
        moving = finite & (np.abs(t_new - t) > 4e-16 * np.abs(t_new))
        t = np.where(finite, t_new, t)
        # Converged pairs leave the iteration at once, so that their result never depends on
        # how long the other pairs of the batch take.
        out[idx[~moving]] = t[~moving]
        if not moving.any():
            return out
        idx, t = idx[moving], t[moving]
        F0, F1, F2 = F0[moving], F1[moving], F2[moving]
    out[idx] = t
    return out


@lru_cache(maxsize=64)
def _whitened_drift(system: System) -> tuple[NDArray, NDArray, NDArray]:
    """(L, c_p L, c_v L) with R = L Lᵀ: the constants of every pair's coefficients."""
    d = system.double_integrator_dim
    L = np.ascontiguousarray(np.linalg.cholesky(system.R))
    return L, np.ascontiguousarray(system.c[:d] @ L), np.ascontiguousarray(system.c[d:] @ L)


def closed_form_tau_star(system: System, x0: NDArray, x1: NDArray,
                         tau_max: float = np.inf) -> tuple[NDArray, NDArray]:
    """Globally optimal arrival time τ* ∈ (0, τ_max] and cost c* for each pair x0[k] → x1[k]
    (the compiled kernel of double_integrator_jit; `closed_form_tau_star_numpy` is its
    oracle)."""
    index = np.arange(x0.shape[0])
    return closed_form_tau_star_indexed(system, x0, x1, index, index, tau_max)


def closed_form_tau_star_indexed(system: System, X0: NDArray, X1: NDArray, i0: NDArray,
                                 i1: NDArray, tau_max: float = np.inf
                                 ) -> tuple[NDArray, NDArray]:
    """τ* and c* for the pairs X0[i0[k]] → X1[i1[k]], without gathering the pairs' states."""
    from .double_integrator_jit import tau_star_pairs

    L, cp, cv = _whitened_drift(system)
    X0, X1, i0, i1, tau, cost = indexed_pairs(X0, X1, i0, i1)

    def block(sl: slice) -> None:  # each pair on its own: blocks may run on any thread
        tau_star_pairs(X0, X1, i0[sl], i1[sl], L, cp, cv, float(tau_max), tau[sl], cost[sl])

    map_blocks(block, pair_blocks(i0.size))
    return tau, cost


def closed_form_tau_star_numpy(system: System, x0: NDArray, x1: NDArray,
                               tau_max: float = np.inf) -> tuple[NDArray, NDArray]:
    """The numpy form of `closed_form_tau_star`, batched over pairs (its test oracle)."""
    P = x0.shape[0]
    tau, cost = np.empty(P), np.empty(P)
    for start in range(0, P, _PAIR_BLOCK):  # cache-sized blocks of pairs
        sl = slice(start, min(start + _PAIR_BLOCK, P))
        tau[sl], cost[sl] = _tau_star_block(system, x0[sl], x1[sl], tau_max)
    return tau, cost


def _tau_star_block(system: System, x0: NDArray, x1: NDArray,
                    tau_max: float) -> tuple[NDArray, NDArray]:
    pairs = DoubleIntegratorPairs(system, x0, x1)
    f4 = pairs.f4
    f0, f1, f2 = pairs.stationarity_coefficients()
    # Every local minimum of c is a root of g where g increases. Fujiwara's bound for the monic
    # τ⁴ − (f₂/f₄)τ² − (2f₁/f₄)τ − 3f₀/f₄ lies above every root (and above the inflection).
    bound = 2.0 * np.maximum.reduce([np.sqrt(np.abs(f2) / f4), np.cbrt(np.abs(2.0 * f1) / f4),
                                     (np.abs(1.5 * f0) / f4) ** 0.25])
    tau_high = np.full(f0.shape, np.nan)
    tau_low = np.full(f0.shape, np.nan)
    # f₀ > 0: g(0) < 0, so g has one or three positive roots. The minima are the largest root
    # (Newton from the bound, or from 0 when the root lies where g is concave) and, with three,
    # the smallest (from 0, where g is concave and increasing).
    sel = np.nonzero(f0 > 0.0)[0]
    F0, F1, F2 = f0[sel], f1[sel], f2[sel]
    three = _three_positive_roots(f4, F0, F1, F2)
    m = np.sqrt(np.maximum(F2, 0.0) / (6.0 * f4))
    start = np.where(three | (_g(f4, F0, F1, F2, m) <= 0.0), bound[sel], 0.0)
    tau_high[sel] = _newton(f4, F0, F1, F2, start)
    tau_low[sel[three]] = _newton(f4, F0[three], F1[three], F2[three], np.zeros(three.sum()))
    # f₀ = 0 (no position offset): g(0) = 0, and the roots of g′ (a depressed cubic,
    # g'(τ)/(4f₄) = τ³ + pτ + q) split (0, ∞) where g is monotone; the one minimum lies
    # above the largest, s₃, if g is negative there
    sel = np.nonzero(f0 == 0.0)[0]
    F0, F1, F2 = f0[sel], f1[sel], f2[sel]
    s3 = _cubic_largest_root(-F2 / (2.0 * f4), -F1 / (2.0 * f4))
    lo = np.maximum(s3, 0.0)
    late = _g(f4, F0, F1, F2, lo) < 0.0
    tau_high[sel[late]] = _root_on_increasing_interval(
        f4, F0[late], F1[late], F2[late], lo[late], np.maximum(bound[sel[late]], lo[late]))
    candidates = [tau_high, tau_low]
    if np.isfinite(tau_max):
        candidates.append(np.full(f0.shape, float(tau_max)))
    taus = np.stack(candidates, axis=1)
    taus[~(taus <= tau_max) | ~(taus > 0.0)] = np.nan
    costs = np.full(taus.shape, np.inf)
    for j in range(taus.shape[1]):
        ok = np.isfinite(taus[:, j])
        if ok.all():
            costs[:, j] = pairs.cost(taus[:, j])
        elif ok.any():
            costs[ok, j] = pairs.cost(np.where(ok, taus[:, j], 1.0))[ok]
    best = np.argmin(costs, axis=1)
    rows = np.arange(taus.shape[0])
    tau, cost = taus[rows, best], costs[rows, best]
    # No stationary point and no bound: x₁ = x̄(τ) for all τ (an equilibrium), c* = lim c = 0.
    rest = ~np.isfinite(cost)
    tau[rest], cost[rest] = 0.0, 0.0
    return tau, cost
