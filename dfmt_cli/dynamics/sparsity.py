"""The structural zeros of a τ* search table, found once per table, so that the compiled search
(global_search_jit, refine_jit) skips every product with a factor that is zero at every grid
point and in every Taylor term.

The systems planned for are made of decoupled axes and chains of integrators, and their
tables are mostly zeros: G̃'s lower triangle has 13 of 21 entries for the 3-D
Clohessy–Wiltshire system and 23 of 55 for the 10-state quadrotor, the grid's rows 30 of 78
and 48 of 210, and G̃'s Cholesky factor has no fill-in for either.

Why skipping keeps the bits: a skipped term adds an exact zero to a sum of finite numbers, so
every sum is the same number in the same order of additions (only the sign of a zero could
differ, and no later step divides by an entry that can be zero). L's zeros follow from G̃'s by
symbolic elimination: L[i, j] is zero wherever G̃[i, j] is and every product L[i, k]·L[j, k]
before it has a zero factor, so the factor's entries outside `cholesky_pattern` are exact
zeros in the dense algorithm too. tests/dynamics/test_sparsity.py runs the search with the
structure found and with a dense one (`Structure.dense`) and asks for the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# The row patterns, by their index in Structure.rows: for row i of a matrix, the columns of its
# structural nonzeros
GRID = 0  # the grid's S[j, i, :] (tau_table layout): the j with a nonzero
IMAGES = 1  # M_k's row i: the j with M[k, i, j] ≠ 0 for some k
SYM = 2  # G̃'s (symmetric) pattern: G̃′d
LOWER = 3  # L's row i: k < i with L[i, k] ≠ 0 (forward substitution)
UPPER = 4  # L's column i: k > i with L[k, i] ≠ 0 (back substitution)
Q = 5  # Q̃ = B̃R⁻¹B̃ᵀ (staircase coordinates)
PHI = 6  # Φ's Taylor coefficients (any grid point, any term)
V = 7  # the staircase basis V by column: x̃ = Vᵀx
A_S = 8  # Ã (staircase coordinates)
A = 9  # A (original coordinates: the bound below the grid)
BELOW = 10  # the bound's terms W₀A^p (any p)
W0 = 11  # W₀
WS = 12  # W̃_g's row i (staircase whitening, any grid point): k ≤ i with W̃[g, i, k] ≠ 0
WS_T = 13  # W̃_g's column i: k ≥ i with W̃[g, k, i] ≠ 0 (d = W̃ᵀu)


@dataclass(frozen=True)
class Structure:
    """The nonzeros the compiled search visits, as three int64 arrays (a kernel takes few
    arguments: numba copies and reference-counts each array passed to a helper).

    rows (14, n, 2n+2): for pattern p (GRID … WS_T above) and row i, rows[p, i, 0] columns, in
    increasing order, at rows[p, i, 1:]. packed (2, m): G̃'s lower-triangle nonzeros, rows
    and columns (G_packed's last axis). cholesky (E, n+3): L's nonzeros in the order the
    factorisation computes them, each as i, j, the count of k < j with L[i, k] and L[j, k]
    both nonzero, and those k.
    """

    rows: NDArray
    packed: NDArray
    cholesky: NDArray

    def entries(self, pattern: int) -> tuple[NDArray, NDArray]:
        """A row pattern's nonzeros (i, j), row by row: the order the kernels visit them."""
        lists = self.rows[pattern]
        i = np.repeat(np.arange(lists.shape[0]), lists[:, 0])
        j = np.concatenate([row[1:1 + row[0]] for row in lists]).astype(np.int64)
        return i, j

    @staticmethod
    def dense(n: int) -> Structure:
        """The structure that skips nothing: the dense algorithm, for the test that the found
        structure gives the same bits."""
        full = np.ones((n, n), dtype=bool)
        return _structure(np.ones((n, 2 * n + 1), dtype=bool), full, full, full, full,
                          full, full, full, full, full, np.tril(full))


def _lists(mask: NDArray, width: int) -> NDArray:
    """Each row's nonzero columns of a boolean mask, as a count and the columns (padded)."""
    out = np.zeros((mask.shape[0], width), dtype=np.int64)
    for i, row in enumerate(np.asarray(mask, dtype=bool)):
        cols = np.flatnonzero(row)
        out[i, 0] = cols.size
        out[i, 1:1 + cols.size] = cols
    return out


def nonzero(array: NDArray, axes: int) -> NDArray:
    """Where `array`'s trailing `axes` axes are nonzero at any index of the leading ones."""
    lead = tuple(range(array.ndim - axes))
    return np.any(array != 0.0, axis=lead) if lead else array != 0.0


def cholesky_pattern(G: NDArray) -> NDArray:
    """The lower triangle of G's Cholesky factor that can be nonzero (symbolic elimination)."""
    n = G.shape[0]
    L = np.tril(G | G.T)
    for j in range(n):
        for i in range(j + 1, n):
            L[i, j] |= bool(np.any(L[i, :j] & L[j, :j]))
    return L


def found(S: NDArray, M: NDArray, G_series: NDArray, q: NDArray, Phi_series: NDArray,
          v: NDArray, a_s: NDArray, a: NDArray, below: NDArray, w0: NDArray,
          ws: NDArray) -> Structure:
    """The structure of a table's arrays (the layouts of search_layout.layout; S is
    (2n+1, n, K), its grid axis last; q, v, a_s: Q̃, V and Ã; a, w0: A and W₀; ws: the
    staircase whitening W̃_g, lower triangular)."""
    g = nonzero(G_series, 2)
    return _structure(np.any(S != 0.0, axis=2).T, nonzero(M, 2), g | g.T,
                      nonzero(q, 2), nonzero(Phi_series, 2), nonzero(v, 2).T,
                      nonzero(a_s, 2), nonzero(a, 2), nonzero(below, 2), nonzero(w0, 2),
                      np.tril(nonzero(ws, 2)))


def _structure(grid: NDArray, images: NDArray, g: NDArray, q: NDArray, phi: NDArray,
               v_columns: NDArray, a_s: NDArray, a: NDArray, below: NDArray,
               w0: NDArray, ws: NDArray) -> Structure:
    # grid: (n, 2n+1), row i listing the j of S[j, i, :]
    n = g.shape[0]
    L = cholesky_pattern(g)
    strictly_lower = np.tril(L, -1)
    masks = {GRID: grid, IMAGES: images, SYM: g, LOWER: strictly_lower,
             UPPER: strictly_lower.T, Q: q, PHI: phi, V: v_columns, A_S: a_s, A: a,
             BELOW: below, W0: w0, WS: ws, WS_T: ws.T}
    rows = np.stack([_lists(masks[p], 2 * n + 2) for p in sorted(masks)])
    cholesky = []
    for j in range(n):  # the dense factorisation's order: column j's diagonal, then below it
        for i in range(j, n):
            if L[i, j]:
                ks = np.flatnonzero(L[i, :j] & L[j, :j])
                cholesky.append(np.concatenate([[i, j, ks.size], ks,
                                                np.zeros(n - ks.size, dtype=np.int64)]))
    packed = np.stack(np.nonzero(np.tril(g)))
    return Structure(rows=rows, packed=packed.astype(np.int64),
                     cholesky=np.array(cholesky, dtype=np.int64).reshape(-1, n + 3))
