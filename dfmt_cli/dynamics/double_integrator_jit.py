"""The double integrator's closed-form τ* (double_integrator.py), compiled: one pair at a time.

The same method as the numpy form in double_integrator.py, which stays as its test oracle
(tests/dynamics/test_kernels.py: costs and times agree to 1e-12 relative): the stationarity
quartic g(τ) = f₄τ⁴ − f₂τ² − 2f₁τ − 3f₀, its increasing intervals from the closed-form roots of
g′, safeguard-free Newton from the side where it converges monotonically, and the cheapest of
the candidate roots and τ_max. Each pair is computed on its own, so a pair's τ* and c* are the
same bits in any batch (what makes cached and uncached plans identical).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import kernel

_SQRT3 = math.sqrt(3.0)
_MAX_NEWTON = 200


@kernel
def _g(f4: float, f0: float, f1: float, f2: float, t: float) -> float:
    return ((f4 * t * t - f2) * t - 2.0 * f1) * t - 3.0 * f0


@kernel
def _root(f4: float, f0: float, f1: float, f2: float, lo: float, hi: float) -> float:
    """The root of g on (lo, hi) where g increases and g(lo) < 0 ≤ g(hi): Newton's method from
    the side where g has the shape that makes it monotone (concave below the inflection
    √(f₂/6f₄), convex above), as in double_integrator._root_on_increasing_interval."""
    m = math.sqrt(max(f2, 0.0) / (6.0 * f4))
    m = min(max(m, lo), hi)
    t = hi if _g(f4, f0, f1, f2, m) <= 0.0 else lo
    for _ in range(_MAX_NEWTON):
        gt = ((f4 * t * t - f2) * t - 2.0 * f1) * t - 3.0 * f0
        dgt = (4.0 * f4 * t * t - 2.0 * f2) * t - 2.0 * f1
        t_new = t - gt / dgt
        if not math.isfinite(t_new):
            return t
        moving = abs(t_new - t) > 4e-16 * abs(t_new)
        t = t_new
        if not moving:
            return t
    return t


@kernel
def _cost(d: int, a0: NDArray, a1: NDArray, a2: NDArray, b0: NDArray, b1: NDArray,
          tau: float) -> float:
    """c(τ) in the sum-of-squares form (eqn optc; double_integrator.py module docstring)."""
    zz = 0.0
    vv = 0.0
    inv = 1.0 / tau
    for i in range(d):
        ep = a0[i] + tau * (a1[i] + tau * a2[i])
        ev = b0[i] + tau * b1[i]
        z = (2.0 * _SQRT3 * inv) * ep - _SQRT3 * ev
        zz += z * z
        vv += ev * ev
    return tau + (zz + vv) * inv


@kernel
def tau_star_pairs(X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray, L: NDArray,
                   cp: NDArray, cv: NDArray, tau_max: float, out_tau: NDArray,
                   out_cost: NDArray) -> None:
    """τ* ∈ (0, τ_max] and c* for the pairs X0[i0[k]] → X1[i1[k]], written to out_*[k].

    L: the Cholesky factor of R (⟨a, b⟩_R = (Lᵀa)·(Lᵀb)); cp, cv: c's position and velocity
    parts in those coordinates.
    """
    d = L.shape[0]
    f4 = 1.0
    for i in range(d):
        f4 += cv[i] * cv[i]
    a0 = np.empty(d)
    a1 = np.empty(d)
    a2 = np.empty(d)
    b0 = np.empty(d)
    b1 = np.empty(d)
    for i in range(d):
        a2[i] = -0.5 * cv[i]
        b1[i] = -cv[i]
    for k in range(i0.size):
        x0 = X0[i0[k]]
        x1 = X1[i1[k]]
        for j in range(d):  # rows times L: p·L and v·L
            p0 = 0.0
            v0 = 0.0
            p1 = 0.0
            v1 = 0.0
            for i in range(d):
                p0 += x0[i] * L[i, j]
                v0 += x0[d + i] * L[i, j]
                p1 += x1[i] * L[i, j]
                v1 += x1[d + i] * L[i, j]
            a0[j] = p1 - p0
            a1[j] = -(v0 + cp[j])
            b0[j] = v1 - v0
        s00 = s01 = s11 = s02 = s0b1 = s1b0 = sbb = s0b0 = 0.0
        for i in range(d):
            s00 += a0[i] * a0[i]
            s01 += a0[i] * a1[i]
            s0b0 += a0[i] * b0[i]
            s11 += a1[i] * a1[i]
            s02 += a0[i] * a2[i]
            s0b1 += a0[i] * b1[i]
            s1b0 += a1[i] * b0[i]
            sbb += b0[i] * b0[i]
        f0 = 12.0 * s00
        f1 = 24.0 * s01 - 12.0 * s0b0
        f2 = 12.0 * (s11 + 2.0 * s02) - 12.0 * (s0b1 + s1b0) + 4.0 * sbb
        # g'(τ)/(4f₄) = τ³ + pτ + q: its roots bound the intervals where g increases
        p = -f2 / (2.0 * f4)
        q = -f1 / (2.0 * f4)
        three = -(4.0 * p * p * p + 27.0 * q * q) > 0.0
        if three:
            m = 2.0 * math.sqrt(-p / 3.0)
            phi = math.acos(min(max(3.0 * q / (p * m), -1.0), 1.0)) / 3.0
            s3 = m * math.cos(phi)
            s2 = m * math.cos(phi - 2.0 * math.pi / 3.0)
        else:
            D = math.sqrt(max(q * q / 4.0 + p * p * p / 27.0, 0.0))
            u = -np.sign(q) * np.cbrt(abs(q) / 2.0 + D)
            s2 = s3 = u - p / (3.0 * u) if u != 0.0 else 0.0
        # above every root of g: each of f₂τ², 2f₁τ, 3f₀ is below f₄τ⁴/3 there
        bound = max(math.sqrt(3.0 * max(f2, 0.0) / f4), np.cbrt(6.0 * max(f1, 0.0) / f4),
                    math.sqrt(math.sqrt(9.0 * f0 / f4)))
        best_tau = 0.0
        best_cost = math.inf
        lo = max(s3, 0.0)
        late = False
        if _g(f4, f0, f1, f2, lo) < 0.0:  # the late basin, on (max(s₃, 0), ∞)
            t = _root(f4, f0, f1, f2, lo, max(bound, lo))
            if 0.0 < t <= tau_max:
                best_tau, best_cost = t, _cost(d, a0, a1, a2, b0, b1, t)
                late = True
        if three and s2 > 0.0 and f0 > 0.0 and _g(f4, f0, f1, f2, max(s2, 0.0)) > 0.0:
            t = _root(f4, f0, f1, f2, 0.0, s2)  # the early basin, on (0, s₂)
            if 0.0 < t <= tau_max:
                c = _cost(d, a0, a1, a2, b0, b1, t)
                if c < best_cost:
                    best_tau, best_cost = t, c
        # beyond the late root c increases (g > 0), so τ_max can only win without it
        if not late and math.isfinite(tau_max) and tau_max > 0.0:
            c = _cost(d, a0, a1, a2, b0, b1, tau_max)
            if c < best_cost:
                best_tau, best_cost = tau_max, c
        if not math.isfinite(best_cost):
            # no stationary point and no bound: x₁ = x̄(τ) for all τ, c* = lim c = 0
            best_tau, best_cost = 0.0, 0.0
        out_tau[k] = best_tau
        out_cost[k] = best_cost
