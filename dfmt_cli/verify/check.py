"""`dfmt verify`: re-check a trajectory.json on its own, trusting nothing it claims.

Everything comes from the file: the system (A, B, c, R), the state bounds, the obstacles, the
start and the goal (its `problem` block), and per segment the waypoints, the arrival time τ,
the reported cost and the costate λ(0) that fixes the control u(t) = R⁻¹Bᵀλ(t),
λ̇ = −Aᵀλ (the paper's eqn optu with λ(t) = e^{Aᵀ(τ−t)}d). This module shares no code with
the planner (it imports no dfmt module but the error type): it integrates

    ẋ = A x + B u(t) + c,   λ̇ = −Aᵀλ,   J̇ = 1 + uᵀRu

with scipy's solve_ivp (DOP853) from each segment's first waypoint and checks that

- the path starts at the start and ends in the goal; the segments follow each other in time;
- each segment ends at the next waypoint, and costs τ + ∫uᵀRu dt as the file says;
- the file's samples of x(t) and u(t) are the integrated ones;
- the integrated trajectory stays inside the state bounds and outside every obstacle (closed
  sets), tested on a polyline whose positions are at most `resolution` apart (default: the
  planner's collision resolution / 10): shapely in 2-D, exact segment tests in 1-D and 3-D;
- with control bounds (`problem.control_bounds`), the integrated control stays within them
  (controls.py: the extremes of each channel on the fine grid, polished), and the file's
  reported range of each channel (`controls`: min, max, peak_abs) is the integrated one;
- the reported cost, duration and control energy are the integrated ones.

Each failed check is one `Finding`; an unreadable file raises DfmtError (exit code 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DfmtError
from .arrays import array, read_json_file
from .controls import check_claimed_range, check_controls, control_bounds
from .geometry import in_goal, obstacle_hits

FORMAT = "dfmt-trajectory/2"
TOLERANCE = 1e-6  # relative: states to the state bounds' span, costs to the cost
FINER = 10  # the default resolution: the planner's collision resolution / FINER
_RTOL = 1e-11  # solve_ivp; reproduces closed-form connections to ~1e-9 on the shipped problems


@dataclass(frozen=True)
class Finding:
    """One failed check: which part of the file, and what is wrong with it."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}"


@dataclass
class Verdict:
    """The outcome of `verify_document`: the failed checks and the figures behind the rest."""

    findings: list[Finding] = field(default_factory=list)
    checks: int = 0
    segments: int = 0
    reported_cost: float = math.nan
    integrated_cost: float = math.nan
    resolution: float = math.nan
    worst: dict[str, float] = field(default_factory=dict)
    control_min: np.ndarray | None = None  # per channel, along the whole path
    control_max: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return not self.findings

    def check(self, passed: bool, where: str, message: str) -> None:
        self.checks += 1
        if not passed:
            self.findings.append(Finding(where, message))

    def record(self, key: str, value: float) -> None:
        self.worst[key] = max(self.worst.get(key, 0.0), float(value))


# ---- reading: plain arrays, each checked for shape and finiteness ---------------------------

