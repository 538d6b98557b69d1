"""The refinement of one grid basin of the global τ* search (global_search._refine and
_Anchor.evaluate), compiled: safeguarded Newton on exact c, c′, c″ at τ_a + δ from the Taylor
series of G̃ and x̄ around the basin's grid point τ_a.

    c′(τ)  = 1 − 2 (A x₁ + c)ᵀ d − dᵀ B R⁻¹ Bᵀ d,          d = G(τ)⁻¹ (x₁ − x̄(τ))
    c″(τ)  = −2 d′ᵀ (A x₁ + c + B R⁻¹ Bᵀ d),               d′ = G⁻¹ (−x̄′(τ) − G′(τ) d)
"""

from __future__ import annotations

import math

from numpy.typing import NDArray

from ..jit import kernel

_GOLDEN = 0.3819660112501051
_MAX_ITER = 100
_STEP_TOL = 1e-5


@kernel
def scaled_cholesky(G: NDArray, s: NDArray, L: NDArray, symmetrise: bool) -> bool:
    """The equilibrated Cholesky factor G = S L Lᵀ S, S = diag(√G_ii), into s and the lower
    triangle of L (batched.equilibrated_cholesky for one matrix); False if G is not
    numerically positive definite. `symmetrise` factors ½(G + Gᵀ) instead of G's lower
    triangle (for a G whose two triangles were computed apart)."""
    n = s.size
    for i in range(n):
        s[i] = math.sqrt(G[i, i])
    for j in range(n):
        acc = G[j, j] / (s[j] * s[j])
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:
            return False
        L[j, j] = math.sqrt(acc)
        for i in range(j + 1, n):
            acc = (0.5 * (G[i, j] + G[j, i]) if symmetrise else G[i, j]) / (s[i] * s[j])
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@kernel
def _evaluate(tau_a: float, delta: float, Gk: NDArray, rows: NDArray, cols: NDArray,
              Y: NDArray, x1: NDArray, w: NDArray, Q: NDArray, work: NDArray,
              derivatives: bool = True) -> tuple[float, float, float]:
    """Exact c, c′, c″ at τ_a + δ (global_search._Anchor.evaluate, for one pair); without
    derivatives, c alone (c′ and c″ nan), a third less work.

    Gk (T+1, m) and Y (T+1, n): Taylor coefficients of G̃'s lower triangle (entry q at
    rows[q], cols[q]; G̃'s series are symmetric to the bit, tau_table.build_tau_table, so the
    upper triangle is the same numbers and summing it again would be wasted: m = n(n+1)/2 of
    n² terms) and of x̄ around τ_a; x1 the target and w = Ãx̃₁ + c̃ in staircase coordinates;
    work: (5n + 8, n) scratch (no allocation per evaluation: it would cost as much as the
    arithmetic).
    """
    T1, n = Y.shape
    m = rows.size
    G = work[8:8 + n]
    dG = work[8 + n:8 + 2 * n]
    L = work[8 + 2 * n:8 + 3 * n]
    Gs = work[8 + 3 * n:8 + 4 * n].reshape(n * n)  # the sums, packed: they vectorise
    dGs = work[8 + 4 * n:8 + 5 * n].reshape(n * n)
    xbar = work[5]
    dxbar = work[6]
    s = work[7]
    for q in range(m):
        Gs[q] = 0.0
        dGs[q] = 0.0
    for i in range(n):
        xbar[i] = 0.0
        dxbar[i] = 0.0
        for j in range(n):
            L[i, j] = 0.0
    power = 1.0
    prev = 0.0  # δ^{p−1}
    for p in range(T1):
        dpow = p * prev
        for q in range(m):
            Gs[q] += power * Gk[p, q]
        for i in range(n):
            xbar[i] += power * Y[p, i]
        if derivatives:
            for q in range(m):
                dGs[q] += dpow * Gk[p, q]
            for i in range(n):
                dxbar[i] += dpow * Y[p, i]
        prev = power
        power *= delta
    for q in range(m):
        i, j = rows[q], cols[q]
        G[i, j] = G[j, i] = Gs[q]
        dG[i, j] = dG[j, i] = dGs[q]
    if not scaled_cholesky(G, s, L, False):
        return math.nan, math.nan, math.nan
    e_hat = work[0]
    d = work[1]
    for i in range(n):  # ê = L⁻¹ S⁻¹ (x₁ − x̄): ‖ê‖² = eᵀG⁻¹e
        acc = (x1[i] - xbar[i]) / s[i]
        for k in range(i):
            acc -= L[i, k] * e_hat[k]
        e_hat[i] = acc / L[i, i]
    if not derivatives:
        ee = 0.0
        for i in range(n):
            ee += e_hat[i] * e_hat[i]
        return tau_a + delta + ee, math.nan, math.nan  # eqn optc
    for i in range(n - 1, -1, -1):  # d = S⁻¹ L⁻ᵀ ê = G⁻¹e
        acc = e_hat[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * d[k]
        d[i] = acc / L[i, i]
    for i in range(n):
        d[i] /= s[i]
    ee = 0.0
    wd = 0.0
    dQd = 0.0
    Qd = work[2]
    for i in range(n):
        ee += e_hat[i] * e_hat[i]
        acc = 0.0
        for j in range(n):
            acc += Q[i, j] * d[j]
        Qd[i] = acc
    for i in range(n):
        wd += w[i] * d[i]
        dQd += d[i] * Qd[i]
    cost = tau_a + delta + ee  # eqn optc
    dcost = 1.0 - 2.0 * wd - dQd
    # c″ = −2 d′ᵀ(w + Qd) with d′ = G⁻¹r, r = −x̄′ − G′d: −2 (L⁻¹S⁻¹r)·(L⁻¹S⁻¹(w + Qd))
    h0 = work[3]
    h1 = work[4]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += dG[i, j] * d[j]
        a0 = (-dxbar[i] - acc) / s[i]
        a1 = (w[i] + Qd[i]) / s[i]
        for k in range(i):
            a0 -= L[i, k] * h0[k]
            a1 -= L[i, k] * h1[k]
        h0[i] = a0 / L[i, i]
        h1[i] = a1 / L[i, i]
    dd = 0.0
    for i in range(n):
        dd += h0[i] * h1[i]
    return cost, dcost, -2.0 * dd


@kernel
def refine(taus: NDArray, a: int, c_lo: float, c_a: float, c_hi: float, Gk: NDArray,
            rows: NDArray, cols: NDArray, Y: NDArray, x1: NDArray, w: NDArray, Q: NDArray,
            work: NDArray) -> tuple[float, float]:
    """Minimise c over the grid bracket [τ_{a−1}, τ_{a+1}] (global_search._refine, one pair;
    Gk, rows, cols: G̃'s packed series as `_evaluate` takes them)."""
    K = taus.size
    tau_a = taus[a]
    t_lo = taus[max(a - 1, 0)] - tau_a
    t_hi = taus[min(a + 1, K - 1)] - tau_a
    lo, hi = t_lo, t_hi
    if 0 < a < K - 1:  # the vertex of the parabola through the three grid values
        num = (0.0 - t_lo) ** 2 * (c_a - c_hi) - (0.0 - t_hi) ** 2 * (c_a - c_lo)
        den = (0.0 - t_lo) * (c_a - c_hi) - (0.0 - t_hi) * (c_a - c_lo)
        t0 = 0.0 - 0.5 * num / den
        if not (t0 > t_lo and t0 < t_hi):
            t0 = 0.5 * t_lo
    else:
        t0 = 0.5 * (t_hi if a == 0 else t_lo)
    c0, p1, p2 = _evaluate(tau_a, t0, Gk, rows, cols, Y, x1, w, Q, work)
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
        _, d1, d2 = _evaluate(tau_a, 0.0, Gk, rows, cols, Y, x1, w, Q, work)
    if a == K - 1 and b == 0.0 and d1 <= 0.0:
        return tau_a, c_a  # at the top of the range with c still falling: τ_max itself
    for _ in range(_MAX_ITER):
        t = b - d1 / d2
        newton = d2 > 0.0 and t > lo and t < hi
        if not newton:
            t = b + _GOLDEN * (hi - b) if (hi - b) > (b - lo) else b - _GOLDEN * (b - lo)
        step = abs(t - b)
        scale = tau_a + abs(b)
        # Newton converges quadratically: a step of relative size s leaves an error O(s²), so
        # after this one the search stops, and only c is needed where it lands
        last = newton and step <= _STEP_TOL * scale
        ct, t1, t2 = _evaluate(tau_a, t, Gk, rows, cols, Y, x1, w, Q, work, not last)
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
    return tau_a + b, cb
