"""The refinement of one grid basin of the global τ* search (global_search._refine and
_Anchor.evaluate), compiled: safeguarded Newton on exact c, c′, c″ at τ_a + δ from the Taylor
series of G̃ and x̄ around the basin's grid point τ_a.

    c′(τ)  = 1 − 2 (A x₁ + c)ᵀ d − dᵀ B R⁻¹ Bᵀ d,          d = G(τ)⁻¹ (x₁ − x̄(τ))
    c″(τ)  = −2 d′ᵀ (A x₁ + c + B R⁻¹ Bᵀ d),               d′ = G⁻¹ (−x̄′(τ) − G′(τ) d)
"""

from __future__ import annotations

import math

from numpy.typing import NDArray

from ..jit import borrowing
from .sparsity import LOWER, SYM, UPPER, Q

_GOLDEN = 0.3819660112501051
_MAX_ITER = 100
_STEP_TOL = 1e-5
_ROUNDING = 2.0 ** -52  # float64's relative spacing
_DECREASE_TOL = 1e-8  # global_search._DECREASE_TOL


@borrowing
def _evaluate(tau_a: float, delta: float, a: int, series: NDArray, Qs: NDArray,
              rows: NDArray, packed: NDArray, cholesky: NDArray, mats: NDArray, flat: NDArray,
              vec: NDArray, out: NDArray, derivatives: bool = True) -> None:
    """Exact c, c′, c″ at τ_a + δ into out[0], out[1], out[2] (global_search._Anchor.evaluate,
    for one pair); without derivatives, c alone (c′ and c″ nan), a third less work.

    series[a] (T+1, m+n): the Taylor coefficients around τ_a of G̃'s lower-triangle nonzeros
    (entry q < m at packed[:, q]; G̃'s series are symmetric to the bit,
    tau_table.build_tau_table, so the upper triangle is the same numbers), then of x̄; one row
    per term, so that each term is one loop of vector instructions (four short loops a term
    cost twice as much). vec[9] holds the target x̃₁ and vec[10] w = Ãx̃₁ + c̃, in staircase
    coordinates. Only the structure's nonzeros are visited (sparsity.py: the same bits as the
    dense algorithm). Scratch, never allocated here (an allocation per evaluation would cost
    as much as the arithmetic), nor sliced (numba counts references to a view): mats (3, n, n)
    holds G̃ (its lower triangle), G̃′ and L, zero outside the structure; flat (2, m+n) the
    series' sums, of values and of derivatives; vec (11, n) the vectors.
    """
    T1 = series.shape[1]
    width = series.shape[2]
    m = packed.shape[1]
    n = width - m
    for q in range(width):  # the first term: 0 + 1·s₀ and 0 + 0·s₀ exactly
        flat[0, q] = series[a, 0, q]
        flat[1, q] = 0.0
    power = delta
    prev = 1.0  # δ^{p−1}
    if derivatives:
        for p in range(1, T1):
            dpow = p * prev
            for q in range(width):
                flat[0, q] += power * series[a, p, q]
                flat[1, q] += dpow * series[a, p, q]
            prev = power
            power *= delta
    else:
        for p in range(1, T1):
            for q in range(width):
                flat[0, q] += power * series[a, p, q]
            power *= delta
    for q in range(m):  # G̃'s lower triangle (all `_factor` reads), G̃′ whole
        i, j = packed[0, q], packed[1, q]
        mats[0, i, j] = flat[0, q]
        mats[1, i, j] = mats[1, j, i] = flat[1, q]
    if not _factor(mats, vec, cholesky):
        out[0] = out[1] = out[2] = math.nan
        return
    for i in range(n):  # ê = L⁻¹ S⁻¹ (x₁ − x̄): ‖ê‖² = eᵀG⁻¹e
        acc = (vec[9, i] - flat[0, m + i]) / vec[7, i]
        for t in range(1, rows[LOWER, i, 0] + 1):
            k = rows[LOWER, i, t]
            acc -= mats[2, i, k] * vec[0, k]
        vec[0, i] = acc / mats[2, i, i]
    if not derivatives:
        ee = 0.0
        for i in range(n):
            ee += vec[0, i] * vec[0, i]
        out[0] = tau_a + delta + ee  # eqn optc
        out[1] = out[2] = math.nan
        return
    for i in range(n - 1, -1, -1):  # d = S⁻¹ L⁻ᵀ ê = G⁻¹e
        acc = vec[0, i]
        for t in range(1, rows[UPPER, i, 0] + 1):
            k = rows[UPPER, i, t]
            acc -= mats[2, k, i] * vec[1, k]
        vec[1, i] = acc / mats[2, i, i]
    for i in range(n):
        vec[1, i] /= vec[7, i]
    ee = 0.0
    wd = 0.0
    dQd = 0.0
    for i in range(n):
        ee += vec[0, i] * vec[0, i]
        acc = 0.0
        for t in range(1, rows[Q, i, 0] + 1):
            j = rows[Q, i, t]
            acc += Qs[i, j] * vec[1, j]
        vec[2, i] = acc  # Qd
    for i in range(n):
        wd += vec[10, i] * vec[1, i]
        dQd += vec[1, i] * vec[2, i]
    out[0] = tau_a + delta + ee  # eqn optc
    out[1] = 1.0 - 2.0 * wd - dQd
    # c″ = −2 d′ᵀ(w + Qd) with d′ = G⁻¹r, r = −x̄′ − G′d: −2 (L⁻¹S⁻¹r)·(L⁻¹S⁻¹(w + Qd))
    for i in range(n):
        acc = 0.0
        for t in range(1, rows[SYM, i, 0] + 1):
            j = rows[SYM, i, t]
            acc += mats[1, i, j] * vec[1, j]
        a0 = (-flat[1, m + i] - acc) / vec[7, i]
        a1 = (vec[10, i] + vec[2, i]) / vec[7, i]
        for t in range(1, rows[LOWER, i, 0] + 1):
            k = rows[LOWER, i, t]
            a0 -= mats[2, i, k] * vec[3, k]
            a1 -= mats[2, i, k] * vec[4, k]
        vec[3, i] = a0 / mats[2, i, i]
        vec[4, i] = a1 / mats[2, i, i]
    dd = 0.0
    for i in range(n):
        dd += vec[3, i] * vec[4, i]
    out[2] = -2.0 * dd


