"""Feasible descent on a path's waypoints (the first step of `refine: optimize`): move each
waypoint to where its connections cost less, keeping every connection feasible.

The path x₀, …, x_K is a chain of optimal connections π*[x_i, x_{i+1}] (τ*, or the fixed τ).
Its waypoints are samples, so the chain bends where nobody chose it to. The start stays where
it is; every interior x_i may move, and so may the last one, within the goal region. A move of
x_i changes only c(x_{i−1}, x_i) + c(x_i, x_{i+1}) (only the first for the last waypoint), so
the odd waypoints move together, then the even ones (their connections are disjoint).

Each waypoint tries a compass of 2n steps of its own length (each coordinate scaled by the
width of the state bounds), then steps along the descent direction those evaluations give. A
candidate that is cheaper is checked like a planner edge (state bounds, obstacles and control
bounds, by the checker given), and the cheapest feasible one is taken. A waypoint that moved
doubles its step, one that could not halves it, and the descent ends when every step is below
`MIN_STEP` or after `MAX_SWEEPS` sweeps.

Every accepted move lowers the cost and keeps both connections feasible (and the last
waypoint inside the goal by a margin of `GOAL_MARGIN` of the widths in each coordinate, so no
rounding puts it out), so the result never costs more than the path it started from and is
feasible by the same checks as any other edge (and verified like any other trajectory,
solver.verify). `tests/planning/test_descent.py` checks it against the direct connection in
free space (the lower bound of every chain) and with the independent oracle among obstacles.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..dynamics.steering import Connections, steer
from ..world.problem import Problem
from .collision import CollisionChecker
from .threshold import max_threshold

FIRST_STEP = 1 / 64  # a waypoint's first step, as a fraction of the state bounds' widths
MAX_STEP = 1 / 8
MIN_STEP = 1 / 8192  # a waypoint whose step falls below this has stopped
MAX_SWEEPS = 100  # sweeps (odd waypoints, then even ones) at most
LINE = (2.0, 1.0, 0.5, 0.25)  # steps along the descent direction, in units of the compass step
GAIN = 1e-12  # a move must lower the two connections' cost by this much (relative)
GOAL_MARGIN = 1e-9


@dataclass(frozen=True)
class Descent:
    """The descended path: waypoints `states` (K + 1, n), the connections' arrival times and
    costs, and what it took."""

    states: NDArray
    tau: NDArray
    cost: NDArray
    sweeps: int
    moves: int  # accepted waypoint moves
    steered: int  # candidate connections steered
    checked: int  # of those, collision-checked (their waypoint's move was cheaper)
    seconds: float


def _compass(n: int) -> NDArray:
    """The 2n unit steps ±e_d."""
    eye = np.eye(n)
    return np.concatenate([eye, -eye])


@dataclass(frozen=True)
class _Candidates:
    """Candidate positions (m, C, n) of m waypoints, with their connections in and out."""

    states: NDArray
    total: NDArray  # (m, C): c(x_{i−1}, y) + c(y, x_{i+1}) (the first alone for x_K)
    into: Connections  # (m·C) pairs x_{i−1} → y
    out: Connections  # (m·C) pairs y → x_{i+1}; zero τ and cost for x_K


def descend(problem: Problem, states: NDArray, tau: NDArray, cost: NDArray,
            checker: CollisionChecker, max_sweeps: int = MAX_SWEEPS,
            poll: Callable[[], None] | None = None) -> Descent:
    """Feasible descent on the waypoints after the start of the path through `states`
    (K + 1, n), whose connections have arrival times `tau` and costs `cost` (module
    docstring); candidates are checked by `checker`, and `poll` is called before each sweep."""
    t0 = time.perf_counter()
    X = np.array(states, dtype=float)
    tau, cost = np.array(tau, dtype=float), np.array(cost, dtype=float)
    K, n = cost.size, X.shape[1]
    step = np.full(K + 1, FIRST_STEP)
    step[0] = 0.0  # the start stays
    scale = problem.bounds.upper - problem.bounds.lower
    compass = _compass(n)
    fixed = problem.planner.connection == "fixed"
    sweeps = moves = steered = checked = 0

    # A move is taken only if its connections cost less than the path (c ≥ τ), so τ* below the
    # path's cost is all the search needs; one bound for the whole descent lets the general
    # systems' search build its τ table once (dynamics/tau_table.py).
    bound = min(float(cost.sum()), max_threshold(problem.system))

    def connect(x0: NDArray, x1: NDArray) -> Connections:
        if fixed:
            return steer(problem.system, x0, x1, tau=problem.planner.tau)
        return steer(problem.system, x0, x1, tau_max=bound)

    def evaluate(idx: NDArray, cand: NDArray) -> _Candidates:
        m, C = cand.shape[:2]
        flat = cand.reshape(-1, n)
        into = connect(np.repeat(X[idx - 1], C, axis=0), flat)
        inner = np.repeat(idx < K, C)
        nxt = np.repeat(X[np.minimum(idx + 1, K)], C, axis=0)
        out = Connections(flat, nxt, np.zeros(m * C), np.zeros(m * C))
        if inner.any():
            part = connect(flat[inner], nxt[inner])
            out.tau[inner], out.cost[inner] = part.tau, part.cost
        return _Candidates(cand, (into.cost + out.cost).reshape(m, C), into, out)

    def admissible(idx: NDArray, cand: NDArray) -> NDArray:
        """In M, and (for x_K) inside the goal with the margin in every coordinate."""
        ok = problem.bounds.contains(cand)
        last = idx == K
        if last.any():
            y = cand[last][..., None, :] + GOAL_MARGIN * scale * compass  # (…, 2n, n)
            ok[last] &= problem.goal.contains(y.reshape(-1, n)).reshape(y.shape[:-1]).all(-1)
        return ok

    while sweeps < max_sweeps and np.any(step >= MIN_STEP):
        if poll is not None:
            poll()
        sweeps += 1
        for parity in (1, 0):
            idx = np.flatnonzero((np.arange(K + 1) % 2 == parity) & (step >= MIN_STEP))
            if not idx.size:
                continue
            m = idx.size
            now = cost[idx - 1] + np.where(idx < K, cost[np.minimum(idx, K - 1)], 0.0)
            # the compass: 2n steps per waypoint; then the line along the descent direction
            size = (step[idx, None] * scale)[:, None, :]  # (m, 1, n)
            ring = evaluate(idx, X[idx, None, :] + compass[None] * size)
            slope = (ring.total[:, :n] - ring.total[:, n:]) / 2.0  # per compass step
            norm = np.linalg.norm(slope, axis=1, keepdims=True)
            direction = -slope / np.where(norm > 0, norm, 1.0)
            line = evaluate(idx, X[idx, None, :] + np.asarray(LINE)[None, :, None]
                            * np.sqrt(n) * direction[:, None, :] * size)
            cand = np.concatenate([ring.states, line.states], axis=1)  # (m, C, n)
            C = cand.shape[1]
            total = np.concatenate([ring.total, line.total], axis=1)
            into = _joined(ring.into, line.into, m)
            out = _joined(ring.out, line.out, m)
            steered += C * (m + int(np.count_nonzero(idx < K)))
            cheaper = (total < now[:, None] * (1 - GAIN)) & admissible(idx, cand)
            chosen, tested = _cheapest_feasible(idx < K, np.where(cheaper, total, np.inf),
                                                into, out, checker)
            checked += tested
            moved = chosen >= 0
            best = np.maximum(chosen, 0)
            for k in np.flatnonzero(moved):
                i, b = idx[k], k * C + best[k]
                X[i] = cand[k, best[k]]
                tau[i - 1], cost[i - 1] = into.tau[b], into.cost[b]
                if i < K:
                    tau[i], cost[i] = out.tau[b], out.cost[b]
            moves += int(np.count_nonzero(moved))
            step[idx] = np.where(moved, np.minimum(2 * step[idx], MAX_STEP), step[idx] / 2)
    return Descent(X, tau, cost, sweeps, moves, steered, checked, time.perf_counter() - t0)


def _cheapest_feasible(inner: NDArray, value: NDArray, into: Connections, out: Connections,
                       checker: CollisionChecker) -> tuple[NDArray, int]:
    """Per waypoint (row of `value`, (m, C): the candidates' costs, inf where not wanted), the
    cheapest candidate whose connections (`into`, and `out` where `inner`) are free, or −1
    (ties keep the earlier candidate); and how many connections were checked."""
    m, C = value.shape
    w, c = np.nonzero(np.isfinite(value))
    free = np.zeros((m, C), dtype=bool)
    pick, two = w * C + c, inner[w]
    test = Connections(np.concatenate([into.x0[pick], out.x0[pick[two]]]),
                       np.concatenate([into.x1[pick], out.x1[pick[two]]]),
                       np.concatenate([into.tau[pick], out.tau[pick[two]]]),
                       np.concatenate([into.cost[pick], out.cost[pick[two]]]))
    if w.size:
        ok = checker.edges_free(test)
        both = ok[: w.size].copy()
        both[two] &= ok[w.size:]
        free[w, c] = both
    value = np.where(free, value, np.inf)
    best = np.argmin(value, axis=1)
    return np.where(np.isfinite(value[np.arange(m), best]), best, -1), len(test)


def _joined(a: Connections, b: Connections, m: int) -> Connections:
    """Per waypoint, a's candidates then b's: the rows of (m·Ca) and (m·Cb) pairs interleaved
    as (m·(Ca + Cb))."""
    def cat(u: NDArray, v: NDArray) -> NDArray:
        return np.concatenate([u.reshape(m, -1, *u.shape[1:]), v.reshape(m, -1, *v.shape[1:])],
                              axis=1).reshape(-1, *u.shape[1:])
    return Connections(cat(a.x0, b.x0), cat(a.x1, b.x1), cat(a.tau, b.tau), cat(a.cost, b.cost))
