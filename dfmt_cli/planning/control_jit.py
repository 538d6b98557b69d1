"""The control bounds' kernels (dynamics/control_range.py: the method and its numpy form, the
test oracle): each edge's optimal control range over [0, τ], exactly where the control is a
polynomial in t (nilpotent A) and by a reject-only bound on sampled steps otherwise."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, kernel
from .collision_jit import expm

_EPS = 2.220446049250313e-16  # float64's machine epsilon


@borrowing
def _poly_value(a: NDArray, deg: int, t: float) -> float:
    v = a[deg]
    for i in range(deg - 1, -1, -1):
        v = v * t + a[i]
    return v


@borrowing
def _bisect(a: NDArray, deg: int, lo: float, hi: float, f_lo: float) -> float:
    """The root of the polynomial in [lo, hi], where it is monotone and changes sign."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        f_mid = _poly_value(a, deg, mid)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@kernel
def _poly_range(a: NDArray, tau: float, work: NDArray, roots: NDArray) -> tuple[float, float]:
    """min and max of Σ_i a[i] t^i over [0, τ]: the ends and the roots of its derivative,
    found from the highest derivative down, each on the monotone pieces between the roots of
    the next one (a sign change there is one root: bisection). work (p, p), roots (p, p)."""
    p = a.size
    deg = p - 1
    while deg > 0 and a[deg] == 0.0:
        deg -= 1
    lo = min(a[0], _poly_value(a, deg, tau))
    hi = max(a[0], _poly_value(a, deg, tau))
    if deg <= 1:
        return lo, hi
    # work[k] holds the k-th derivative's coefficients (degree deg − k)
    for i in range(deg + 1):
        work[0, i] = a[i]
    for k in range(1, deg):
        for i in range(deg - k + 1):
            work[k, i] = work[k - 1, i + 1] * (i + 1)
    count = np.zeros(p, dtype=np.int64)  # count[k]: roots of the k-th derivative in (0, τ)
    lin = deg - 1  # the (deg − 1)-th derivative is linear: work[lin, 0] + work[lin, 1] t
    if work[lin, 1] != 0.0:
        r = -work[lin, 0] / work[lin, 1]
        if 0.0 < r < tau:
            roots[lin, 0] = r
            count[lin] = 1
    for k in range(lin - 1, 0, -1):  # roots of the k-th derivative from those of the (k+1)-th
        d = deg - k
        left = 0.0
        f_left = _poly_value(work[k], d, left)
        for q in range(count[k + 1] + 1):
            right = roots[k + 1, q] if q < count[k + 1] else tau
            f_right = _poly_value(work[k], d, right)
            if f_left == 0.0 and left > 0.0:
                roots[k, count[k]] = left
                count[k] += 1
            elif (f_left < 0.0) != (f_right < 0.0) and f_right != 0.0:
                roots[k, count[k]] = _bisect(work[k], d, left, right, f_left)
                count[k] += 1
            left, f_left = right, f_right
    for q in range(count[1]):
        v = _poly_value(a, deg, roots[1, q])
        lo = min(lo, v)
        hi = max(hi, v)
    return lo, hi