@borrowing
def _factor(mats: NDArray, vec: NDArray, cholesky: NDArray) -> bool:
    """The equilibrated Cholesky factor G̃ = S L Lᵀ S, S = diag(√G̃_ii), of G̃ = mats[0]
    (its lower triangle) into vec[7] (S's diagonal) and L = mats[2]
    (batched.equilibrated_cholesky for one matrix), visiting only the structure's nonzeros
    of L, in the dense algorithm's order (the same bits); False if G̃ is not numerically
    positive definite."""
    n = vec.shape[1]
    for i in range(n):
        vec[7, i] = mats[0, i, i]
    for i in range(n):  # apart from the strided gather, so the roots run in vector instructions
        vec[7, i] = math.sqrt(vec[7, i])
    for e in range(cholesky.shape[0]):
        i, j = cholesky[e, 0], cholesky[e, 1]
        acc = mats[0, i, j] / (vec[7, i] * vec[7, j])
        for t in range(3, 3 + cholesky[e, 2]):
            k = cholesky[e, t]
            acc -= mats[2, i, k] * mats[2, j, k]
        if i == j:
            if not acc > 0.0:
                return False
            mats[2, j, j] = math.sqrt(acc)
        else:
            mats[2, i, j] = acc / mats[2, j, j]
    return True


