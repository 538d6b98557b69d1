"""Optimal arrival time τ* = argmin_τ c(τ) (eqn optc) for any controllable Σ, batched.

c(τ) need not be unimodal (Webb & van den Berg), so the search is global: c(τ_k) on a grid
covering (0, τ_max] for all pairs at once (one matrix product per chunk of pairs, `TauTable`),
then, around each pair's best grid point, a safeguarded Newton iteration on exact values of
c, c' and c'' (golden-section steps whenever Newton would leave the bracket). Pairs whose best
grid point is the grid's smallest τ are searched again on a grid one range lower.

    c'(τ)  = 1 − 2 (A x₁ + c)ᵀ d − dᵀ B R⁻¹ Bᵀ d,          d = G(τ)⁻¹ (x₁ − x̄(τ))
    c''(τ) = −2 d'ᵀ (A x₁ + c + B R⁻¹ Bᵀ d),               d' = G⁻¹ (−x̄'(τ) − G'(τ) d)
(the first is Webb & van den Berg's; the second follows by differentiating it once more.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..threads import map_blocks, pair_blocks
from .batched import (
    back_substitute,
    equilibrated_cholesky,
    forward_substitute,
    indexed_pairs,
    matvec,
    rowdot,
    rows_matmul,
)
from .propagation import free_motion_bound
from .search_layout import kernel_layout, reach_scale, with_probe
from .system import System
from .tau_table import TauTable, cached_tau_table

_RANGE = 1e-2  # each search table spans [τ_hi · _RANGE, τ_hi]; lower ranges only when needed
# A Near search's table spans four decades: its grid costs are cheap there (the pairs' images
# are computed once per source and target), and a τ* far below r (a quadrotor pays for its
# hover thrust every second) then needs no second table.
_NEAR_RANGE = 1e-4
_SMALLEST = 1e-12  # relative to τ_max: below this a pair's τ* is reported as the grid's floor
_CHUNK_FLOATS = 250_000
_PAIR_BLOCK = 32_768  # working-set size of one grid-evaluation chunk
_GOLDEN = 0.3819660112501051
_MAX_ITER = 100
_STEP_TOL = 1e-5
_DECREASE_TOL = 1e-8  # of c: what Newton's last step may still predict


def grid_costs(table: TauTable, x0: NDArray, x1: NDArray) -> NDArray:
    """c(τ_k) for every pair and grid point: (P, K), +inf where G(τ_k) is singular in floats."""
    K, n = table.W.shape[:2]
    # One product [x₁, x₀, 1] @ [W_kᵀ; −M_kᵀ; −b_k] gives W_k x₁ − M_k x₀ − b_k for all k.
    stacked = np.concatenate([table.W.transpose(2, 0, 1).reshape(n, K * n),
                              -table.M.transpose(2, 0, 1).reshape(n, K * n),
                              -table.b.reshape(1, K * n)])
    P = x0.shape[0]
    out = np.empty((P, K))
    chunk = max(2, _CHUNK_FLOATS // (K * n))
    ones = np.ones((min(chunk, P), 1))
    for start in range(0, P, chunk):
        sl = slice(start, min(start + chunk, P))
        rows = np.concatenate([x1[sl], x0[sl], ones[: sl.stop - sl.start]], axis=1)
        w = rows_matmul(rows, stacked).reshape(-1, K, n)
        out[sl] = table.taus + np.einsum("pkj,pkj->pk", w, w)
    out[np.isnan(out)] = np.inf
    return out


class _Anchor:
    """Exact c, c', c'' at τ = τ_a + δ for the pairs refined around grid point a."""

    def __init__(self, table: TauTable, a: int, x0s: NDArray, x1s: NDArray):
        st = table.system.staircase
        n = table.system.n
        T = table.terms
        self.tau_a = table.taus[a]
        self.A, self.Q = st.A, st.Q
        self.G_p = table.G_series[:, a].reshape(T + 1, n * n)  # (T+1, n²)
        self.powers = np.arange(T + 1)
        F = table.Phi_series[:, a]  # (T+1, n, n)
        # Y_p = Φ_p x̃₀ + k_p: the Taylor coefficients of x̄(τ_a + δ), per pair.
        Y = rows_matmul(x0s, F.transpose(2, 0, 1).reshape(n, (T + 1) * n))
        self.Y = Y.reshape(-1, T + 1, n) + table.k_series[:, a][None]
        self.x1 = x1s
        self.w = rows_matmul(x1s, st.A.T) + st.c  # A x₁ + c, constant in τ

    def evaluate(self, idx: NDArray, delta: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        n = self.A.shape[0]
        g = delta.size
        pw = np.zeros((g, 2, self.powers.size))
        pw[:, 0] = np.vander(delta, self.powers.size, increasing=True)  # δ^p
        pw[:, 1, 1:] = pw[:, 0, :-1] * self.powers[1:]  # p δ^{p−1}
        both = rows_matmul(pw.reshape(2 * g, -1), self.G_p).reshape(g, 2, n, n)
        G, dG = both[:, 0], both[:, 1]
        xb = np.matmul(pw, self.Y[idx])
        xbar, dxbar = xb[:, 0], xb[:, 1]
        e = self.x1[idx] - xbar
        w = self.w[idx]
        s, L = equilibrated_cholesky(G)  # G = S L Lᵀ S
        e_hat = forward_substitute(L, e / s)  # ‖ê‖² = eᵀG⁻¹e
        d = back_substitute(L, e_hat) / s  # G⁻¹e
        Qd = rows_matmul(d, self.Q.T)
        cost = self.tau_a + delta + rowdot(e_hat, e_hat)  # eqn optc
        dcost = 1.0 - 2.0 * rowdot(w, d) - rowdot(d, Qd)
        # c'' = −2 d'ᵀ(w + Qd) with d' = G⁻¹r, r = −x̄' − G'd, i.e. −2 (L⁻¹S⁻¹r)·(L⁻¹S⁻¹(w+Qd)).
        r = -dxbar - matvec(dG, d)
        hat = forward_substitute(L, np.stack([r / s, (w + Qd) / s], axis=2))
        ddcost = -2.0 * rowdot(hat[:, :, 0], hat[:, :, 1])
        return cost, dcost, ddcost


def _parabola_vertex(t: tuple[float, float, float], c: NDArray) -> NDArray:
    """Vertex of the parabola through (t_j, c[:, j]), j = 0, 1, 2 (NaN where degenerate)."""
    t1, t2, t3 = t
    c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):  # inf − inf beside a singular G(τ)
        num = (t2 - t1) ** 2 * (c2 - c3) - (t2 - t3) ** 2 * (c2 - c1)
        den = (t2 - t1) * (c2 - c3) - (t2 - t3) * (c2 - c1)
        return t2 - 0.5 * num / den


