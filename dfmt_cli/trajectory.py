"""Optimal controls and states along connections and chains of connections.

For a connection x₀ → x₁ of duration τ, with d = G(τ)⁻¹(x₁ − x̄(τ)):
    u(t) = R⁻¹Bᵀ e^{Aᵀ(τ−t)} d                   (eqn optu)
    x(t) = x̄(t) + G(t) e^{Aᵀ(τ−t)} d            (eqn exptraj)
Everything is computed in staircase coordinates (where G keeps full relative precision) and
mapped back. `rollout` steps the same trajectory with one exact transition matrix per edge, the
cheap way to sample many edges densely for collision checking.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .batched import expm_small, matvec, rows_matmul, spd_solve
from .propagation import Propagators, propagators
from .steering import Connections, steer
from .system import System


def costates(system: System, conns: Connections,
             prop: Propagators | None = None) -> NDArray:
    """d = G(τ)⁻¹(x₁ − x̄(τ)) per connection, in staircase coordinates: (P, n)."""
    V = system.staircase.V
    if prop is None:
        prop = propagators(system, conns.tau, staircase=True)
    x0s, x1s = rows_matmul(conns.x0, V), rows_matmul(conns.x1, V)
    e = x1s - matvec(prop.Phi, x0s) - prop.k
    return spd_solve(prop.G, e)


def sample_connections(system: System, conns: Connections,
                       fractions: ArrayLike) -> tuple[NDArray, NDArray]:
    """States (P, S, n) and controls (P, S, m) at t = f·τ for each fraction f ∈ [0, 1]."""
    f = np.asarray(fractions, dtype=float)
    P, S, n = len(conns), f.size, system.n
    st = system.staircase
    d = costates(system, conns)
    t = (conns.tau[:, None] * f[None, :]).reshape(-1)
    back = np.maximum(np.repeat(conns.tau, S) - t, 0.0)
    prop_t = propagators(system, t, staircase=True)
    prop_b = propagators(system, back, staircase=True)
    x0s = np.repeat(rows_matmul(conns.x0, st.V), S, axis=0)
    lam = np.einsum("kji,kj->ki", prop_b.Phi, np.repeat(d, S, axis=0))  # e^{Aᵀ(τ−t)} d
    xs = matvec(prop_t.Phi, x0s) + prop_t.k + matvec(prop_t.G, lam)  # eqn exptraj
    us = rows_matmul(lam, st.B @ system.R_inv)  # (R⁻¹Bᵀλ)ᵀ, eqn optu
    x = rows_matmul(xs, st.V.T).reshape(P, S, n)
    return x, us.reshape(P, S, system.m)


@lru_cache(maxsize=64)
def _hamiltonian(system: System) -> tuple[NDArray, int]:
    """H with z' = H z for z = (x, λ, 1): ẋ = Ax + BR⁻¹Bᵀλ + c, λ' = −Aᵀλ (original
    coordinates), and the smallest p with H^p = 0 exactly (0 when H is not nilpotent)."""
    n = system.n
    H = np.zeros((2 * n + 1, 2 * n + 1))
    H[:n, :n] = system.A
    H[:n, n:2 * n] = system.Q
    H[:n, 2 * n] = system.c
    H[n:2 * n, n:2 * n] = -system.A.T
    H.setflags(write=False)
    power = np.eye(2 * n + 1)
    for p in range(1, 2 * n + 3):
        power = power @ H
        if not power.any():
            return H, p
    return H, 0


def initial_costates(system: System, conns: Connections) -> NDArray:
    """z(0) = (x₀, λ(0), 1) per connection, λ(0) = e^{Aᵀτ} d: the start of `rollout`."""
    P = len(conns)
    prop = propagators(system, conns.tau, staircase=True)
    d = costates(system, conns, prop)
    lam0 = rows_matmul(np.einsum("kji,kj->ki", prop.Phi, d), system.staircase.V.T)
    return np.concatenate([conns.x0, lam0, np.ones((P, 1))], axis=1)


def rollout(system: System, conns: Connections, steps: int | NDArray,
            z0: NDArray | None = None) -> NDArray:
    """States at t = jτ/steps_e, j = 0 … S, for each connection e: (P, S + 1, n), S = max steps.

    z(t) = e^{Ht} z(0) for the Hamiltonian system of the connection. When H is nilpotent (A is)
    the exponential is a finite polynomial: z(t) = Σ_p t^p/p! H^p z(0), exact, evaluated at all
    steps at once. Otherwise one exact step matrix E = e^{HΔ} per connection (Δ = τ/steps_e)
    and its powers by doubling: z_{m+j} = E^m z_j for all j < m at once. Rows beyond a
    connection's own steps_e continue the motion past x₁ and are to be ignored by the caller.
    `z0` (from `initial_costates`) can be passed in when the same connections are rolled out
    again.
    """
    P, n = len(conns), system.n
    steps = np.broadcast_to(np.asarray(steps, dtype=int), (P,))
    S = int(steps.max(initial=0))
    if P == 0:
        return np.zeros((0, S + 1, n))
    z = initial_costates(system, conns) if z0 is None else z0
    H, index = _hamiltonian(system)
    dt = conns.tau / steps
    if index:
        terms = [z[:, :n]]
        v = z
        fact = 1.0
        for p in range(1, index):
            v = v @ H.T
            fact *= p
            terms.append(v[:, :n] / fact)
        t = dt[:, None] * np.arange(S + 1)[None, :]  # (P, S+1)
        states = terms[-1][:, None, :] * np.ones((1, S + 1, 1))
        for term in terms[-2::-1]:  # Horner in t
            states = states * t[:, :, None] + term[:, None, :]
        return states
    E = expm_small(H[None] * dt[:, None, None])
    Z = z[:, None, :]  # (P, m, 2n+1): states 0 … m−1
    while Z.shape[1] < S + 1:
        Z = np.concatenate([Z, np.matmul(Z, E.transpose(0, 2, 1))], axis=1)
        E = E @ E
    return Z[:, : S + 1, :n].copy()


@dataclass(frozen=True)
class Trajectory:
    """π*[x₀, …, x_K]: the concatenation of optimal connections between waypoints."""

    system: System
    waypoints: NDArray  # (K+1, n)
    taus: NDArray  # (K,)
    costs: NDArray  # (K,)

    @property
    def duration(self) -> float:
        return float(self.taus.sum())

    @property
    def cost(self) -> float:
        return float(self.costs.sum())

    @property
    def control_energy(self) -> float:
        return float((self.costs - self.taus).sum())

    @property
    def segment_starts(self) -> NDArray:
        return np.concatenate([[0.0], np.cumsum(self.taus)[:-1]]) if self.taus.size else np.zeros(0)

    def connections(self) -> Connections:
        return Connections(x0=self.waypoints[:-1], x1=self.waypoints[1:], tau=self.taus,
                           cost=self.costs)

    def at(self, t: ArrayLike) -> tuple[NDArray, NDArray]:
        """States (T, n) and controls (T, m) at global times t ∈ [0, duration].

        At a waypoint the control of the segment that starts there is reported (the control is
        piecewise continuous; it may jump at waypoints).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        K = self.taus.size
        if K == 0:
            return (np.repeat(self.waypoints[:1], t.size, axis=0),
                    np.zeros((t.size, self.system.m)))
        starts = self.segment_starts
        seg = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, K - 1)
        frac = np.clip((t - starts[seg]) / self.taus[seg], 0.0, 1.0)
        x = np.empty((t.size, self.system.n))
        u = np.empty((t.size, self.system.m))
        conns = self.connections()
        for k in np.unique(seg):
            sel = np.nonzero(seg == k)[0]
            one = Connections(x0=conns.x0[k:k + 1], x1=conns.x1[k:k + 1],
                              tau=conns.tau[k:k + 1], cost=conns.cost[k:k + 1])
            xs, us = sample_connections(self.system, one, frac[sel])
            x[sel], u[sel] = xs[0], us[0]
        return x, u

    def sample(self, max_step: float) -> tuple[NDArray, NDArray, NDArray]:
        """(t, x, u) with steps ≤ max_step that include every waypoint's time exactly."""
        times = [np.zeros(1)]
        for start, tau in zip(self.segment_starts, self.taus, strict=True):
            k = max(1, int(np.ceil(tau / max_step)))
            times.append(start + tau * np.arange(1, k + 1) / k)
        t = np.concatenate(times)
        x, u = self.at(t)
        return t, x, u


def chain(system: System, waypoints: ArrayLike, *, tau: float | None = None,
          tau_max: float | None = None) -> Trajectory:
    """π*[x₀, …, x_K] with optimal (τ*) or fixed-τ connections between consecutive waypoints."""
    wp = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if wp.shape[0] < 2:
        return Trajectory(system, wp, np.zeros(0), np.zeros(0))
    conns = steer(system, wp[:-1], wp[1:], tau=tau, tau_max=tau_max)
    return Trajectory(system, wp, conns.tau, conns.cost)
