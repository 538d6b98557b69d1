"""Anytime planning (`time_limit`): the growing roadmap is the fresh roadmap of its samples and
threshold, every batch's plan is a one-shot solve's, nothing is recomputed, a run is a function
of its batch sizes, the deadline stops work, and a cached run plans on prefixes of the cache."""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import threading
import time
import weakref
from pathlib import Path

import numpy as np
import pytest

from dfmt_cli import load_problem, solve
from dfmt_cli.formats.trajectory_json import result_document
from dfmt_cli.planning import anytime, neighbours
from dfmt_cli.planning.anytime import anytime_solve, replay
from dfmt_cli.planning.cache import build_cache
from dfmt_cli.planning.collision import CollisionChecker
from dfmt_cli.planning.deadline import Deadline, DeadlineError, settle
from dfmt_cli.planning.incremental import CacheSamples, GrowingRoadmap, StreamSamples
from dfmt_cli.planning.roadmap import build_roadmap
from dfmt_cli.planning.sampling import sample_free
from dfmt_cli.planning.solver import edge_connections
from dfmt_cli.planning.threshold import CostThreshold

from ..oracles import check_plan

MAZE = Path("problems/maze_di.yaml")
CW = Path("problems/cw_rendezvous.yaml")
LIMITED = Path("problems/maze_di_limited.yaml")


def one_shot(problem, N: int, r: float):
    """The problem as a one-shot solve of the first N samples at the explicit threshold r."""
    cfg = dataclasses.replace(problem.planner, samples=N, cost_threshold=r, time_limit=None)
    return dataclasses.replace(problem, planner=cfg)


def graph_arrays(roadmap):
    g = roadmap.graph
    return (roadmap.nodes, g.indptr, g.indices, g.cost, g.tau, g.bwd_indptr, g.bwd_indices,
            g.bwd_edge, np.array([roadmap.start, roadmap.goal_node or -1]))


def test_the_stream_continued_gives_the_samples_of_sample_free():
    problem = load_problem(MAZE).with_planner(seed=4)
    stream = StreamSamples(problem)
    for N in (100, 3000, 9000):  # 9000 spans several of the stream's blocks
        got, want = stream.sample_set(N), sample_free(problem, N, 4, "uniform")
        assert np.array_equal(got.states, want.states) and got.drawn == want.drawn


@pytest.mark.parametrize("connection", ["optimal", "fixed"])
def test_each_batch_is_the_fresh_roadmap_of_its_samples_and_threshold(connection):
    problem = load_problem(MAZE).with_planner(connection=connection, tau=0.8)
    growing = GrowingRoadmap(problem, StreamSamples(problem))
    for N, r in ((150, 2.6), (400, 2.2), (900, 1.9)):
        evaluated = growing.grow(N, r)
        batch = growing.roadmap(CostThreshold(r, "explicit"), {})
        fresh = build_roadmap(one_shot(problem, N, r))
        for a, b in zip(graph_arrays(batch), graph_arrays(fresh), strict=True):
            assert np.array_equal(a, b)  # the double integrator's τ* is exact: bit for bit
        # only pairs with a new sample were evaluated: far fewer than a fresh build's
        assert 0 < evaluated < fresh.cost_evaluations or N == 150


def test_a_general_system_batch_has_the_fresh_pairs_with_costs_to_rounding():
    problem = load_problem(CW)
    growing = GrowingRoadmap(problem, StreamSamples(problem))
    for N, r in ((120, 9.0), (300, 7.0)):
        growing.grow(N, r)
        g = growing.roadmap(CostThreshold(r, "explicit"), {}).graph
        f = build_roadmap(one_shot(problem, N, r)).graph
        assert np.array_equal(g.indptr, f.indptr) and np.array_equal(g.indices, f.indices)
        # carried pairs were found under a larger threshold: the τ* search grid differs
        np.testing.assert_allclose(g.cost, f.cost, rtol=1e-11)
        np.testing.assert_allclose(g.tau, f.tau, rtol=1e-6)  # c(τ) is flat at its minimum


