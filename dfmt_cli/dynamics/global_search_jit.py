"""The global τ* search of global_search.py, compiled: one pair at a time.

The same method as the numpy form in global_search.py, which stays as its test oracle
(tests/dynamics/test_kernels.py): c(τ_k) on the table's grid, every grid basin refined by
safeguarded Newton on exact c, c′, c″ from the Taylor series around its grid point, the lowest
basin kept (ties to the shorter time), and a rigorous lower bound that says whether the range
below the grid must be searched too (the caller does that with the next table down). Grid
costs loop over the grid points innermost, so each pair's grid is evaluated with vector
instructions; each pair is computed on its own, so its result does not depend on the batch.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import kernel
from .refine_jit import refine


@kernel
def _grid_costs(z: NDArray, taus: NDArray, S: NDArray, wgrid: NDArray, C: NDArray) -> None:
    """C[g] = c(τ_g) = τ_g + ‖Σ_j z_j S[j, :, g]‖² (inf where G(τ_g) is singular)."""
    n, K = wgrid.shape
    wgrid[:] = 0.0
    for j in range(z.size):  # the grid innermost: vector instructions over τ_g
        zj = z[j]
        for i in range(n):
            for g in range(K):
                wgrid[i, g] += zj * S[j, i, g]
    for g in range(K):
        C[g] = taus[g]
    for i in range(n):
        for g in range(K):
            C[g] += wgrid[i, g] * wgrid[i, g]
    for g in range(K):
        if not (C[g] < math.inf):  # NaN rows of a numerically singular G(τ_g)
            C[g] = math.inf


@kernel
def _lower_bound_below(x0: NDArray, x1: NDArray, A: NDArray, c: NDArray, W0: NDArray,
                       below: NDArray, below_tail: float) -> float:
    """A lower bound of c(τ) over (0, τ₀] (global_search.lower_bound_below): G(τ) ≼ G(τ₀) and
    ‖W₀(x̄(τ) − x₀)‖ ≤ Σ_p h^{p+1}/(p+1)! ‖W₀A^p z‖ + tail, z = Ax₀ + c."""
    reach = _reach_below(x0, A, c, below, below_tail, np.empty(x0.size))
    return _bound_from_reach(x0, x1, W0, reach)


@kernel
def _bound_from_reach(x0: NDArray, x1: NDArray, W0: NDArray, reach: float) -> float:
    """The pair's part of `_lower_bound_below`: max(‖W₀(x₁ − x₀)‖ − reach, 0)²."""
    n = x0.size
    dd = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += W0[i, j] * (x1[j] - x0[j])
        dd += acc * acc
    gap = max(math.sqrt(dd) - reach, 0.0)
    return gap * gap


@kernel
def _basins(C: NDArray, taus: NDArray, x0: NDArray, x1: NDArray, V: NDArray, As: NDArray,
            Qs: NDArray, cs: NDArray, G_packed: NDArray, rows: NDArray, cols: NDArray,
            Phi_series: NDArray, k_series: NDArray, x0s: NDArray, x1s: NDArray, wv: NDArray,
            Ys: NDArray, y_source: NDArray, source: int, work: NDArray) -> tuple[float, float]:
    """Every local minimum of the grid costs C refined (global_search._search's basins): the
    lowest (τ, c), ties to the shorter time.

    G_packed (K, T+1, m): G̃'s series by grid point, lower triangles packed (refine_jit).
    Ys (K, T+1, n): the Taylor coefficients of x̄ around each grid point, valid where
    y_source equals `source` (the index of x0): pairs from one source share them.
    """
    n = x0.size
    K = taus.size
    T1 = G_packed.shape[1]
    for i in range(n):  # staircase coordinates x̃ = Vᵀx and w = Ãx̃₁ + c̃, for every basin
        a0 = 0.0
        a1 = 0.0
        for j in range(n):
            a0 += x0[j] * V[j, i]
            a1 += x1[j] * V[j, i]
        x0s[i] = a0
        x1s[i] = a1
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += x1s[j] * As[i, j]
        wv[i] = acc + cs[i]
    best_tau = math.nan
    best_cost = math.inf
    for a in range(K):
        ca = C[a]
        c_lo = C[a - 1] if a > 0 else math.inf
        c_hi = C[a + 1] if a < K - 1 else math.inf
        if not (c_lo >= ca and c_hi >= ca and ca < math.inf):
            continue
        Y = Ys[a]
        if y_source[a] != source:
            for p in range(T1):  # Y_p = Φ_p x̃₀ + k_p: the Taylor coefficients of x̄
                for i in range(n):
                    acc = 0.0
                    for j in range(n):
                        acc += x0s[j] * Phi_series[p, a, i, j]
                    Y[p, i] = acc + k_series[p, a, i]
            y_source[a] = source
        t_g, c_g = refine(taus, a, c_lo, ca, c_hi, G_packed[a], rows, cols, Y, x1s, wv, Qs,
                          work)
        if c_g < best_cost or (c_g == best_cost and t_g < best_tau):
            best_tau, best_cost = t_g, c_g
    return best_tau, best_cost


