"""The global τ* search of global_search.py, compiled: one pair at a time.

The same method as the numpy form in global_search.py, which stays as its test oracle
(tests/dynamics/test_kernels.py): c(τ_k) on the table's grid, every grid basin refined by
safeguarded Newton on exact c, c′, c″ from the Taylor series around its grid point, the lowest
basin kept (ties to the shorter time), and a rigorous lower bound that says whether the range
below the grid must be searched too (the caller does that with the next table down). Four
things differ, and none moves a result beyond rounding: a basin's Newton iteration starts at
the minimum of a Hermite polynomial through the grid's own c′ and c″ (hermite_jit: two
evaluations a basin instead of about four); it also stops where the Newton decrease left is
below c's rounding; a basin at the top of the range whose c still falls ends without an
evaluation when the grid's extra column, c at refine's first trial point there
(search_layout.with_probe), is no cheaper (half of bench-steering's Clohessy–Wiltshire
basins: their τ* is τ_max); and the basins whose bracket starts above the lowest cost found
so far are not refined (`_beyond_the_best`: an unstable system's grid far beyond τ* holds
many, from c's rounding there). Grid costs loop over the grid points innermost, so each
pair's grid is evaluated with vector instructions; each pair is computed on its own, so its
result does not depend on the batch. Every product skips the table's structural zeros
(sparsity.py: the same bits as dense loops).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, inlined, kernel
from .grid_jit import grid_component, taylor_row
from .hermite_jit import centre_derivatives, falling, hermite_start, top_slope
from .refine_jit import refine
from .sparsity import A_S, BELOW, GRID
from .sparsity import W0 as W0_ROWS
from .sparsity import A as A_ROWS
from .sparsity import V as V_ROWS


@inlined
def _grid_costs(z: NDArray, times: NDArray, S: NDArray, S_probe: NDArray, rows: NDArray,
                U: NDArray, row: NDArray, squares: NDArray, zeros: NDArray, C: NDArray) -> None:
    """C[g] = c(τ_g) = τ_g + Σ_i U[i, g]², U[i, g] = Σ_j z_j S_ij[g] (inf where G(τ_g) is
    singular; U's rows of zeros are not written) at the grid's K times, S's nonzero rows S_ij
    packed in the order visited (row i, then j: search_layout.layout); then C[K], at the probe
    (search_layout.with_probe; its column S_probe), where the grid's top is a basin
    (`_top_is_a_basin`). Each component's sums are grid_jit's (row, squares and zeros (K,):
    the caller's scratch).
    """
    n = rows.shape[1]
    K = times.size - 1
    for g in range(K):
        squares[g] = times[g]
    e = 0
    for i in range(n):
        if rows[GRID, i, 0] > 0:  # a row of zeros adds nothing
            e = grid_component(z, S, rows, i, e, row, zeros, U, squares)
    for g in range(K):  # NaN rows of a numerically singular G(τ_g); a select, which vectorises
        C[g] = squares[g] if squares[g] < math.inf else math.inf
    if _top_is_a_basin(C, K):
        C[K] = times[K]
        e = 0
        for i in range(n):
            acc = 0.0
            for t in range(1, rows[GRID, i, 0] + 1):
                acc += z[rows[GRID, i, t]] * S_probe[e]
                e += 1
            C[K] += acc * acc


@borrowing
def _top_is_a_basin(C: NDArray, K: int) -> bool:
    """Whether `_basins` refines the grid's top point (its basin test with c(τ_K) = ∞), the one
    basin that reads the probe C[K]."""
    return C[K - 1] < math.inf and (K == 1 or C[K - 2] >= C[K - 1])


@borrowing
def _times(M: NDArray, x: NDArray, rows: NDArray, pattern: int, i: int) -> float:
    """(M x)_i over row i's structural nonzeros (M's pattern in rows)."""
    acc = 0.0
    for t in range(1, rows[pattern, i, 0] + 1):
        j = rows[pattern, i, t]
        acc += M[i, j] * x[j]
    return acc


@borrowing
def _drift(x0: NDArray, A: NDArray, c: NDArray, rows: NDArray, z: NDArray) -> float:
    """z = Ax₀ + c into z, and ‖z‖²."""
    zz = 0.0
    for i in range(x0.size):
        z[i] = _times(A, x0, rows, A_ROWS, i) + c[i]
        zz += z[i] * z[i]
    return zz


@borrowing
def _term(below: NDArray, p: int, z: NDArray, rows: NDArray) -> float:
    """‖below[p] z‖²: the bound's term p (h^{p+1}/(p+1)! W₀A^p z), squared (z may be longer
    than n: scratch)."""
    vv = 0.0
    for i in range(below.shape[1]):
        acc = 0.0
        for t in range(1, rows[BELOW, i, 0] + 1):
            j = rows[BELOW, i, t]
            acc += below[p, i, j] * z[j]
        vv += acc * acc
    return vv


@borrowing
def _offset(x0: NDArray, x1: NDArray, W0: NDArray, rows: NDArray, diff: NDArray) -> float:
    """‖W₀(x₁ − x₀)‖²."""
    for j in range(x0.size):
        diff[j] = x1[j] - x0[j]
    dd = 0.0
    for i in range(x0.size):
        acc = _times(W0, diff, rows, W0_ROWS, i)
        dd += acc * acc
    return dd


@borrowing
def _gap_squared(offset: float, reach: float) -> float:
    """The bound below the grid (global_search.lower_bound_below): max(‖W₀(x₁ − x₀)‖ − reach,
    0)², from offset = ‖W₀(x₁ − x₀)‖."""
    gap = max(offset - reach, 0.0)
    return gap * gap


@borrowing
def _bound_from_reach(x0: NDArray, x1: NDArray, W0: NDArray, rows: NDArray,
                      diff: NDArray, reach: float) -> float:
    """The pair's part of the bound below the grid, given its source's reach."""
    return _gap_squared(math.sqrt(_offset(x0, x1, W0, rows, diff)), reach)


@borrowing
def _reach(below: NDArray, below_tail: float, rows: NDArray, z: NDArray, zz: float,
           first: float) -> float:
    """Σ_p h^{p+1}/(p+1)! ‖W₀A^p z‖ + tail·‖z‖, given its term p = 0 (first)."""
    reach = first
    for p in range(1, below.shape[0]):
        reach += math.sqrt(_term(below, p, z, rows))
    return reach + below_tail * math.sqrt(zz)


@borrowing
def _reach_below(x0: NDArray, A: NDArray, c: NDArray, below: NDArray, below_tail: float,
                 rows: NDArray, z: NDArray) -> float:
    """The source's part of the bound below the grid: Σ_p h^{p+1}/(p+1)! ‖W₀A^p z‖ + tail·‖z‖,
    z = Ax₀ + c, which bounds ‖W₀(x̄(τ) − x₀)‖ over (0, τ₀] (G(τ) ≼ G(τ₀) there)."""
    zz = _drift(x0, A, c, rows, z)
    return _reach(below, below_tail, rows, z, zz, math.sqrt(_term(below, 0, z, rows)))


@inlined
def _below_may_be_cheaper(x0: NDArray, x1: NDArray, A: NDArray, c: NDArray, W0: NDArray,
                          below: NDArray, below_tail: float, rows: NDArray, z: NDArray,
                          diff: NDArray, reach_scale: float, cost: float) -> bool:
    """Whether the bound below the grid is under `cost` (`_reach_below` and
    `_bound_from_reach` for one pair), settled first by a cheap bound of the reach: its first
    term exactly and reach_scale·‖z‖ for the others. A margin of 1e-9 covers the roundings of
    both, so the answer is the exact bound's; 99.5 % of bench-steering's quadrotor pairs and
    all of its Clohessy–Wiltshire pairs are settled there, at a fifth of the cost."""
    zz = _drift(x0, A, c, rows, z)
    first = math.sqrt(_term(below, 0, z, rows))
    offset = math.sqrt(_offset(x0, x1, W0, rows, diff))
    gap = offset - (first + reach_scale * math.sqrt(zz)) * (1.0 + 1e-9)
    if gap > 0.0 and gap * gap >= cost * (1.0 + 1e-9):
        return False
    return _gap_squared(offset, _reach(below, below_tail, rows, z, zz, first)) < cost


@borrowing
def _beyond_the_best(taus: NDArray, a: int, best_cost: float) -> bool:
    """Whether no basin at grid point a or above can beat or tie best_cost: refine keeps τ in
    [τ_{a−1}, τ_{a+1}] (τ_a + (τ_{a−1} − τ_a) is τ_{a−1} exactly: grid ratio ≤ 1.1, Sterbenz),
    and c(τ) = τ + ‖·‖² ≥ τ (eqn optc). The numpy form refines them all (tests/dynamics/
    test_kernels.py, the two tests of basins far beyond τ* and of a later, cheaper one)."""
    return a > 0 and taus[a - 1] > best_cost


@inlined
def _basins(C: NDArray, U: NDArray, taus: NDArray, x0: NDArray, x1: NDArray, V: NDArray,
            As: NDArray, Qs: NDArray, cs: NDArray, phi_packed: NDArray, k_packed: NDArray,
            Ws: NDArray, dG: NDArray, hermite: NDArray, rows: NDArray, packed: NDArray,
            cholesky: NDArray, series: NDArray, y_source: NDArray, source: int,
            mats: NDArray, flat: NDArray, vec: NDArray, terms: NDArray, slopes: NDArray,
            out: NDArray, found: NDArray) -> None:
    """Every local minimum of the grid costs C refined (global_search._search's basins): the
    lowest (τ, c), ties to the shorter time, into out[3], out[4].

    series (K, T+1, m+n): by grid point, G̃'s series (its lower triangle's nonzeros packed,
    refine_jit) and x̄'s, the latter valid where y_source equals `source` (the index of x0):
    pairs from one source share them.
    vec[8], vec[9], vec[10]: x̃₀, x̃₁ and w; vec[:8] and the rest of the scratch: `refine`'s.
    c′ and c″ at each basin's grid point come from the grid's U and the whitening Ws, and an
    interior basin starts at the minimum of its Hermite polynomial (hermite_jit; slopes is its
    scratch). found (K,): the basins' grid points, all listed before any is refined (refining
    inside the scan mispredicted where each pair's basin lies), with a branch taken at a basin
    only: listed without one, the count stayed on the stack in this large loop, and each
    point waited on its store and load (1.5–3 % slower).
    """
    n = x0.size
    K = taus.size
    m = packed.shape[1]
    for i in range(n):  # staircase coordinates x̃ = Vᵀx and w = Ãx̃₁ + c̃, for every basin
        a0 = 0.0
        a1 = 0.0
        for t in range(1, rows[V_ROWS, i, 0] + 1):
            j = rows[V_ROWS, i, t]
            a0 += x0[j] * V[j, i]
            a1 += x1[j] * V[j, i]
        vec[8, i] = a0
        vec[9, i] = a1
    for i in range(n):
        acc = 0.0
        for t in range(1, rows[A_S, i, 0] + 1):
            j = rows[A_S, i, t]
            acc += vec[9, j] * As[i, j]
        vec[10, i] = acc + cs[i]
    count = 0
    for a in range(K):
        c_lo = C[a - 1] if a > 0 else math.inf
        c_hi = C[a + 1] if a < K - 1 else math.inf
        if c_lo >= C[a] and c_hi >= C[a] and C[a] < math.inf:
            found[count] = a
            count += 1
    best_tau = math.nan
    best_cost = math.inf
    for b in range(count):
        a = found[b]
        if _beyond_the_best(taus, a, best_cost):
            break
        ca = C[a]
        c_lo = C[a - 1] if a > 0 else math.inf
        c_hi = C[a + 1] if a < K - 1 else math.inf
        if a == K - 1 and K > 1 and not (C[K] < ca):
            # at the top of the range: where c still falls and the trial point halfway down
            # (the probe, C[K]) is no cheaper, τ_max is refine's answer, without x̄'s series
            d1, size = top_slope(Ws, U, a, Qs, rows, vec, slopes)
            if falling(d1, size):
                if ca < best_cost or (ca == best_cost and taus[a] < best_tau):
                    best_tau, best_cost = taus[a], ca
                continue
        if y_source[a] != source:
            e = 0
            for i in range(n):  # Y_p = Φ_p x̃₀ + k_p: the Taylor coefficients of x̄
                e = taylor_row(phi_packed, k_packed, vec, rows, a, i, e, terms, series, m)
            y_source[a] = source
        d1, d2 = centre_derivatives(Ws, dG, U, a, series, Qs, rows, vec, slopes)
        start = math.nan
        if 0 < a < K - 1 and c_lo < math.inf and c_hi < math.inf:
            start = hermite_start(taus, a, c_lo, ca, c_hi, d1, d2, U, Ws, hermite, Qs, rows,
                                  vec, slopes)
        refine(taus, a, c_lo, ca, c_hi, start, series, Qs, rows, packed, cholesky, mats, flat,
               vec, out)
        t_g, c_g = out[3], out[4]
        if c_g < best_cost or (c_g == best_cost and t_g < best_tau):
            best_tau, best_cost = t_g, c_g
    out[3], out[4] = best_tau, best_cost


@kernel
def _scratch(G_packed: NDArray, n: int) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray,
                                                 NDArray, NDArray, NDArray, NDArray, NDArray]:
    """`_basins`' scratch: series (G̃'s series copied, room for x̄'s), y_source, mats (zero
    outside the structure, which is never written), flat, vec, terms, slopes, out, U (the
    grid's vectors u_g by component, zero in the rows the grid skips) and found."""
    K, T1, m = G_packed.shape
    series = np.empty((K, T1, m + n))
    series[:, :, :m] = G_packed
    return (series, np.full(K, -1, dtype=np.int64), np.zeros((3, n, n)),
            np.empty((2, m + n)), np.zeros((11, n)), np.empty(T1), np.empty((3, n)),
            np.empty(5), np.zeros((n, K)), np.empty(K, dtype=np.int64))


@kernel
def search_pairs(X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray, taus: NDArray, times: NDArray,
                 S: NDArray, S_probe: NDArray, G_packed: NDArray, phi_packed: NDArray,
                 k_packed: NDArray, Ws: NDArray, dG: NDArray, hermite: NDArray, V: NDArray,
                 As: NDArray, Qs: NDArray, cs: NDArray, A: NDArray, c: NDArray, W0: NDArray,
                 below: NDArray, below_tail: float, rows: NDArray, packed: NDArray,
                 cholesky: NDArray, reach_scale: float, floor: float, out_tau: NDArray,
                 out_cost: NDArray, out_lower: NDArray) -> None:
    """One table level of the global search for the pairs X0[i0[k]] → X1[i1[k]].

    S: the grid rows [W_kᵀ; −M_kᵀ; −b_k] (tau_table.TauTable), c(τ_k) = τ_k + ‖Σ_j z_j
    S[j, :, k]‖² with z = (x₁, x₀, 1), only the nonzero S[j, i, :], packed (`_grid_costs`),
    at the grid's times and, last, the top basin's probe (times: search_layout.with_probe).
    G_packed (G̃'s series), phi_packed and k_packed (Φ's and k's: `_basins`), Ws, dG and
    hermite (the Hermite start: hermite_jit) and staircase V, Ã, Q̃, c̃ serve the
    refinement; A, c, W₀ (NaN when G(τ₀) is singular) and below =
    h^{p+1}/(p+1)! W₀A^p, below_tail (0 for nilpotent A) the bound below the grid, and
    reach_scale a bound of its reach's factors (`_below_may_be_cheaper`); rows, packed,
    cholesky the arrays' structure (sparsity.Structure). out_lower[k]: whether the range
    below τ₀ may hold a cheaper time, to be searched with the next table down.
    """
    n = X0.shape[1]
    K = taus.size
    # the scratch, then every pair in a kernel that counts no references (jit.borrowing):
    # here, each pair's views X0[i0[k]], X1[i1[k]] would cost four atomic operations
    work = (np.empty(K + 1), np.empty(K), np.empty(K), np.zeros(K), np.empty(2 * n + 1),
            np.empty(n), *_scratch(G_packed, n))
    table = (taus, times, S, S_probe, phi_packed, k_packed, Ws, dG, hermite, V, As, Qs, cs, A,
             c, W0, below, rows, packed, cholesky)
    _each_pair(X0, X1, i0, i1, table, work, below_tail, reach_scale, floor,
               not np.isnan(W0).any(), out_tau, out_cost, out_lower)


@borrowing
def _each_pair(X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray, table: tuple, work: tuple,
               below_tail: float, reach_scale: float, floor: float, W0_ok: bool,
               out_tau: NDArray, out_cost: NDArray, out_lower: NDArray) -> None:
    """`search_pairs`' loop over its pairs: table, its arrays; work, its scratch (C, the grid's
    row, squares and zeros, z, diff, then `_scratch`'s)."""
    (taus, times, S, S_probe, phi_packed, k_packed, Ws, dG, hermite, V, As, Qs, cs, A, c, W0,
     below, rows, packed, cholesky) = table
    (C, row, squares, zeros, z, diff, series, y_source, mats, flat, vec, terms, slopes, out,
     U, found) = work
    n = X0.shape[1]
    for k in range(i0.size):
        x0 = X0[i0[k]]
        x1 = X1[i1[k]]
        for j in range(n):
            z[j] = x1[j]
            z[n + j] = x0[j]
        z[2 * n] = 1.0
        _grid_costs(z, times, S, S_probe, rows, U, row, squares, zeros, C)
        _basins(C, U, taus, x0, x1, V, As, Qs, cs, phi_packed, k_packed, Ws, dG, hermite,
                rows, packed, cholesky, series, y_source, i0[k], mats, flat, vec, terms,
                slopes, out, found)
        out_tau[k] = out[3]
        out_cost[k] = out[4]
        lower = False
        if taus[0] > floor:
            # lower_bound_below: G(τ) ≼ G(τ₀) below the grid
            lower = not W0_ok or _below_may_be_cheaper(x0, x1, A, c, W0, below, below_tail,
                                                       rows, z, diff, reach_scale, out[4])
        out_lower[k] = lower
