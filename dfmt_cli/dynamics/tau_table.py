"""The τ* search's precomputation: e^{Aτ}, G(τ), x̄(τ) on a grid of arrival times, with Taylor
coefficients around each grid point, so that the quantities at any τ near a grid point cost only
a short polynomial evaluation shared by every pair that uses that grid point (global_search.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .propagation import coefficients, propagators, whitening
from .system import System


@dataclass(frozen=True)
class TauTable:
    """Everything the τ* search needs on a grid of arrival times, shared by all pairs.

    For grid point k: W_k with W_k G(τ_k) W_kᵀ = I, M_k = W_k e^{Aτ_k} and b_k = W_k k(τ_k), all
    acting on original coordinates, so that c(τ_k) = τ_k + ‖W_k x₁ − M_k x₀ − b_k‖² (eqn optc).
    And Taylor coefficients in δ = τ − τ_k of G, e^{Aτ} and k, in staircase coordinates
    x̃ = Vᵀx, exact to rounding for |δ| up to the neighbouring grid points.
    """

    system: System
    taus: NDArray  # (K,) increasing
    W: NDArray  # (K, n, n); NaN where G(τ_k) is numerically singular
    W_staircase: NDArray  # (K, n, n): W_k V, lower triangular (G̃(τ_k)⁻¹ = W̃ᵀW̃)
    M: NDArray  # (K, n, n)
    b: NDArray  # (K, n)
    G_series: NDArray  # (T+1, K, n, n): G̃(τ_k + δ) = Σ_p δ^p G_series[p, k]
    Phi_series: NDArray  # (T+1, K, n, n)
    k_series: NDArray  # (T+1, K, n)

    @property
    def terms(self) -> int:
        return self.G_series.shape[0] - 1


def _series_terms(series: NDArray, reach: NDArray, scale: NDArray) -> int:
    """Smallest T such that every Taylor term beyond T is below 1e-17 of its entry's scale.

    series: (T_max+1, K, ...) coefficients; reach: (K,) largest |δ| served; scale: like series[0].
    """
    extra = (1,) * (series.ndim - 2)
    p = np.arange(series.shape[0]).reshape((-1, 1, *extra))
    with np.errstate(over="ignore", invalid="ignore"):
        magnitude = np.abs(series) * reach.reshape((1, -1, *extra)) ** p
    negligible = np.all(magnitude <= 1e-17 * scale[None], axis=tuple(range(1, series.ndim)))
    from_here_on = np.flip(np.cumprod(np.flip(negligible))).astype(bool)
    if not from_here_on.any():
        return series.shape[0] - 1
    return max(int(np.argmax(from_here_on)) - 1, 1)


def grid_rows(system: System, taus: ArrayLike) -> tuple:
    """W_k, M_k, b_k at the times taus (`TauTable`), the staircase whitening W̃_k, and the
    propagators they come from."""
    taus = np.asarray(taus, dtype=float)
    prop = propagators(system, taus, staircase=True)
    V = system.staircase.V
    W_s = whitening(prop.G)
    W = W_s @ V.T  # x̃ = Vᵀx: fold the change of basis into the whitening
    M = W_s @ prop.Phi @ V.T
    b = np.einsum("kij,kj->ki", W_s, prop.k)
    return W, M, b, W_s, prop


def probe_time(taus: NDArray) -> float:
    """The first trial time of a basin at the top of the grid (refine_jit.refine): halfway
    back to the grid point below, in the same floating-point steps."""
    tau_a = taus[-1]
    return float(tau_a + 0.5 * (taus[-2] - tau_a)) if taus.size > 1 else float(tau_a)


def build_tau_table(system: System, taus: ArrayLike, max_terms: int = 40) -> TauTable:
    """Precompute the grid quantities and their Taylor coefficients (see `TauTable`)."""
    taus = np.asarray(taus, dtype=float)
    W, M, b, W_s, prop = grid_rows(system, taus)
    A, Q, c = coefficients(system, staircase=True)
    K, n = taus.size, system.n
    G_s = np.zeros((max_terms + 1, K, n, n))
    F_s = np.zeros((max_terms + 1, K, n, n))
    k_s = np.zeros((max_terms + 1, K, n))
    G_s[0], F_s[0], k_s[0] = prop.G, prop.Phi, prop.k
    G_s[1] = A @ prop.G + prop.G @ A.T + Q  # Lyapunov equation G' = AG + GAᵀ + BR⁻¹Bᵀ
    F_s[1] = A @ prop.Phi
    k_s[1] = prop.Phi @ c
    last = max_terms
    for p in range(1, max_terms):
        if not (G_s[p].any() or F_s[p].any() or k_s[p].any()):
            # a nilpotent A's: every later term is A times these, exact zeros too, so the
            # series end here (one row of zeros kept: `_series_terms` finds the same T)
            last = p
            break
        G_s[p + 1] = (A @ G_s[p] + G_s[p] @ A.T) / (p + 1)
        F_s[p + 1] = (A @ F_s[p]) / (p + 1)
        k_s[p + 1] = (k_s[p] @ A.T) / (p + 1)
    G_s, F_s, k_s = G_s[:last + 1], F_s[:last + 1], k_s[:last + 1]
    # symmetric to the bit, as G is: the compiled search sums only the lower triangles
    # (refine_jit._evaluate); a no-op wherever the products above already are
    G_s = 0.5 * (G_s + G_s.swapaxes(-1, -2))
    # Reach: the largest |δ| a grid point serves (its bracket to both neighbours).
    gaps = np.diff(taus) if taus.size > 1 else np.array([taus[0]])
    reach = np.maximum(np.concatenate([gaps[:1], gaps]), np.concatenate([gaps, gaps[-1:]]))
    diag = np.sqrt(np.einsum("kii->ki", prop.G))
    G_scale = diag[:, :, None] * diag[:, None, :]
    F_scale = np.broadcast_to(np.abs(prop.Phi).max(axis=(1, 2))[:, None, None], prop.Phi.shape)
    k_mag = (np.abs(k_s[0]) + reach[:, None] * np.abs(k_s[1])).max(axis=1, keepdims=True)
    k_scale = np.broadcast_to(np.maximum(k_mag, 1e-300), prop.k.shape)
    T = max(_series_terms(G_s, reach, G_scale), _series_terms(F_s, reach, F_scale),
            _series_terms(k_s, reach, k_scale))
    return TauTable(system=system, taus=taus, W=W, W_staircase=W_s, M=M, b=b,
                    G_series=G_s[:T + 1].copy(), Phi_series=F_s[:T + 1].copy(),
                    k_series=k_s[:T + 1].copy())


def search_grid(system: System, tau_lo: float, tau_hi: float, ratio: float = 1.1,
                max_step_scale: float = 0.5) -> NDArray:
    """Grid over [tau_lo, tau_hi]: geometric with `ratio`, steps capped at scale/ρ(A).

    The cap keeps the grid finer than the system's own time scale (oscillation period, growth
    rate), so a basin of c(τ) cannot hide between two grid points because of the dynamics.
    """
    taus = [tau_lo]
    rho = system.spectral_radius
    cap = max_step_scale / rho if rho > 0 else math.inf
    while taus[-1] < tau_hi:
        step = min(taus[-1] * (ratio - 1.0), cap)
        taus.append(min(taus[-1] + step, tau_hi))
    return np.array(taus)


@lru_cache(maxsize=32)
def cached_tau_table(system: System, tau_lo: float, tau_hi: float) -> TauTable:
    """The search table for (system, [tau_lo, tau_hi]), built once per process."""
    return build_tau_table(system, search_grid(system, tau_lo, tau_hi))
