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

from .batched import expm_small, matvec, rows_matmul, spd_solve, stacked_matmul
from .propagation import Propagators, propagators, series_at_zero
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
    """States x(t) (eqn exptraj) and controls u(t) (eqn optu) at t = f·τ of each connection.

    Parameters
    ----------
    system : System
    conns : Connections
        P connections (from `steer`).
    fractions : array_like
        S fractions f ∈ [0, 1] of each connection's arrival time.

    Returns
    -------
    x : ndarray, (P, S, n)
    u : ndarray, (P, S, m)

    Examples
    --------
    >>> from dfmt_cli import presets, sample_connections, steer
    >>> di = presets.double_integrator(1)
    >>> x, u = sample_connections(di, steer(di, [0, 0], [1, 0], tau=2.0), [0.0, 0.5, 1.0])
    >>> x[0].round(9).tolist(), u[0].round(9).tolist()  # bang-bang-like: u = 1.5 (1 − t)
    ([[0.0, 0.0], [0.5, 0.75], [1.0, 0.0]], [[1.5], [0.0], [-1.5]])
    """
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
def _hamiltonian(system: System) -> tuple[NDArray, NDArray | None]:
    """H with z' = H z for z = (x, λ, 1): ẋ = Ax + BR⁻¹Bᵀλ + c, λ' = −Aᵀλ (original
    coordinates), and when H is nilpotent (H^p = 0 exactly) the x-rows of its Taylor terms
    stacked, (p·n, 2n+1): x(t) = Σ_j t^j [H^j/j!]_x z(0)."""
    n = system.n
    H = np.zeros((2 * n + 1, 2 * n + 1))
    H[:n, :n] = system.A
    H[:n, n:2 * n] = system.Q
    H[:n, 2 * n] = system.c
    H[n:2 * n, n:2 * n] = -system.A.T
    H.setflags(write=False)
    power = np.eye(2 * n + 1)
    rows = [power[:n]]
    for p in range(1, 2 * n + 3):
        power = power @ H / p
        if not power.any():
            taylor = np.concatenate(rows)
            taylor.setflags(write=False)
            return H, taylor
        rows.append(power[:n])
    return H, None


def initial_costates(system: System, conns: Connections) -> NDArray:
    """λ(0) = e^{Aᵀτ} d per connection (P, n), original coordinates: with x₀ it fixes the whole
    connection (u(t) = R⁻¹Bᵀ e^{−Aᵀt} λ(0)), and it is where `rollout` starts."""
    prop = propagators(system, conns.tau, staircase=True)
    d = costates(system, conns, prop)
    return rows_matmul(np.einsum("kji,kj->ki", prop.Phi, d), system.staircase.V.T)


def initial_costates_compiled(system: System, conns: Connections) -> NDArray:
    """`initial_costates` by the compiled kernel of costates_jit (which it is tested against):
    for the collision checker's control verdicts and the solver's batches of a few edges (the
    lazy checks call the kernel from their own, collision_jit.check_graph_edges)."""
    from .costates_jit import initial_costates as kernel

    out = np.empty((len(conns), system.n))
    kernel(np.ascontiguousarray(conns.x0, dtype=float),
           np.ascontiguousarray(conns.x1, dtype=float),
           np.ascontiguousarray(conns.tau, dtype=float), *costate_arguments(system), out)
    return out


@lru_cache(maxsize=64)
def costate_arguments(system: System) -> tuple:
    """The costates kernel's arguments that depend on the system alone (once per system, not
    per batch of the collision checker's lazy checks)."""
    Phi_p, k_p, G_p, theta = series_at_zero(system)
    n = system.n
    # index loops over the nonzeros beat dense loops only for larger, sparser systems (the
    # quadrotor: 4.4 against 7.8 µs a connection; 4-state systems are slower with them)
    pattern = costate_pattern(system)
    return (np.ascontiguousarray(system.staircase.V), Phi_p, k_p, G_p, float(system.A_norm),
            float(theta), pattern, bool(n >= 8 and pattern[:, :, 0].sum() <= 2 * n * n))


