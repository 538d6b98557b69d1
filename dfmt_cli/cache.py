"""Obstacle-independent neighbour caches (Section VI): samples over all of M with their Near⁺
sets, costs and arrival times, built once per (system, bounds, sampler, seed, N, variant, r).

File format (numpy .npz, loaded with allow_pickle=False; format version 1):
    samples  float64 (N, n)   candidate states, the first N of the sampler's stream over M
    indptr   int64   (N+1,)   CSR row pointers: the Near⁺ list of sample i is
    indices  int32   (E,)         indices[indptr[i]:indptr[i+1]] (sorted), with
    cost     float64 (E,)         c*(x_i, x_j) < r and
    tau      float64 (E,)         the arrival time of each edge
    meta     str (JSON)       {"format": "dfmt-neighbour-cache", "version": 1,
                               "fingerprint": sha256 of "depends_on", "depends_on": {A, B, c, R,
                               lower, upper, sampler, seed, N, connection, tau, r},
                               "threshold": {mode, details}, "content_sha256": of the arrays,
                               "edges": E, "build_seconds": …, "dfmt_version": …}
Near⁻ is the transpose. Start and goal are never stored: a solve adds them with their own Near
sets. A solve with a cache drops the samples that collide with its obstacles, keeps the edges
between the others, and plans; its result is identical to an uncached solve on the same samples
(the free ones, in order) with the same threshold.

Policy: a solve with a cache uses the cache's own samples, seed, sampler and threshold, and says
so when the problem asks for something else; a different system, state space or connection
variant is refused (exit code 2), as is a file that is truncated, corrupt or of an unknown
version.
"""

from __future__ import annotations

import hashlib
import json
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import __version__
from .errors import CacheError
from .neighbours import NeighbourGraph, PairSet, concat, near_forward
from .output import atomic_write
from .problem import PlannerConfig, Problem
from .radius import CostThreshold, choose_threshold
from .sampling import SampleSet, draw_candidates
from .solve import Progress, Roadmap, connect_extras

FORMAT = "dfmt-neighbour-cache"
VERSION = 1
ARRAYS = ("samples", "indptr", "indices", "cost", "tau")


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def dependencies(problem: Problem, *, sampler: str, seed: int, N: int, connection: str,
                 tau: float | None, r: float) -> dict[str, Any]:
    """Everything a cache's content depends on (floats as repr-exact JSON numbers)."""
    s = problem.system
    return {"A": s.A.tolist(), "B": s.B.tolist(), "c": s.c.tolist(), "R": s.R.tolist(),
            "lower": problem.bounds.lower.tolist(), "upper": problem.bounds.upper.tolist(),
            "sampler": sampler, "seed": int(seed), "N": int(N), "connection": connection,
            "tau": float(tau) if connection == "fixed" else None, "r": float(r)}


def fingerprint(deps: dict[str, Any]) -> str:
    return hashlib.sha256(_canonical(deps).encode()).hexdigest()


def _content_hash(arrays: dict[str, NDArray]) -> str:
    h = hashlib.sha256()
    for name in ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class BuildReport:
    path: Path
    samples: int
    edges: int
    bytes: int
    seconds: float
    threshold: CostThreshold


