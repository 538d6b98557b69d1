"""The control bounds of a trajectory file, checked on the integrated control u(t) = R⁻¹Bᵀλ(t)
for `dfmt verify` alone: each channel's extremes come from the dense integration (solve_ivp's
dense output) on the fine grid of the bound and obstacle checks, every discrete local extremum
polished by scipy's bounded scalar minimiser. The bounds must hold to the tolerance (relative
to each channel's span upper − lower), and the range the file reports per channel (`controls`:
min, max, peak_abs) must be the integrated one (relative to 1 + |u|). Nothing here comes from
the planner's control-range code."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import DfmtError
from .arrays import array


def control_bounds(problem: dict[str, Any], m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) of the file's `problem.control_bounds`, or None when it has none."""
    bounds = problem.get("control_bounds")
    if bounds is None:
        return None
    where = "problem.control_bounds"
    if not isinstance(bounds, dict):
        raise DfmtError("must be a mapping {lower, upper}", field=where)
    lower = array(bounds.get("lower"), f"{where}.lower", (m,))
    upper = array(bounds.get("upper"), f"{where}.upper", (m,))
    if not np.all(lower < upper):
        raise DfmtError("must have lower < upper in every channel", field=where)
    return lower, upper


def extremes(control, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per channel of `control` (times (T,) → (T, m)): min, max and the times they occur,
    from the samples at `t` with every local extremum among them polished."""
    from scipy.optimize import minimize_scalar  # here: importing it costs every command

    u = control(t)
    m = u.shape[1]
    lo, hi = u.min(axis=0), u.max(axis=0)
    t_lo, t_hi = t[u.argmin(axis=0)], t[u.argmax(axis=0)]
    for j in range(m):
        for sign in (1.0, -1.0):  # maxima of u_j, then maxima of −u_j
            v = sign * u[:, j]
            # a rise then no fall: once per peak, never along a constant stretch
            peaks = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:])) + 1
            for i in peaks:
                res = minimize_scalar(lambda s, j=j, sign=sign: -sign * control(
                    np.array([s]))[0, j], bounds=(t[i - 1], t[i + 1]), method="bounded",
                    options={"xatol": 1e-12 * max(1.0, t[-1])})
                value = sign * -res.fun
                if sign > 0 and value > hi[j]:
                    hi[j], t_hi[j] = value, res.x
                elif sign < 0 and value < lo[j]:
                    lo[j], t_lo[j] = value, res.x
    return lo, hi, t_lo, t_hi


def check_controls(v: Any, pr: Any, where: str, control, t: np.ndarray, tol: float) -> None:
    """The segment's control within the control bounds; its range joins the path's."""
    lo, hi, t_lo, t_hi = extremes(control, t)
    v.control_min = lo if v.control_min is None else np.minimum(v.control_min, lo)
    v.control_max = hi if v.control_max is None else np.maximum(v.control_max, hi)
    if pr.controls is None:
        return
    lower, upper = pr.controls
    span = upper - lower
    excess = np.maximum(lower - lo, hi - upper) / span
    v.record("control_excess", max(float(excess.max()), 0.0))
    j = int(np.argmax(excess))
    above = hi[j] - upper[j] >= lower[j] - lo[j]
    v.check(excess.max() <= tol, where, f"breaks the control bounds: {pr.control_names[j]} = "
            f"{(hi if above else lo)[j]:.9g} at t = {(t_hi if above else t_lo)[j]:.6g} into "
            f"the segment, bounds [{lower[j]:g}, {upper[j]:g}]")


def check_claimed_range(v: Any, doc: dict[str, Any], pr: Any, tol: float) -> None:
    """The file's `controls` record (when present): the integrated range of each channel."""
    claims = doc.get("controls")
    if not isinstance(claims, dict) or v.control_min is None:
        return
    m = pr.B.shape[1]
    peak = np.maximum(np.abs(v.control_min), np.abs(v.control_max))
    for key, value in (("min", v.control_min), ("max", v.control_max), ("peak_abs", peak)):
        if claims.get(key) is None:
            continue
        given = array(claims[key], f"controls.{key}", (m,))
        gap = np.abs(given - value) / (1.0 + np.abs(value))
        v.record("control_range", float(gap.max()))
        j = int(np.argmax(gap))
        v.check(gap.max() <= tol, "controls", f"the file says {key} {pr.control_names[j]} = "
                f"{given[j]:.9g}, the integration gives {value[j]:.9g}")
