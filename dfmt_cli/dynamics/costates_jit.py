"""λ(0) of connections (trajectory.initial_costates), compiled: one connection at a time.

The same method as the numpy form, which stays its test oracle (tests/dynamics/test_kernels.py:
agreement to 1e-12 relative): e^{Ãτ}, G̃(τ) and k̃(τ) in staircase coordinates from their
Taylor series at τ/2^s and s doublings (propagation.propagators), d = G̃⁻¹(x̃₁ − x̄̃(τ)) by an
equilibrated Cholesky solve, and λ(0) = V e^{Ãᵀτ} d. The collision checker asks for a few dozen
connections at a time, hundreds of times per solve: in numpy each call costs ~25 small array
operations (~0.2 ms) whatever its size, here a few microseconds. For a larger, sparse system
the doublings visit only the entries that can be nonzero (trajectory.costate_pattern: the
same bits as visiting all, tests/dynamics/test_kernels.py): the quadrotor's connections
7.8 → 4.3 µs each.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, inlined, kernel


@borrowing
def _symmetrised_cholesky(G: NDArray, s: NDArray, L: NDArray) -> bool:
    """The equilibrated Cholesky factor ½(G + Gᵀ) = S L Lᵀ S, S = diag(√G_ii), into s and
    the lower triangle of L (batched.equilibrated_cholesky for one matrix; G's two triangles
    come from the doublings apart); False if it is not numerically positive definite."""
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
            acc = 0.5 * (G[i, j] + G[j, i]) / (s[i] * s[j])
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@inlined
def _horner(Phi_f: NDArray, G_f: NDArray, k_p: NDArray, t: float, acc: NDArray,
            kk: NDArray) -> None:
    """acc[0] = Σ_p t^p Φ_p and acc[1] = Σ_p t^p G_p (entries flattened), kk = Σ_p t^p k_p,
    each entry by Horner in t from the highest term, all entries a step at a time (acc and
    kk allocated by the caller, inlined there: then the compiler knows they alias nothing)."""
    T, nn = Phi_f.shape
    n = kk.size
    for i in range(nn):
        acc[0, i] = Phi_f[T - 1, i]
        acc[1, i] = G_f[T - 1, i]
    for i in range(n):
        kk[i] = k_p[T - 1, i]
    for p in range(T - 2, -1, -1):
        for i in range(nn):
            acc[0, i] = acc[0, i] * t + Phi_f[p, i]
            acc[1, i] = acc[1, i] * t + G_f[p, i]
        for i in range(n):
            kk[i] = kk[i] * t + k_p[p, i]


@inlined
def _product(X: NDArray, x_rows: NDArray, Y: NDArray, y_rows: NDArray, out: NDArray) -> None:
    """out = X Y, visiting only the products whose factors can be nonzero (x_rows[i]: row
    i's columns that can be nonzero, a count then the columns; y_rows likewise): each entry
    the same sum as Σ_m X[i, m] Y[m, j] from 0 in the order of m, less exact zeros (the same
    bits: costate_pattern). out allocated by the caller (inlined there)."""
    n = X.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        for v in range(1, x_rows[i, 0] + 1):
            m = x_rows[i, v]
            x = X[i, m]
            for u in range(1, y_rows[m, 0] + 1):
                j = y_rows[m, u]
                out[i, j] += x * Y[m, j]


@kernel
def initial_costates(x0: NDArray, x1: NDArray, tau: NDArray, V: NDArray, Phi_p: NDArray,
                     k_p: NDArray, G_p: NDArray, A_norm: float, theta: float,
                     pattern: NDArray, sparse: bool, out: NDArray) -> None:
    """out[k] = λ(0) of the connection x0[k] → x1[k] arriving at tau[k] (original
    coordinates; NaN where G̃(τ) is numerically singular).

    Phi_p, k_p, G_p: the staircase Taylor coefficients at zero (propagation._taylor_at_zero);
    A_norm and theta set the doublings as in propagation.propagators. pattern (4, n, n+1):
    the rows of Φ, the columns of Φ, the rows of G̃ and of Φ G̃ that can be nonzero at any
    doubling (trajectory.costate_pattern); sparse: whether the doublings visit only those
    (faster where they are few: the quadrotor's 23 and 36 of 100) or every entry, one sum
    after another (faster for small systems). Both give the same bits.
    """
    n = x0.shape[1]
    T = Phi_p.shape[0]
    # The series' entries advance together, innermost, in arrays of the kernel's own (each
    # entry's Horner chain the same operations in the same order: the same bits): vector
    # instructions instead of one chain of dependent additions after another (numba
    # vectorises no loop that writes an argument: it might alias)
    Phi_f = Phi_p.reshape(T, n * n)
    G_f = G_p.reshape(T, n * n)
    flat = np.empty((2, n * n))
    Phi = flat[0].reshape(n, n)
    G = flat[1].reshape(n, n)
    k = np.empty(n)
    tmp = np.empty((n, n))
    L = np.empty((n, n))
    s_ = np.empty(n)
    e = np.empty(n)
    y = np.empty(n)
    x0s = np.empty(n)
    x1s = np.empty(n)
    for q in range(tau.size):
        t = tau[q]
        doublings = 0
        if A_norm > 0.0:
            doublings = max(0, math.ceil(math.log2(max(t * A_norm / theta, 1.0))))
        t = t / 2.0 ** doublings
        _horner(Phi_f, G_f, k_p, t, flat, k)  # the Taylor series at t
        for _ in range(doublings):
            # G(2t) = G(t) + Φ G(t) Φᵀ, k(2t) = k(t) + Φ k(t), Φ(2t) = Φ²
            if sparse:
                _product(Phi, pattern[0], G, pattern[2], tmp)
                for i in range(n):  # L = (Φ G) Φᵀ: L[i, j] = Σ_m tmp[i, m] Φ[j, m]
                    for j in range(n):
                        L[i, j] = 0.0
                    for v in range(1, pattern[3, i, 0] + 1):
                        m = pattern[3, i, v]
                        x = tmp[i, m]
                        for u in range(1, pattern[1, m, 0] + 1):
                            j = pattern[1, m, u]
                            L[i, j] += x * Phi[j, m]
            else:  # every entry, one after another (faster for small n)
                for i in range(n):
                    for j in range(n):
                        acc = 0.0
                        for m in range(n):
                            acc += Phi[i, m] * G[m, j]
                        tmp[i, j] = acc
                for i in range(n):
                    for j in range(n):
                        acc = 0.0
                        for m in range(n):
                            acc += tmp[i, m] * Phi[j, m]
                        L[i, j] = acc
            for i in range(n):
                acc = 0.0
                for m in range(n):
                    acc += Phi[i, m] * k[m]
                y[i] = k[i] + acc
            for i in range(n):
                k[i] = y[i]
                for j in range(n):
                    G[i, j] += L[i, j]
            if sparse:
                _product(Phi, pattern[0], Phi, pattern[0], tmp)
            else:
                for i in range(n):
                    for j in range(n):
                        acc = 0.0
                        for m in range(n):
                            acc += Phi[i, m] * Phi[m, j]
                        tmp[i, j] = acc
            for i in range(n):
                for j in range(n):
                    Phi[i, j] = tmp[i, j]
        for i in range(n):  # staircase coordinates x̃ = Vᵀx
            a = 0.0
            b = 0.0
            for j in range(n):
                a += x0[q, j] * V[j, i]
                b += x1[q, j] * V[j, i]
            x0s[i] = a
            x1s[i] = b
        for i in range(n):  # e = x̃₁ − Φx̃₀ − k
            acc = 0.0
            for j in range(n):
                acc += Phi[i, j] * x0s[j]
            e[i] = x1s[i] - acc - k[i]
        # G = S L Lᵀ S with S = diag(√G_ii), G symmetrised (the doublings compute both halves)
        if not _symmetrised_cholesky(G, s_, L):
            for i in range(n):
                out[q, i] = math.nan
            continue
        for i in range(n):  # d = S⁻¹ L⁻ᵀ L⁻¹ S⁻¹ e
            acc = e[i] / s_[i]
            for m in range(i):
                acc -= L[i, m] * y[m]
            y[i] = acc / L[i, i]
        for i in range(n - 1, -1, -1):
            acc = y[i]
            for m in range(i + 1, n):
                acc -= L[m, i] * e[m]
            e[i] = acc / L[i, i]
        for i in range(n):
            e[i] /= s_[i]
        for i in range(n):  # λ(0) = V Φᵀ d
            acc = 0.0
            for m in range(n):
                acc += Phi[m, i] * e[m]
            y[i] = acc
        for i in range(n):
            acc = 0.0
            for m in range(n):
                acc += V[i, m] * y[m]
            out[q, i] = acc
