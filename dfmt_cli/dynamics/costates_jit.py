"""λ(0) of connections (trajectory.initial_costates), compiled: one connection at a time.

The same method as the numpy form, which stays its test oracle (tests/dynamics/test_kernels.py:
agreement to 1e-12 relative): e^{Ãτ}, G̃(τ) and k̃(τ) in staircase coordinates from their
Taylor series at τ/2^s and s doublings (propagation.propagators), d = G̃⁻¹(x̃₁ − x̄̃(τ)) by an
equilibrated Cholesky solve, and λ(0) = V e^{Ãᵀτ} d. The collision checker asks for a few dozen
connections at a time, hundreds of times per solve: in numpy each call costs ~25 small array
operations (~0.2 ms) whatever its size, here a few microseconds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import kernel


@kernel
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


@kernel
def initial_costates(x0: NDArray, x1: NDArray, tau: NDArray, V: NDArray, Phi_p: NDArray,
                     k_p: NDArray, G_p: NDArray, A_norm: float, theta: float,
                     out: NDArray) -> None:
    """out[k] = λ(0) of the connection x0[k] → x1[k] arriving at tau[k] (original
    coordinates; NaN where G̃(τ) is numerically singular).

    Phi_p, k_p, G_p: the staircase Taylor coefficients at zero (propagation._taylor_at_zero);
    A_norm and theta set the doublings as in propagation.propagators.
    """
    n = x0.shape[1]
    T = Phi_p.shape[0]
    Phi = np.empty((n, n))
    G = np.empty((n, n))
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
        for i in range(n):  # Taylor series at t, Horner in t
            for j in range(n):
                a = Phi_p[T - 1, i, j]
                g = G_p[T - 1, i, j]
                for p in range(T - 2, -1, -1):
                    a = a * t + Phi_p[p, i, j]
                    g = g * t + G_p[p, i, j]
                Phi[i, j] = a
                G[i, j] = g
            b = k_p[T - 1, i]
            for p in range(T - 2, -1, -1):
                b = b * t + k_p[p, i]
            k[i] = b
        for _ in range(doublings):
            # G(2t) = G(t) + Φ G(t) Φᵀ, k(2t) = k(t) + Φ k(t), Φ(2t) = Φ²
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
                    L[i, j] = G[i, j] + acc
            for i in range(n):
                acc = 0.0
                for m in range(n):
                    acc += Phi[i, m] * k[m]
                y[i] = k[i] + acc
            for i in range(n):
                k[i] = y[i]
                for j in range(n):
                    G[i, j] = L[i, j]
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