def test_the_threshold_may_only_shrink_and_the_samples_only_grow():
    problem = load_problem(MAZE)
    growing = GrowingRoadmap(problem, StreamSamples(problem))
    growing.grow(200, 2.0)
    with pytest.raises(ValueError):
        growing.grow(400, 2.5)
    with pytest.raises(ValueError):
        growing.grow(100, 1.5)


def test_the_carried_sample_costs_are_those_of_the_sample_to_sample_near_pairs():
    """What the next batch's threshold is calibrated on: no pair of the start or goal node."""
    problem = load_problem(MAZE)
    growing = GrowingRoadmap(problem, StreamSamples(problem))
    growing.grow(300, 2.4)
    growing.grow(700, 2.0)
    states = growing.samples.states[:700]
    fresh = neighbours.near_forward(problem.system, states, states, 2.0, same_set=True)
    assert np.array_equal(np.sort(growing.sample_costs()), np.sort(fresh.cost))


def test_carried_verdicts_are_the_checkers_own_and_are_not_checked_again():
    problem = load_problem(MAZE)
    growing = GrowingRoadmap(problem, StreamSamples(problem))
    checker = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                               problem.collision_resolution)
    growing.grow(300, 2.4)
    first = growing.roadmap(CostThreshold(2.4, "explicit"), {})
    asked = []

    def check(edges):
        asked.append(edges)
        return checker.edges_free(edge_connections(first, edges))

    carried = growing.check_with_verdicts(check)
    picked = np.arange(0, first.graph.num_edges, 7)
    carried(picked)
    growing.grow(600, 2.1)
    second = growing.roadmap(CostThreshold(2.1, "explicit"), {})
    known = np.flatnonzero(growing.edges.verdict != 0)
    assert known.size > 0
    truth = CollisionChecker(problem.system, problem.bounds, problem.workspace,
                             problem.collision_resolution).edges_free(
        edge_connections(second, known))
    assert np.array_equal(growing.edges.verdict[known] > 0, truth)
    asked.clear()
    growing.check_with_verdicts(check)(known)
    assert not asked  # every one of them was known


@pytest.mark.parametrize("algorithm,connection", [("dfmt", "optimal"), ("dprm", "optimal"),
                                                  ("dfmt", "fixed"), ("dprm", "fixed"),
                                                  ("bdfmt", "optimal"), ("bdfmt", "fixed")])
def test_every_batch_plans_what_a_one_shot_solve_of_its_n_and_r_plans(algorithm, connection):
    problem = load_problem(MAZE).with_planner(algorithm=algorithm, connection=connection,
                                              tau=0.8, k0=8.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(150, 300, 700))
    assert [b.N for b in result.history if b.role == "batch"] == [150, 300, 700]
    for b in result.history:
        alone = solve(one_shot(problem, b.N, b.r))
        assert b.status == alone.plan.status
        if alone.solved:
            assert b.cost == alone.plan.cost
    returned = result.history[result.anytime.returned]
    assert result.plan.cost == min(b.cost for b in result.history if b.cost is not None)
    alone = solve(one_shot(problem, returned.N, returned.r))
    assert np.array_equal(result.plan.path, alone.plan.path)
    rs = [b.r for b in result.history if b.role == "batch"]
    assert rs == sorted(rs, reverse=True)


@pytest.mark.parametrize("algorithm", ["dfmt", "bdfmt"])
def test_with_control_bounds_each_batch_is_a_one_shot_solve_and_the_oracle_accepts_it(
        algorithm):
    problem = load_problem(LIMITED).with_planner(algorithm=algorithm, k0=8.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(1000, 4000))
    for b in result.history:
        alone = solve(one_shot(problem, b.N, b.r))
        assert (b.status, b.cost) == (alone.plan.status, alone.plan.cost
                                      if alone.solved else None)
    assert result.solved and result.counts["control_rejected_edges"] > 0
    check_plan(json.loads(json.dumps(result_document(result))), LIMITED)  # bounds included


def test_a_failed_anytime_solve_with_control_bounds_names_them_in_its_hints():
    problem = load_problem(LIMITED).with_planner(k0=8.0, time_limit=600.0)
    result = anytime_solve(problem, batches=(250,))  # far too few samples under the bounds
    assert not result.solved and result.counts["control_rejected_edges"] > 0
    hints = result.hints()
    assert any("--time-limit" in h for h in hints)
    assert any(f"{result.counts['control_rejected_edges']:,} of" in h and "control bounds" in h
               for h in hints)


