"""Exact time-dependent quantities of Σ: e^{Aτ}, the Gramian G(τ) (eqn G) and ∫₀^τ e^{As}c ds.

The zero-input response (eqn xbar) is x̄(τ) = e^{Aτ} x₀ + k(τ) with k(τ) = ∫₀^τ e^{As} c ds.

Method: a Taylor series at τ/2^s (short enough that every entry is dominated by its leading
term, so even the tiny entries of G(τ) at small τ, which scale as τ^{2e_i+1} by Lemma III.1,
keep full relative precision), then s doublings
    e^{A2t} = (e^{At})²,  k(2t) = k(t) + e^{At} k(t),  G(2t) = G(t) + e^{At} G(t) e^{Aᵀt}.
Van Loan's block exponential computes the same G(τ) but in absolute precision, which loses the
small eigenvalues at small τ; the tests use it (and solve_ivp) as the independent reference.

`TauTable` precomputes these on a grid of τ values together with Taylor coefficients around each
grid point, so that the quantities at any τ near a grid point cost only a short polynomial
evaluation shared by every pair that uses that grid point (the τ* search, `tau_star.py`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .batched import (
    equilibrated_cholesky,
    forward_substitute,
    matvec,
    rowdot,
    rows_matmul,
    stacked_matmul,
)
from .system import System

# Taylor at t with ||A|| t ≤ _THETA: terms shrink at least like (2θ)^p / p!.
_THETA = 0.25
_TAYLOR_TERMS = 18  # (0.5)^18 / 18! ≈ 6e-22: below double precision relative to the sum
_THETA_NILPOTENT = 4.0


@dataclass(frozen=True)
class Propagators:
    """e^{Aτ}, G(τ) and k(τ) = ∫₀^τ e^{As}c ds for each τ of a batch."""

    taus: NDArray  # (K,)
    Phi: NDArray  # (K, n, n)
    G: NDArray  # (K, n, n)
    k: NDArray  # (K, n)


def _coefficients(system: System, staircase: bool) -> tuple[NDArray, NDArray, NDArray]:
    """(A, BR⁻¹Bᵀ, c) in original or staircase coordinates (see System.staircase)."""
    if staircase:
        st = system.staircase
        return st.A, st.Q, st.c
    return system.A, system.Q, system.c


@lru_cache(maxsize=64)
def _taylor_at_zero(system: System, staircase: bool) -> tuple[NDArray, NDArray, NDArray]:
    """Coefficients at τ = 0: e^{At} = Σ t^p Φ_p, k(t) = Σ t^p k_p, G(t) = Σ t^p G_p."""
    A, Q, c = _coefficients(system, staircase)
    terms = _TAYLOR_TERMS
    n = A.shape[0]
    Phi_p = np.zeros((terms + 1, n, n))
    k_p = np.zeros((terms + 1, n))
    G_p = np.zeros((terms + 1, n, n))
    Phi_p[0] = np.eye(n)
    M = Q.copy()  # d^p G/dt^p at 0: M_1 = Q, M_{p+1} = A M_p + M_p Aᵀ
    Apc = c.copy()  # A^{p-1} c
    fact = 1.0
    Ap = np.eye(n)
    for p in range(1, terms + 1):
        fact *= p
        Ap = A @ Ap
        Phi_p[p] = Ap / fact
        k_p[p] = Apc / fact
        G_p[p] = M / fact
        Apc = A @ Apc
        M = A @ M + M @ A.T
    # A nilpotent system's series terminate: keep only the coefficients that are not all zero.
    used = 1 + max(int(np.flatnonzero(arr.reshape(terms + 1, -1).any(axis=1)).max(initial=0))
                   for arr in (Phi_p, k_p, G_p))
    return Phi_p[:used], k_p[:used], G_p[:used]


def propagators(system: System, taus: ArrayLike, *, staircase: bool = False) -> Propagators:
    """Exact e^{Aτ}, G(τ), k(τ) for every τ ≥ 0 in `taus`, batched.

    With `staircase=True` the results are in the staircase coordinates x̃ = Vᵀx, where G(τ)
    keeps full relative precision at any small τ; use that for anything that inverts G.
    """
    taus = np.atleast_1d(np.asarray(taus, dtype=float))
    if taus.size and not (taus.min() >= 0 and taus.max() < np.inf):  # NaN fails both
        raise ValueError("propagation times must be finite and non-negative")
    a = system.A_norm
    # For nilpotent A the series terminates (exact at any t); doublings then only serve to
    # keep the polynomial's terms of moderate size.
    theta = _THETA_NILPOTENT if system.is_nilpotent else _THETA
    if a > 0:
        s = np.ceil(np.log2(np.maximum(taus * a / theta, 1.0))).astype(int)
    else:
        s = np.zeros(taus.shape, dtype=int)
    t = taus / np.exp2(s)
    Phi_p, k_p, G_p = _taylor_at_zero(system, staircase)
    powers = np.vander(t, Phi_p.shape[0], increasing=True)
    n = Phi_p.shape[1]
    # row-wise products throughout: a τ's propagators must not depend on the rest of the batch
    Phi = rows_matmul(powers, Phi_p.reshape(-1, n * n)).reshape(-1, n, n)
    k = rows_matmul(powers, k_p)
    G = rows_matmul(powers, G_p.reshape(-1, n * n)).reshape(-1, n, n)
    for j in range(int(s.max(initial=0))):
        sel = np.nonzero(s > j)[0]
        P = Phi[sel]
        # G(2t) = G(t) + Φ G(t) Φᵀ
        G[sel] = G[sel] + stacked_matmul(stacked_matmul(P, G[sel]), P.transpose(0, 2, 1))
        k[sel] = k[sel] + matvec(P, k[sel])  # k(2t) = k(t) + Φ k(t)
        Phi[sel] = stacked_matmul(P, P)
    G = 0.5 * (G + G.transpose(0, 2, 1))
    return Propagators(taus=taus, Phi=Phi, G=G, k=k)


def free_motion_bound(system: System, M: NDArray, z: NDArray, h: float) -> NDArray:
    """Per row of z = A x + c: a bound on ‖M Σ_p δ^{p+1}/(p+1)! A^p z‖ over |δ| ≤ h.

    With M = W e^{Am} this bounds ‖W (x̄(m + δ) − x̄(m))‖, how far the zero-input response
    (eqn xbar) moves in a W-metric within h of time m: term by term (triangle inequality),
    and for a non-nilpotent A the terms beyond the last by the tail of the exponential series.
    """
    reach = np.zeros(z.shape[0])
    term = M.T.copy()  # (M A^p)ᵀ
    terms = system.n if system.is_nilpotent else max(12, system.n)
    fact = 1.0
    for p in range(terms + 1):
        fact *= p + 1
        v = rows_matmul(z, term)
        reach += h ** (p + 1) / fact * np.sqrt(rowdot(v, v))
        term = system.A.T @ term
    if not system.is_nilpotent:
        a = system.A_norm * h
        tail = a ** (terms + 1) * h * math.exp(a) / math.factorial(terms + 2)
        reach += tail * np.linalg.norm(M, 2) * np.sqrt(rowdot(z, z))
    return reach


def gramian(system: System, taus: ArrayLike) -> NDArray:
    """G(τ) (eqn G), shape (K, n, n)."""
    return propagators(system, taus).G


def state_transition(system: System, taus: ArrayLike) -> NDArray:
    """e^{Aτ}, shape (K, n, n)."""
    return propagators(system, taus).Phi


def zero_input_response(system: System, x0: ArrayLike, taus: ArrayLike) -> NDArray:
    """x̄(τ) = e^{Aτ}x₀ + ∫₀^τ e^{As}c ds (eqn xbar) for one x₀ (n,) and K times: (K, n)."""
    prop = propagators(system, taus)
    return prop.Phi @ np.asarray(x0, dtype=float) + prop.k


def whitening(G: NDArray) -> NDArray:
    """W with W G Wᵀ = I, so ‖e‖²_{G⁻¹} = ‖W e‖² (the L⁻¹ of Lemma III.2), for (K, n, n) or (n, n).

    Uses `equilibrated_cholesky`; a G that is not positive definite in floating point gives
    NaN rows.
    """
    G = np.asarray(G, dtype=float)
    if G.ndim == 2:
        return whitening(G[None])[0]
    s, L = equilibrated_cholesky(G)
    inv_s = np.zeros_like(G)
    idx = np.arange(G.shape[1])
    inv_s[:, idx, idx] = 1.0 / s
    return forward_substitute(L, inv_s)  # W = L⁻¹ S⁻¹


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


def build_tau_table(system: System, taus: ArrayLike, max_terms: int = 40) -> TauTable:
    """Precompute the grid quantities and their Taylor coefficients (see `TauTable`)."""
    taus = np.asarray(taus, dtype=float)
    prop = propagators(system, taus, staircase=True)
    V = system.staircase.V
    W_s = whitening(prop.G)
    W = W_s @ V.T  # x̃ = Vᵀx: fold the change of basis into the whitening
    M = W_s @ prop.Phi @ V.T
    b = np.einsum("kij,kj->ki", W_s, prop.k)
    A, Q, c = _coefficients(system, staircase=True)
    K, n = taus.size, system.n
    G_s = np.zeros((max_terms + 1, K, n, n))
    F_s = np.zeros((max_terms + 1, K, n, n))
    k_s = np.zeros((max_terms + 1, K, n))
    G_s[0], F_s[0], k_s[0] = prop.G, prop.Phi, prop.k
    G_s[1] = A @ prop.G + prop.G @ A.T + Q  # Lyapunov equation G' = AG + GAᵀ + BR⁻¹Bᵀ
    F_s[1] = A @ prop.Phi
    k_s[1] = prop.Phi @ c
    for p in range(1, max_terms):
        G_s[p + 1] = (A @ G_s[p] + G_s[p] @ A.T) / (p + 1)
        F_s[p + 1] = (A @ F_s[p]) / (p + 1)
        k_s[p + 1] = (k_s[p] @ A.T) / (p + 1)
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
    return TauTable(system=system, taus=taus, W=W, M=M, b=b,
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
