"""CollisionFree (collision.py) compiled: one edge at a time, its rollout, the state bounds
and the obstacles, refining its sampling until consecutive positions are closer than the
resolution.

The same method as CollisionChecker's numpy form (`CollisionChecker.edges_free_numpy`, the
test oracle): the Hamiltonian rollout z(t) = e^{Ht} z(0) (a finite polynomial when H is
nilpotent, else one exact step matrix per edge and its powers by doubling), 16 steps first,
multiplied by ⌈1.1 · longest segment / resolution⌉ until every segment is shorter than the
resolution; a sample outside M, or (before a finer pass) inside an obstacle, settles the edge
at once; a settled edge's closed segments must miss every obstacle. An edge's samples depend on
the edge alone, so a verdict never depends on the other edges of a call.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..dynamics.costates_jit import initial_costates
from ..jit import inlined, kernel
from ..world.obstacles_jit import path_hits

_EXPM_TERMS = 14  # as batched.expm_small: ‖X‖₁ ≤ 1/4 after scaling


@inlined
def _multiply(X: NDArray, Y: NDArray, out: NDArray) -> None:
    """out = X Y, each entry Σ_j X[a, j] Y[j, b] from 0 in the order of j, a row of out at a
    time, skipping the terms whose X[a, j] is zero (with Y finite, which the growth limits
    keep it, they add an exact zero: the same bits; the Hamiltonian's blocks are mostly
    zeros). out allocated by the caller (inlined there: the compiler then knows it aliases
    nothing, and the row runs in vector instructions)."""
    k, m = X.shape[0], Y.shape[1]
    for a in range(k):
        for b in range(m):
            out[a, b] = 0.0
        for j in range(X.shape[1]):
            x = X[a, j]
            if x == 0.0:
                continue
            for b in range(m):
                out[a, b] += x * Y[j, b]


@kernel
def expm(M: NDArray) -> NDArray:
    """e^M by Taylor series and squaring (batched.expm_small for one matrix)."""
    k = M.shape[0]
    norm = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            col += abs(M[i, j])
        norm = max(norm, col)
    s = math.ceil(math.log2(max(norm / 0.25, 1.0)))
    X = M / 2.0 ** s
    E = np.eye(k)
    P = np.empty((k, k))
    for p in range(_EXPM_TERMS, 0, -1):  # Horner: I + X/1 (I + X/2 (I + …))
        _multiply(X, E, P)
        for a in range(k):
            for b in range(k):
                E[a, b] = (1.0 if a == b else 0.0) + P[a, b] / p
    for _ in range(s):
        _multiply(E, E, P)
        E, P = P, E
    return E


@kernel
def _rollout(z0: NDArray, tau: float, steps: int, n: int, taylor: NDArray, H: NDArray,
             nilpotent: bool) -> NDArray:
    """States at t = kτ/steps, k = 0 … steps (trajectory.rollout for one edge)."""
    out = np.empty((steps + 1, n))
    dt = tau / steps
    if nilpotent:
        J = taylor.shape[0] // n
        terms = np.zeros((J, n))
        for j in range(J):  # terms[j, i] = Σ_ell z0[ell] taylor[j n + i, ell], ell in order
            for ell in range(z0.size):
                z = z0[ell]
                for i in range(n):
                    terms[j, i] += z * taylor[j * n + i, ell]
        x = np.empty(n)
        for s in range(steps + 1):
            t = min(dt * s, tau)
            for i in range(n):
                x[i] = terms[J - 1, i]
            for j in range(J - 2, -1, -1):  # Horner in t, the components together
                for i in range(n):
                    x[i] = x[i] * t + terms[j, i]
            for i in range(n):
                out[s, i] = x[i]
        return out
    E = expm(H * dt)
    k = z0.size
    ET = np.empty((k, k))
    P = np.empty((k, k))
    Z = np.empty((steps + 1, k))
    Z[0] = z0
    have = 1
    while have < steps + 1:  # z_{have+j} = E^{have} z_j, as rollout's doubling
        for b in range(k):
            for a in range(k):
                ET[b, a] = E[a, b]
        # z_{have+j}[a] = Σ_b E[a, b] z_j[b] in the order of b: Z's row as the product ET's
        for j in range(min(have, steps + 1 - have)):
            _row_times(Z, j, ET, have + j)
        _multiply(E, E, P)
        E, P = P, E
        have *= 2
    for s in range(steps + 1):
        for i in range(n):
            out[s, i] = Z[s, i]
    return out


@inlined
def _row_times(Z: NDArray, j: int, ET: NDArray, target: int) -> None:
    """Z[target] = Z[j] ET (= E Z[j]), each entry summed from 0 in the order of ET's rows,
    skipping Z[j]'s zeros (exact zeros added: the same bits)."""
    k = ET.shape[0]
    for a in range(k):
        Z[target, a] = 0.0
    for b in range(k):
        z = Z[j, b]
        if z == 0.0:
            continue
        for a in range(k):
            Z[target, a] += z * ET[b, a]