def _refine(table: TauTable, a: int, x0s: NDArray, x1s: NDArray,
            grid: NDArray) -> tuple[NDArray, NDArray]:
    """Minimise c over the grid bracket [τ_{a−1}, τ_{a+1}] for each pair.

    grid holds each pair's c(τ_{a−1}), c(τ_a), c(τ_{a+1}) (inf beyond the grid's ends), so
    τ_a with c(τ_a) ≤ both ends is a valid starting bracket. The first trial point is the
    vertex of the parabola through the three grid values.
    """
    anchor = _Anchor(table, a, x0s, x1s)
    taus = table.taus
    K = taus.size
    tau_a = taus[a]
    g = x0s.shape[0]
    # Work in δ = τ − τ_a.
    t_lo = taus[max(a - 1, 0)] - tau_a
    t_hi = taus[min(a + 1, K - 1)] - tau_a
    lo = np.full(g, t_lo)
    hi = np.full(g, t_hi)
    out_tau = np.full(g, tau_a)
    out_cost = grid[:, 1].copy()
    if 0 < a < K - 1:
        t0 = _parabola_vertex((t_lo, 0.0, t_hi), grid)
        t0 = np.where((t0 > t_lo) & (t0 < t_hi), t0, 0.5 * t_lo)
    else:
        t0 = np.full(g, 0.5 * (t_hi if a == 0 else t_lo))
    idx = np.arange(g)
    c0, p1, p2 = anchor.evaluate(idx, t0)
    better = c0 < grid[:, 1]
    left = t0 < 0.0
    hi = np.where(better & left, 0.0, np.where(~better & ~left, t0, hi))
    lo = np.where(better & ~left, 0.0, np.where(~better & left, t0, lo))
    b = np.where(better, t0, 0.0)
    cb = np.where(better, c0, grid[:, 1])
    d1, d2 = p1, p2
    if (~better).any():  # the grid point stays best: its derivatives are needed too
        back = np.nonzero(~better)[0]
        _, d1[back], d2[back] = anchor.evaluate(back, np.zeros(back.size))
    # At the top of the range with c still falling, τ_max itself is the constrained minimum.
    active = ~((a == K - 1) & (b == 0.0) & (d1 <= 0.0))
    out_tau[~active] = tau_a
    idx = idx[active]
    b, cb, d1, d2, lo, hi = (arr[active] for arr in (b, cb, d1, d2, lo, hi))
    for _ in range(_MAX_ITER):
        if idx.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            t = b - d1 / d2
        newton = (d2 > 0) & (t > lo) & (t < hi)
        right = (hi - b) > (b - lo)
        golden = np.where(right, b + _GOLDEN * (hi - b), b - _GOLDEN * (b - lo))
        t = np.where(newton, t, golden)
        step = np.abs(t - b)
        scale = tau_a + np.abs(b)
        small = 0.5 * d1 * d1 <= _DECREASE_TOL * cb * d2  # the decrease Newton predicts
        ct, t1, t2 = anchor.evaluate(idx, t)
        better = ct < cb
        left = t < b
        # Keep a valid bracket: lo, hi with c(lo), c(hi) ≥ c(b).
        hi = np.where(better & left, b, np.where(~better & ~left, t, hi))
        lo = np.where(better & ~left, b, np.where(~better & left, t, lo))
        b = np.where(better, t, b)
        cb = np.where(better, ct, cb)
        d1 = np.where(better, t1, d1)
        d2 = np.where(better, t2, d2)
        # Newton converges quadratically: after a step of relative size s the error in τ is
        # O(s²), so s ≤ 1e-5 leaves c within ~1e-20 (relative) of its minimum, where the
        # decrease the step predicts is small against c too (a basin far sharper than the
        # step, c falling from 10¹⁵ to 10⁻⁹ within 10⁻¹¹ s, is not converged after it).
        done = (newton & (step <= _STEP_TOL * scale) & small) | (hi - lo <= 1e-13 * scale)
        if done.any():
            out_tau[idx[done]] = tau_a + b[done]
            out_cost[idx[done]] = cb[done]
            keep = ~done
            idx, b, cb, d1, d2, lo, hi = (arr[keep] for arr in (idx, b, cb, d1, d2, lo, hi))
    out_tau[idx] = tau_a + b
    out_cost[idx] = cb
    return out_tau, out_cost


