"""The candidate search of Near⁺ for optimal connections (neighbours.py), compiled.

For each source x and each time slice [a, b] of (0, r) (sub-centre m), every target y with
c*(x, y) < r and τ* in the slice lies in the ball of radius √(r − a) + ρ(x) around
W_b x̄_x(m) in the slice's whitened coordinates (neighbours.py module docstring). One k-d tree
per slice (kdtree.Forest) answers those balls; a source's candidates are the union over its
slices, marked once each and returned sorted, so the exact filter that follows sees the same
pairs in the same order as the numpy form (`neighbours_numpy.candidates_optimal_numpy`, the oracle).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..jit import borrowing, kernel
from .kdtree import query


@kernel
def _grow(arr: NDArray, need: int) -> NDArray:
    if need <= arr.size:
        return arr
    bigger = np.empty(max(need, 2 * arr.size), dtype=arr.dtype)
    bigger[:arr.size] = arr
    return bigger


@borrowing
def _digits(m: int) -> tuple[int, int]:
    """(digit bits, passes) of `sorted_indices` for indices below m: as few counting passes as
    keep each one's histogram at 2¹¹ buckets or fewer."""
    bits = 1
    while (1 << bits) < m:
        bits += 1
    passes = (bits + 10) // 11
    return (bits + passes - 1) // passes, passes


@kernel
def sorted_indices(a: NDArray, n: int, tmp: NDArray, hist: NDArray, digit: int,
                   passes: int) -> NDArray:
    """a[:n] in ascending order (indices below 2^(digit·passes)), in a or tmp (the array
    returned): an LSD radix sort, `passes` stable counting passes of `digit` bits. A source's
    few hundred candidates among thousands of targets sort in a fifth of quicksort's time (8 %
    of the maze's candidate search, N = 6000)."""
    mask = (1 << digit) - 1
    src = a
    dst = tmp
    for p in range(passes):
        shift = p * digit
        hist[:] = 0
        for i in range(n):
            hist[(src[i] >> shift) & mask] += 1
        total = 0
        for b in range(hist.size):
            c = hist[b]
            hist[b] = total
            total += c
        for i in range(n):
            v = src[i]
            d = (v >> shift) & mask
            dst[hist[d]] = v
            hist[d] += 1
        src, dst = dst, src
    return src


@borrowing
def _balls(x: NDArray, z: NDArray, zz: float, WPhi: NDArray, Wk: NDArray, base: NDArray,
           reach: NDArray, reach_tail: NDArray, slice_of: NDArray, slack: float,
           centres: NDArray, r2: NDArray, acc: NDArray, vv: NDArray, radius: NDArray) -> None:
    """Every sub-centre s's ball for the source x (z = Ax + c): its centre W_b x̄_x(m_s) into
    centres[s] and its squared radius, inflated against rounding, into r2[s] (`candidates`).

    The arrays hold the sub-centres innermost (`by_sub_centre`: WPhi (n, n, S), Wk (n, S),
    reach (P, n, n, S)), so every product runs over the S sub-centres at once in vector
    instructions; each sub-centre's sums are the ones a loop per sub-centre would add, in the
    same order (the same bits). acc, vv, radius: (S,) scratch."""
    n = x.size
    P = reach.shape[0]
    S = slice_of.size
    root = math.sqrt(zz)
    for s in range(S):
        radius[s] = base[slice_of[s]] + reach_tail[s] * root
    for p in range(P):  # Σ_p ‖h^{p+1}/(p+1)! W_b e^{Am} A^p z‖ (free_motion_bound)
        for s in range(S):
            vv[s] = 0.0
        for i in range(n):
            for s in range(S):
                acc[s] = 0.0
            for k in range(n):
                zk = z[k]
                for s in range(S):
                    acc[s] += reach[p, i, k, s] * zk
            for s in range(S):
                vv[s] += acc[s] * acc[s]
        for s in range(S):
            radius[s] += math.sqrt(vv[s])
    for i in range(n):  # W_b e^{Am} x + W_b k(m)
        for s in range(S):
            acc[s] = Wk[i, s]
        for k in range(n):
            xk = x[k]
            for s in range(S):
                acc[s] += WPhi[i, k, s] * xk
        for s in range(S):
            centres[s, i] = acc[s]
    for s in range(S):
        bound = radius[s] * (1.0 + slack) + slack  # rounding must not lose a pair
        r2[s] = bound * bound


