"""The batches of an anytime solve (planning/anytime.py): how large each one is, and the
history records of the plans they made."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

FIRST_BATCH = 250  # N of the first batch: ~0.1 s on the shipped problems' systems
GROWTH = 4.0  # N at most quadruples from batch to batch
MIN_GROWTH = 1.25  # a last batch smaller than this much growth is not started
SAFETY = 1.2  # how pessimistic the prediction of the next batch's seconds is
# ... and for a batch predicted to run longer than LONG_BATCH seconds: the 60 s maze solves'
# last batches (90 000–125 000 samples, 4–5 GB) ran 1.02–1.55× their prediction on the
# reference machine, whose memory beyond ~3.5 GB took 20× longer to touch first (README,
# "Anytime planning"); no batch of a budget up to 12 s is that long
LONG_BATCH, SAFETY_LONG = 10.0, 1.6


@dataclass(frozen=True)
class Batch:
    """One entry of the history: a plan on the first N samples at threshold r."""

    index: int
    N: int
    r: float
    k0: float | None  # the neighbour-count constant the threshold was set for
    role: str  # "batch", or "probe": the same samples at half the neighbour count
    status: str  # "solved" | "failed" | "abandoned"
    cost: float | None
    found_at: float | None  # seconds since planning started, when the plan was complete
    seconds: float  # what this plan took
    edges: int
    cost_evaluations: int  # new exact cost evaluations (carried pairs cost none)
    collision_checks: int  # edges rolled out and checked (carried verdicts cost none)

    def record(self) -> dict[str, Any]:
        return {"batch": self.index, "role": self.role, "N": self.N, "r": self.r,
                "k0": self.k0, "status": self.status, "cost": self.cost,
                "found_at": None if self.found_at is None else round(self.found_at, 4),
                "seconds": round(self.seconds, 4), "edges": self.edges,
                "cost_evaluations": self.cost_evaluations,
                "collision_checks": self.collision_checks}


@dataclass(frozen=True)
class AnytimeRun:
    """How an anytime solve went: its budget, every plan it made, which one it returned."""

    time_limit: float
    history: tuple[Batch, ...]
    returned: int | None  # position in `history` of the returned plan
    stopped: str  # why no further batch ran
    elapsed: float  # seconds from the start of planning to the return
    warm_up: float  # seconds spent loading the compiled kernels before the clock started
    notes: tuple[str, ...] = ()

    def describe(self) -> list[str]:
        """What the run did, for people: a line on the whole, then one per plan."""
        done = [b for b in self.history if b.role == "batch" and b.status != "abandoned"]
        sizes = f"N = {done[0].N:,} … {done[-1].N:,}" if done else "none finished"
        lines = [f"{len(done)} batches in {self.elapsed:.3f}s of the {self.time_limit:g}s limit "
                 f"({sizes}); stopped: {self.stopped}"]
        for i, b in enumerate(self.history):
            found = "abandoned" if b.status == "abandoned" else (
                f"{b.cost:.6g}" if b.cost is not None else "no path")
            at = f" at {b.found_at:.3f}s" if b.found_at is not None else ""
            r = f", r = {b.r:.4g}" if math.isfinite(b.r) else ""  # none yet when abandoned
            lines.append(f"{b.role} {b.index + 1}: N = {b.N:,}{r}: {found}{at}"
                         + ("  ← returned" if i == self.returned else ""))
        return lines

    def record(self) -> dict[str, Any]:
        return {"time_limit": self.time_limit, "stopped": self.stopped,
                "returned": self.returned, "elapsed": round(self.elapsed, 4),
                "overrun": round(max(0.0, self.elapsed - self.time_limit), 4),
                "warm_up": round(self.warm_up, 4)}


@dataclass
class BatchSizes:
    """The batch sizes: `FIRST_BATCH`, then `GROWTH` times more while the next batch is
    predicted to finish, then one sized to fit the time left, and while time is left but no
    batch is predicted to fit, a last try at `MIN_GROWTH` times more (abandoned if the
    deadline comes first).

    A batch's seconds are modelled as c + a·W, W its work in pairs (new pairs evaluated and
    edges searched), fitted by least squares to the batches so far: small batches are mostly
    fixed cost (forests, calls), so a rate taken from the last batch alone would be far too
    pessimistic for the next. After the first batch only, its time is taken as all rate, no
    fixed part: pessimistic where small batches are mostly fixed cost (the maze's second batch
    took 2.3× its first for 4.9× the work), right where τ* dominates (cw_rendezvous: 4.1×; with
    half the first batch's time taken as fixed, its second batch was predicted to fit at 0.5 s
    and the deadline cut it in 15 of 20 runs). The prediction is `SAFETY` times the fit, or
    `SAFETY_LONG` times when the fit exceeds `LONG_BATCH` seconds: a batch cut by the deadline
    is wasted whole, and the longer it runs, the more of the machine's memory it touches.

    A batch sized to fit the time left is predicted to be the last, so it plans without the
    rule's probe (`probing`), which could only inform a batch that will not follow; a batch
    of full growth is predicted with its probe, at the share of the last probe's seconds."""

    limit: int | None
    replay: Sequence[int] | None
    replay_probes: Sequence[bool] | None = None  # whether each replayed batch may probe
    fits: list[tuple[float, float]] = field(default_factory=list)  # (work W, seconds)
    probe_share: float = 0.0  # the last probe's seconds per second of its batch
    probing: bool = True  # whether the batch just sized may probe

    def first(self) -> int:
        N = self.replay[0] if self.replay else FIRST_BATCH
        return N if self.limit is None else min(N, self.limit)

    @staticmethod
    def work(old: int, N: int, degree: float) -> float:
        """New pairs (those with a new sample: N·d − old²·d/N) and edges searched (N·d)."""
        return degree * (N - old * old / N) + degree * N

    def learn(self, old: int, N: int, degree: float, seconds: float,
              probe_seconds: float | None = None) -> None:
        """A batch's seconds without its probe, and its probe's seconds if it had one."""
        self.fits.append((self.work(old, N, degree), seconds))
        if probe_seconds is not None:
            self.probe_share = probe_seconds / max(seconds, 1e-9)

    def model(self) -> tuple[float, float]:
        """(c, a) of seconds = c + a·W."""
        W, t = (np.array(v, dtype=float) for v in zip(*self.fits, strict=True))
        if W.size == 1:
            return 0.0, t[0] / max(W[0], 1.0)
        a, c = np.polyfit(W, t, 1)
        if c < 0 or a <= 0:  # no fixed part to speak of: a rate through the origin
            return 0.0, float(np.dot(W, t) / np.dot(W, W))
        return float(c), float(a)

    def next(self, k: int, N: int, degree: float, remaining: float) -> int | None:
        """The next N, or None to stop; `degree` is the next batch's mean Near⁺ count at N
        samples (it grows like k₀ log N)."""
        if self.replay is not None:
            self.probing = self.replay_probes is None or (
                k < len(self.replay_probes) and self.replay_probes[k])
            return self.replay[k] if k < len(self.replay) else None
        if self.limit is not None and self.limit <= N:
            return None
        top = int(GROWTH * N) if self.limit is None else min(int(GROWTH * N), self.limit)
        c, a = self.model()

        def seconds(M: int, probe: bool = False) -> float:
            main = c + a * self.work(N, M, degree * math.log(M) / math.log(N))
            margin = SAFETY_LONG if main > LONG_BATCH else SAFETY  # non-decreasing in M
            return margin * main * (1.0 + (self.probe_share if probe else 0.0))

        self.probing = seconds(top, probe=True) <= remaining
        if self.probing or seconds(top) <= remaining:
            return top
        lo, hi = N, top  # the largest M that fits, by bisection
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if seconds(mid) <= remaining else (lo, mid)
        if lo >= MIN_GROWTH * N:
            return lo
        # nothing is predicted to fit, yet time is left: try the smallest batch worth having.
        # A batch the deadline cuts costs only the time that would otherwise go unused (the
        # best earlier path is returned), and the model errs on the slow side (SAFETY, and
        # fixed costs that shrink per pair as N grows).
        last = math.ceil(MIN_GROWTH * N)
        last = last if self.limit is None else min(last, self.limit)
        return last if remaining > 0 and last > N else None