def lower_bound_below(table: TauTable, x0: NDArray, x1: NDArray) -> NDArray:
    """A lower bound of c(τ) over τ ∈ (0, τ₀], τ₀ the table's smallest grid time, per pair.

    For τ ≤ τ₀, G(τ) ≼ G(τ₀), so c(τ) > ‖W₀(x₁ − x̄(τ))‖², and ‖W₀(x̄(τ) − x₀)‖ is bounded by
    `free_motion_bound`.
    """
    system = table.system
    tau0 = table.taus[0]
    W0 = table.W[0]
    if np.isnan(W0).any():
        return np.zeros(x0.shape[0])
    z = rows_matmul(x0, system.A.T) + system.c
    reach = free_motion_bound(system, W0, z, tau0)  # x̄(τ) − x₀ for 0 ≤ τ ≤ τ₀
    d = rows_matmul(x1 - x0, W0.T)
    gap = np.maximum(np.sqrt(rowdot(d, d)) - reach, 0.0)
    return gap * gap


def global_tau_star(system: System, x0: NDArray, x1: NDArray,
                    tau_max: float) -> tuple[NDArray, NDArray]:
    """Global minimiser τ* ∈ (0, τ_max] of c(τ) and c* = c(τ*), per pair x0[k] → x1[k] (the
    compiled kernel of global_search_jit; `global_tau_star_numpy` is its oracle)."""
    index = np.arange(x0.shape[0])
    return global_tau_star_indexed(system, x0, x1, index, index, tau_max)


