"""End-to-end oracles that share no code with the planner.

Everything here is computed from the problem file's own numbers (read with `yaml.safe_load`,
not with dfmt's loader) and from the returned trajectory.json, with scipy and shapely only:

- `in_goal`: goal membership with the norm and the box bounds spelled out;
- `check_plan`: the returned plan, re-derived independently. For every segment the optimal
  control u(t) = R⁻¹Bᵀ e^{Aᵀ(τ−t)} d, d = G(τ)⁻¹(x₁ − e^{Aτ}x₀ − ∫e^{As}c ds), is built from
  Van Loan block exponentials (scipy.linalg.expm), the state and costate are integrated with
  solve_ivp from the segment's first waypoint, and the integrated trajectory must reach the
  next waypoint, cost what the file says, and stay inside the state bounds and outside every
  obstacle at a step ten times finer than the planner's collision resolution (every polyline
  segment between those samples tested with shapely in 2-D, plain numpy in 3-D). The JSON's
  own samples of x(t) and u(t) must agree with the integration. With control bounds (explicit,
  or a preset's typical limits from their formulas written out here) the integrated control
  must stay within them at 20 001 times per segment, and the range per channel that the file
  reports must be the densely sampled one.

A planner bug that breaks feasibility, goal membership or the reported cost shows here even if
the planner's own predicates agree with it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import yaml
from scipy.integrate import simpson, solve_ivp
from scipy.linalg import expm

from .helpers import van_loan

# How far the integrated trajectory may stray from what the file claims: solve_ivp at
# rtol = atol = 1e-11 over a segment reproduces the closed form to ~1e-9 on these problems.
STATE_TOL = 1e-6
COST_RTOL = 1e-7
# Samples of the dense check, relative to the planner's collision resolution.
FINER = 10
# The control bounds: times per segment, and how far (relative to upper − lower) the
# integrated control may pass them (solve_ivp's error, far below any real violation)
CONTROL_SAMPLES = 20_001
CONTROL_TOL = 1e-7


def read_problem(path: str | Path) -> dict[str, Any]:
    """The problem file as plain data (what the user wrote), never through dfmt's loader."""
    return yaml.safe_load(Path(path).read_text(encoding="utf-8"))


# ---- the system, written out --------------------------------------------------------------

