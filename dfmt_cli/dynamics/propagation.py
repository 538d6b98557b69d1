"""Exact time-dependent quantities of Σ: e^{Aτ}, the Gramian G(τ) (eqn G) and ∫₀^τ e^{As}c ds.

The zero-input response (eqn xbar) is x̄(τ) = e^{Aτ} x₀ + k(τ) with k(τ) = ∫₀^τ e^{As} c ds.

Method: a Taylor series at τ/2^s (short enough that every entry is dominated by its leading
term, so even the tiny entries of G(τ) at small τ, which scale as τ^{2e_i+1} by Lemma III.1,
keep full relative precision), then s doublings
    e^{A2t} = (e^{At})²,  k(2t) = k(t) + e^{At} k(t),  G(2t) = G(t) + e^{At} G(t) e^{Aᵀt}.
Van Loan's block exponential computes the same G(τ) but in absolute precision, which loses the
small eigenvalues at small τ; the tests use it (and solve_ivp) as the independent reference.

`tau_table.TauTable` precomputes these on a grid of τ values for the global τ* search.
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


def coefficients(system: System, staircase: bool) -> tuple[NDArray, NDArray, NDArray]:
    """(A, BR⁻¹Bᵀ, c) in original or staircase coordinates (see System.staircase)."""
    if staircase:
        st = system.staircase
        return st.A, st.Q, st.c
    return system.A, system.Q, system.c


@lru_cache(maxsize=64)
def _taylor_at_zero(system: System, staircase: bool) -> tuple[NDArray, NDArray, NDArray]:
    """Coefficients at τ = 0: e^{At} = Σ t^p Φ_p, k(t) = Σ t^p k_p, G(t) = Σ t^p G_p."""
    A, Q, c = coefficients(system, staircase)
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


def series_at_zero(system: System) -> tuple[NDArray, NDArray, NDArray, float]:
    """What `propagators` starts from, for compiled twins: the staircase Taylor coefficients
    (Φ_p, k_p, G_p) at τ = 0 and θ, the largest ‖A‖t a series step covers."""
    return (*_taylor_at_zero(system, True),
            _THETA_NILPOTENT if system.is_nilpotent else _THETA)


def propagators(system: System, taus: ArrayLike, *, staircase: bool = False) -> Propagators:
    """Exact e^{Aτ}, G(τ) (eqn G) and k(τ) = ∫₀^τ e^{As}c ds for every τ ≥ 0 in `taus`.

    Parameters
    ----------
    system : System
    taus : array_like
        K arrival times, finite and non-negative.
    staircase : bool
        Return them in the staircase coordinates x̃ = Vᵀx, where G(τ) keeps full relative
        precision at any small τ (Lemma III.1); use that for anything that inverts G.

    Returns
    -------
    Propagators
        ``Phi`` (K, n, n), ``G`` (K, n, n) and ``k`` (K, n).

    Examples
    --------
    >>> from dfmt_cli import presets, propagators
    >>> p = propagators(presets.double_integrator(1), [1.0])
    >>> p.Phi[0].tolist(), p.G[0].round(6).tolist()
    ([[1.0, 1.0], [0.0, 1.0]], [[0.333333, 0.5], [0.5, 1.0]])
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
    """The weighted controllability Gramian G(τ) = ∫₀^τ e^{A(τ−s)} B R⁻¹ Bᵀ e^{Aᵀ(τ−s)} ds
    (eqn G).

    Parameters
    ----------
    system : System
    taus : array_like
        K times τ ≥ 0.

    Returns
    -------
    ndarray, (K, n, n)

    Examples
    --------
    >>> from dfmt_cli import gramian, presets
    >>> gramian(presets.double_integrator(1), [2.0])[0].tolist()  # [[τ³/3, τ²/2], [τ²/2, τ]]
    [[2.6666666666666665, 2.0], [2.0, 2.0]]
    """
    return propagators(system, taus).G


def state_transition(system: System, taus: ArrayLike) -> NDArray:
    """The state transition matrix e^{Aτ}.

    Parameters
    ----------
    system : System
    taus : array_like
        K times τ ≥ 0.

    Returns
    -------
    ndarray, (K, n, n)

    Examples
    --------
    >>> from dfmt_cli import presets, state_transition
    >>> state_transition(presets.double_integrator(1), [0.5])[0].tolist()
    [[1.0, 0.5], [0.0, 1.0]]
    """
    return propagators(system, taus).Phi


def zero_input_response(system: System, x0: ArrayLike, taus: ArrayLike) -> NDArray:
    """The free motion x̄(τ) = e^{Aτ}x₀ + ∫₀^τ e^{As}c ds (eqn xbar): where x₀ drifts to with
    u = 0.

    Parameters
    ----------
    system : System
    x0 : array_like, (n,)
    taus : array_like
        K times τ ≥ 0.

    Returns
    -------
    ndarray, (K, n)

    Examples
    --------
    >>> from dfmt_cli import presets, zero_input_response
    >>> falling = presets.double_integrator(1, gravity=1.0)  # c = (0, −1)
    >>> zero_input_response(falling, [1.0, 0.0], [2.0]).tolist()
    [[-1.0, -2.0]]
    """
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