@borrowing
def refine(taus: NDArray, a: int, c_lo: float, c_a: float, c_hi: float, start: float,
           series: NDArray, Qs: NDArray, rows: NDArray,
           packed: NDArray, cholesky: NDArray, mats: NDArray, flat: NDArray, vec: NDArray,
           out: NDArray) -> None:
    """Minimise c over the grid bracket [τ_{a−1}, τ_{a+1}] (global_search._refine, one pair):
    (τ, c) into out[3], out[4]. The first trial is τ_a + start when that lies inside the
    bracket (hermite_jit.hermite_start), else the parabola's vertex as in the numpy form.
    A basin at the top of the range whose c falls and whose trial point is no cheaper never
    gets here (global_search_jit._basins settles it on the grid's probe). The series and the
    scratch as `_evaluate` takes them."""
    K = taus.size
    tau_a = taus[a]
    t_lo = taus[max(a - 1, 0)] - tau_a
    t_hi = taus[min(a + 1, K - 1)] - tau_a
    lo, hi = t_lo, t_hi
    if start > t_lo and start < t_hi:  # NaN: no Hermite start
        t0 = start
    elif 0 < a < K - 1:  # the vertex of the parabola through the three grid values
        num = (0.0 - t_lo) ** 2 * (c_a - c_hi) - (0.0 - t_hi) ** 2 * (c_a - c_lo)
        den = (0.0 - t_lo) * (c_a - c_hi) - (0.0 - t_hi) * (c_a - c_lo)
        t0 = 0.0 - 0.5 * num / den
        if not (t0 > t_lo and t0 < t_hi):
            t0 = 0.5 * t_lo
    else:
        t0 = 0.5 * (t_hi if a == 0 else t_lo)
    _evaluate(tau_a, t0, a, series, Qs, rows, packed, cholesky, mats, flat, vec, out)
    c0, p1, p2 = out[0], out[1], out[2]
    better = c0 < c_a
    left = t0 < 0.0
    if better:
        if left:
            hi = 0.0
        else:
            lo = 0.0
        b, cb, d1, d2 = t0, c0, p1, p2
    else:
        if left:
            lo = t0
        else:
            hi = t0
        b, cb = 0.0, c_a
        _evaluate(tau_a, 0.0, a, series, Qs, rows, packed, cholesky, mats, flat, vec, out)
        d1, d2 = out[1], out[2]
    if a == K - 1 and b == 0.0 and d1 <= 0.0:
        out[3], out[4] = tau_a, c_a  # at the top of the range with c still falling: τ_max
        return
    for _ in range(_MAX_ITER):
        if d2 > 0.0 and 0.5 * d1 * d1 <= _ROUNDING * cb * d2:
            break  # the Newton decrease ½c′²/c″ left is below c's rounding: c(b) is the minimum
        t = b - d1 / d2
        newton = d2 > 0.0 and t > lo and t < hi
        if not newton:
            t = b + _GOLDEN * (hi - b) if (hi - b) > (b - lo) else b - _GOLDEN * (b - lo)
        step = abs(t - b)
        scale = tau_a + abs(b)
        # Newton converges quadratically: a step of relative size s leaves an error O(s²), so
        # after this one the search stops, and only c is needed where it lands; unless the
        # decrease it predicts is not small against c (a basin far sharper than the step)
        last = (newton and step <= _STEP_TOL * scale
                and 0.5 * d1 * d1 <= _DECREASE_TOL * cb * d2)
        _evaluate(tau_a, t, a, series, Qs, rows, packed, cholesky, mats, flat, vec, out, not last)
        ct, t1, t2 = out[0], out[1], out[2]
        better = ct < cb
        left = t < b
        if better:
            if left:
                hi = b
            else:
                lo = b
            b, cb, d1, d2 = t, ct, t1, t2
        elif left:
            lo = t
        else:
            hi = t
        if last or hi - lo <= 1e-13 * scale:
            break
    out[3], out[4] = tau_a + b, cb
