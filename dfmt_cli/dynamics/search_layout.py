"""The arrays the compiled τ* search (global_search_jit) takes for one table, built once per
system and range: the table's grid and series packed to their structural nonzeros
(sparsity.py), in the order the kernels visit them, so that what one pair reads is a few short
stretches of memory.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from . import sparsity
from .system import System
from .tau_table import cached_tau_table, grid_rows, probe_time


class Layout(NamedTuple):
    """`search_pairs`' parameters taus … cholesky, in its order (a tuple: `*layout` passes
    them; the names document them)."""

    taus: NDArray
    times: NDArray  # taus, then the top basin's trial time (`with_probe`)
    S: NDArray
    S_probe: NDArray  # S's column at the probe (its own array: S's rows stay K long)
    G_packed: NDArray
    phi_packed: NDArray
    k_packed: NDArray
    Ws: NDArray
    G_rate: NDArray  # G̃′(τ_g), the Hermite start's c″
    hermite: NDArray
    V: NDArray
    As: NDArray
    Qs: NDArray
    cs: NDArray
    A: NDArray
    c: NDArray
    W0: NDArray
    below: NDArray
    below_tail: float
    rows: NDArray
    packed: NDArray
    cholesky: NDArray


@lru_cache(maxsize=32)
def kernel_layout(system: System, tau_lo: float, tau_hi: float) -> Layout:
    """The arrays `search_pairs` takes for the table of [tau_lo, tau_hi] (its parameters
    taus … cholesky), packed to the structure `sparsity.found` finds."""
    return layout(system, tau_lo, tau_hi, found=True)


def layout(system: System, tau_lo: float, tau_hi: float, found: bool = True) -> Layout:
    """`kernel_layout`, built afresh; found=False packs to the dense structure instead
    (`sparsity.Structure.dense`: every product computed, the test that skipping changes no
    bit)."""
    table = cached_tau_table(system, tau_lo, tau_hi)
    n = table.W.shape[1]
    times, W, M, b = with_probe(system, tau_lo, tau_hi)
    S = np.concatenate([W.transpose(2, 1, 0), -M.transpose(2, 1, 0),
                        -b.T[None]])  # S[j, i, k]: (2n+1, n, K+1), the probe last
    st = system.staircase
    W0 = table.W[0]
    below, tail = _below_the_grid(system, W0, float(table.taus[0]))
    structure = (sparsity.found(S, M, table.G_series, st.Q, table.Phi_series, st.V,
                                st.A, system.A, below, W0, table.W_staircase) if found
                 else sparsity.Structure.dense(n))
    i, j = structure.entries(sparsity.GRID)
    S_packed = S[j, i]  # (nonzeros, K+1), row by row as _grid_costs visits them
    S_packed, S_probe = S_packed[:, :-1], S_packed[:, -1]
    rows, cols = structure.packed
    G_packed = table.G_series[:, :, rows, cols].transpose(1, 0, 2)  # (K, T+1, m)
    # Φ's and k's series by grid point with the terms innermost, Φ's nonzeros only, by row
    i, j = structure.entries(sparsity.PHI)
    phi_packed = table.Phi_series[:, :, i, j].transpose(1, 2, 0)  # (K, nonzeros, T+1)
    k_packed = table.k_series.transpose(1, 2, 0)  # (K, n, T+1)

    def floats(*arrays: NDArray) -> list[NDArray]:
        return [np.ascontiguousarray(a, dtype=float) for a in arrays]

    return Layout(*floats(table.taus, times, S_packed, S_probe, G_packed, phi_packed, k_packed,
                          table.W_staircase, table.G_series[1], hermite_inverses(table.taus),
                          st.V, st.A, st.Q,
                          st.c, system.A, system.c, W0, below), float(tail), structure.rows,
                  structure.packed, structure.cholesky)


@lru_cache(maxsize=32)
def with_probe(system: System, tau_lo: float, tau_hi: float) -> tuple:
    """The table's grid times, W, M and b (tau_table.TauTable) with one more entry, last: at
    the top basin's first trial time (tau_table.probe_time), so that the grid's product prices
    that trial point too (c there, exactly, without the series)."""
    table = cached_tau_table(system, tau_lo, tau_hi)
    t = probe_time(table.taus)
    W, M, b = grid_rows(system, [t])[:3]
    return tuple(np.ascontiguousarray(x) for x in (
        np.append(table.taus, t), np.concatenate([table.W, W]),
        np.concatenate([table.M, M]), np.concatenate([table.b, b])))


def hermite_inverses(taus: NDArray) -> NDArray:
    """For each interior grid point a, the inverse of the 4×4 system that fixes the Hermite
    start's coefficients of s³ … s⁶ (hermite_jit; s = δ / (τ_{a+1} − τ_a)) from the values
    and slopes at both neighbours; zeros at the two ends, which have no bracket on both
    sides."""
    K = taus.size
    out = np.zeros((K, 4, 4))
    p = np.arange(3, 7, dtype=float)
    for a in range(1, K - 1):
        h = taus[a + 1] - taus[a]
        sl = (taus[a - 1] - taus[a]) / h
        H = np.array([sl ** p, np.ones(4), p * sl ** (p - 1), p])
        out[a] = np.linalg.inv(H)
    return out


def _below_the_grid(system: System, W0: NDArray, h: float) -> tuple[NDArray, float]:
    """below = h^{p+1}/(p+1)! W₀A^p and the tail of that series (0 for nilpotent A):
    Σ_p ‖below_p z‖ + tail·‖z‖ bounds ‖W₀(x̄(τ) − x₀)‖ over (0, h], z = Ax₀ + c
    (global_search.lower_bound_below)."""
    n = system.n
    terms = n if system.is_nilpotent else max(12, n)
    below = np.empty((terms + 1, n, n))
    term = W0.copy()  # W₀ A^p
    fact = 1.0
    for p in range(terms + 1):
        fact *= p + 1
        below[p] = h ** (p + 1) / fact * term
        term = term @ system.A
    tail = 0.0
    if not system.is_nilpotent and not np.isnan(W0).any():
        a = system.A_norm * h
        tail = (a ** (terms + 1) * h * math.exp(a) / math.factorial(terms + 2)
                * np.linalg.norm(W0, 2))
    return below, tail


@lru_cache(maxsize=32)
def reach_scale(system: System, tau_lo: float, tau_hi: float) -> float:
    """β with Σ_{p≥1} h^{p+1}/(p+1)! ‖W₀A^p z‖ + tail·‖z‖ ≤ β‖z‖ (global_search_jit's
    `_below_may_be_cheaper`) on the table of [tau_lo, tau_hi]: Σ_{p≥1} of those terms' ‖·‖₂ and the
    tail, enlarged by 1e-9 so that it bounds the rounded sum too."""
    lay = kernel_layout(system, tau_lo, tau_hi)
    below, tail = lay.below, lay.below_tail
    if np.isnan(below).any():
        return math.inf
    return (float(np.linalg.norm(below[1:], 2, axis=(1, 2)).sum()) + tail) * (1.0 + 1e-9)
