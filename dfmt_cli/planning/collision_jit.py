"""CollisionFree (collision.py) compiled: one edge at a time, its rollout, the state bounds
and the obstacles, refining its sampling until consecutive positions are closer than the
resolution.

The same method as CollisionChecker's numpy form (`CollisionChecker.edges_free_numpy`, the
test oracle): the Hamiltonian rollout z(t) = e^{Ht} z(0) (a finite polynomial when H is
nilpotent, else one exact step matrix per edge and its powers by doubling), 16 steps first,
multiplied by ⌈1.1 · longest segment / resolution⌉ until every segment is shorter than the
resolution; a sample outside M, or (before a finer pass) inside an obstacle, settles the edge
at once; a settled edge's closed segments must miss every obstacle. An edge's samples depend on
the edge alone, so a verdict never depends on the other edges of a call.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, inlined, kernel
from ..world.obstacles_jit import path_hits

_EXPM_TERMS = 14  # as batched.expm_small: ‖X‖₁ ≤ 1/4 after scaling
_EPS = 2.220446049250313e-16  # float64's machine epsilon


@inlined
def _multiply(X: NDArray, Y: NDArray, out: NDArray) -> None:
    """out = X Y, each entry Σ_j X[a, j] Y[j, b] from 0 in the order of j, a row of out at a
    time, skipping the terms whose X[a, j] is zero (with Y finite, which the growth limits
    keep it, they add an exact zero: the same bits; the Hamiltonian's blocks are mostly
    zeros). out allocated by the caller (inlined there: the compiler then knows it aliases
    nothing, and the row runs in vector instructions)."""
    k, m = X.shape[0], Y.shape[1]
    for a in range(k):
        for b in range(m):
            out[a, b] = 0.0
        for j in range(X.shape[1]):
            x = X[a, j]
            if x == 0.0:
                continue
            for b in range(m):
                out[a, b] += x * Y[j, b]


@kernel
def _expm(M: NDArray) -> NDArray:
    """e^M by Taylor series and squaring (batched.expm_small for one matrix)."""
    k = M.shape[0]
    norm = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            col += abs(M[i, j])
        norm = max(norm, col)
    s = math.ceil(math.log2(max(norm / 0.25, 1.0)))
    X = M / 2.0 ** s
    E = np.eye(k)
    P = np.empty((k, k))
    for p in range(_EXPM_TERMS, 0, -1):  # Horner: I + X/1 (I + X/2 (I + …))
        _multiply(X, E, P)
        for a in range(k):
            for b in range(k):
                E[a, b] = (1.0 if a == b else 0.0) + P[a, b] / p
    for _ in range(s):
        _multiply(E, E, P)
        E, P = P, E
    return E


@kernel
def _rollout(z0: NDArray, tau: float, steps: int, n: int, taylor: NDArray, H: NDArray,
             nilpotent: bool) -> NDArray:
    """States at t = kτ/steps, k = 0 … steps (trajectory.rollout for one edge)."""
    out = np.empty((steps + 1, n))
    dt = tau / steps
    if nilpotent:
        J = taylor.shape[0] // n
        terms = np.zeros((J, n))
        for j in range(J):  # terms[j, i] = Σ_ell z0[ell] taylor[j n + i, ell], ell in order
            for ell in range(z0.size):
                z = z0[ell]
                for i in range(n):
                    terms[j, i] += z * taylor[j * n + i, ell]
        x = np.empty(n)
        for s in range(steps + 1):
            t = min(dt * s, tau)
            for i in range(n):
                x[i] = terms[J - 1, i]
            for j in range(J - 2, -1, -1):  # Horner in t, the components together
                for i in range(n):
                    x[i] = x[i] * t + terms[j, i]
            for i in range(n):
                out[s, i] = x[i]
        return out
    E = _expm(H * dt)
    k = z0.size
    ET = np.empty((k, k))
    P = np.empty((k, k))
    Z = np.empty((steps + 1, k))
    Z[0] = z0
    have = 1
    while have < steps + 1:  # z_{have+j} = E^{have} z_j, as rollout's doubling
        for b in range(k):
            for a in range(k):
                ET[b, a] = E[a, b]
        # z_{have+j}[a] = Σ_b E[a, b] z_j[b] in the order of b: Z's row as the product ET's
        for j in range(min(have, steps + 1 - have)):
            _row_times(Z, j, ET, have + j)
        _multiply(E, E, P)
        E, P = P, E
        have *= 2
    for s in range(steps + 1):
        for i in range(n):
            out[s, i] = Z[s, i]
    return out


@inlined
def _row_times(Z: NDArray, j: int, ET: NDArray, target: int) -> None:
    """Z[target] = Z[j] ET (= E Z[j]), each entry summed from 0 in the order of ET's rows,
    skipping Z[j]'s zeros (exact zeros added: the same bits)."""
    k = ET.shape[0]
    for a in range(k):
        Z[target, a] = 0.0
    for b in range(k):
        z = Z[j, b]
        if z == 0.0:
            continue
        for a in range(k):
            Z[target, a] += z * ET[b, a]