def _get(obj: object, key: str, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise DfmtError("is missing", field=f"{where}.{key}" if where else key)
    return obj[key]


@dataclass(frozen=True)
class _Problem:
    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    R: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    pos: list[int]
    obstacles: list[dict[str, Any]]
    start: np.ndarray
    goal: dict[str, Any]
    state_names: list[str]
    control_names: list[str]
    controls: tuple[np.ndarray, np.ndarray] | None = None  # (lower, upper) control bounds


def _problem(doc: dict[str, Any]) -> _Problem:
    p = _get(doc, "problem", "")
    system = _get(p, "system", "problem")
    A = array(_get(system, "A", "problem.system"), "problem.system.A", (None, None))
    n = A.shape[0]
    B = array(_get(system, "B", "problem.system"), "problem.system.B", (n, None))
    m = B.shape[1]
    c = array(_get(system, "c", "problem.system"), "problem.system.c", (n,))
    R = array(_get(system, "R", "problem.system"), "problem.system.R", (m, m))
    bounds = _get(p, "state_bounds", "problem")
    lower = array(_get(bounds, "lower", "problem.state_bounds"), "problem.state_bounds.lower",
                   (n,))
    upper = array(_get(bounds, "upper", "problem.state_bounds"), "problem.state_bounds.upper",
                   (n,))
    workspace = _get(p, "workspace", "problem")
    pos = array(_get(workspace, "position_indices", "problem.workspace"),
                 "problem.workspace.position_indices", (None,))
    if not (1 <= pos.size <= 3 and np.all(pos == np.round(pos)) and np.all((pos >= 0) & (pos < n))):
        raise DfmtError(f"must be 1 to 3 state indices in 0 … {n - 1}",
                        field="problem.workspace.position_indices")
    obstacles = workspace.get("obstacles") or []
    if not isinstance(obstacles, list):
        raise DfmtError("must be a list", field="problem.workspace.obstacles")
    names = [p.get("state_names") or [f"x{i}" for i in range(n)],
             p.get("control_names") or [f"u{j}" for j in range(m)]]
    return _Problem(A, B, c, R, lower, upper, [int(i) for i in pos], obstacles,
                    array(_get(p, "start", "problem"), "problem.start", (n,)),
                    _get(p, "goal", "problem"), *names, control_bounds(p, m))


# ---- the checks ---------------------------------------------------------------------------------

def _integrate(pr: _Problem, x0: np.ndarray, lam0: np.ndarray, tau: float):
    """Dense solution of (x, λ, J) over [0, τ] and the control u(t) = R⁻¹Bᵀλ(t)."""
    n = pr.A.shape[0]
    gain = np.linalg.solve(pr.R, pr.B.T)  # R⁻¹Bᵀ

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        u = gain @ z[n:2 * n]
        return np.concatenate([pr.A @ z[:n] + pr.B @ u + pr.c, -pr.A.T @ z[n:2 * n],
                               [1.0 + u @ pr.R @ u]])

    scale = max(1.0, float(np.abs(x0).max()), float(np.abs(lam0).max()))
    from scipy.integrate import solve_ivp  # here: importing it costs every command 0.4 s

    sol = solve_ivp(rhs, (0.0, tau), np.concatenate([x0, lam0, [0.0]]), method="DOP853",
                    rtol=_RTOL, atol=_RTOL * scale, dense_output=True)
    if not sol.success:
        raise DfmtError(f"cannot be integrated ({sol.message})", field="segments")
    return sol, gain


def _fine_times(sol, tau: float, pos: list[int], resolution: float) -> np.ndarray:
    """Times at which consecutive positions are at most about `resolution` apart (refined
    once from the measured arc length)."""
    t = np.linspace(0.0, tau, 257)
    p = sol.sol(t)[pos].T
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return np.linspace(0.0, tau, max(257, math.ceil(1.25 * length / resolution) + 1))


def _check_segment(v: Verdict, pr: _Problem, k: int, x0: np.ndarray, x1: np.ndarray,
                   seg: dict[str, Any], samples: tuple[np.ndarray, ...], u_before: np.ndarray,
                   resolution: float, tol: float) -> tuple[float, np.ndarray]:
    """Check segment k; returns its integrated cost and its control at the end. `samples`
    are the file's (local t, x, u, at the start waypoint); `u_before` is the previous
    segment's final control, which a sample at the start waypoint may carry instead."""
    n = pr.A.shape[0]
    where = f"segment {k}"
    tau = float(array(seg.get("tau"), f"segments[{k}].tau", ()))
    cost = float(array(seg.get("cost"), f"segments[{k}].cost", ()))
    lam0 = array(seg.get("costate"), f"segments[{k}].costate", (n,))
    v.check(tau > 0, where, f"has a non-positive arrival time τ = {tau:g}")
    if not tau > 0:
        return math.nan, u_before
    sol, gain = _integrate(pr, x0, lam0, tau)
    span = pr.upper - pr.lower
    end = sol.sol(tau)
    miss = np.abs(end[:n] - x1) / span
    v.record("end_state", miss.max())
    i = int(np.argmax(miss))
    v.check(miss.max() <= tol, where, f"ends {abs(end[i] - x1[i]):.3g} away from waypoint {k + 1}"
            f" in {pr.state_names[i]} (integrated {end[i]:.9g}, the file says {x1[i]:.9g})")
    integrated = float(end[-1])
    v.record("segment_cost", abs(integrated - cost) / max(abs(cost), 1e-300))
    v.check(abs(integrated - cost) <= tol * abs(cost), where,
            f"costs {integrated:.9g} by integration (τ + ∫uᵀRu dt), the file says {cost:.9g}")
    # the state bounds and the obstacles along the fine polyline
    t = _fine_times(sol, tau, pr.pos, resolution)
    z = sol.sol(t)
    x = z[:n].T
    excess = np.maximum(pr.lower - x, x - pr.upper) / span
    j, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
    v.record("bound_excess", max(excess.max(), 0.0))
    v.check(excess.max() <= tol, where, f"leaves the state bounds at t = {t[j]:.6g} into the "
            f"segment: {pr.state_names[i]} = {x[j, i]:.9g}, bounds [{pr.lower[i]:g}, "
            f"{pr.upper[i]:g}]")
    points = x[:, pr.pos]
    for o, obstacle in enumerate(pr.obstacles):
        hit = np.flatnonzero(obstacle_hits(obstacle, f"problem.workspace.obstacles[{o}]",
                                            points))
        v.check(hit.size == 0, where, f"meets problem.workspace.obstacles[{o}] near t = "
                f"{t[hit[0]] if hit.size else 0:.6g} into the segment")
    check_controls(v, pr, where, lambda s: (gain @ sol.sol(s)[n:2 * n]).T, t, tol)
    # the file's own samples of this segment
    ts, xs, us, at_start = samples
    if ts.size:
        zs = sol.sol(ts)
        dx = np.abs(xs - zs[:n].T) / span
        u_true = (gain @ zs[n:2 * n]).T
        du = np.abs(us - u_true) / (1.0 + np.abs(u_true))
        # at the waypoint itself u jumps: either side's value is the control there
        du[at_start] = np.minimum(du[at_start], np.abs(us[at_start] - u_before) /
                                  (1.0 + np.abs(u_before)))
        v.record("sample_state", dx.max())
        v.record("sample_control", du.max())
        a, b = np.unravel_index(int(np.argmax(dx)), dx.shape)
        v.check(dx.max() <= tol, where, f"the file's x(t) differs from the integration: "
                f"{pr.state_names[b]} = {xs[a, b]:.9g} at t = {ts[a]:.6g} into the segment, "
                f"integrated {zs[b, a]:.9g}")
        a, b = np.unravel_index(int(np.argmax(du)), du.shape)
        v.check(du.max() <= tol, where, f"the file's u(t) differs from the control its costate "
                f"fixes: {pr.control_names[b]} = {us[a, b]:.9g} at t = {ts[a]:.6g} into the "
                f"segment, R⁻¹Bᵀλ(t) = {u_true[a, b]:.9g}")
    return integrated, gain @ end[n:2 * n]


def _samples(doc: dict[str, Any], pr: _Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    columns = _get(doc, "trajectory", "")
    t = array(_get(columns, "t", "trajectory"), "trajectory.t", (None,))
    x = np.column_stack([array(_get(columns, k, "trajectory"), f"trajectory.{k}", (t.size,))
                         for k in pr.state_names]) if t.size else np.zeros((0, pr.A.shape[0]))
    u = np.column_stack([array(_get(columns, k, "trajectory"), f"trajectory.{k}", (t.size,))
                         for k in pr.control_names]) if t.size else np.zeros((0, pr.B.shape[1]))
    return t, x, u


def verify_document(doc: dict[str, Any], *, resolution: float | None = None,
                    tolerance: float = TOLERANCE) -> Verdict:
    """Re-check a trajectory.json document (see the module docstring).

    Parameters
    ----------
    doc : dict
        The parsed file.
    resolution : float, optional
        The largest position step of the obstacle and bound checks (default: the file's
        collision resolution / 10).
    tolerance : float
        Relative tolerance of the state, control and cost comparisons.

    Returns
    -------
    Verdict
        ``verdict.ok`` and one `Finding` per failed check.
    """
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else None
        raise DfmtError(f"is not a dfmt trajectory file (format {got!r}, expected '{FORMAT}')")
    v = Verdict()
    if doc.get("status") != "solved":
        v.check(False, "status", f"the file records no path ({doc.get('reason') or 'failed'})")
        return v
    pr = _problem(doc)
    n = pr.A.shape[0]
    wp = array(_get(doc, "waypoints", ""), "waypoints", (None, n))
    segments = _get(doc, "segments", "")
    if not isinstance(segments, list) or len(segments) < 1 or len(segments) != len(wp) - 1:
        raise DfmtError("must hold one segment per pair of consecutive waypoints",
                        field="segments")
    if resolution is None:
        resolved = array(_get(_get(doc, "resolved", ""), "collision_resolution", "resolved"),
                          "resolved.collision_resolution", ())
        resolution = float(resolved) / FINER
    if not resolution > 0:
        raise DfmtError(f"must be positive, got {resolution:g}", field="resolution")
    v.segments, v.resolution = len(segments), resolution
    scale = np.maximum(np.abs(pr.start), 1.0)
    v.check(bool(np.all(np.abs(wp[0] - pr.start) <= 1e-12 * scale)), "start",
            f"the path starts at {wp[0].tolist()}, not at the problem's start "
            f"{pr.start.tolist()}")
    v.check(in_goal(pr.goal, wp[-1]), "goal",
            f"the path ends at {wp[-1].tolist()}, outside the goal region")
    t, x, u = _samples(doc, pr)
    taus = np.array([float(array(s.get("tau") if isinstance(s, dict) else None,
                                  f"segments[{k}].tau", ())) for k, s in enumerate(segments)])
    ends = np.cumsum(taus)
    starts = np.concatenate([[0.0], ends[:-1]])
    for k, seg in enumerate(segments):
        t0 = float(array(seg.get("start_time"), f"segments[{k}].start_time", ()))
        v.check(abs(t0 - starts[k]) <= 1e-9 * max(1.0, ends[-1]), f"segment {k}",
                f"starts at t = {t0:.9g}, but the arrival times before it add up to "
                f"{starts[k]:.9g}")
    v.check(t.size > 0 and t[0] == 0 and abs(t[-1] - ends[-1]) <= 1e-9 * ends[-1]
            and bool(np.all(np.diff(t) >= 0)), "trajectory",
            f"its samples must run from t = 0 to the duration {ends[-1]:.9g} in order")
    # A sample at a waypoint carries the control of the segment that starts there (the file's
    # convention), whichever side of the waypoint's time rounding has put it.
    slack = 1e-9 * max(1.0, float(ends[-1]))
    owner = np.clip(np.searchsorted(starts - slack, t, side="right") - 1, 0, len(segments) - 1)
    total, u_end = 0.0, np.full(pr.B.shape[1], np.nan)
    for k, seg in enumerate(segments):
        mine = owner == k
        local = np.clip(t[mine] - starts[k], 0.0, taus[k])
        at_start = (np.abs(t[mine] - starts[k]) <= slack) & (k > 0)
        cost, u_end = _check_segment(v, pr, k, wp[k], wp[k + 1], seg,
                                     (local, x[mine], u[mine], at_start), u_end, resolution,
                                     tolerance)
        total += cost
    v.integrated_cost = total
    check_claimed_range(v, doc, pr, tolerance)
    for key, value in (("cost", total), ("duration", float(ends[-1])),
                       ("control_energy", total - float(ends[-1]))):
        given = doc.get(key)
        ok = isinstance(given, int | float) and abs(given - value) <= tolerance * abs(total)
        v.check(ok, key, f"the file says {given}, the integration gives {value:.9g}")
        if key == "cost" and isinstance(given, int | float):
            v.reported_cost = float(given)
    return v


def verify_file(path: str | Path, *, resolution: float | None = None,
                tolerance: float = TOLERANCE) -> Verdict:
    """Re-check the trajectory.json at `path` on its own (`verify_document`).

    Parameters
    ----------
    path : str or Path
    resolution : float, optional
        The largest position step of the bound and obstacle checks (default: the file's
        collision resolution / 10).
    tolerance : float
        Relative tolerance of the state, control and cost comparisons.

    Returns
    -------
    Verdict
        ``ok``, ``findings`` (one per failed check), ``checks``, the integrated cost.

    Raises
    ------
    DfmtError
        When the file is not a readable trajectory file.

    Examples
    --------
    >>> import tempfile
    >>> from dfmt_cli import load_problem, solve, verify_trajectory, write_outputs
    >>> out = write_outputs(solve(load_problem("problems/free_di2.yaml").with_planner(
    ...     samples=300)), tempfile.mkdtemp(), plot=False)
    >>> verdict = verify_trajectory(out[0])
    >>> verdict.ok, verdict.findings
    (True, [])
    """
    source = str(path)
    doc = read_json_file(path)
    try:
        return verify_document(doc, resolution=resolution, tolerance=tolerance)
    except DfmtError as err:
        raise err.located(source) from None