def by_sub_centre(WPhi: NDArray, Wk: NDArray, reach: NDArray) -> tuple[NDArray, ...]:
    """time_slices.slice_arrays' centre maps and free-motion terms with the sub-centres
    innermost, as `candidates` takes them: WPhi (n, n, S), Wk (n, S), reach (P, n, n, S)."""
    return (np.ascontiguousarray(WPhi.transpose(1, 2, 0)), np.ascontiguousarray(Wk.T),
            np.ascontiguousarray(reach.transpose(1, 2, 3, 0)))


@kernel
def candidates(sources: NDArray, order: NDArray, first: int, stop: int, A: NDArray, c: NDArray,
               sub_first: NDArray, WPhi: NDArray, Wk: NDArray, base: NDArray, reach: NDArray,
               reach_tail: NDArray, slack: float, tpoints: NDArray, perm: NDArray,
               mid: NDArray, half: NDArray, start: NDArray, end: NDArray, left: NDArray,
               exclude_self: bool) -> tuple[NDArray, NDArray]:
    """Candidate pairs (i, t) for the sources i = order[first] … order[stop−1], in that order,
    each source's targets sorted (order: a spatial order, so consecutive queries meet the same
    tree nodes in the cache).

    Slice j has the sub-centres sub_first[j] … sub_first[j+1]−1, with centre maps WPhi =
    W_b e^{Am_q} and Wk = W_b k(m_q), the terms reach = h^{p+1}/(p+1)! W_b e^{Am_q} A^p of the
    free-motion bound (all three with the sub-centres innermost: `by_sub_centre`) and its
    remainder coefficient reach_tail; base (J,) = √(r − a); the forest holds the targets in
    each slice's whitened coordinates.

    Every source's balls first, then one slice's tree for all the block's sources before the
    next tree: source by source, each source went through all J trees (64 MB at N = 10⁵ on
    the maze), and the trees left the cache between sources. A hit is kept when its source
    has not met its target before (a bit per source and target), so the block holds no more
    than its candidates; each source's are then gathered in the order of the slices and
    sorted: the same pairs in the same order.
    """
    J = base.size
    n = WPhi.shape[0]
    S = sub_first[J]
    m = perm.shape[1]
    count_sources = stop - first
    slice_of = np.empty(S, dtype=np.int64)
    for j in range(J):
        for s in range(sub_first[j], sub_first[j + 1]):
            slice_of[s] = j
    r2 = np.empty((count_sources, S))
    centres = np.empty((count_sources, S, n))
    acc = np.empty(S)
    vv = np.empty(S)
    radius = np.empty(S)
    z = np.empty(n)
    for b in range(count_sources):
        x = sources[order[first + b]]
        zz = 0.0
        for r_ in range(n):  # x̄'(0) = A x + c
            dot = 0.0
            for k in range(n):
                dot += A[r_, k] * x[k]
            z[r_] = dot + c[r_]
            zz += z[r_] * z[r_]
        _balls(x, z, zz, WPhi, Wk, base, reach, reach_tail, slice_of, slack, centres[b], r2[b],
               acc, vv, radius)
    hits = np.empty(max(4 * m, 1024), dtype=np.int64)
    segment = np.empty((J, count_sources + 1), dtype=np.int64)  # new hits of (slice, source)
    met = np.zeros((count_sources, (m + 63) // 64), dtype=np.int64)  # bit t: source met t
    total = 0
    stack = np.empty(256, dtype=np.int64)
    for j in range(J):  # the slice's balls, one per sub-centre, in one traversal a source
        lo, hi = sub_first[j], sub_first[j + 1]
        for b in range(count_sources):
            segment[j, b] = total
            hits = _grow(hits, total + m)
            got = query(tpoints[j], perm[j], mid[j], half[j], start, end, left,
                        centres[b, lo:hi], r2[b, lo:hi], stack, hits, total)
            i = order[first + b]
            for h in range(total, got):  # the first hit of each target, compacted in place
                t = hits[h]
                bit = 1 << (t & 63)
                if not (met[b, t >> 6] & bit) and not (exclude_self and t == i):
                    met[b, t >> 6] |= bit
                    hits[total] = t
                    total += 1
        segment[j, count_sources] = total
    out_src = np.empty(1024, dtype=np.int64)
    out_dst = np.empty(1024, dtype=np.int64)
    count = 0
    found = np.empty(m, dtype=np.int64)  # a source's targets, each once
    digit, passes = _digits(m)
    sorting = np.empty(m, dtype=np.int64)
    hist = np.empty(1 << digit, dtype=np.int64)
    for b in range(count_sources):
        i = order[first + b]
        nc = 0
        for j in range(J):
            for h in range(segment[j, b], segment[j, b + 1]):
                found[nc] = hits[h]
                nc += 1
        ordered = sorted_indices(found, nc, sorting, hist, digit, passes)
        out_src = _grow(out_src, count + nc)
        out_dst = _grow(out_dst, count + nc)
        for h in range(nc):
            out_src[count + h] = i
            out_dst[count + h] = ordered[h]
        count += nc
    return out_src[:count].copy(), out_dst[:count].copy()


@kernel
def ball_candidates(centres: NDArray, order: NDArray, first: int, stop: int, radius: float,
                    tpoints: NDArray, perm: NDArray, mid: NDArray, half: NDArray, start: NDArray,
                    end: NDArray, left: NDArray, exclude_self: bool) -> tuple[NDArray, NDArray]:
    """Pairs (i, t) with ‖tree point t − centres[i]‖ ≤ radius for i = order[first] …
    order[stop−1], in that order, each i's targets sorted (one tree: the fixed-τ Near sets are
    exact balls in whitened coordinates)."""
    m = perm.size
    out_src = np.empty(1024, dtype=np.int64)
    out_dst = np.empty(1024, dtype=np.int64)
    count = 0
    found = np.empty(m, dtype=np.int64)
    stack = np.empty(256, dtype=np.int64)
    r2 = np.full(1, radius * radius)
    digit, passes = _digits(m)
    sorting = np.empty(m, dtype=np.int64)
    hist = np.empty(1 << digit, dtype=np.int64)
    for k_ in range(first, stop):
        i = order[k_]
        hits = query(tpoints, perm, mid, half, start, end, left, centres[i:i + 1], r2, stack,
                     found, 0)
        ordered = sorted_indices(found, hits, sorting, hist, digit, passes)
        out_src = _grow(out_src, count + hits)
        out_dst = _grow(out_dst, count + hits)
        for h in range(hits):
            t = ordered[h]
            if not (exclude_self and t == i):
                out_src[count] = i
                out_dst[count] = t
                count += 1
    return out_src[:count].copy(), out_dst[:count].copy()


@kernel
def fixed_costs(source_images: NDArray, target_images: NDArray, src: NDArray, dst: NDArray,
                tau: float, out: NDArray) -> None:
    """c(τ) = τ + ‖W y − (W e^{Aτ} x + W k(τ))‖² (steering.FixedTauMap) for the pairs."""
    n = source_images.shape[1]
    for k in range(src.size):
        a = source_images[src[k]]
        b = target_images[dst[k]]
        acc = 0.0
        for i in range(n):
            w = b[i] - a[i]
            acc += w * w
        out[k] = tau + acc


@kernel
def fixed_tau_upper(source_images: NDArray, target_images: NDArray, taus: NDArray,
                    out: NDArray) -> None:
    """out[i, t] = min_j τ_j + ‖target_images[j, :, t] − source_images[j, i]‖²: the least of
    the fixed-τ costs c(τ_j) (steering.FixedTauMap), each an upper bound of the pair's c*.

    target_images (J, n, T) holds the targets innermost, so each sum runs over all targets at
    once in vector instructions, the terms of each added in the order of its components, as a
    loop per pair would (the same bits; tests/planning/test_kernels.py)."""
    J, S, n = source_images.shape
    T = target_images.shape[2]
    acc = np.empty(T)  # the kernel's own: it aliases nothing, so the loops vectorise
    best = np.empty(T)
    for i in range(S):
        for t in range(T):
            best[t] = math.inf
        for j in range(J):
            for t in range(T):
                acc[t] = taus[j]
            for k in range(n):
                sk = source_images[j, i, k]
                for t in range(T):
                    u = target_images[j, k, t] - sk
                    acc[t] += u * u
            for t in range(T):
                best[t] = min(best[t], acc[t])
        for t in range(T):
            out[i, t] = best[t]


@kernel
def below_threshold(src: NDArray, dst: NDArray, cost: NDArray, tau: NDArray,
                    r: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The pairs with cost < r (NaN never is), in their order: copies of src, dst, cost, tau
    at those pairs, as boolean indexing would give them, which took 0.7 ms a block of the
    maze's Near search (41 000 candidates; its branch on each comparison mispredicted about
    half the time) where this takes 0.1 ms: each pair is written to the front's end, which
    advances by the comparison's 0 or 1, then the front is copied; the inputs are
    overwritten."""
    k = 0
    for i in range(cost.size):
        c = cost[i]
        src[k] = src[i]
        dst[k] = dst[i]
        cost[k] = c
        tau[k] = tau[i]
        k += c < r
    return src[:k].copy(), dst[:k].copy(), cost[:k].copy(), tau[:k].copy()