@kernel
def search_pairs(X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray, taus: NDArray,
                 S: NDArray, G_packed: NDArray, rows: NDArray, cols: NDArray,
                 Phi_series: NDArray, k_series: NDArray, V: NDArray, As: NDArray, Qs: NDArray,
                 cs: NDArray, A: NDArray, c: NDArray, W0: NDArray, below: NDArray,
                 below_tail: float, floor: float, out_tau: NDArray, out_cost: NDArray,
                 out_lower: NDArray) -> None:
    """One table level of the global search for the pairs X0[i0[k]] → X1[i1[k]].

    S (2n+1, n, K): the grid rows [W_kᵀ; −M_kᵀ; −b_k] (tau_table.TauTable) laid out so that
    c(τ_k) = τ_k + ‖Σ_j z_j S[j, :, k]‖² with z = (x₁, x₀, 1). G_packed, rows, cols (G̃'s
    series, `_basins`) and staircase V, Ã, Q̃, c̃ serve the refinement; A, c, W₀ (NaN when
    G(τ₀) is singular) and below = h^{p+1}/(p+1)! W₀A^p, below_tail (0 for nilpotent A) the
    bound below the grid. out_lower[k]: whether the range below τ₀ may hold a cheaper time, to
    be searched with the next table down.
    """
    n = X0.shape[1]
    K = taus.size
    T1 = G_packed.shape[1]
    wgrid = np.empty((n, K))
    C = np.empty(K)
    z = np.empty(2 * n + 1)
    x0s = np.empty(n)
    x1s = np.empty(n)
    wv = np.empty(n)
    Ys = np.empty((K, T1, n))
    y_source = np.full(K, -1, dtype=np.int64)
    work = np.empty((8 + 5 * n, n))
    W0_ok = not np.isnan(W0).any()
    for k in range(i0.size):
        x0 = X0[i0[k]]
        x1 = X1[i1[k]]
        for j in range(n):
            z[j] = x1[j]
            z[n + j] = x0[j]
        z[2 * n] = 1.0
        _grid_costs(z, taus, S, wgrid, C)
        best_tau, best_cost = _basins(C, taus, x0, x1, V, As, Qs, cs, G_packed, rows, cols,
                                      Phi_series, k_series, x0s, x1s, wv, Ys, y_source,
                                      i0[k], work)
        out_tau[k] = best_tau
        out_cost[k] = best_cost
        lower = False
        if taus[0] > floor:
            bound = (_lower_bound_below(x0, x1, A, c, W0, below, below_tail) if W0_ok
                     else 0.0)
            lower = bound < best_cost
        out_lower[k] = lower


@kernel
def _reach_below(x0: NDArray, A: NDArray, c: NDArray, below: NDArray, below_tail: float,
                 z: NDArray) -> float:
    """The source's part of `_lower_bound_below`: Σ_p h^{p+1}/(p+1)! ‖W₀A^p z‖ + tail·‖z‖,
    z = Ax₀ + c, which bounds ‖W₀(x̄(τ) − x₀)‖ over (0, τ₀]."""
    n = x0.size
    zz = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += x0[j] * A[i, j]
        z[i] = acc + c[i]
        zz += z[i] * z[i]
    reach = 0.0
    for p in range(below.shape[0]):
        vv = 0.0
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += below[p, i, j] * z[j]
            vv += acc * acc
        reach += math.sqrt(vv)
    return reach + below_tail * math.sqrt(zz)


@kernel
def search_under(X0: NDArray, X1: NDArray, src: NDArray, dst: NDArray, r: float,
                 target_images: NDArray, M: NDArray, b: NDArray, taus: NDArray,
                 G_packed: NDArray, rows: NDArray, cols: NDArray, Phi_series: NDArray,
                 k_series: NDArray, V: NDArray, As: NDArray, Qs: NDArray, cs: NDArray,
                 A: NDArray, c: NDArray, W0: NDArray, below: NDArray, below_tail: float,
                 floor: float, out_tau: NDArray, out_cost: NDArray, out_lower: NDArray) -> None:
    """The global search for the pairs X0[src[k]] → X1[dst[k]] (grouped by source) of a Near
    search with threshold r = τ_max, as `search_pairs` does it, with each source's share of
    the work done once: its images M_k x₀ + b_k (target_images (targets, K, n) holds W_k x₁,
    so c(τ_k) = τ_k + ‖W_k x₁ − M_k x₀ − b_k‖²), its Taylor coefficients of x̄ at each grid
    point a basin needs (`_basins`) and its part of the bound below the grid.
    """
    n = X0.shape[1]
    K = taus.size
    T1 = G_packed.shape[1]
    C = np.empty(K)
    x0s = np.empty(n)
    x1s = np.empty(n)
    wv = np.empty(n)
    Ys = np.empty((K, T1, n))
    y_source = np.full(K, -1, dtype=np.int64)
    work = np.empty((8 + 5 * n, n))
    images = np.empty((K, n))  # M_k x₀ + b_k
    z = np.empty(n)
    W0_ok = not np.isnan(W0).any()
    reach = 0.0
    current = -1
    for k in range(src.size):
        x0 = X0[src[k]]
        x1 = X1[dst[k]]
        if src[k] != current:  # a new source: its images and its reach below the grid
            current = src[k]
            for g in range(K):
                for i in range(n):
                    acc = b[g, i]
                    for j in range(n):
                        acc += M[g, i, j] * x0[j]
                    images[g, i] = acc
            if W0_ok:
                reach = _reach_below(x0, A, c, below, below_tail, z)
        for g in range(K):
            ww = 0.0
            for i in range(n):
                u = target_images[dst[k], g, i] - images[g, i]
                ww += u * u
            C[g] = taus[g] + ww
            if not (C[g] < math.inf):  # NaN rows of a numerically singular G(τ_g)
                C[g] = math.inf
        best_tau, best_cost = _basins(C, taus, x0, x1, V, As, Qs, cs, G_packed, rows, cols,
                                      Phi_series, k_series, x0s, x1s, wv, Ys, y_source,
                                      src[k], work)
        out_tau[k] = best_tau
        out_cost[k] = best_cost
        lower = False
        if taus[0] > floor:
            # lower_bound_below: G(τ) ≼ G(τ₀) below the grid
            bound = _bound_from_reach(x0, x1, W0, reach) if W0_ok else 0.0
            lower = bound < best_cost
        out_lower[k] = lower
