"""Sums of a few structured products per row in the compiled τ* search, several terms in one
pass: a component of the grid costs (global_search_jit._grid_costs), U[i, g] = Σ_t z_{j_t}
S[e_t, g] over row i's structural nonzeros and its square added to c(τ_g), the grid innermost
(vector instructions over τ_g); and a row of x̄'s Taylor coefficients at a basin
(`taylor_row`: one pass instead of one per nonzero, 1.7 % of a Clohessy–Wiltshire pair).

Up to four of a row's terms are added in one pass over the grid, and the last pass stores U
and the squares itself: a pass per term loaded and stored the running sums once for each
(30 passes over the 50-point grid for a Clohessy–Wiltshire pair, 9 now). The terms are added
in the same order, starting from 0.0 instead of the first product, which changes only the
sign of a zero sum, and U is stored as that sum + 0.0, so the bits are those of a loop per
term (tests/dynamics/test_kernels.py compares the search with its numpy form).
"""

from __future__ import annotations

from numpy.typing import NDArray

from ..jit import inlined
from .sparsity import GRID, PHI


@inlined
def grid_component(z: NDArray, S: NDArray, rows: NDArray, i: int, e: int, row: NDArray,
                   zeros: NDArray, U: NDArray, squares: NDArray) -> int:
    """U[i, :] = Σ_t z[rows[GRID, i, t]] S[e + t − 1, :] for t = 1 … T (T = rows[GRID, i, 0]
    ≥ 1), plus 0.0, and squares += U[i, :]²; returns e + T. row: scratch (K,); zeros: (K,)
    zeros, the sums' start."""
    K = squares.size
    T = rows[GRID, i, 0]
    base = zeros
    t = 1
    while T - t >= 4:  # more than four terms left: four of them, into row
        za, zb = z[rows[GRID, i, t]], z[rows[GRID, i, t + 1]]
        zc, zd = z[rows[GRID, i, t + 2]], z[rows[GRID, i, t + 3]]
        for g in range(K):
            row[g] = (((base[g] + za * S[e, g]) + zb * S[e + 1, g]) + zc * S[e + 2, g]
                      ) + zd * S[e + 3, g]
        base = row
        e += 4
        t += 4
    left = T - t + 1
    za = z[rows[GRID, i, t]]
    if left == 1:
        for g in range(K):
            v = base[g] + za * S[e, g]
            U[i, g] = v + 0.0  # −0 becomes +0 (the numpy form's bits)
            squares[g] += v * v
        return e + 1
    zb = z[rows[GRID, i, t + 1]]
    if left == 2:
        for g in range(K):
            v = (base[g] + za * S[e, g]) + zb * S[e + 1, g]
            U[i, g] = v + 0.0
            squares[g] += v * v
        return e + 2
    zc = z[rows[GRID, i, t + 2]]
    if left == 3:
        for g in range(K):
            v = ((base[g] + za * S[e, g]) + zb * S[e + 1, g]) + zc * S[e + 2, g]
            U[i, g] = v + 0.0
            squares[g] += v * v
        return e + 3
    zd = z[rows[GRID, i, t + 3]]
    for g in range(K):
        v = (((base[g] + za * S[e, g]) + zb * S[e + 1, g]) + zc * S[e + 2, g]) + zd * S[e + 3, g]
        U[i, g] = v + 0.0
        squares[g] += v * v
    return e + 4


@inlined
def taylor_row(phi_packed: NDArray, k_packed: NDArray, vec: NDArray, rows: NDArray, a: int,
               i: int, e: int, terms: NDArray, series: NDArray, m: int) -> int:
    """Row i of x̄'s Taylor coefficients at grid point a (global_search_jit._basins):
    series[a, p, m + i] = Σ_t x̃₀[j_t] Φ_p[i, j_t] + k_p[i] over row i's structural nonzeros
    (phi_packed[a, e + t − 1], x̃₀ = vec[8]); returns e + T, T ≥ 1 (Φ(τ_a) is invertible: no
    row is zero). A row of up to four nonzeros (every row of the shipped systems) is summed in
    one pass, from 0.0 and in the order of t, as the loop per nonzero that longer rows still
    take (terms (T+1,): its scratch): the same bits."""
    T1 = terms.size
    T = rows[PHI, i, 0]
    if T > 4:
        for p in range(T1):
            terms[p] = 0.0
        for t in range(1, T + 1):
            xj = vec[8, rows[PHI, i, t]]
            for p in range(T1):
                terms[p] += xj * phi_packed[a, e, p]
            e += 1
        for p in range(T1):
            series[a, p, m + i] = terms[p] + k_packed[a, i, p]
        return e
    xa = vec[8, rows[PHI, i, 1]]
    if T == 1:
        for p in range(T1):
            series[a, p, m + i] = (0.0 + xa * phi_packed[a, e, p]) + k_packed[a, i, p]
        return e + 1
    xb = vec[8, rows[PHI, i, 2]]
    if T == 2:
        for p in range(T1):
            series[a, p, m + i] = ((0.0 + xa * phi_packed[a, e, p])
                                   + xb * phi_packed[a, e + 1, p]) + k_packed[a, i, p]
        return e + 2
    xc = vec[8, rows[PHI, i, 3]]
    if T == 3:
        for p in range(T1):
            series[a, p, m + i] = (((0.0 + xa * phi_packed[a, e, p])
                                    + xb * phi_packed[a, e + 1, p])
                                   + xc * phi_packed[a, e + 2, p]) + k_packed[a, i, p]
        return e + 3
    xd = vec[8, rows[PHI, i, 4]]
    for p in range(T1):
        series[a, p, m + i] = ((((0.0 + xa * phi_packed[a, e, p])
                                 + xb * phi_packed[a, e + 1, p])
                                + xc * phi_packed[a, e + 2, p])
                               + xd * phi_packed[a, e + 3, p]) + k_packed[a, i, p]
    return e + 4
