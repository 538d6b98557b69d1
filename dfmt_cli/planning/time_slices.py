"""The time slices of the optimal-τ* Near search (neighbours.py module docstring): slice
[a, b] of (0, r) has the metric W_b (‖W_b e‖ = ‖e‖_{G(b)⁻¹}) and sub-centres m along the
free motion; every neighbour whose τ* lies in the slice is within √(r − a) + ρ(x) of
W_b x̄_x(m) (ρ bounds the free motion over half a sub-interval, term by term). How the slices
are laid out changes only how much the search prunes, never the pairs it finds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..dynamics.propagation import propagators, whitening
from ..dynamics.system import System

SLACK = 1e-9  # inflation of every candidate radius against rounding at the boundary
_SLICES = 20
# measured on the maze, N = 6000, with the closed form at 0.12 µs a pair: ratios 1.15 and 1.25
# with two sub-centres, and 1.2 with one or three, take 3–8 % longer than 1.2 with two
_SLICE_RATIO = 1.2
_SUB_CENTRES = 2
# Where each exact cost is ~20× dearer (the general τ* search: ~3.5 µs a pair for 4 states,
# ~8 µs for 10, against the double integrator's closed form, then ~0.2 µs), tighter balls pay:
# ratio 1.1 with three sub-centres evaluates 0.6× the pairs for 1.7× the candidate search,
# 20–30 % less time in all (measured on cw_rendezvous, unstable_saddle, N = 2000, and a
# quadrotor, N = 1000; ratios 1.08 … 1.12 are within 5 % of each other).
_SEARCH_SLICE_RATIO = 1.1
_SEARCH_SUB_CENTRES = 3
_BOTTOM_HITS = 8  # candidates per source the first slice may add
_BOTTOM_HALVINGS = 40


def time_slices(r: float, count: int = _SLICES, ratio: float = _SLICE_RATIO) -> NDArray:
    """Boundaries 0 = b₀ < b₁ < … < b_J = r, geometric towards r."""
    inner = r * ratio ** -np.arange(count - 1, 0, -1, dtype=float)
    return np.concatenate([[0.0], inner, [r]])


@dataclass(frozen=True)
class _Slice:
    """One time slice [a, b] of (0, r): metric W_b and sub-centres along the free motion."""

    a: float
    b: float
    W: NDArray  # ‖W e‖ = ‖e‖_{G(b)⁻¹}, original coordinates
    WPhi: list[NDArray]  # W e^{A m_q} for each sub-centre time m_q
    Wk: list[NDArray]  # W k(m_q)
    half_width: float  # |τ − m_q| ≤ half_width within the sub-interval


def _searched(system: System) -> bool:
    """Whether the exact costs come from the general τ* search (not a closed form)."""
    return system.double_integrator_dim is None


def slice_ratio(system: System) -> float:
    """The slices' geometric ratio: G(b)/G(a) has eigenvalue ratios up to (b/a)^{2e+1}
    (Lemma III.1), so the ratio shrinks with the largest controllability exponent e to keep
    the metric as tight as the double integrator's (e = 1, ratio 1.2; 1.08 where the exact
    costs are searched)."""
    e = max(system.controllability_exponents)
    base = _SEARCH_SLICE_RATIO if _searched(system) else _SLICE_RATIO
    return base ** (3.0 / (2 * e + 1))


def slices(system: System, r: float, states: tuple[NDArray, NDArray] | None = None
            ) -> list[_Slice]:
    """The slices covering (0, r): the first is [0, b₁], the others geometric from b₁ to r
    (`slice_ratio`). b₁ is r·1.2^{-19} (the double integrator's span), or lower where that
    first, widest-metric slice would still hold many targets of each source (`_bottom`)."""
    ratio = slice_ratio(system)
    bottom = r * _SLICE_RATIO ** -(_SLICES - 1)
    if states is not None:
        bottom = _bottom(system, r, bottom, *states)
    count = max(_SLICES, math.ceil(math.log(r / bottom) / math.log(ratio)) + 1)
    return _slices_between(system, time_slices(r, count, ratio))


def _slices_between(system: System, b: NDArray) -> list[_Slice]:
    """The slices [b_j, b_{j+1}], their propagators in two batched calls; a slice whose
    G(b_{j+1}) is singular in floats is left out (no pair is that cheap: c → ∞)."""
    lo, hi = b[:-1], b[1:]
    V = system.staircase.V
    W = whitening(propagators(system, hi, staircase=True).G) @ V.T
    count = _SEARCH_SUB_CENTRES if _searched(system) else _SUB_CENTRES
    subs = lo[:, None] + (hi - lo)[:, None] * ((np.arange(count) + 0.5) / count)
    pm = propagators(system, subs.ravel(), staircase=True)
    n = system.n
    Phi = (V @ pm.Phi @ V.T).reshape(lo.size, count, n, n)
    k = (pm.k @ V.T).reshape(lo.size, count, n)
    return [_Slice(float(lo[j]), float(hi[j]), W[j], list(W[j] @ Phi[j]),
                   list(k[j] @ W[j].T), 0.5 * float(hi[j] - lo[j]) / count)
            for j in range(lo.size) if not np.isnan(W[j]).any()]


def _bottom(system: System, r: float, bottom: float, sources: NDArray,
            targets: NDArray) -> float:
    """Halve the first slice's top b₁ while [0, b₁] would give a sample of sources more than
    `_BOTTOM_HITS` candidates each: when the cheap connections are far shorter than r (a
    quadrotor paying for hover thrust every second), a first slice reaching up to r/32 holds
    every pair. Only how much the search prunes depends on this, never the pairs it finds."""
    from .kdtree import Forest
    from .neighbours_jit import by_sub_centre, candidates

    pick = np.unique(np.linspace(0, sources.shape[0] - 1, min(32, sources.shape[0]))
                     .round().astype(np.int64))
    sample = np.ascontiguousarray(sources[pick])
    for _ in range(_BOTTOM_HALVINGS):
        one = _slices_between(system, np.array([0.0, bottom]))
        if not one:
            break
        sl = one[0]
        first, WPhi, Wk, base, reach, tail, W = _arrays_of(system, r, [sl])
        WPhi, Wk, reach = by_sub_centre(WPhi, Wk, reach)
        forest = Forest.build((targets @ W[0].T)[None])
        src, _ = candidates(sample, np.arange(sample.shape[0]), 0, sample.shape[0],
                            np.ascontiguousarray(system.A),
                            np.ascontiguousarray(system.c), first, WPhi, Wk, base, reach,
                            tail, SLACK, forest.tpoints, forest.perm, forest.mid, forest.half,
                            forest.start, forest.end, forest.left, False)
        if src.size <= _BOTTOM_HITS * sample.shape[0]:
            break
        bottom /= 2.0
    return bottom


def slice_arrays(system: System, r: float, states: tuple[NDArray, NDArray] | None = None
                  ) -> tuple[NDArray, ...]:
    """The time slices as the compiled candidate search takes them, their sub-centres
    flattened: slice j's are first[j] … first[j+1]−1. Per sub-centre the centre maps WPhi,
    Wk, the free-motion bound's terms h^{p+1}/(p+1)!·W e^{Am} A^p (…, P, n, n) and remainder
    coefficient (propagation.free_motion_bound); per slice the base radius √(r − a) and the
    metric W (J, n, n)."""
    return _arrays_of(system, r, slices(system, r, states))


def _arrays_of(system: System, r: float, slices: list[_Slice]) -> tuple[NDArray, ...]:
    n = system.n
    terms = n if system.is_nilpotent else max(12, n)
    first = np.concatenate([[0], np.cumsum([len(sl.WPhi) for sl in slices])]).astype(np.int64)
    S = int(first[-1])
    WPhi = np.empty((S, n, n))
    Wk = np.empty((S, n))
    for j, sl in enumerate(slices):
        WPhi[first[j]:first[j + 1]], Wk[first[j]:first[j + 1]] = sl.WPhi, sl.Wk
    h = np.repeat([sl.half_width for sl in slices], np.diff(first))
    A_powers = np.array([np.linalg.matrix_power(system.A, q) for q in range(terms + 1)])
    # a nilpotent A's vanishing powers add exact zeros to every radius: the candidate search
    # skips them (the quadrotor's A⁴ = 0: 4 terms of 11, its candidate search 1.4× faster)
    p = np.arange(_last_nonzero(A_powers) + 1)
    A_powers = A_powers[p].reshape(-1, n, n)
    scale = h[:, None] ** (p + 1) / np.cumprod(p + 1.0)  # h^{p+1}/(p+1)!
    reach = scale[:, :, None, None] * np.matmul(WPhi[:, None], A_powers[None])
    tail = np.zeros(S)
    if not system.is_nilpotent:
        a = system.A_norm * h
        tail = (a ** (terms + 1) * h * np.exp(a) / math.factorial(terms + 2)
                * np.linalg.norm(WPhi, 2, axis=(1, 2)))
    base = np.array([math.sqrt(r - sl.a) for sl in slices])
    W = np.array([sl.W for sl in slices]).reshape(len(slices), n, n)
    return first, WPhi, Wk, base, reach, tail, W


def _last_nonzero(powers: NDArray) -> int:
    """The index of the last nonzero matrix of A⁰, A¹, … (A⁰ = I is never zero)."""
    return int(np.flatnonzero(np.any(powers != 0.0, axis=(1, 2)))[-1])
