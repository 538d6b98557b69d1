"""Result files: trajectory.json (and the PNG, see plot.py), written atomically, never over a
user's earlier result unless asked to."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DfmtError
from .problem import BallGoal, BoxGoal
from .solve import SolveResult

FORMAT = "dfmt-trajectory/1"
# Output samples: at most 1 % of the total duration apart (and every waypoint exactly).
SAMPLE_FRACTION = 0.01


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write via a temporary file in the same directory, then rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    try:
        write(tmp_path)
        os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp's 0600 is for the temporary only
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def refuse_overwrite(paths: list[Path], force: bool) -> None:
    existing = [p for p in paths if p.exists()]
    if existing and not force:
        raise DfmtError(f"{', '.join(str(p) for p in existing)} already exist(s); pass --force "
                        "to overwrite or --out to write elsewhere")


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


def _goal(goal: BallGoal | BoxGoal) -> dict[str, Any]:
    if isinstance(goal, BallGoal):
        return {"center": goal.center.tolist(), "radius": goal.radius}
    return {"lower": goal.lower.tolist(), "upper": goal.upper.tolist()}


def result_document(result: SolveResult) -> dict[str, Any]:
    """The trajectory.json content (see README: every field documented there)."""
    p = result.problem
    cfg = result.config
    plan = result.plan
    th = result.roadmap.threshold
    doc: dict[str, Any] = {
        "format": FORMAT,
        "problem": p.name,
        "source": p.source,
        "status": plan.status,
        "reason": plan.reason or None,
        "cost": _num(plan.cost) if plan.solved else None,
        "duration": None,
        "control_energy": None,
        "start": p.start.tolist(),
        "goal": _goal(p.goal),
        "system": {"name": p.system.name, "n": p.system.n, "m": p.system.m,
                   "A": p.system.A.tolist(), "B": p.system.B.tolist(),
                   "c": p.system.c.tolist(), "R": p.system.R.tolist()},
        "waypoints": [],
        "segments": [],
        "trajectory": {"t": [], "x": [], "u": []},
        "planner": {
            "algorithm": cfg.algorithm,
            "connection": cfg.connection,
            "tau": cfg.tau if cfg.connection == "fixed" else None,
            "samples": int(result.roadmap.samples.states.shape[0]),
            "nodes": int(result.roadmap.nodes.shape[0]),
            "radius": th.value,
            "radius_mode": th.mode,
            "radius_details": th.details,
            "eta": cfg.eta,
            "k0": th.details.get("k0", cfg.k0),
            "seed": cfg.seed,
            "sampler": cfg.sampler,
            "collision_resolution": p.collision_resolution,
            "position_indices": list(p.workspace.position_indices),
        },
        "timing": {k: round(v, 6) for k, v in result.timing.items()},
        "counts": result.counts,
        "notes": list(result.notes),
    }
    traj = result.trajectory
    if traj is not None:
        t, x, u = traj.sample(SAMPLE_FRACTION * traj.duration)
        starts = traj.segment_starts
        doc.update(
            duration=traj.duration,
            control_energy=traj.control_energy,
            waypoints=traj.waypoints.tolist(),
            segments=[{"start_time": float(s), "tau": float(tau), "cost": float(c),
                       "control_energy": float(c - tau)}
                      for s, tau, c in zip(starts, traj.taus, traj.costs, strict=True)],
            trajectory={"t": t.tolist(), "x": x.tolist(), "u": u.tolist()},
        )
        v = result.verification
        if v is not None:
            doc["verification"] = {"resolution": v.resolution, "collision_free": v.collision_free,
                                   "endpoint_error": v.endpoints_error}
    return doc


def write_json(path: Path, doc: dict[str, Any]) -> None:
    def dump(tmp: Path) -> None:
        with tmp.open("w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=1, allow_nan=False, default=_default)
            fh.write("\n")

    atomic_write(path, dump)


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