def test_a_time_limited_run_is_reproduced_by_replaying_its_batches():
    problem = load_problem(MAZE).with_planner(time_limit=1.5, seed=2)
    timed = solve(problem)
    again = replay(problem, timed.history)
    done = [b for b in timed.history if b.status != "abandoned"]
    assert done and [(b.index, b.role, b.N, b.r, b.cost) for b in done] == [
        (b.index, b.role, b.N, b.r, b.cost) for b in again.history]
    assert np.array_equal(timed.plan.path, again.plan.path)
    assert np.array_equal(timed.trajectory.waypoints, again.trajectory.waypoints)


def cut_after(readings: int):
    """A Deadline class that passes at its `readings`-th clock reading (a clock that never
    moves otherwise), so where work stops does not depend on the machine's speed."""
    count = [0]

    class Cut(Deadline):
        def remaining(self) -> float:
            return 1e9

        def check(self, now: float | None = None) -> None:
            count[0] += 1
            if count[0] >= readings:
                raise DeadlineError

    return Cut, count


def test_a_batch_the_deadline_cuts_is_abandoned_and_the_best_earlier_path_returned(
        monkeypatch):
    problem = load_problem(MAZE).with_planner(time_limit=600.0, k0=8.0)
    sizes = (150, 300, 700, 1500)
    full = anytime_solve(problem, batches=sizes)
    Cut, count = cut_after(10**9)
    monkeypatch.setattr(anytime, "Deadline", Cut)
    anytime_solve(problem, batches=sizes)
    readings = count[0]  # the clock readings of the whole run
    for at in (1, readings // 2, readings - 1):
        Cut, count = cut_after(at)
        monkeypatch.setattr(anytime, "Deadline", Cut)
        cut = anytime_solve(problem, batches=sizes)
        assert cut.history[-1].status == "abandoned"  # and nothing after it was started
        done = cut.history[:-1]
        assert [(b.role, b.N, b.r, b.cost) for b in done] == [
            (b.role, b.N, b.r, b.cost) for b in full.history[:len(done)]]
        solved = [b.cost for b in done if b.cost is not None]
        assert cut.solved == bool(solved)
        if solved:
            assert cut.plan.cost == min(solved)
        else:
            assert "passed before the first batch finished" in cut.plan.reason or \
                "no batch found a path" in cut.plan.reason


def test_a_batch_that_reads_no_clock_is_abandoned_at_the_deadline_not_waited_for(
        monkeypatch):
    """The second batch's graph takes a minute without a clock reading: the solve returns at
    its 2 s deadline with the first batch's path, and the stuck batch publishes nothing."""
    problem = load_problem(MAZE).with_planner(time_limit=2.0)
    release, calls = threading.Event(), [0]
    original = GrowingRoadmap.roadmap

    def stuck(self, threshold, timing):
        calls[0] += 1
        if calls[0] == 2:
            release.wait(60.0)
        return original(self, threshold, timing)

    monkeypatch.setattr(GrowingRoadmap, "roadmap", stuck)
    t0 = time.perf_counter()
    result = anytime_solve(problem)
    returned = time.perf_counter() - t0 - result.anytime.warm_up
    release.set()
    settle()  # the abandoned batch ends at its next clock reading
    assert not any(t.name == "dfmt-batch" and t.is_alive() for t in threading.enumerate())
    assert returned < 2.0 + 10.0  # far from the minute the batch would have taken
    assert [(b.index, b.status) for b in result.history][-1] == (1, "abandoned")
    assert result.solved and result.history[0].status == "solved"
    assert result.plan.cost == result.history[0].cost
    check_plan(json.loads(json.dumps(result_document(result))), MAZE)


def test_within_returns_raises_or_closes_the_deadline_on_an_overrun():
    deadline = Deadline.after(30.0)
    assert deadline.within(lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(ZeroDivisionError):  # the work's own error, in the caller
        deadline.within(lambda: 1 / 0)
    late, release, after = Deadline.after(0.2), threading.Event(), []

    def overrun():
        release.wait(30.0)
        try:
            late.check()  # the work's next clock reading, after the caller has returned
        except DeadlineError:
            after.append("stopped")
            raise
        after.append("published")

    with pytest.raises(DeadlineError):
        late.within(overrun)
    release.set()
    settle()
    assert after == ["stopped"]
    # closed: even a reading the work took before the deadline publishes nothing now
    with pytest.raises(DeadlineError):
        late.check(late.at - 1.0)
    Deadline.after(30.0).check(late.at - 1.0)  # (an open deadline accepts that reading)


def test_an_abandoned_batch_is_freed_when_it_stops_not_at_a_garbage_collection():
    # its arrays (gigabytes at N ≈ 10⁵) would otherwise sit beside the next solve of the process
    late, release, freed = Deadline.after(0.05), threading.Event(), []

    class Arrays:
        pass

    def batch():
        arrays = Arrays()  # the abandoned batch's own data, a local of its frame
        weakref.finalize(arrays, freed.append, True)
        release.wait(30.0)
        late.check()

    gc.disable()
    try:
        with pytest.raises(DeadlineError):
            late.within(batch)
        release.set()
        settle()
        assert freed == [True]
    finally:
        gc.enable()


def test_a_deadline_stops_the_near_search_at_the_next_block(monkeypatch):
    # one thread: which blocks other threads finish meanwhile depends on the machine's load
    monkeypatch.setenv("DFMT_THREADS", "1")
    problem = load_problem(MAZE)
    states = sample_free(problem, 4000, 0, "uniform").states
    reports = []

    def hook(message, done=None, total=None):
        reports.append(done)
        if done is not None and done >= 2:
            raise DeadlineError

    with pytest.raises(DeadlineError):
        neighbours.near_forward(problem.system, states, states, 1.5, same_set=True,
                                progress=hook)
    assert len(neighbours._blocks(4000)) > 3
    assert reports == [0, 1, 2]  # the block after the report that raised was never started


def test_a_deadline_reads_the_clock_in_progress_reports_and_edge_checks():
    past = Deadline.after(-1.0)
    with pytest.raises(DeadlineError):
        past.progress(lambda *a: None)("neighbours", 1, 10)
    with pytest.raises(DeadlineError):
        past.edges(lambda edges: edges)(np.arange(3))
    assert Deadline.after(60.0).edges(lambda edges: edges * 2)(np.arange(3)).tolist() == [0, 2, 4]


def test_a_replay_leaves_out_the_probe_the_deadline_cut(monkeypatch):
    problem = load_problem(MAZE).with_planner(time_limit=600.0)  # self-tuning: probes
    sizes = (250, 1000, 2500)
    Cut, count = cut_after(10**9)
    monkeypatch.setattr(anytime, "Deadline", Cut)
    full = anytime_solve(problem, batches=sizes)
    assert [(b.index, b.role) for b in full.history][-1] == (2, "probe")
    Cut, _ = cut_after(count[0])  # the deadline passes at the probe's last clock reading
    monkeypatch.setattr(anytime, "Deadline", Cut)
    cut = anytime_solve(problem, batches=sizes)
    assert (cut.history[-1].role, cut.history[-1].status) == ("probe", "abandoned")
    monkeypatch.undo()
    again = replay(problem, cut.history)
    assert [b.role for b in again.history] == [b.role for b in cut.history[:-1]]
    assert np.array_equal(again.trajectory.waypoints, cut.trajectory.waypoints)
    assert again.plan.cost == min(b.cost for b in full.history[:-1] if b.cost is not None)


def test_a_replay_leaves_out_the_probes_the_history_lacks(monkeypatch):
    problem = load_problem(MAZE).with_planner(time_limit=600.0)  # self-tuning: probes
    sizes = (250, 1000, 2500, 4000)
    result = anytime_solve(problem, batches=sizes, probes=[True, True, True, False])
    roles = [(b.index, b.role) for b in result.history]
    assert (2, "probe") in roles and (3, "batch") in roles and (3, "probe") not in roles
    again = replay(problem, result.history)
    assert [(b.index, b.role, b.N, b.r, b.cost) for b in again.history] == [
        (b.index, b.role, b.N, b.r, b.cost) for b in result.history]
    assert np.array_equal(again.trajectory.waypoints, result.trajectory.waypoints)


def test_the_probes_graph_is_the_graph_of_the_kept_edges_in_their_order():
    from dfmt_cli.planning.graph import NeighbourGraph
    from dfmt_cli.planning.neighbours import PairSet

    full = build_roadmap(one_shot(load_problem(MAZE), 600, 2.0))
    g = full.graph
    for keep in (np.flatnonzero(g.cost < np.median(g.cost)), np.arange(0),
                 np.arange(g.num_edges), np.flatnonzero(g.src == g.src[-1])):
        sub = anytime._restricted(full, full.threshold, keep).graph
        want = NeighbourGraph.from_pairs(g.num_nodes, PairSet(
            g.src[keep], g.indices[keep], g.cost[keep], g.tau[keep]))
        for name in ("indptr", "src", "indices", "cost", "tau", "bwd_indptr", "bwd_indices",
                     "bwd_cost", "bwd_edge"):
            assert np.array_equal(getattr(sub, name), getattr(want, name)), name
        assert np.array_equal(sub.indices, g.indices[keep])  # edge e is the full edge keep[e]


def test_a_budget_too_short_for_any_batch_fails_with_the_reason():
    result = solve(load_problem(MAZE).with_planner(time_limit=0.001))
    assert not result.solved and result.trajectory is None
    assert "time limit of 0.001 s passed before the first batch finished" in result.plan.reason
    assert [b.status for b in result.history] == ["abandoned"]
    assert any("--time-limit" in h for h in result.hints())


def test_a_cached_anytime_solve_plans_on_prefixes_of_the_cache():
    problem = load_problem(MAZE).with_planner(k0=8.0, time_limit=600.0, seed=3)
    cache = build_cache(problem.with_planner(samples=900))
    cached = anytime_solve(problem, cache=cache, batches=(200, 400, 800))
    free = ~problem.workspace.in_collision(cache.samples)
    assert np.array_equal(cached.roadmap.samples.states,
                          cache.samples[free][: cached.roadmap.samples.states.shape[0]])
    # the same samples (the cache holds the stream's first candidates) and thresholds give
    # the same plans as without the cache: batch by batch, with no pair steered
    for b in cached.history:
        alone = solve(one_shot(problem, b.N, b.r))
        assert b.status == alone.plan.status and b.cost == (
            alone.plan.cost if alone.solved else None)
    # no pair of samples was steered: only the start's and the goal centre's own pairs
    assert cached.counts["cost_evaluations"] == 2 * 800 + 1
    assert all(b.r <= cache.cost_threshold for b in cached.history)


def test_a_cache_smaller_than_the_budget_allows_ends_the_growth():
    problem = load_problem(MAZE).with_planner(time_limit=30.0)
    cache = build_cache(problem.with_planner(samples=400))
    result = solve(problem, cache=cache)
    assert result.anytime.stopped == "the cache's samples are all used"
    assert max(b.N for b in result.history) == CacheSamples(problem, cache).limit
    assert result.solved


def test_history_is_what_the_batches_found_and_when():
    result = solve(load_problem(MAZE).with_planner(time_limit=2.0))
    found = [b.found_at for b in result.history if b.found_at is not None]
    assert found == sorted(found) and found[-1] <= result.anytime.elapsed
    solved = [b for b in result.history if b.cost is not None]
    assert result.plan.cost == min(b.cost for b in solved)
    assert math.isclose(sum(b.seconds for b in result.history if b.found_at is not None),
                        found[-1], rel_tol=1e-6)


def test_batch_sizes_grow_fourfold_then_fit_the_time_left_then_make_a_last_try():
    from dfmt_cli.planning.batches import BatchSizes

    sizes = BatchSizes(limit=None, replay=None)
    sizes.learn(0, 250, 20.0, 0.1)
    sizes.learn(250, 1000, 25.0, 0.3)
    assert sizes.next(2, 1000, 25.0, remaining=100.0) == 4000  # plenty of time: 4×
    fitted = sizes.next(2, 1000, 25.0, remaining=0.5)
    assert 1250 <= fitted < 4000  # the largest batch predicted to fit
    # nothing predicted to fit, but time is left: the smallest batch worth having, 1.25×
    assert sizes.next(2, 1000, 25.0, remaining=0.01) == 1250
    assert sizes.next(2, 1000, 25.0, remaining=0.0) is None
    capped = BatchSizes(limit=1100, replay=None)
    capped.learn(0, 250, 20.0, 0.1)
    assert capped.next(1, 1000, 25.0, remaining=0.01) == 1100  # a cache ends the growth
    assert capped.next(1, 1100, 25.0, remaining=5.0) is None
    assert BatchSizes(limit=None, replay=[250, 700]).next(1, 250, 20.0, 0.0) == 700


def test_after_one_batch_the_next_is_predicted_at_its_rate_without_a_fixed_part():
    from dfmt_cli.planning.batches import SAFETY, BatchSizes

    sizes = BatchSizes(limit=None, replay=None)
    sizes.learn(0, 250, 20.0, 0.1)
    W1 = BatchSizes.work(0, 250, 20.0)
    assert sizes.model() == (0.0, 0.1 / W1)
    degree = 20.0 * math.log(1000) / math.log(250)
    t2 = SAFETY * 0.1 * BatchSizes.work(250, 1000, degree) / W1  # 4.9× the work: 0.58 s
    assert sizes.next(1, 250, 20.0, remaining=t2 * 1.001) == 1000
    assert sizes.next(1, 250, 20.0, remaining=t2 * 0.999) < 1000  # sized to fit instead


def test_a_batch_predicted_to_run_long_is_sized_with_the_wider_margin():
    from dfmt_cli.planning.batches import LONG_BATCH, SAFETY, SAFETY_LONG, BatchSizes

    sizes = BatchSizes(limit=None, replay=None)
    sizes.learn(0, 250, 20.0, 4.0)  # a slow system: 4 s for the first batch
    c, a = sizes.model()

    def fit(M: int) -> float:  # the model's seconds for the batch 250 → M
        return c + a * BatchSizes.work(250, M, 20.0 * math.log(M) / math.log(250))

    M = sizes.next(1, 250, 20.0, remaining=25.0)  # 4× would take 19.6 s: too long for 25 s
    assert fit(M) > LONG_BATCH and SAFETY_LONG * fit(M) <= 25.0 < SAFETY_LONG * fit(M + 1)
    M = sizes.next(1, 250, 20.0, remaining=6.0)  # a short batch keeps the narrow margin
    assert fit(M) <= LONG_BATCH and SAFETY * fit(M) <= 6.0 < SAFETY * fit(M + 1)


def test_a_batch_sized_as_the_last_plans_without_the_probe():
    from dfmt_cli.planning.batches import SAFETY, BatchSizes

    sizes = BatchSizes(limit=None, replay=None)
    sizes.learn(0, 250, 20.0, 0.1)
    sizes.learn(250, 1000, 25.0, 0.3, probe_seconds=0.15)  # the probe: half a batch more
    assert sizes.next(2, 1000, 25.0, remaining=100.0) == 4000 and sizes.probing
    with_probe = sizes.next(2, 1000, 25.0, remaining=0.6)
    assert with_probe < 4000 and not sizes.probing
    plain = BatchSizes(limit=None, replay=None, fits=list(sizes.fits))  # no probe seen
    assert plain.next(2, 1000, 25.0, remaining=0.6) == with_probe  # sized without one
    # the full 4× fits only without its probe: it is the last, so it plans none
    c, a = sizes.model()
    main = SAFETY * (c + a * BatchSizes.work(1000, 4000, 25.0 * math.log(4000) / math.log(1000)))
    assert sizes.next(2, 1000, 25.0, remaining=1.2 * main) == 4000 and not sizes.probing
    replayed = BatchSizes(limit=None, replay=[250, 1000, 4000], replay_probes=[True, True, False])
    assert replayed.next(1, 250, 20.0, 0.0) == 1000 and replayed.probing
    assert replayed.next(2, 1000, 20.0, 0.0) == 4000 and not replayed.probing