def build_cache(problem: Problem, config: PlannerConfig, path: Path, *,
                progress: Progress | None = None) -> BuildReport:
    """Draw N candidates over the whole of M (no obstacle checks), compute every Near⁺ list
    with costs and arrival times, and write the cache atomically to `path`."""
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    N = config.samples
    say(f"drawing {N} samples over M")
    states = draw_candidates(problem.bounds, config.sampler, config.seed, N)
    say("choosing the cost threshold")
    # obstacle-independent: M_free is all of M here
    threshold = choose_threshold(problem.system, config, states, problem.bounds.volume)
    say(f"neighbours of {N} samples ({threshold.describe()})")
    pairs = near_forward(problem.system, states, states, threshold.value,
                         connection=config.connection, tau=config.tau, same_set=True,
                         progress=progress)
    order = np.lexsort((pairs.dst, pairs.src))
    arrays = {
        "samples": np.ascontiguousarray(states, dtype=np.float64),
        "indptr": np.searchsorted(pairs.src[order], np.arange(N + 1)).astype(np.int64),
        "indices": pairs.dst[order].astype(np.int32),
        "cost": pairs.cost[order].astype(np.float64),
        "tau": pairs.tau[order].astype(np.float64),
    }
    deps = dependencies(problem, sampler=config.sampler, seed=config.seed, N=N,
                        connection=config.connection, tau=config.tau, r=threshold.value)
    seconds = time.perf_counter() - t0
    meta = {"format": FORMAT, "version": VERSION, "fingerprint": fingerprint(deps),
            "depends_on": deps, "threshold": {"mode": threshold.mode,
                                              "details": threshold.details},
            "content_sha256": _content_hash(arrays), "edges": int(pairs.src.size),
            "cost_evaluations": int(pairs.evaluated), "build_seconds": seconds,
            "system_name": problem.system.name, "dfmt_version": __version__}

    def save(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            np.savez(fh, meta=np.array(_canonical(meta)), **arrays)

    say(f"writing {path}")
    atomic_write(path, save)
    return BuildReport(path, N, int(pairs.src.size), path.stat().st_size, seconds, threshold)


@dataclass(frozen=True)
class NeighbourCache:
    path: Path
    meta: dict[str, Any]
    samples: NDArray
    indptr: NDArray
    indices: NDArray
    cost: NDArray
    tau: NDArray

    @property
    def deps(self) -> dict[str, Any]:
        return self.meta["depends_on"]

    @property
    def r(self) -> float:
        return float(self.deps["r"])


def _corrupt(path: Path, why: str) -> CacheError:
    return CacheError(f"is not a usable neighbour cache: {why}", source=str(path))


def load_cache(path: Path) -> NeighbourCache:
    """Read and fully validate a cache file (never unpickles anything)."""
    path = Path(path)
    if not path.is_file():
        raise CacheError("no such cache file", source=str(path))
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in ("meta", *ARRAYS) if k not in npz.files]
            if missing:
                raise _corrupt(path, f"missing array(s) {', '.join(missing)}")
            meta_raw = npz["meta"]
            arrays = {k: npz[k] for k in ARRAYS}
    except CacheError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise _corrupt(path, f"it cannot be read as a .npz archive ({exc})") from None
    try:
        meta = json.loads(str(meta_raw[()]))
    except (ValueError, TypeError) as exc:
        raise _corrupt(path, f"its metadata is not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _corrupt(path, "it is not a dfmt neighbour cache (wrong 'format')")
    if meta.get("version") != VERSION:
        raise CacheError(f"has format version {meta.get('version')!r}; this dfmt reads version "
                         f"{VERSION}: rebuild it with `dfmt cache build`", source=str(path))
    deps = meta.get("depends_on")
    if not isinstance(deps, dict) or fingerprint(deps) != meta.get("fingerprint"):
        raise _corrupt(path, "its fingerprint does not match its recorded dependencies")
    if _content_hash(arrays) != meta.get("content_sha256"):
        raise _corrupt(path, "its arrays do not match their checksum (truncated or modified)")
    N = int(deps["N"])
    n = len(deps["lower"])
    s, indptr, idx = arrays["samples"], arrays["indptr"], arrays["indices"]
    E = idx.size
    ok = (s.shape == (N, n) and indptr.shape == (N + 1,) and indptr[0] == 0
          and indptr[-1] == E and np.all(np.diff(indptr) >= 0)
          and arrays["cost"].shape == (E,) and arrays["tau"].shape == (E,)
          and (E == 0 or (idx.min() >= 0 and idx.max() < N)))
    if not ok:
        raise _corrupt(path, "its arrays are inconsistent with each other")
    return NeighbourCache(path, meta, s, indptr, idx.astype(np.int64), arrays["cost"],
                          arrays["tau"])


def _fmt(value: Any) -> str:
    return np.array2string(np.asarray(value, dtype=float), separator=", ", max_line_width=1000,
                           formatter={"float_kind": lambda v: f"{v:.10g}"}).replace("\n", "")


def check_compatible(cache: NeighbourCache, problem: Problem) -> None:
    """Refuse a cache built for another system, state space or connection variant."""
    deps = cache.deps
    ours = dependencies(problem, sampler=deps["sampler"], seed=deps["seed"], N=deps["N"],
                        connection=problem.planner.connection, tau=problem.planner.tau,
                        r=deps["r"])
    names = {"A": "A", "B": "B", "c": "c", "R": "R", "lower": "state_bounds.lower",
             "upper": "state_bounds.upper"}
    for key, label in names.items():
        a, b = np.asarray(deps[key], dtype=float), np.asarray(ours[key], dtype=float)
        if a.shape != b.shape or not np.array_equal(a, b):
            raise CacheError(f"was built for {label} = {_fmt(a)} but the problem has "
                             f"{label} = {_fmt(b)}", source=str(cache.path))
    if deps["connection"] != ours["connection"]:
        raise CacheError(f"was built for connection '{deps['connection']}' but the problem "
                         f"asks for '{ours['connection']}'", source=str(cache.path))
    if deps["connection"] == "fixed" and deps["tau"] != ours["tau"]:
        raise CacheError(f"was built for tau = {deps['tau']} but the problem asks for tau = "
                         f"{ours['tau']}", source=str(cache.path))


def roadmap_from_cache(path: Path, problem: Problem) -> tuple[Roadmap, str]:
    """The roadmap of an uncached solve, from a cache: drop colliding samples, keep their
    edges, connect start and goal. Returns it with a message on what the cache decided."""
    t0 = time.perf_counter()
    cache = load_cache(path)
    check_compatible(cache, problem)
    deps = cache.deps
    N = int(deps["N"])
    free = ~problem.workspace.in_collision(cache.samples)
    keep = np.flatnonzero(free)
    new_index = np.full(N, -1, dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    src = np.repeat(np.arange(N, dtype=np.int64), np.diff(cache.indptr))
    both = free[src] & free[cache.indices]
    ss = PairSet(new_index[src[both]], new_index[cache.indices[both]], cache.cost[both],
                 cache.tau[both], evaluated=0)
    samples = SampleSet(states=cache.samples[keep], drawn=N, box_volume=problem.bounds.volume)
    t1 = time.perf_counter()
    nodes, extra, start, goal_node = connect_extras(problem, problem.planner, samples.states,
                                                    cache.r)
    graph = NeighbourGraph.from_pairs(nodes.shape[0], concat([ss, extra]))
    built = cache.meta["threshold"]
    th = CostThreshold(cache.r, "cache", {**built.get("details", {}), "samples_in_cache": N})
    notes = [f"neighbour cache {path}: {N} samples over M (sampler {deps['sampler']}, seed "
             f"{deps['seed']}), {keep.size} collision-free here, r = {cache.r:.6g} "
             f"({built['mode']} when built)"]
    cfg = problem.planner
    ignored = [f"{k} = {v}" for k, v, own in (("samples", cfg.samples, N),
                                              ("seed", cfg.seed, deps["seed"]),
                                              ("sampler", cfg.sampler, deps["sampler"]))
               if v != own]
    if cfg.radius is not None and cfg.radius != cache.r:
        ignored.append(f"radius = {cfg.radius}")
    if ignored:
        notes.append("the cache's own samples and threshold are used, not the requested "
                     + ", ".join(ignored))
    timing = {"cache_load": t1 - t0, "neighbours": time.perf_counter() - t1}
    roadmap = Roadmap(samples, nodes, start, goal_node, th, graph,
                      cost_evaluations=extra.evaluated, notes=tuple(notes), timing=timing)
    return roadmap, "; ".join(notes)