@lru_cache(maxsize=64)
def costate_pattern(system: System) -> NDArray:
    """Where the compiled costates' e^{Ãt} and G̃(t) can be nonzero (4, n, n+1: the rows of
    Φ, the columns of Φ, the rows of G̃ and of Φ G̃, each a count then the columns): the
    Taylor coefficients' nonzeros, closed under the doublings (Φ ← Φ², G̃ ← G̃ + Φ G̃ Φᵀ).

    Outside it every entry the dense doublings compute is a sum of products with a zero
    factor, so skipping those products adds the same nonzero terms in the same order: the
    same bits (tests/dynamics/test_kernels.py, against the dense kernel's bits). The
    quadrotor's Φ has 23 of 100 such entries, G̃ 36."""
    Phi_p, _, G_p, _ = series_at_zero(system)
    phi, g = np.any(Phi_p != 0, axis=0), np.any(G_p != 0, axis=0)
    while True:
        phi_next = phi | ((phi.astype(int) @ phi) > 0)
        g_next = g | ((phi.astype(int) @ g @ phi.T) > 0)
        if np.array_equal(phi_next, phi) and np.array_equal(g_next, g):
            break
        phi, g = phi_next, g_next
    n = system.n
    out = np.zeros((4, n, n + 1), dtype=np.int64)
    for p, mask in enumerate((phi, phi.T, g, (phi.astype(int) @ g) > 0)):
        for i, row in enumerate(mask):
            cols = np.flatnonzero(row)
            out[p, i, 0] = cols.size
            out[p, i, 1:1 + cols.size] = cols
    out.setflags(write=False)
    return out


def rollout(system: System, conns: Connections, steps: int | NDArray,
            lam0: NDArray | None = None) -> NDArray:
    """States at t = jτ/steps_e, j = 0 … S, for each connection e: (P, S + 1, n), S = max steps.

    Parameters
    ----------
    system : System
    conns : Connections
    steps : int or array_like
        Steps per connection (one for all, or one each).
    lam0 : ndarray, optional
        λ(0) per connection, when `initial_costates` has computed it already.

    Returns
    -------
    ndarray, (P, S + 1, n)

    Examples
    --------
    >>> from dfmt_cli import presets, rollout, steer
    >>> di = presets.double_integrator(1)
    >>> rollout(di, steer(di, [0, 0], [1, 0], tau=2.0), 2)[0].round(9).tolist()
    [[0.0, 0.0], [0.5, 0.75], [1.0, 0.0]]

    Notes
    -----

    z(t) = e^{Ht} z(0) for the Hamiltonian system of the connection. When H is nilpotent (A is)
    the exponential is a finite polynomial: z(t) = Σ_p t^p/p! H^p z(0), exact, evaluated at all
    steps at once. Otherwise one exact step matrix E = e^{HΔ} per connection (Δ = τ/steps_e)
    and its powers by doubling: z_{m+j} = E^m z_j for all j < m at once. Rows beyond a
    connection's own steps_e repeat its final state, so whole rows can be tested at once.
    `lam0` (from `initial_costates`) can be passed in when it is known already.
    """
    P, n = len(conns), system.n
    steps = np.asarray(steps, dtype=int)
    steps = np.full(P, steps) if steps.ndim == 0 else steps
    S = int(steps.max(initial=0))
    if P == 0:
        return np.zeros((0, S + 1, n))
    lam0 = initial_costates(system, conns) if lam0 is None else lam0
    z = np.concatenate([conns.x0, lam0, np.ones((P, 1))], axis=1)  # z(0) = (x₀, λ(0), 1)
    H, taylor = _hamiltonian(system)
    dt = conns.tau / steps
    if taylor is not None:
        terms = rows_matmul(z, taylor.T).reshape(P, -1, n)  # x-coefficients of t^j
        # t = jτ/steps, held at τ beyond the connection's own steps
        t = np.minimum(dt[:, None] * np.arange(S + 1)[None, :], conns.tau[:, None])[:, :, None]
        states = np.empty((P, S + 1, n))
        states[:] = terms[:, -1:, :]
        for j in range(terms.shape[1] - 2, -1, -1):  # Horner in t
            states *= t
            states += terms[:, j:j + 1, :]
        return states
    E = expm_small(H[None] * dt[:, None, None])
    Z = z[:, None, :]  # (P, m, 2n+1): states 0 … m−1
    while Z.shape[1] < S + 1:  # the same doublings whatever S: rows do not depend on the batch
        Z = np.concatenate([Z, stacked_matmul(Z, E.transpose(0, 2, 1))], axis=1)
        E = stacked_matmul(E, E)
    states = Z[:, : S + 1, :n]
    if steps.min() < S:  # hold each connection's final state beyond its own steps
        beyond = np.arange(S + 1)[None, :, None] > steps[:, None, None]
        return np.where(beyond, states[np.arange(P), steps][:, None, :], states)
    return states.copy()


