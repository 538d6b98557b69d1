"""The global τ* search of a Near search's pairs (global_search.global_tau_star_under),
compiled: global_search_jit's search, with the work each source and each target shares done
once.

A Near search's pairs come grouped by source, and its targets are the same few thousand
states in every block: each target's images W_k x₁ on the grid are computed once for the
whole search (global_search.near_target_images), each source's M_k x₀ + b_k, Taylor
coefficients of x̄ and reach below the grid once for its pairs; a pair then costs one
difference per grid entry and its basins' refinement (global_search_jit._basins, the same
code as the pair-by-pair search, so the same result: tests/dynamics/test_kernels.py).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, inlined, kernel
from .global_search_jit import (
    _basins,
    _bound_from_reach,
    _reach_below,
    _scratch,
    _top_is_a_basin,
)
from .sparsity import IMAGES


@inlined
def _near_grid_costs(target_images: NDArray, target: int, images: NDArray, taus: NDArray,
                     times: NDArray, U: NDArray, squares: NDArray, C: NDArray) -> None:
    """C[g] = c(τ_g) = τ_g + ‖u_g‖², u_g = W_g x₁ − (M_g x₀ + b_g) into U[:, g], from the
    target's and the source's images by component (`search_under`), inf where G(τ_g) is
    singular; then C[K], at the probe, where the grid's top is a basin (`_top_is_a_basin`).

    Each ‖u_g‖² is summed over the components in order, as a loop per τ_g would, but with the
    grid innermost, so the K sums advance together in vector instructions instead of each
    waiting on its own chain of n additions: the same bits. squares (K,) is their scratch.
    """
    n, K = U.shape
    for g in range(K):
        squares[g] = 0.0
    for i in range(n):
        for g in range(K):
            u = target_images[target, i, g] - images[i, g]
            U[i, g] = u
            squares[g] += u * u
    for g in range(K):
        cost = taus[g] + squares[g]
        # NaN rows of a numerically singular G(τ_g); a select, which vectorises
        C[g] = cost if cost < math.inf else math.inf
    if _top_is_a_basin(C, K):  # the probe (search_layout.with_probe): _basins reads it
        ww = 0.0
        for i in range(n):
            u = target_images[target, i, K] - images[i, K]
            ww += u * u
        C[K] = times[K] + ww


@kernel
def search_under(X0: NDArray, X1: NDArray, src: NDArray, dst: NDArray, r: float,
                 target_images: NDArray, M: NDArray, b: NDArray, taus: NDArray,
                 times: NDArray, G_packed: NDArray,
                 phi_packed: NDArray, k_packed: NDArray, Ws: NDArray, dG: NDArray,
                 hermite: NDArray, V: NDArray, As: NDArray, Qs: NDArray, cs: NDArray, A: NDArray,
                 c: NDArray, W0: NDArray, below: NDArray, below_tail: float, rows: NDArray,
                 packed: NDArray, cholesky: NDArray, floor: float, out_tau: NDArray,
                 out_cost: NDArray, out_lower: NDArray) -> None:
    """The global search for the pairs X0[src[k]] → X1[dst[k]] (grouped by source) of a Near
    search with threshold r = τ_max, as `search_pairs` does it, with each source's share of
    the work done once: its images M_k x₀ + b_k (target_images (targets, n, K+1) holds W_k x₁
    by component, the probe's last, so c(τ_k) = τ_k + ‖W_k x₁ − M_k x₀ − b_k‖²), its Taylor
    coefficients of x̄ at each grid point a basin needs (`_basins`) and its part of the bound
    below the grid.
    """
    n = X0.shape[1]
    K = taus.size
    # the scratch, then every pair in a kernel that counts no references (jit.borrowing, as
    # global_search_jit.search_pairs): C, the source's images M_k x₀ + b_k by component (the
    # probe's last), `_near_grid_costs`' sums, z, diff
    work = (np.empty(K + 1), np.empty((n, K + 1)), np.empty(K), np.empty(n), np.empty(n),
            *_scratch(G_packed, n))
    table = (taus, times, phi_packed, k_packed, Ws, dG, hermite, V, As, Qs, cs, A, c, W0, below,
             rows, packed, cholesky)
    _each_pair(X0, X1, src, dst, target_images, M, b, table, work, below_tail, floor,
               not np.isnan(W0).any(), out_tau, out_cost, out_lower)


@borrowing
def _each_pair(X0: NDArray, X1: NDArray, src: NDArray, dst: NDArray, target_images: NDArray,
               M: NDArray, b: NDArray, table: tuple, work: tuple, below_tail: float,
               floor: float, W0_ok: bool, out_tau: NDArray, out_cost: NDArray,
               out_lower: NDArray) -> None:
    """`search_under`'s loop over its pairs: table, its arrays; work, its scratch."""
    (taus, times, phi_packed, k_packed, Ws, dG, hermite, V, As, Qs, cs, A, c, W0, below, rows,
     packed, cholesky) = table
    (C, images, squares, z, diff, series, y_source, mats, flat, vec, terms, slopes, out, U,
     found) = work
    n = X0.shape[1]
    K = taus.size
    reach = 0.0
    current = -1
    for k in range(src.size):
        x0 = X0[src[k]]
        x1 = X1[dst[k]]
        if src[k] != current:  # a new source: its images and its reach below the grid
            current = src[k]
            for g in range(K + 1):
                for i in range(n):
                    acc = b[g, i]
                    for t in range(1, rows[IMAGES, i, 0] + 1):
                        j = rows[IMAGES, i, t]
                        acc += M[g, i, j] * x0[j]
                    images[i, g] = acc
            if W0_ok:
                reach = _reach_below(x0, A, c, below, below_tail, rows, z)
        _near_grid_costs(target_images, dst[k], images, taus, times, U, squares, C)
        _basins(C, U, taus, x0, x1, V, As, Qs, cs, phi_packed, k_packed, Ws, dG, hermite,
                rows, packed, cholesky, series, y_source, src[k], mats, flat, vec, terms,
                slopes, out, found)
        out_tau[k] = out[3]
        out_cost[k] = out[4]
        lower = False
        if taus[0] > floor:
            # lower_bound_below: G(τ) ≼ G(τ₀) below the grid
            bound = _bound_from_reach(x0, x1, W0, rows, diff, reach) if W0_ok else 0.0
            lower = bound < out[4]
        out_lower[k] = lower
