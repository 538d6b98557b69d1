"""timeseries.png: x(t) and u(t) of the solution against time.

Panels: the position states, the other states (when there are any), the controls. Each signal
is drawn from the steering core segment by segment (eqns exptraj and optu), so the controls'
jumps at waypoints show as breaks; waypoint times are dotted lines with the states marked on
them, and the largest |u| is marked and written in the controls panel's title. Control bounds
(when the problem has them) are dashed lines in each control's colour.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..dynamics.trajectory import sample_connections
from ..files import atomic_write
from ..planning.solver import SolveResult

_PER_SEGMENT = 200


def _signal(names: tuple[str, ...], units: tuple[str, ...], i: int) -> str:
    return f"{names[i]} [{units[i]}]" if units[i] else names[i]


def timeseries_figure(result: SolveResult) -> Figure:
    """timeseries.png's figure for a solved result (module docstring)."""
    traj = result.trajectory
    if traj is None:
        raise ValueError("a failed solve has no trajectory to plot")
    s = result.problem.system
    f = np.linspace(0.0, 1.0, _PER_SEGMENT)
    xs, us = sample_connections(s, traj.connections(), f)  # (K, S, n), (K, S, m)
    K = traj.taus.size
    starts = traj.segment_starts
    t = starts[:, None] + traj.taus[:, None] * f[None, :]
    # a NaN after each segment: u may jump at a waypoint, and x is drawn per segment alike
    gap = np.full((K, 1), np.nan)
    t_plot = np.concatenate([t, gap], axis=1).ravel()
    x_plot = np.concatenate([xs, np.full((K, 1, s.n), np.nan)], axis=1).reshape(-1, s.n)
    u_plot = np.concatenate([us, np.full((K, 1, s.m), np.nan)], axis=1).reshape(-1, s.m)
    wp_t = np.concatenate([starts, [traj.duration]])
    pos = list(result.problem.workspace.position_indices)
    groups = [("position", pos), ("other states", [i for i in range(s.n) if i not in pos])]
    groups = [g for g in groups if g[1]]
    fig = Figure(figsize=(10, 2.9 * (len(groups) + 1) + 0.6), layout="constrained")
    axes = fig.subplots(len(groups) + 1, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (what, idx) in zip(axes, groups, strict=False):
        for i in idx:
            line, = ax.plot(t_plot, x_plot[:, i], lw=1.6, label=_signal(s.state_names,
                                                                         s.state_units, i))
            ax.plot(wp_t, traj.waypoints[:, i], "o", color=line.get_color(), markersize=4)
        shared = {s.state_units[i] for i in idx}
        ax.set_ylabel(f"{what} [{shared.pop()}]" if len(shared) == 1 and "" not in shared
                      else what)
        ax.set_title(f"{what}: x(t) (dots: waypoints)", fontsize=9, loc="left")
    ax = axes[-1]
    bounds = result.problem.control_bounds
    colours = [ax.plot(t_plot, u_plot[:, j], lw=1.6,
                       label=_signal(s.control_names, s.control_units, j))[0].get_color()
               for j in range(s.m)]
    if bounds is not None:  # channels with the same bounds share one pair of lines
        groups: dict[tuple[float, float], list[int]] = {}
        for j in range(s.m):
            groups.setdefault((float(bounds.lower[j]), float(bounds.upper[j])), []).append(j)
        for (low, high), channels in groups.items():
            colour = colours[channels[0]] if len(channels) == 1 else "0.25"
            for k, value in enumerate((low, high)):
                ax.axhline(value, color=colour, lw=1.1, ls="--", zorder=1, label=None if k else
                           f"bounds of {', '.join(s.control_names[j] for j in channels)}")
    flat = np.abs(us).reshape(-1, s.m)
    k = int(np.nanargmax(flat.max(axis=1)))
    j = int(np.argmax(flat[k]))
    t_peak, u_peak = float(t.ravel()[k]), float(us.reshape(-1, s.m)[k, j])
    ax.plot(t_peak, u_peak, "v" if u_peak < 0 else "^", color="k", markersize=9, clip_on=False,
            zorder=5, label=f"peak |u|: {abs(u_peak):.4g}")
    ax.set_ylabel("controls")
    ax.set_title(f"controls: u(t); peak |u| = {abs(u_peak):.4g} ({s.control_names[j]} at "
                 f"t = {t_peak:.4g})" + ("; dashed: control bounds" if bounds is not None
                                         else ""), fontsize=9, loc="left")
    ax.set_xlabel("t [s]")
    for ax in axes:
        for tw in wp_t:
            ax.axvline(tw, color="0.6", lw=0.7, ls=":", zorder=0)
        ax.grid(alpha=0.25)
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    ax.set_xlim(0.0, traj.duration)
    text = (f"{result.problem.name}: cost {traj.cost:.6g} = duration {traj.duration:.6g} + "
            f"control energy {traj.control_energy:.6g}; {K} segments (dotted: waypoint times)")
    fig.suptitle("\n".join(textwrap.wrap(text, 110)), fontsize=10)
    return fig


def render_timeseries(result: SolveResult, path: Path) -> None:
    """Write timeseries.png for a solved result (atomically)."""
    fig = timeseries_figure(result)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