@dataclass(frozen=True)
class Trajectory:
    """π*[x₀, …, x_K]: the concatenation of optimal connections between waypoints.

    Parameters
    ----------
    system : System
    waypoints : ndarray, (K+1, n)
    taus : ndarray, (K,)
        Arrival time of each segment.
    costs : ndarray, (K,)
        c = τ + ∫ uᵀRu dt of each segment.

    Examples
    --------
    >>> from dfmt_cli import chain, presets
    >>> traj = chain(presets.double_integrator(1), [[0, 0], [1, 0]], tau=2.0)
    >>> traj.duration, round(traj.cost, 6)
    (2.0, 3.5)
    >>> t, x, u = traj.sample(0.5)
    >>> t.tolist()
    [0.0, 0.5, 1.0, 1.5, 2.0]
    """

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
            one = conns.subset(slice(k, k + 1))
            xs, us = sample_connections(self.system, one, frac[sel])
            x[sel], u[sel] = xs[0], us[0]
        return x, u

    def sample(self, max_step: float) -> tuple[NDArray, NDArray, NDArray]:
        """(t, x, u) with steps ≤ max_step that include every waypoint's time exactly."""
        times = [np.zeros(1)]
        ends = np.cumsum(self.taus)  # segment k + 1 starts at ends[k], to the bit
        for start, end, tau in zip(self.segment_starts, ends, self.taus, strict=True):
            k = max(1, int(np.ceil(tau / max_step)))
            times.append(np.append(start + tau * np.arange(1, k) / k, end))
        t = np.concatenate(times)
        x, u = self.at(t)
        return t, x, u


def chain(system: System, waypoints: ArrayLike, *, tau: float | None = None,
          tau_max: float | None = None) -> Trajectory:
    """π*[x₀, …, x_K] with optimal (τ*) or fixed-τ connections between consecutive waypoints.

    Parameters
    ----------
    system : System
    waypoints : array_like, (K+1, n)
    tau : float, optional
        A fixed arrival time for every segment; by default each segment's τ*.
    tau_max : float, optional
        Bound of the τ* search (required for systems other than the double integrator).

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> from dfmt_cli import chain, presets
    >>> traj = chain(presets.double_integrator(1), [[0, 0], [1, 1], [2, 0]])
    >>> traj.taus.size, traj.cost > traj.duration
    (2, True)
    """
    wp = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if wp.shape[0] < 2:
        return Trajectory(system, wp, np.zeros(0), np.zeros(0))
    conns = steer(system, wp[:-1], wp[1:], tau=tau, tau_max=tau_max)
    return Trajectory(system, wp, conns.tau, conns.cost)