def global_tau_star_indexed(system: System, X0: NDArray, X1: NDArray, i0: NDArray,
                            i1: NDArray, tau_max: float) -> tuple[NDArray, NDArray]:
    """τ* and c* for the pairs X0[i0[k]] → X1[i1[k]], without gathering the pairs' states."""
    X0, X1, i0, i1, tau, cost = indexed_pairs(X0, X1, i0, i1)

    def block(sl: slice) -> None:  # each pair on its own: blocks may run on any thread
        tau[sl], cost[sl] = _compiled_level(system, X0, X1, i0[sl], i1[sl], tau_max,
                                            tau_max * _SMALLEST)

    map_blocks(block, pair_blocks(i0.size))
    return tau, cost


def _compiled_level(system: System, X0: NDArray, X1: NDArray, i0: NDArray, i1: NDArray,
                    tau_hi: float, floor: float) -> tuple[NDArray, NDArray]:
    """One table's search for the pairs, then the table below for those that need it."""
    from .global_search_jit import search_pairs

    P = i0.size
    tau, cost, lower = np.empty(P), np.empty(P), np.zeros(P, dtype=np.bool_)
    if P == 0:
        return tau, cost
    layout = kernel_layout(system, tau_hi * _RANGE, tau_hi)
    search_pairs(X0, X1, i0, i1, *layout, reach_scale(system, tau_hi * _RANGE, tau_hi), floor,
                 tau, cost, lower)
    sub = np.flatnonzero(lower)
    if sub.size:
        t_sub, c_sub = _compiled_level(system, X0, X1, i0[sub], i1[sub], layout.taus[1], floor)
        won = c_sub < cost[sub]
        tau[sub[won]] = t_sub[won]
        cost[sub[won]] = c_sub[won]
    return tau, cost


def near_target_images(system: System, X1: NDArray, r: float) -> NDArray:
    """W_k x₁ by component (targets, n, K+1) on the grid of a Near search with threshold r
    and at its probe (search_layout.with_probe), the grid innermost as search_under reads it:
    what every block of `global_tau_star_under` for these targets shares (compute it once)."""
    W = with_probe(system, r * _NEAR_RANGE, r)[1]  # the grid's, and the probe's last
    K, n = W.shape[:2]
    flat = np.asarray(X1, dtype=float) @ W.reshape(K * n, n).T
    return np.ascontiguousarray(flat.reshape(-1, K, n).transpose(0, 2, 1))


