"""One component of the compiled τ* search's grid costs (global_search_jit._grid_costs):
U[i, g] = Σ_t z_{j_t} S[e_t, g] over row i's structural nonzeros, and its square added to
c(τ_g), the grid innermost (vector instructions over τ_g).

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
from .sparsity import GRID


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
