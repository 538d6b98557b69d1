"""The double integrator's closed-form τ* (double_integrator.py), compiled.

The same method as the numpy form in double_integrator.py, which stays as its test oracle
(tests/dynamics/test_kernels.py: costs and times agree to 1e-12 relative): the minima of c are
roots of the stationarity quartic g(τ) = f₄τ⁴ − f₂τ² − 2f₁τ − 3f₀ where g increases; with
f₀ > 0 the largest root and, when Descartes' rule and the discriminant say there are three
(`_three_positive_roots`), the smallest; with f₀ = 0 the roots of g′ bound the one minimum
(`_late_root_at_rest`). Each is found by safeguard-free Newton from the side where it converges
monotonically, and c* is the cheapest of them and τ_max.

Newton's steps are latency-bound and their number varies from pair to pair, so a block of pairs
iterates together (`_newton_interleaved`), one step per pair per sweep: the processor overlaps
the independent steps of different pairs. With the closed-form classification (no arccos, no
cosines, no cube root of the cubic's) this made the kernel 2.1× faster on one thread (263 →
124 ns a pair on `dfmt bench-steering`'s pairs, 245 → 118 ns on the maze's Near search). Every
pair's arithmetic is its own, so a pair's τ* and c* are the same bits in any batch (what makes
cached and uncached plans identical).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, kernel

_SQRT3 = math.sqrt(3.0)
_MAX_NEWTON = 200


@borrowing
def _g(f4: float, f0: float, f1: float, f2: float, t: float) -> float:
    return ((f4 * t * t - f2) * t - 2.0 * f1) * t - 3.0 * f0


@borrowing
def _newton_step(f4: float, f0: float, f1: float, f2: float, t: float) -> float:
    """t − g(t)/g′(t)."""
    gt = ((f4 * t * t - f2) * t - 2.0 * f1) * t - 3.0 * f0
    dgt = (4.0 * f4 * t * t - 2.0 * f2) * t - 2.0 * f1
    return t - gt / dgt


@borrowing
def _above_roots(f4: float, f0: float, f1: float, f2: float) -> float:
    """A τ above every root of g (and above its inflection): each of f₂τ², 2f₁τ and 3f₀ is
    below f₄τ⁴/3 there (the cube root only where f₁ > 0: it is dear)."""
    return max(math.sqrt(3.0 * max(f2, 0.0) / f4), np.cbrt(6.0 * f1 / f4) if f1 > 0.0 else 0.0,
               math.sqrt(math.sqrt(9.0 * f0 / f4)))


@borrowing
def _root(f4: float, f0: float, f1: float, f2: float, lo: float, hi: float) -> float:
    """The root of g on (lo, hi) where g increases and g(lo) < 0 ≤ g(hi): Newton's method from
    the side where g has the shape that makes it monotone (concave below the inflection
    √(f₂/6f₄), convex above), as in double_integrator._root_on_increasing_interval."""
    m = math.sqrt(max(f2, 0.0) / (6.0 * f4))
    m = min(max(m, lo), hi)
    t = hi if _g(f4, f0, f1, f2, m) <= 0.0 else lo
    for _ in range(_MAX_NEWTON):
        t_new = _newton_step(f4, f0, f1, f2, t)
        if not math.isfinite(t_new):
            return t
        moving = abs(t_new - t) > 4e-16 * abs(t_new)
        t = t_new
        if not moving:
            return t
    return t


_SWEEPS = 8  # interleaved steps without branches: most pairs converge in 6–9 (measured)


@kernel
def _newton_interleaved(f4: float, F0: NDArray, F1: NDArray, F2: NDArray, T: NDArray,
                        todo: NDArray, count: int) -> None:
    """Newton's iteration on g for the pairs todo[:count] at once, each from its T[k] (the
    iterate, updated in place), one step per pair per sweep: the steps of different pairs are
    independent, so the processor overlaps them. A pair stops when its step is below rounding
    (or not finite), and its iterates are those `_root` would compute alone.

    The first `_SWEEPS` sweeps run over contiguous copies without branches (a pair that has
    stopped keeps its value); then the few pairs still moving are iterated on their own list.
    """
    t_ = np.empty(count)
    f0_ = np.empty(count)
    f1_ = np.empty(count)
    f2_ = np.empty(count)
    moving = np.ones(count, dtype=np.bool_)
    for a in range(count):
        k = todo[a]
        t_[a], f0_[a], f1_[a], f2_[a] = T[k], F0[k], F1[k], F2[k]
    for _ in range(_SWEEPS):
        for a in range(count):
            t = t_[a]
            t_new = _newton_step(f4, f0_[a], f1_[a], f2_[a], t)
            step = moving[a] and math.isfinite(t_new)
            t_[a] = t_new if step else t
            moving[a] = step and abs(t_new - t) > 4e-16 * abs(t_new)
    still = 0
    for a in range(count):
        T[todo[a]] = t_[a]
        if moving[a]:
            todo[still] = todo[a]
            still += 1
    count = still
    for _ in range(_MAX_NEWTON - _SWEEPS):
        if count == 0:
            return
        still = 0
        for a in range(count):
            k = todo[a]
            t = T[k]
            t_new = _newton_step(f4, F0[k], F1[k], F2[k], t)
            if math.isfinite(t_new):
                T[k] = t_new
                if abs(t_new - t) > 4e-16 * abs(t_new):
                    todo[still] = k
                    still += 1
        count = still


@borrowing
def _cost(d: int, a0: NDArray, a1: NDArray, a2: NDArray, b0: NDArray, b1: NDArray, k: int,
          tau: float) -> float:
    """c(τ) of the pair in row k of a0, a1, b0 (a2, b1 shared), in the sum-of-squares form
    (eqn optc; double_integrator.py module docstring). Rows, not views of them: a view per
    call, or a call that returns a tuple, costs reference counting that was a third of the
    kernel."""
    zz = 0.0
    vv = 0.0
    inv = 1.0 / tau
    for i in range(d):
        ep = a0[k, i] + tau * (a1[k, i] + tau * a2[i])
        ev = b0[k, i] + tau * b1[i]
        z = (2.0 * _SQRT3 * inv) * ep - _SQRT3 * ev
        zz += z * z
        vv += ev * ev
    return tau + (zz + vv) * inv


@borrowing
def _three_positive_roots(f4: float, f0: float, f1: float, f2: float) -> bool:
    """Whether g has three positive roots (c two local minima), for f₀ > 0: Descartes' rule
    allows it only with f₂ > 0 and f₁ < 0, and then it holds iff all four roots are real
    (the quartic's discriminant is positive)."""
    if not (f2 > 0.0 and f1 < 0.0):
        return False
    c2 = -f2
    d1 = -2.0 * f1
    e0 = -3.0 * f0
    disc = (256.0 * f4 * f4 * f4 * e0 * e0 * e0 - 128.0 * f4 * f4 * c2 * c2 * e0 * e0
            + 144.0 * f4 * f4 * c2 * d1 * d1 * e0 - 27.0 * f4 * f4 * d1 * d1 * d1 * d1
            + 16.0 * f4 * c2 * c2 * c2 * c2 * e0 - 4.0 * f4 * c2 * c2 * c2 * d1 * d1)
    return disc > 0.0


@borrowing
def _late_root_at_rest(f4: float, f0: float, f1: float, f2: float) -> float:
    """The one minimum of c where f₀ = 0 (no position offset to cover), or nan: g(0) = 0, and
    the minimum is the root of g above the largest root s₃ of g′ (a depressed cubic, closed
    form) if g is negative there."""
    # g'(τ)/(4f₄) = τ³ + pτ + q
    p = -f2 / (2.0 * f4)
    q = -f1 / (2.0 * f4)
    if -(4.0 * p * p * p + 27.0 * q * q) > 0.0:  # three real roots
        m = 2.0 * math.sqrt(-p / 3.0)
        s3 = m * math.cos(math.acos(min(max(3.0 * q / (p * m), -1.0), 1.0)) / 3.0)
    else:
        D = math.sqrt(max(q * q / 4.0 + p * p * p / 27.0, 0.0))
        u = -np.sign(q) * np.cbrt(abs(q) / 2.0 + D)
        s3 = u - p / (3.0 * u) if u != 0.0 else 0.0
    lo = max(s3, 0.0)
    if not _g(f4, f0, f1, f2, lo) < 0.0:
        return math.nan
    return _root(f4, f0, f1, f2, lo, max(_above_roots(f4, f0, f1, f2), lo))


_BLOCK = 256  # pairs whose Newton iterations are interleaved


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
    a2 = np.empty(d)
    b1 = np.empty(d)
    for i in range(d):
        a2[i] = -0.5 * cv[i]
        b1[i] = -cv[i]
    B = _BLOCK
    a0 = np.empty((B, d))
    a1 = np.empty((B, d))
    b0 = np.empty((B, d))
    F0 = np.empty(B)
    F1 = np.empty(B)
    F2 = np.empty(B)
    late = np.empty(B)  # the late basin's Newton iterate
    early = np.empty(B)  # the early basin's, where there is one
    three = np.zeros(B, dtype=np.bool_)
    todo = np.empty(B, dtype=np.int64)
    todo_early = np.empty(B, dtype=np.int64)
    for first in range(0, i0.size, B):
        nb = min(B, i0.size - first)
        nl = 0
        ne = 0
        for k in range(nb):
            x0 = X0[i0[first + k]]
            x1 = X1[i1[first + k]]
            for j in range(d):  # rows times L: Δp·L, v₀·L, Δv·L
                dp = 0.0
                v0 = 0.0
                dv = 0.0
                for i in range(d):
                    # differences first: exact for close states (Sterbenz), where a coast of
                    # Δp/v₀ can be the cheapest connection and e_p cancels to nothing
                    dp += (x1[i] - x0[i]) * L[i, j]
                    v0 += x0[d + i] * L[i, j]
                    dv += (x1[d + i] - x0[d + i]) * L[i, j]
                a0[k, j] = dp
                a1[k, j] = -(v0 + cp[j])
                b0[k, j] = dv
            s00 = s01 = s11 = s02 = s0b1 = s1b0 = sbb = s0b0 = 0.0
            for i in range(d):
                s00 += a0[k, i] * a0[k, i]
                s01 += a0[k, i] * a1[k, i]
                s0b0 += a0[k, i] * b0[k, i]
                s11 += a1[k, i] * a1[k, i]
                s02 += a0[k, i] * a2[i]
                s0b1 += a0[k, i] * b1[i]
                s1b0 += a1[k, i] * b0[k, i]
                sbb += b0[k, i] * b0[k, i]
            f0 = 12.0 * s00
            f1 = 24.0 * s01 - 12.0 * s0b0
            f2 = 12.0 * (s11 + 2.0 * s02) - 12.0 * (s0b1 + s1b0) + 4.0 * sbb
            F0[k], F1[k], F2[k] = f0, f1, f2
            if f0 > 0.0:
                three[k] = _three_positive_roots(f4, f0, f1, f2)
                m = math.sqrt(max(f2, 0.0) / (6.0 * f4))
                late[k] = (_above_roots(f4, f0, f1, f2)
                           if three[k] or _g(f4, f0, f1, f2, m) <= 0.0 else 0.0)
                todo[nl] = k
                nl += 1
                if three[k]:
                    early[k] = 0.0
                    todo_early[ne] = k
                    ne += 1
            else:
                three[k] = False
                late[k] = _late_root_at_rest(f4, f0, f1, f2)
        _newton_interleaved(f4, F0, F1, F2, late, todo, nl)
        _newton_interleaved(f4, F0, F1, F2, early, todo_early, ne)
        for k in range(nb):
            best_tau = 0.0
            best_cost = math.inf
            found_late = 0.0 < late[k] <= tau_max
            if found_late:
                best_tau, best_cost = late[k], _cost(d, a0, a1, a2, b0, b1, k, late[k])
            if three[k] and 0.0 < early[k] <= tau_max:
                c = _cost(d, a0, a1, a2, b0, b1, k, early[k])
                if c < best_cost:
                    best_tau, best_cost = early[k], c
            # beyond the late root c increases (g > 0), so τ_max can only win without it
            if not found_late and math.isfinite(tau_max) and tau_max > 0.0:
                c = _cost(d, a0, a1, a2, b0, b1, k, tau_max)
                if c < best_cost:
                    best_tau, best_cost = tau_max, c
            if not math.isfinite(best_cost):
                # no stationary point and no bound: x₁ = x̄(τ) for all τ, c* = lim c = 0
                best_tau, best_cost = 0.0, 0.0
            out_tau[first + k] = best_tau
            out_cost[first + k] = best_cost