@kernel
def check_edges(X0: NDArray, LAM0: NDArray, TAU: NDArray, taylor: NDArray, H: NDArray,
                nilpotent: bool, pos: NDArray, lower: NDArray, upper: NDArray, res: float,
                initial: int, refinements: int, box_lo: NDArray, box_hi: NDArray,
                ball_c: NDArray, ball_r: NDArray, poly_xy: NDArray, poly_start: NDArray,
                poly_tol: NDArray, kind: NDArray, index: NDArray, origin: NDArray,
                cell: NDArray, shape: NDArray, cell_start: NDArray, cell_items: NDArray,
                out_free: NDArray, out_steps: NDArray) -> tuple[int, bool]:
    """CollisionFree for each edge (x₀, λ(0), τ); returns (segments tested, all settled)."""
    P, n = X0.shape
    d = pos.size
    has_obstacles = kind.size > 0
    seen = np.zeros(max(kind.size, 1), dtype=np.int64)
    tag = 0
    z0 = np.empty(2 * n + 1)
    segments = 0
    settled = True
    for e in range(P):
        for i in range(n):
            z0[i] = X0[e, i]
            z0[n + i] = LAM0[e, i]
        z0[2 * n] = 1.0
        steps = initial
        done = False
        free = True
        for _ in range(refinements):
            states = _rollout(z0, TAU[e], steps, n, taylor, H, nilpotent)
            inside = True
            for s in range(steps + 1):
                for i in range(n):
                    if not (states[s, i] >= lower[i] and states[s, i] <= upper[i]):
                        inside = False
            if not inside:  # a sample outside M is on the true trajectory: settled
                free = False
                done = True
                break
            longest = 0.0
            for s in range(steps):
                acc = 0.0
                for i in range(d):
                    u = states[s + 1, pos[i]] - states[s, pos[i]]
                    acc += u * u
                longest = max(longest, math.sqrt(acc))
            if longest >= res:
                if has_obstacles:  # a sample in an obstacle settles it before a finer pass
                    hit, tag = path_hits(states, pos, steps, True, box_lo, box_hi, ball_c,
                                         ball_r, poly_xy, poly_start, poly_tol, kind, index,
                                         origin, cell, shape, cell_start, cell_items, seen, tag)
                    if hit:
                        free = False
                        done = True
                        break
                steps = steps * math.ceil(1.1 * longest / res)
                continue
            done = True
            if has_obstacles:  # settled by resolution: its closed segments decide
                segments += steps
                hit, tag = path_hits(states, pos, steps, False, box_lo, box_hi, ball_c, ball_r,
                                     poly_xy, poly_start, poly_tol, kind, index, origin, cell,
                                     shape, cell_start, cell_items, seen, tag)
                free = not hit
            break
        if not done:
            settled = False
        out_free[e] = free
        out_steps[e] = steps
    return segments, settled


# ---- control bounds (dynamics/control_range.py: the method and its numpy form) ---------------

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
            E = _expm(neg_AT * h)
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
        E = _expm(neg_AT * (TAU[e] / STEPS[e]))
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
