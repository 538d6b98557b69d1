"""trajectory.json: a solve's result as a self-describing document (README, "Outputs").

The document carries the whole problem (as a problem file's mapping, explicit matrices), so it
can be re-checked (`dfmt verify`), exported (`dfmt export`) or solved again on its own; the
sampled trajectory is column-oriented, one named list per signal, so
`pandas.DataFrame(doc["trajectory"])` has numeric columns t, <states>, <controls>.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..dynamics.trajectory import initial_costates
from ..planning.solver import SolveResult
from ..provenance import provenance
from ..version import __version__
from ..world.spec import problem_to_dict

FORMAT = "dfmt-trajectory/2"
# Output samples: at most 1 % of the total duration apart (and every waypoint exactly).
SAMPLE_FRACTION = 0.01


def columns(t: np.ndarray, x: np.ndarray, u: np.ndarray, state_names: tuple[str, ...],
            control_names: tuple[str, ...]) -> dict[str, list[float]]:
    """{"t": …, <state name>: …, <control name>: …}: one list per signal."""
    out = {"t": np.asarray(t, dtype=float).tolist()}
    out.update({name: x[:, i].tolist() for i, name in enumerate(state_names)})
    out.update({name: u[:, j].tolist() for j, name in enumerate(control_names)})
    return out


def result_document(result: SolveResult) -> dict[str, Any]:
    """The trajectory.json content (see README: every field documented there)."""
    p = result.problem
    plan = result.plan
    th = result.roadmap.threshold
    s = p.system
    doc: dict[str, Any] = {
        "format": FORMAT,
        "dfmt_version": __version__,
        "created": provenance(),
        "problem": problem_to_dict(p),
        "source": p.source,
        "system_name": s.name,
        "status": plan.status,
        "reason": plan.reason or None,
        "cost": plan.cost if plan.solved else None,
        "duration": None,
        "control_energy": None,
        "waypoints": [],
        "segments": [],
        "trajectory": columns(np.zeros(0), np.zeros((0, s.n)), np.zeros((0, s.m)),
                              s.state_names, s.control_names),
        "cost_threshold": {"value": th.value, "mode": th.mode, "details": th.details},
        "resolved": {"samples": int(result.roadmap.samples.states.shape[0]),
                     "nodes": int(result.roadmap.nodes.shape[0]),
                     "collision_resolution": p.collision_resolution,
                     "position_indices": list(p.workspace.position_indices)},
        "timing": {k: round(v, 6) for k, v in result.timing.items()},
        "wall": {k: round(v, 3) for k, v in result.wall.items()},
        "counts": result.counts,
        "notes": list(result.notes),
        "controls": {"names": list(s.control_names), "bounds": None if p.control_bounds is None
                     else {"lower": p.control_bounds.lower.tolist(),
                           "upper": p.control_bounds.upper.tolist()},
                     "min": None, "max": None, "peak_abs": None, "exact": None,
                     "within_bounds": None},
    }
    traj = result.trajectory
    if traj is not None:
        t, x, u = traj.sample(SAMPLE_FRACTION * traj.duration)
        starts = traj.segment_starts
        lam0 = initial_costates(s, traj.connections())
        doc.update(
            duration=traj.duration,
            control_energy=traj.control_energy,
            waypoints=traj.waypoints.tolist(),
            segments=[{"start_time": float(t0), "tau": float(tau), "cost": float(c),
                       "control_energy": float(c - tau), "costate": lam.tolist()}
                      for t0, tau, c, lam in zip(starts, traj.taus, traj.costs, lam0,
                                                 strict=True)],
            trajectory=columns(t, x, u, s.state_names, s.control_names),
        )
        v = result.verification
        if v is not None:
            doc["controls"].update(min=v.control_min.tolist(), max=v.control_max.tolist(),
                                   peak_abs=np.maximum(np.abs(v.control_min),
                                                       np.abs(v.control_max)).tolist(),
                                   exact=v.control_exact)
            doc["verification"] = {"resolution": v.resolution, "collision_free": v.collision_free,
                                   "endpoint_error": v.endpoints_error}
            doc["controls"]["within_bounds"] = v.within_control_bounds
    if result.refinement is not None:  # refine: shortcut | optimize (README, "Outputs")
        doc["refinement"] = result.refinement.record()
    if result.anytime is not None:  # a time-limited solve: its batches (README, "Outputs")
        doc["anytime"] = result.anytime.record()
        doc["history"] = [b.record() for b in result.history]
    closest = result.closest
    if closest is not None:
        doc["failure"] = {"nodes_reached": int(plan.tree_size),
                          "closest": {"node": closest.node, "state": closest.state.tolist(),
                                      "distance_to_goal": closest.distance,
                                      "cost_to_come": closest.cost_to_come},
                          "hints": result.hints()}
    return doc