def _preset(spec: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """(A, B, c, R) of the presets the shipped problems use, from their textbook equations."""
    name = spec["preset"]
    r = spec.get("r", 1.0)
    if name == "double_integrator":
        d = int(spec.get("dim", 2))
        A = np.zeros((2 * d, 2 * d))
        A[:d, d:] = np.eye(d)
        B = np.vstack([np.zeros((d, d)), np.eye(d)])
        g = spec.get("gravity", 0.0)
        acc = np.zeros(d)
        if np.ndim(g) == 0:
            acc[-1] = -float(g)
        else:
            acc = np.asarray(g, dtype=float)
        c = np.concatenate([np.zeros(d), acc])
    elif name == "clohessy_wiltshire":
        d = int(spec.get("dim", 3))
        w = float(spec.get("mean_motion", 1.0))
        A = np.zeros((2 * d, 2 * d))
        A[:d, d:] = np.eye(d)
        A[d, 0], A[d, d + 1], A[d + 1, d] = 3 * w * w, 2 * w, -2 * w  # ẍ = 3n²x + 2nẏ, ÿ = −2nẋ
        if d == 3:
            A[d + 2, 2] = -w * w  # z̈ = −n²z
        B = np.vstack([np.zeros((d, d)), np.eye(d)])
        c = np.zeros(2 * d)
    elif name == "quadrotor":
        # hover linearisation, state (p, v, roll φ, pitch θ, φ̇, θ̇), u = (thrust, τ_φ, τ_θ):
        # v̇x = g θ, v̇y = −g φ, v̇z = u₁/m − g, φ̈ = τ_φ/J, θ̈ = τ_θ/J
        g = float(spec.get("gravity", 9.81))
        mass = float(spec.get("mass", 1.0))
        J = float(spec.get("inertia", 0.01))
        A = np.zeros((10, 10))
        for i in range(3):
            A[i, 3 + i] = 1.0  # ṗ = v
        A[3, 7], A[4, 6] = g, -g
        A[6, 8] = A[7, 9] = 1.0
        B = np.zeros((10, 3))
        B[5, 0], B[8, 1], B[9, 2] = 1.0 / mass, 1.0 / J, 1.0 / J
        c = np.zeros(10)
        c[5] = -g
    else:
        raise NotImplementedError(f"oracle has no equations for preset {name!r}")
    m = B.shape[1]
    R = float(r) * np.eye(m) if np.ndim(r) == 0 else np.asarray(r, dtype=float)
    return A, B, c, R


def system_matrices(problem: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """(A, B, c, R) as the problem file defines them."""
    spec = problem["system"]
    if "preset" in spec:
        return _preset(spec)
    A = np.asarray(spec["A"], dtype=float)
    B = np.asarray(spec["B"], dtype=float).reshape(A.shape[0], -1)
    c = np.zeros(A.shape[0]) if spec.get("c") is None else np.asarray(spec["c"], dtype=float)
    R = spec.get("R")
    m = B.shape[1]
    R = np.eye(m) if R is None else (float(R) * np.eye(m) if np.ndim(R) == 0
                                     else np.asarray(R, dtype=float))
    return A, B, c, R


def control_bounds(problem: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) of the file's control_bounds: explicit, or a preset's typical limits
    (|a| ≤ 1, or 2‖g‖ under gravity, for the double integrator; |a| ≤ 1 for
    Clohessy–Wiltshire; thrust in [0, 2mg] and torques ±0.25·(2 − 1)·mg/2 for the quadrotor,
    each with its options)."""
    spec = problem.get("control_bounds")
    if spec is None:
        return None
    if isinstance(spec, dict) and "lower" in spec:
        return np.asarray(spec["lower"], float), np.asarray(spec["upper"], float)
    options = (spec.get("typical") or {}) if isinstance(spec, dict) else {}
    system = problem["system"]
    name = system["preset"]
    if name == "quadrotor":
        mg = float(system.get("mass", 1.0)) * abs(float(system.get("gravity", 9.81)))
        ratio = float(options.get("thrust_to_weight", 2.0))
        torque = float(options.get("arm_length", 0.25)) * (ratio - 1.0) * mg / 2.0
        return np.array([0.0, -torque, -torque]), np.array([ratio * mg, torque, torque])
    d = int(system.get("dim", 2 if name == "double_integrator" else 3))
    gravity = np.linalg.norm(np.atleast_1d(system.get("gravity", 0.0)))
    default = max(1.0, 2.0 * float(gravity)) if name == "double_integrator" else 1.0
    a = float(options.get("max_acceleration", default))
    return np.full(d, -a), np.full(d, a)


# ---- goal and obstacles, written out ----------------------------------------------------------

def in_goal(goal: dict[str, Any], x: np.ndarray) -> bool:
    """x ∈ M_goal for the goal mapping of a problem file: ‖x − center‖₂ ≤ radius, or
    lower ≤ x ≤ upper in every coordinate."""
    x = [float(v) for v in x]
    if "center" in goal:
        squares = [(xi - float(ci)) ** 2 for xi, ci in zip(x, goal["center"], strict=True)]
        return math.sqrt(sum(squares)) <= float(goal["radius"])
    return all(float(lo) <= xi <= float(hi)
               for xi, lo, hi in zip(x, goal["lower"], goal["upper"], strict=True))


def _obstacles_2d(obstacles: list[dict[str, Any]]) -> list[shapely.Geometry]:
    shapes = []
    for o in obstacles:
        if "box" in o:
            shapes.append(shapely.box(*o["box"]))
        elif "polygon" in o:
            shapes.append(shapely.Polygon(o["polygon"]))
        else:
            ball = o.get("circle", o.get("sphere"))
            shapes.append(("ball", np.asarray(ball["center"], float), float(ball["radius"])))
    return shapes


def collisions(problem: dict[str, Any], positions: np.ndarray) -> list[str]:
    """Which obstacles the polyline through `positions` (S, d) meets (closed sets)."""
    obstacles = (problem["workspace"].get("obstacles") or [])
    d = positions.shape[1]
    hits = []
    if d == 2:
        line = shapely.LineString(positions) if positions.shape[0] > 1 else shapely.Point(
            positions[0])
        for k, shape in enumerate(_obstacles_2d(obstacles)):
            if isinstance(shape, tuple):
                _, centre, radius = shape
                if line.distance(shapely.Point(centre)) <= radius:
                    hits.append(f"obstacle {k}")
            elif line.intersects(shape):
                hits.append(f"obstacle {k}")
        return hits
    # 1-D and 3-D: boxes and balls against the samples, dense enough that no obstacle fits
    # between them
    for k, o in enumerate(obstacles):
        if "box" in o:
            lo, hi = np.asarray(o["box"][:d], float), np.asarray(o["box"][d:], float)
            inside = np.all((positions >= lo) & (positions <= hi), axis=1)
        else:
            ball = o.get("sphere", o.get("circle"))
            centre, radius = np.asarray(ball["center"], float), float(ball["radius"])
            inside = np.sqrt(((positions - centre) ** 2).sum(axis=1)) <= radius
        if inside.any():
            hits.append(f"obstacle {k}")
    return hits


# ---- the plan ------------------------------------------------------------------------------

def integrate_segment(A, B, c, R, x0, x1, tau, *, rtol=1e-11):
    """solve_ivp of ẋ = Ax + BR⁻¹Bᵀλ + c, λ̇ = −Aᵀλ from x₀ with the optimal λ(0) = e^{Aᵀτ}d:
    the dense solution and the control u(t) = R⁻¹Bᵀλ(t)."""
    n = A.shape[0]
    Phi, G, k = van_loan(A, B, c, R, tau)
    d = np.linalg.solve(G, x1 - Phi @ x0 - k)
    lam0 = expm(A.T * tau) @ d
    Rinv_Bt = np.linalg.solve(R, B.T)

    def rhs(_t, z):
        x, lam = z[:n], z[n:]
        return np.concatenate([A @ x + B @ (Rinv_Bt @ lam) + c, -A.T @ lam])

    sol = solve_ivp(rhs, (0.0, tau), np.concatenate([x0, lam0]), method="DOP853",
                    rtol=rtol, atol=rtol, dense_output=True)
    assert sol.success, sol.message

    def states(t):
        return sol.sol(np.asarray(t, float))[:n].T

    def controls(t):
        return (Rinv_Bt @ sol.sol(np.asarray(t, float))[n:]).T

    return states, controls


def sampled(doc: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t (T,), x (T, n), u (T, m) from the file's column-oriented samples, in the order of the
    file's state and control names."""
    columns, names = doc["trajectory"], doc["problem"]
    t = np.asarray(columns["t"], float)
    x = np.array([columns[k] for k in names["state_names"]], float).reshape(-1, t.size).T
    u = np.array([columns[k] for k in names["control_names"]], float).reshape(-1, t.size).T
    return t, x, u


def check_plan(doc: dict[str, Any], problem_path: str | Path) -> dict[str, float]:
    """Assert that trajectory.json `doc` is a feasible plan of the problem file, judged
    independently (module docstring). Returns the independently integrated cost and the
    largest deviations seen, for tests that want to look closer."""
    problem = read_problem(problem_path)
    A, B, c, R = system_matrices(problem)
    n = A.shape[0]
    lower = np.asarray(problem["state_bounds"]["lower"], float)
    upper = np.asarray(problem["state_bounds"]["upper"], float)
    pos = list(problem["workspace"]["position_indices"])
    assert doc["status"] == "solved", doc.get("reason")
    wp = np.asarray(doc["waypoints"], float)
    taus = np.array([s["tau"] for s in doc["segments"]], float)
    costs = np.array([s["cost"] for s in doc["segments"]], float)
    assert wp.shape == (taus.size + 1, n)
    assert np.array_equal(wp[0], np.asarray(problem["start"], float)), "does not start at start"
    assert in_goal(problem["goal"], wp[-1]), f"ends outside the goal: {wp[-1].tolist()}"
    step = float(doc["resolved"]["collision_resolution"]) / FINER
    span = upper - lower
    total, worst_end, worst_bound = 0.0, 0.0, 0.0
    limits = control_bounds(problem)
    u_lo, u_hi = np.full(B.shape[1], np.inf), np.full(B.shape[1], -np.inf)
    t_json, x_json, u_json = sampled(doc)
    ends = np.cumsum(taus)
    starts = np.concatenate([[0.0], ends[:-1]])
    for j in range(taus.size):
        states, controls = integrate_segment(A, B, c, R, wp[j], wp[j + 1], taus[j])
        end = states([taus[j]])[0]
        worst_end = max(worst_end, float(np.abs(end - wp[j + 1]).max()))
        assert np.allclose(end, wp[j + 1], atol=STATE_TOL), f"segment {j} misses its waypoint"
        coarse = states(np.linspace(0.0, taus[j], 257))[:, pos]
        length = float(np.linalg.norm(np.diff(coarse, axis=0), axis=1).sum())
        t = np.linspace(0.0, taus[j], max(257, math.ceil(length / step) + 1))
        x, u = states(t), controls(t)
        energy = simpson(np.einsum("ti,ij,tj->t", u, R, u), x=t)
        assert taus[j] + energy == _approx(costs[j]), f"segment {j} costs {taus[j] + energy}"
        total += taus[j] + energy
        out = np.maximum(lower - x, x - upper) / span
        worst_bound = max(worst_bound, float(out.max()))
        assert out.max() <= STATE_TOL, f"segment {j} leaves the state bounds by {out.max():.3g}"
        hits = collisions(problem, x[:, pos])
        assert not hits, f"segment {j} meets {', '.join(hits)}"
        dense = controls(np.linspace(0.0, taus[j], CONTROL_SAMPLES))
        u_lo, u_hi = np.minimum(u_lo, dense.min(axis=0)), np.maximum(u_hi, dense.max(axis=0))
        if limits is not None:
            u_min, u_max = limits
            excess = float(np.max(np.maximum(u_min - dense, dense - u_max) / (u_max - u_min)))
            assert excess <= CONTROL_TOL, f"segment {j} breaks the control bounds by {excess:.3g}"
        # the file's own samples of this segment agree with the integration
        sel = (t_json >= starts[j]) & ((t_json < ends[j]) | (j == taus.size - 1))
        local = np.clip(t_json[sel] - starts[j], 0.0, taus[j])
        assert np.allclose(x_json[sel], states(local), atol=STATE_TOL)
        assert np.allclose(u_json[sel], controls(local), rtol=STATE_TOL, atol=STATE_TOL)
    assert doc["cost"] == _approx(total), "the reported cost is not the integrated cost"
    claims = doc["controls"]
    assert claims["bounds"] == (None if limits is None else {
        "lower": limits[0].tolist(), "upper": limits[1].tolist()})
    for key, value in (("min", u_lo), ("max", u_hi),
                       ("peak_abs", np.maximum(np.abs(u_lo), np.abs(u_hi)))):
        assert np.allclose(claims[key], value, rtol=0, atol=1e-6 * (1 + np.abs(value).max())), key
    assert doc["duration"] == _approx(float(taus.sum()))
    return {"cost": total, "endpoint_error": worst_end, "bound_excess": worst_bound,
            "control_min": u_lo, "control_max": u_hi}


def _approx(value: float):
    import pytest

    return pytest.approx(value, rel=COST_RTOL, abs=1e-9)