@kernel
def control_ranges(LAM0: NDArray, TAU: NDArray, poly: NDArray, nilpotent: bool, K: NDArray,
                   neg_AT: NDArray, a_norm: float, mu: float, curvature: NDArray,
                   gain_norm: NDArray, lower: NDArray, upper: NDArray, rounding: float,
                   per_norm: float,
                   refinements: int, max_steps: int, out_within: NDArray, out_lo: NDArray,
                   out_hi: NDArray) -> None:
    """Whether each edge's optimal control u(t) = K e^{−Aᵀt} λ(0) stays in [lower, upper]
    on [0, τ], and the range the verdict rests on (control_range.controls_within, one edge at
    a time): exact for nilpotent A (poly (p, m, n) = C_i), else samples and the chord bound."""
    P, n = LAM0.shape
    m = K.shape[0]
    p = poly.shape[0]
    a = np.empty(max(p, 1))
    work = np.zeros((max(p, 1), max(p, 1)))
    roots = np.zeros((max(p, 1), max(p, 1)))
    lam = np.empty(n)
    nxt = np.empty(n)
    s_lo, s_hi, slack = np.empty(m), np.empty(m), np.empty(m)
    for e in range(P):
        tau = TAU[e]
        if nilpotent:
            ok = True
            for j in range(m):
                for i in range(p):
                    acc = 0.0
                    for ell in range(n):
                        acc += poly[i, j, ell] * LAM0[e, ell]
                    a[i] = acc
                lo, hi = _poly_range(a[:p], tau, work, roots)
                out_lo[e, j], out_hi[e, j] = lo, hi
                if not (lo >= lower[j] and hi <= upper[j]):
                    ok = False
            out_within[e] = ok
            continue
        steps = max(16, math.ceil(min(per_norm * a_norm * tau, max_steps)))
        growth = math.exp(min(mu * tau, 700.0))
        out_within[e] = False
        for _ in range(refinements + 1):
            h = tau / steps
            E = expm(neg_AT * h)
            width = h * h / 8.0 * math.exp(a_norm * h / 2.0)
            norm = 0.0
            for i in range(n):
                lam[i] = LAM0[e, i]
                norm += lam[i] * lam[i]
            norm = math.sqrt(norm)
            peak_norm = norm
            for j in range(m):
                acc = 0.0
                for i in range(n):
                    acc += K[j, i] * lam[i]
                s_lo[j], s_hi[j], slack[j] = acc, acc, 0.0
            for _ in range(steps):
                nn = 0.0
                for i in range(n):
                    acc = 0.0
                    for ell in range(n):
                        acc += E[i, ell] * lam[ell]
                    nxt[i] = acc
                    nn += acc * acc
                nn = math.sqrt(nn)
                for i in range(n):
                    lam[i] = nxt[i]
                big = max(norm, nn)
                for j in range(m):
                    acc = 0.0
                    for i in range(n):
                        acc += K[j, i] * lam[i]
                    s_lo[j] = min(s_lo[j], acc)
                    s_hi[j] = max(s_hi[j], acc)
                    slack[j] = max(slack[j], width * curvature[j] * big)
                peak_norm = max(peak_norm, nn)
                norm = nn
            broken = False
            inside = True
            rho = rounding + 8.0 * n * _EPS * (steps + 1.0) * growth
            for j in range(m):
                margin = slack[j] + rho * gain_norm[j] * peak_norm
                out_lo[e, j], out_hi[e, j] = s_lo[j] - margin, s_hi[j] + margin
                if s_lo[j] < lower[j] or s_hi[j] > upper[j]:
                    broken = True
                if not (out_lo[e, j] >= lower[j] and out_hi[e, j] <= upper[j]):
                    inside = False
            if inside:
                out_within[e] = True
                break
            if broken or steps * 4 > max_steps:
                break
            steps *= 4


@kernel
def sampled_ranges(LAM0: NDArray, TAU: NDArray, STEPS: NDArray, K: NDArray, neg_AT: NDArray,
                   out_lo: NDArray, out_hi: NDArray) -> None:
    """The sampled min and max of each edge's u(t) = K e^{−Aᵀt} λ(0) at STEPS[e] equal steps
    of [0, τ] (the attained values of control_range.sampled_enclosure, one edge at a time)."""
    P, n = LAM0.shape
    m = K.shape[0]
    lam = np.empty(n)
    nxt = np.empty(n)
    for e in range(P):
        E = expm(neg_AT * (TAU[e] / STEPS[e]))
        for i in range(n):
            lam[i] = LAM0[e, i]
        for step in range(STEPS[e] + 1):
            if step:
                for i in range(n):
                    acc = 0.0
                    for ell in range(n):
                        acc += E[i, ell] * lam[ell]
                    nxt[i] = acc
                for i in range(n):
                    lam[i] = nxt[i]
            for j in range(m):
                acc = 0.0
                for i in range(n):
                    acc += K[j, i] * lam[i]
                if step == 0 or acc < out_lo[e, j]:
                    out_lo[e, j] = acc
                if step == 0 or acc > out_hi[e, j]:
                    out_hi[e, j] = acc
