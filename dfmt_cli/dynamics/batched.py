"""Batched array kernels whose result for one row never depends on the rest of the batch.

A pair's cost must be the same bits whether it is computed alone, among all pairs of a sample
set, or when a cache is built: the cached and uncached planners must make identical decisions.
BLAS matrix products are not: OpenBLAS picks kernels (and summation orders) by the shape of the
whole product, so a row's result changes with the number of rows and its position among them
(measured: most shapes differ). A product computed row by row — numpy's matmul over a stack of
1×k rows, or einsum's own loops for narrow outputs — accumulates every entry in the same order
whatever the batch, within 1–3× of BLAS for the thin products used here. Every per-pair product
goes through `rows_matmul`; tests/test_batched.py guards the property.
"""

from __future__ import annotations

import contextlib

import numpy as np
from numpy.typing import NDArray


def rows_matmul(X: NDArray, M: NDArray) -> NDArray:
    """X @ M for X of shape (P, k), with row i of the result depending only on X[i]."""
    if M.shape[1] >= 16:
        return np.matmul(X[:, None, :], M)[:, 0]
    return np.einsum("pk,kn->pn", X, M)


def rowdot(a: NDArray, b: NDArray) -> NDArray:
    """Σ_j a[..., j] b[..., j] with a fixed summation order per row."""
    return np.einsum("...j,...j->...", a, b)


def matvec(M: NDArray, x: NDArray) -> NDArray:
    """Stacked matrix–vector products M[i] @ x[i] for M (P, n, n) and x (P, n)."""
    return np.einsum("pij,pj->pi", M, x)


def forward_substitute(L: NDArray, b: NDArray) -> NDArray:
    """Solve L y = b for stacked lower-triangular L (P, n, n) and b (P, n) or (P, n, r)."""
    vec = b.ndim == 2
    y = np.array(b[:, :, None] if vec else b, dtype=float)
    for i in range(L.shape[1]):
        if i:
            y[:, i] -= np.einsum("pk,pkr->pr", L[:, i, :i], y[:, :i])
        y[:, i] /= L[:, i, i, None]
    return y[:, :, 0] if vec else y


def back_substitute(L: NDArray, b: NDArray) -> NDArray:
    """Solve Lᵀ y = b for stacked lower-triangular L (P, n, n) and b (P, n)."""
    y = np.array(b, dtype=float)
    n = L.shape[1]
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            y[:, i] -= np.einsum("pk,pk->p", L[:, i + 1:, i], y[:, i + 1:])
        y[:, i] /= L[:, i, i]
    return y


def stacked_matmul(X: NDArray, Y: NDArray) -> NDArray:
    """X[i] @ Y[i] for stacks (P, a, k) and (P, k, b), each product in its own fixed order."""
    return np.einsum("pak,pkb->pab", X, Y)


_EXPM_TERMS = 14  # ‖X‖ ≤ 1/4 after scaling: 4^-14 / 14! ≈ 4·10⁻²⁰, below rounding


def expm_small(M: NDArray) -> NDArray:
    """e^{M} for a stack of matrices (P, k, k): Taylor series plus squaring, batched.

    scipy.linalg.expm loops over a stack in Python; here the whole stack moves at once. Each
    matrix is scaled by its own power of two and gets the same number of terms, so its result
    does not depend on the rest of the stack (collision rollouts must give the same states
    whether an edge is checked alone or among others).
    """
    norm = np.abs(M).sum(axis=1).max(axis=1, initial=0.0)  # ‖M_i‖₁
    s = np.ceil(np.log2(np.maximum(norm / 0.25, 1.0))).astype(int)
    X = M / (2.0 ** s)[:, None, None]
    k = M.shape[1]
    eye = np.eye(k)
    E = np.broadcast_to(eye, M.shape).copy()
    for p in range(_EXPM_TERMS, 0, -1):  # Horner: I + X/1 (I + X/2 (I + …))
        E = eye + stacked_matmul(X, E) / p
    for it in range(int(s.max(initial=0))):
        square = s > it
        E[square] = stacked_matmul(E[square], E[square])
    return E


def equilibrated_cholesky(G: NDArray) -> tuple[NDArray, NDArray]:
    """(s, L) with G = S L Lᵀ S for stacked SPD G (P, n, n), S = diag(s), s = √diag(G).

    The diagonal scaling removes the conditioning of G(τ) that is only a matter of scale
    (Lemma III.1) before the factorisation. L is NaN for matrices that are not positive
    definite in floating point, so callers see NaN costs rather than an exception.
    """
    s = np.sqrt(np.einsum("pii->pi", G))
    with np.errstate(invalid="ignore", divide="ignore"):
        Gt = G / (s[:, :, None] * s[:, None, :])
    try:
        L = np.linalg.cholesky(Gt)
    except np.linalg.LinAlgError:
        L = np.full_like(Gt, np.nan)
        for i, Gi in enumerate(Gt):
            with contextlib.suppress(np.linalg.LinAlgError):  # stays NaN
                L[i] = np.linalg.cholesky(Gi)
    return s, L


def spd_solve(G: NDArray, b: NDArray) -> NDArray:
    """G⁻¹b for stacked SPD G (P, n, n) and b (P, n), equilibrated by the diagonal as in
    `equilibrated_cholesky` (one LAPACK solve per matrix: fastest for the small batches of
    the collision checker)."""
    s = np.sqrt(np.einsum("pii->pi", G))
    y = np.linalg.solve(G / (s[:, :, None] * s[:, None, :]), (b / s)[:, :, None])[:, :, 0]
    return y / s


def indexed_pairs(X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray
                  ) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    """A compiled τ* kernel's arguments for the pairs X0[i0[k]] → X1[i1[k]]: the states and
    indices as contiguous float and int64 arrays, and the outputs τ and c (uninitialised)."""
    i0 = np.ascontiguousarray(i0, dtype=np.int64)
    return (np.ascontiguousarray(X0, dtype=float), np.ascontiguousarray(X1, dtype=float), i0,
            np.ascontiguousarray(i1, dtype=np.int64), np.empty(i0.size), np.empty(i0.size))