@kernel
def check_edges(X0: NDArray, LAM0: NDArray, TAU: NDArray, taylor: NDArray, H: NDArray,
                nilpotent: bool, pos: NDArray, lower: NDArray, upper: NDArray, res: float,
                initial: int, refinements: int, box_lo: NDArray, box_hi: NDArray,
                ball_c: NDArray, ball_r: NDArray, poly_xy: NDArray, poly_start: NDArray,
                poly_tol: NDArray, kind: NDArray, index: NDArray, origin: NDArray,
                cell: NDArray, shape: NDArray, cell_start: NDArray, cell_items: NDArray,
                out_free: NDArray, out_steps: NDArray) -> tuple[int, bool]:
    """CollisionFree for each edge (x₀, λ(0), τ); returns (segments tested, all settled)."""
    P, n = X0.shape
    d = pos.size
    has_obstacles = kind.size > 0
    seen = np.zeros(max(kind.size, 1), dtype=np.int64)
    tag = 0
    z0 = np.empty(2 * n + 1)
    segments = 0
    settled = True
    for e in range(P):
        for i in range(n):
            z0[i] = X0[e, i]
            z0[n + i] = LAM0[e, i]
        z0[2 * n] = 1.0
        steps = initial
        done = False
        free = True
        for _ in range(refinements):
            states = _rollout(z0, TAU[e], steps, n, taylor, H, nilpotent)
            inside = True
            for s in range(steps + 1):
                for i in range(n):
                    if not (states[s, i] >= lower[i] and states[s, i] <= upper[i]):
                        inside = False
            if not inside:  # a sample outside M is on the true trajectory: settled
                free = False
                done = True
                break
            longest = 0.0
            for s in range(steps):
                acc = 0.0
                for i in range(d):
                    u = states[s + 1, pos[i]] - states[s, pos[i]]
                    acc += u * u
                longest = max(longest, math.sqrt(acc))
            if longest >= res:
                if has_obstacles:  # a sample in an obstacle settles it before a finer pass
                    hit, tag = path_hits(states, pos, steps, True, box_lo, box_hi, ball_c,
                                         ball_r, poly_xy, poly_start, poly_tol, kind, index,
                                         origin, cell, shape, cell_start, cell_items, seen, tag)
                    if hit:
                        free = False
                        done = True
                        break
                steps = steps * math.ceil(1.1 * longest / res)
                continue
            done = True
            if has_obstacles:  # settled by resolution: its closed segments decide
                segments += steps
                hit, tag = path_hits(states, pos, steps, False, box_lo, box_hi, ball_c, ball_r,
                                     poly_xy, poly_start, poly_tol, kind, index, origin, cell,
                                     shape, cell_start, cell_items, seen, tag)
                free = not hit
            break
        if not done:
            settled = False
        out_free[e] = free
        out_steps[e] = steps
    return segments, settled


@kernel
def check_graph_edges(states: NDArray, src: NDArray, dst: NDArray, tau_of: NDArray,
                      edges: NDArray, V: NDArray, Phi_p: NDArray, k_p: NDArray, G_p: NDArray,
                      A_norm: float, theta: float, pattern: NDArray, sparse: bool,
                      taylor: NDArray, H: NDArray, nilpotent: bool, pos: NDArray,
                      lower: NDArray, upper: NDArray, res: float, initial: int,
                      refinements: int, box_lo: NDArray, box_hi: NDArray, ball_c: NDArray,
                      ball_r: NDArray, poly_xy: NDArray, poly_start: NDArray,
                      poly_tol: NDArray, kind: NDArray, index: NDArray, origin: NDArray,
                      cell: NDArray, shape: NDArray, cell_start: NDArray,
                      cell_items: NDArray, out_free: NDArray, out_steps: NDArray
                      ) -> tuple[int, bool]:
    """`check_edges` for the graph edges `edges`, edge e joining states[src[e]] to
    states[dst[e]] in tau_of[e]: their states gathered and their λ(0) computed
    (costates_jit.initial_costates, its arguments V … sparse) in the same call, which is what a
    lazy batch of some 50 edges otherwise spent most of its Python on."""
    P = edges.size
    n = states.shape[1]
    x0 = np.empty((P, n))
    x1 = np.empty((P, n))
    tau = np.empty(P)
    for k in range(P):
        e = edges[k]
        tau[k] = tau_of[e]
        for i in range(n):
            x0[k, i] = states[src[e], i]
            x1[k, i] = states[dst[e], i]
    lam0 = np.empty((P, n))
    initial_costates(x0, x1, tau, V, Phi_p, k_p, G_p, A_norm, theta, pattern, sparse, lam0)
    return check_edges(x0, lam0, tau, taylor, H, nilpotent, pos, lower, upper, res, initial,
                       refinements, box_lo, box_hi, ball_c, ball_r, poly_xy, poly_start,
                       poly_tol, kind, index, origin, cell, shape, cell_start, cell_items,
                       out_free, out_steps)