def global_tau_star_under(system: System, X0: NDArray, X1: NDArray, src: NDArray,
                          dst: NDArray, r: float, images: NDArray | None = None
                          ) -> tuple[NDArray, NDArray]:
    """τ* ∈ (0, r] and c* for the pairs X0[src[k]] → X1[dst[k]] (grouped by source) of a Near
    search with threshold r: the same search as `global_tau_star` (see
    near_search_jit.search_under), with the work each source and each target shares done
    once. images: `near_target_images` of X1 (computed here if not given)."""
    from .near_search_jit import search_under

    X0 = np.ascontiguousarray(X0, dtype=float)
    X1 = np.ascontiguousarray(X1, dtype=float)
    src = np.ascontiguousarray(src, dtype=np.int64)
    dst = np.ascontiguousarray(dst, dtype=np.int64)
    P = src.size
    tau, cost, lower = np.empty(P), np.empty(P), np.zeros(P, dtype=np.bool_)
    if P == 0:
        return tau, cost
    lo = r * _NEAR_RANGE
    layout = kernel_layout(system, lo, r)
    _, _, M, b = with_probe(system, lo, r)
    if images is None:
        images = near_target_images(system, X1, r)
    taus, times, _, _, *refinement = layout  # search_under prices its grid from images
    search_under(X0, X1, src, dst, float(r), images, M, b, taus, times, *refinement,
                 r * _SMALLEST, tau, cost, lower)
    sub = np.flatnonzero(lower)
    if sub.size:
        t_sub, c_sub = _compiled_level(system, X0, X1, src[sub], dst[sub], taus[1],
                                       r * _SMALLEST)
        won = c_sub < cost[sub]
        tau[sub[won]] = t_sub[won]
        cost[sub[won]] = c_sub[won]
    return tau, cost


def global_tau_star_numpy(system: System, x0: NDArray, x1: NDArray,
                          tau_max: float) -> tuple[NDArray, NDArray]:
    """The numpy form of `global_tau_star`, batched over pairs (its test oracle)."""
    P = x0.shape[0]
    tau, cost = np.empty(P), np.empty(P)
    for start in range(0, P, _PAIR_BLOCK):  # bounded working set: (block, K) grid costs
        sl = slice(start, min(start + _PAIR_BLOCK, P))
        tau[sl], cost[sl] = _search(system, x0[sl], x1[sl], tau_max, floor=tau_max * _SMALLEST)
    return tau, cost


def _search(system: System, x0: NDArray, x1: NDArray, tau_hi: float,
            floor: float) -> tuple[NDArray, NDArray]:
    P = x0.shape[0]
    if P == 0:
        return np.empty(0), np.empty(0)
    table = cached_tau_table(system, tau_hi * _RANGE, tau_hi)
    taus = table.taus
    C = grid_costs(table, x0, x1)
    # Every local minimum of the grid is refined, not only the best one: a narrow basin's grid
    # values can sit far above a wide basin's (c is not unimodal; measured: 1.0-1.5 basins per
    # pair for the shipped systems).
    Cpad = np.concatenate([np.full((P, 1), np.inf), C, np.full((P, 1), np.inf)], axis=1)
    basin = (Cpad[:, :-2] >= C) & (Cpad[:, 2:] >= C) & np.isfinite(C)
    pair, k = np.nonzero(basin)
    tau = np.full(P, np.nan)
    cost = np.full(P, np.inf)
    order = np.argsort(k, kind="stable")
    pair, k = pair[order], k[order]
    V = system.staircase.V
    for grp in np.split(np.arange(k.size), np.flatnonzero(np.diff(k)) + 1):
        if grp.size == 0:
            continue
        a = int(k[grp[0]])
        rows = pair[grp]
        t_g, c_g = _refine(table, a, rows_matmul(x0[rows], V), rows_matmul(x1[rows], V),
                           Cpad[rows, a:a + 3])
        # Several basins per pair: keep the lowest cost, ties to the shorter time.
        better = (c_g < cost[rows]) | ((c_g == cost[rows]) & (t_g < tau[rows]))
        tau[rows[better]] = t_g[better]
        cost[rows[better]] = c_g[better]
    if taus[0] > floor:
        # c(τ) ≥ ‖x₁ − x̄(τ)‖²_{G(τ₀)⁻¹} for τ ≤ τ₀ (G is increasing): search below this grid
        # only where that bound does not already exceed the best cost found.
        sub = np.nonzero(lower_bound_below(table, x0, x1) < cost)[0]
        if sub.size:
            t_sub, c_sub = _search(system, x0[sub], x1[sub], taus[1], floor)
            won = c_sub < cost[sub]
            tau[sub[won]] = t_sub[won]
            cost[sub[won]] = c_sub[won]
    return tau, cost
