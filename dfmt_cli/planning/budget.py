"""What a run will cost before it allocates: the memory estimate behind `--max-memory`
(limits.py) and the bound on the collision work per edge.

The estimate has four parts, each from the problem and N alone, refined once the cost threshold
r is known:
- samples: N states of n floats, a few copies (candidates, free samples, nodes);
- edges: N × the mean Near⁺ count × `BYTES_PER_EDGE`. The calibrated threshold's mean count is
  k₀ log N by construction; an explicit or theorem threshold's is measured from
  `PROBE_SOURCES` samples once r is known (before that, k₀ log N is a lower bound);
- τ* search: the general search evaluates blocks of 32 768 pairs on a grid of
  ≈ log(100)/log(1.1) + 2 ρ(A) r arrival times (dynamics/global_search.py);
- collision sampling: one planner batch (13 Near⁻ sets, its look-ahead) of edges, each sampled
  at up to 16 + 1.1 · diagonal / resolution points.
The collision resolution itself must be at least diagonal / `MAX_STEPS_PER_DIAGONAL`: finer asks
for more samples per edge than any workspace needs.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..dynamics.system import System
from ..errors import DfmtError
from ..limits import require
from ..world.problem import Problem
from .neighbours import near_forward

# Peak resident memory per Near⁺ edge, measured on the maze (N = 2000 … 12 000: ~220 bytes,
# the edge arrays, their CSR transpose and the exact-evaluation chunks), with a 1.5× margin.
BYTES_PER_EDGE = 320
MAX_STEPS_PER_DIAGONAL = 10_000
PROBE_SOURCES = 16
_PAIR_BLOCK = 32_768  # global_search's working block of pairs
_LOOKAHEAD_SETS = 13  # the planners check the next 12 queue entries' Near⁻ sets with their own


def check_resolution(problem: Problem) -> None:
    """Refuse a collision resolution finer than the workspace allows."""
    res, diag = problem.collision_resolution, problem.workspace_diagonal
    if diag / res > MAX_STEPS_PER_DIAGONAL:
        raise DfmtError(f"is {res:.3g}, finer than the workspace allows: at most "
                        f"{MAX_STEPS_PER_DIAGONAL:,} collision samples per workspace diagonal "
                        f"({diag:.3g}) means at least {diag / MAX_STEPS_PER_DIAGONAL:.3g}",
                        field="planner.collision_resolution")


def default_degree(system: System, k0: float | None, N: int) -> float:
    """The calibrated threshold's mean Near⁺ count, k₀ log N (threshold.py)."""
    from .threshold import default_k0

    return (k0 if k0 is not None else default_k0(system)) * math.log(max(N, 2))


def measured_degree(system: System, points: NDArray, r: float, connection: str,
                    tau: float) -> float:
    """The mean Near⁺ count at threshold r, from `PROBE_SOURCES` of the samples."""
    N = points.shape[0]
    pick = np.unique(np.linspace(0, N - 1, min(N, PROBE_SOURCES)).round().astype(int))
    pairs = near_forward(system, points[pick], points, r, connection=connection, tau=tau,
                         own=pick)
    return pairs.src.size / pick.size


def run_parts(problem: Problem, N: int, degree: float, r: float | None = None
              ) -> dict[str, float]:
    """The memory estimate of a run (module docstring), by part, in bytes."""
    s = problem.system
    edges = N * min(degree, N) + 2.0 * N  # and the start's and the goal's own Near sets
    parts = {"samples": 4.0 * 8 * N * s.n, "edges": edges * BYTES_PER_EDGE}
    if r is not None and s.double_integrator_dim is None:
        grid = math.log(100) / math.log(1.1) + 2.0 * s.spectral_radius * r
        parts["τ* search"] = 4.0 * 8 * min(_PAIR_BLOCK, edges) * grid
    steps = 16 + 1.1 * problem.workspace_diagonal / problem.collision_resolution
    batch = min(edges, _LOOKAHEAD_SETS * max(degree, 1.0))
    parts["collision sampling"] = 4.0 * 8 * batch * steps * s.n
    return parts


def check_run(problem: Problem, N: int, limit: int, *, degree: float | None = None,
              r: float | None = None, concurrent: int = 1, what: str | None = None) -> None:
    """Refuse (exit 2) a run of N samples that cannot fit `limit` bytes; `concurrent` runs of
    it at once (bench workers) must fit together."""
    check_resolution(problem)
    if degree is None:
        degree = default_degree(problem.system, problem.planner.k0, N)
    parts = {k: v * concurrent for k, v in run_parts(problem, N, degree, r).items()}
    who = what or f"a run with N = {N:,} samples"
    if concurrent > 1:
        who += f" on {concurrent} workers at once"
    require(parts, limit, who, "lower --samples" + (" or --workers" if concurrent > 1 else ""))
