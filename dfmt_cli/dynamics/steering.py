"""The two-point boundary value problem of Section III-A, batched over pairs of states.

`fixed_time_cost` is c(τ) (eqn optc); `tau_star` is τ* = argmin c(τ) and c* = c(τ*), closed form
for the double integrator and a global search otherwise; `steer` returns the small record
`Connections` that the planners and the trajectory code pass around.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .batched import equilibrated_cholesky, forward_substitute, rowdot, rows_matmul
from .double_integrator import closed_form_tau_star
from .global_search import global_tau_star
from .propagation import propagators
from .system import System
from .tau_table import grid_rows


def _pairs(system: System, x0: ArrayLike, x1: ArrayLike) -> tuple[NDArray, NDArray]:
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    x1 = np.atleast_2d(np.asarray(x1, dtype=float))
    x0, x1 = np.broadcast_arrays(x0, x1)
    if x0.shape[-1] != system.n:
        raise ValueError(f"states must have {system.n} entries, got {x0.shape[-1]}")
    return np.ascontiguousarray(x0), np.ascontiguousarray(x1)


@dataclass(frozen=True)
class FixedTauMap:
    """For one arrival time τ: c(τ) = τ + ‖target(x₁) − source(x₀)‖² exactly (eqn optc).

    target(x₁) = W x₁ and source(x₀) = W (e^{Aτ} x₀ + k(τ)) with W G(τ) Wᵀ = I, so fixed-τ
    neighbour sets are Euclidean balls of radius √(r − τ) between these images.

    Parameters
    ----------
    tau : float
        The arrival time.
    W, M, b : ndarray
        W (n, n), M = W e^{Aτ} (n, n) and b = W k(τ) (n,); build them with `FixedTauMap.build`.

    Examples
    --------
    >>> from dfmt_cli import FixedTauMap, presets
    >>> m = FixedTauMap.build(presets.double_integrator(1), 2.0)
    >>> round(float(m.cost([[0.0, 0.0]], [[1.0, 0.0]])[0]), 6)
    3.5
    """

    tau: float
    W: NDArray  # (n, n), acting on original coordinates
    M: NDArray  # W e^{Aτ}
    b: NDArray  # W k(τ)

    @classmethod
    def build(cls, system: System, tau: float) -> FixedTauMap:
        fmap = cls.build_many(system, [tau])[0]
        if fmap is None:
            raise ValueError(f"G({tau:g}) is numerically singular: the arrival time is too short")
        return fmap

    @classmethod
    def build_many(cls, system: System, taus: ArrayLike) -> list[FixedTauMap | None]:
        """`build` at several arrival times from one batched call of the propagators (each map
        the same bits as built alone); None where G(τ) is numerically singular."""
        taus = np.atleast_1d(np.asarray(taus, dtype=float))
        if not np.all(taus > 0):
            raise ValueError(f"the arrival time must be positive, got {taus[~(taus > 0)][0]}")
        W, M, _, W_s, prop = grid_rows(system, taus)
        b = np.matmul(W_s, prop.k[..., None])[..., 0]  # each W_s k alone (not grid_rows' sum)
        return [None if np.isnan(W_s[j]).any() else cls(tau=float(t), W=W[j], M=M[j], b=b[j])
                for j, t in enumerate(taus)]

    def target(self, x1: NDArray) -> NDArray:
        return rows_matmul(x1, self.W.T)

    def source(self, x0: NDArray) -> NDArray:
        return rows_matmul(x0, self.M.T) + self.b

    def cost(self, x0: NDArray, x1: NDArray) -> NDArray:
        w = self.target(x1) - self.source(x0)
        return self.tau + rowdot(w, w)


def fixed_time_cost(system: System, x0: ArrayLike, x1: ArrayLike,
                    tau: float | ArrayLike) -> NDArray:
    """The fixed-time cost c(τ) = τ + ‖x₁ − x̄(τ)‖²_{G(τ)⁻¹} (eqn optc).

    Parameters
    ----------
    system : System
    x0, x1 : array_like, (n,) or (P, n)
    tau : float or array_like
        One arrival time, or one per pair; positive.

    Returns
    -------
    ndarray, (P,)

    Examples
    --------
    >>> from dfmt_cli import fixed_time_cost, presets
    >>> di = presets.double_integrator(1)
    >>> [round(float(c), 6) for c in fixed_time_cost(di, [[0, 0], [0, 0]], [[1, 0], [1, 0]],
    ...                                             [1.0, 2.0])]
    [13.0, 3.5]
    """
    x0, x1 = _pairs(system, x0, x1)
    if np.ndim(tau) == 0:
        return FixedTauMap.build(system, float(tau)).cost(x0, x1)
    taus = np.broadcast_to(np.asarray(tau, dtype=float), (x0.shape[0],))
    if np.any(~(taus > 0)):
        raise ValueError("arrival times must be positive")
    # One exact propagation per distinct τ, then per-pair solves in staircase coordinates.
    values, inverse = np.unique(taus, return_inverse=True)
    prop = propagators(system, values, staircase=True)
    V = system.staircase.V
    x0s, x1s = rows_matmul(x0, V), rows_matmul(x1, V)
    e = x1s - np.einsum("pij,pj->pi", prop.Phi[inverse], x0s) - prop.k[inverse]
    s, L = equilibrated_cholesky(prop.G[inverse])
    w = forward_substitute(L, e / s)
    return taus + rowdot(w, w)


def tau_star(system: System, x0: ArrayLike, x1: ArrayLike,
             tau_max: float | None = None) -> tuple[NDArray, NDArray]:
    """Optimal arrival time τ* = argmin c(τ) ∈ (0, τ_max] and cost c* = c(τ*) for each pair
    (Section III-A: c(τ) of eqn optc, minimised over τ).

    The double integrator (any c, any R) uses the closed-form stationarity quartic; every other
    system a global grid search refined by Newton's method (see `global_search`).

    Parameters
    ----------
    system : System
    x0, x1 : array_like, (n,) or (P, n)
        Start and end states (broadcast against each other).
    tau_max : float, optional
        Bounds the search; required for general systems (c* < r implies τ* < r, so planners
        pass r).

    Returns
    -------
    tau, cost : ndarray, (P,)

    Examples
    --------
    >>> import math
    >>> from dfmt_cli import presets, tau_star
    >>> tau, cost = tau_star(presets.double_integrator(1), [0.0, 0.0], [1.0, 1.0])
    >>> bool(abs(tau[0] - (math.sqrt(7) - 1)) < 1e-12)
    True
    """
    x0, x1 = _pairs(system, x0, x1)
    if system.double_integrator_dim is not None:
        return closed_form_tau_star(system, x0, x1,
                                    np.inf if tau_max is None else float(tau_max))
    if tau_max is None or not np.isfinite(tau_max) or tau_max <= 0:
        raise ValueError("tau_star needs a finite positive tau_max for a general system")
    return global_tau_star(system, x0, x1, float(tau_max))


@dataclass(frozen=True)
class Connections:
    """Optimal connections π*[x₀, x₁] for a batch of pairs: the steering record.

    Attributes
    ----------
    x0, x1 : ndarray, (P, n)
        Start and end states.
    tau : ndarray, (P,)
        Arrival times.
    cost : ndarray, (P,)
        c = τ + ∫ uᵀRu dt (eqn optc).

    Examples
    --------
    >>> from dfmt_cli import presets, steer
    >>> conns = steer(presets.double_integrator(1), [[0, 0], [0, 0]], [[1, 1], [1, 0]])
    >>> len(conns), bool((conns.energy > 0).all())
    (2, True)
    """

    x0: NDArray  # (P, n)
    x1: NDArray  # (P, n)
    tau: NDArray  # (P,) arrival times
    cost: NDArray  # (P,) c = τ + control energy

    @property
    def energy(self) -> NDArray:
        """∫ uᵀRu dt of each connection."""
        return self.cost - self.tau

    def __len__(self) -> int:
        return self.tau.shape[0]

    def subset(self, index: ArrayLike) -> Connections:
        """The connections at `index` (an index array, a mask or a slice)."""
        return Connections(self.x0[index], self.x1[index], self.tau[index], self.cost[index])


def steer(system: System, x0: ArrayLike, x1: ArrayLike, *, tau: float | ArrayLike | None = None,
          tau_max: float | None = None) -> Connections:
    """Connections x₀ → x₁ (the two-point boundary value problem of Section III-A): with
    arrival time `tau` if given, else optimal (τ*).

    Parameters
    ----------
    system : System
    x0, x1 : array_like, (n,) or (P, n)
    tau : float or array_like, optional
        Fixed arrival time(s); by default each pair's τ*.
    tau_max : float, optional
        Bound of the τ* search (required for systems other than the double integrator).

    Returns
    -------
    Connections

    Examples
    --------
    >>> from dfmt_cli import presets, steer
    >>> c = steer(presets.double_integrator(1), [0, 0], [1, 0], tau=2.0)
    >>> float(c.tau[0]), round(float(c.cost[0]), 6)  # τ + 12 Δx²/τ³ = 2 + 1.5
    (2.0, 3.5)
    """
    x0, x1 = _pairs(system, x0, x1)
    if tau is None:
        t, c = tau_star(system, x0, x1, tau_max)
    else:
        t = np.broadcast_to(np.asarray(tau, dtype=float), (x0.shape[0],)).copy()
        c = fixed_time_cost(system, x0, x1, t)
    return Connections(x0=x0, x1=x1, tau=t, cost=c)
