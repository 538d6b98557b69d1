"""DFMT* is Algorithm 1 exactly; DPRM* is the shortest path of the collision-free graph."""

from __future__ import annotations

import heapq
from typing import NamedTuple

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from dfmt_cli.planning.graph import NeighbourGraph
from dfmt_cli.planning.neighbours import PairSet
from dfmt_cli.planning.planners import dfmt, dprm
from dfmt_cli.planning.planners.plan import peek


def random_graph(seed: int, N: int = 120, p: float = 0.08, ties: bool = False):
    rng = np.random.default_rng(seed)
    mask = rng.random((N, N)) < p
    np.fill_diagonal(mask, False)
    src, dst = np.nonzero(mask)
    # with ties, costs are small integers: many y reach the same Cost[y] + c*(y, x)
    cost = rng.integers(1, 4, src.size).astype(float) if ties else rng.uniform(0.1, 1.0, src.size)
    pairs = PairSet(src.astype(np.int64), dst.astype(np.int64), cost, cost * 0.5)
    blocked = rng.random(src.size) < 0.3  # these edges are "in collision"
    blocked_set = {(int(a), int(b)) for a, b, k in zip(src, dst, blocked, strict=True) if k}
    goal = np.zeros(N, bool)
    goal[rng.choice(N, 3, replace=False)] = True
    goal[0] = False
    return NeighbourGraph.from_pairs(N, pairs), blocked_set, goal


def checker_for(graph, blocked, calls):
    """check(edge ids) as the solve layer gives it; records each call's edges (as pairs)."""
    def check(edges):
        pairs = list(zip(graph.src[edges].tolist(), graph.indices[edges].tolist(), strict=True))
        calls.append(pairs)
        return np.array([p not in blocked for p in pairs], dtype=bool)
    return check


class Reference(NamedTuple):
    """What a reference run found: the path and its cost (None on failure), the distinct edges
    asked about, the tree (child → parent) and the number of nodes expanded."""

    path: list[int] | None
    cost: float | None
    asked: set[tuple[int, int]]
    parent: dict[int, int]
    tree_size: int
    expanded: int


def assert_same_run(plan, ref):
    """The plan is the reference's: path, cost, counts and the whole tree (−1: root, unreached)."""
    assert (plan.path.tolist() if plan.solved else None) == ref.path
    if ref.path is not None:
        assert plan.cost == pytest.approx(ref.cost, rel=1e-12)
    assert plan.collision_checks == len(ref.asked) and plan.expanded == ref.expanded
    assert plan.tree_size == ref.tree_size
    expected = np.full(plan.parent.size, -1)
    expected[list(ref.parent)] = list(ref.parent.values())
    assert plan.parent.tolist() == expected.tolist()


def literal_algorithm_1(graph, start, goal, blocked):
    """Algorithm 1 transcribed line by line, one x at a time (the reference); `expanded`
    counts the nodes z of line 3 that were not in the goal region."""
    N = graph.num_nodes
    asked = set()
    cost = {start: 0.0}
    parent = {}
    W = set(range(N)) - {start}
    H = {start}
    z = start
    expanded = 0
    while not goal[z]:
        expanded += 1
        H_new = set()
        X_near = [int(x) for x in graph.indices[graph.forward(z)] if int(x) in W]
        for x in X_near:
            sl = graph.backward(x)
            Y = [(cost[int(y)] + float(c), int(y)) for y, c in
                 zip(graph.bwd_indices[sl], graph.bwd_cost[sl], strict=True) if int(y) in H]
            best, y_min = min(Y)
            asked.add((y_min, x))
            if (y_min, x) not in blocked:
                parent[x], cost[x] = y_min, best
                H_new.add(x)
                W.discard(x)
        H = (H | H_new) - {z}
        if not H:
            return Reference(None, None, asked, parent, len(cost), expanded)
        z = min(H, key=lambda v: (cost[v], v))
    path = [z]
    while path[-1] in parent:
        path.append(parent[path[-1]])
    return Reference(path[::-1], cost[z], asked, parent, len(cost), expanded)


def literal_dprm(graph, start, goal, blocked):
    """DPRM*'s specification transcribed (the reference): Dijkstra from the start that asks
    about an edge (u, v) exactly when u is settled and Cost[u] + c(u, v) would improve an
    unsettled v; `expanded` counts the settled nodes."""
    cost, parent, settled, asked = {start: 0.0}, {}, set(), set()
    queue = [(0.0, start)]
    while queue:
        c_u, u = heapq.heappop(queue)
        if u in settled or c_u > cost[u]:
            continue
        settled.add(u)
        if goal[u]:
            path = [u]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            return Reference(path[::-1], c_u, asked, parent, len(cost), len(settled))
        sl = graph.forward(u)
        for v, c in zip(graph.indices[sl].tolist(), graph.cost[sl].tolist(), strict=True):
            if v in settled or c_u + c >= cost.get(v, np.inf):
                continue
            asked.add((u, v))
            if (u, v) not in blocked:
                cost[v], parent[v] = c_u + c, u
                heapq.heappush(queue, (c_u + c, v))
    return Reference(None, None, asked, parent, len(cost), len(settled))


def assert_failed_plan(plan, words):
    """A failure: the reason, no path, no cost, no per-edge data (empty, never None)."""
    assert plan.status == "failed" and not plan.solved and words in plan.reason
    assert plan.path.size == 0 and plan.path.dtype.kind == "i"
    assert plan.cost == float("inf")
    assert plan.edge_tau.shape == plan.edge_cost.shape == (0,)


@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("lookahead", [0, 1, 6])
@pytest.mark.parametrize("seed", range(8))
def test_batched_dfmt_equals_the_literal_algorithm(seed, lookahead, ties):
    graph, blocked, goal = random_graph(seed, ties=ties)
    calls = []
    plan = dfmt(graph, 0, goal, checker_for(graph, blocked, calls), lookahead=lookahead)
    ref = literal_algorithm_1(graph, 0, goal, blocked)
    # the counts are Algorithm 1's own, whatever was checked speculatively
    assert_same_run(plan, ref)
    if ref.path is None:
        assert_failed_plan(plan, f"wavefront H emptied before reaching the goal region "
                                 f"({ref.expanded} nodes expanded)")
    else:
        assert plan.solved and plan.reason == ""
        assert plan.edge_cost.sum() == pytest.approx(plan.cost, rel=1e-12)
        checked = {p for call in calls for p in call}
        assert ref.asked <= checked


@pytest.mark.parametrize("planner", [dfmt, dprm])
def test_speculative_checks_share_calls_without_changing_the_plan(planner):
    graph, blocked, goal = random_graph(5, N=400, p=0.05)
    runs = {}
    for lookahead in (0, 6):
        calls = []
        plan = planner(graph, 0, goal, checker_for(graph, blocked, calls), lookahead=lookahead)
        runs[lookahead] = (plan, calls)
    (lazy, lazy_calls), (ahead, ahead_calls) = runs[0], runs[6]
    assert lazy.solved and ahead.path.tolist() == lazy.path.tolist()
    assert ahead.cost == lazy.cost and ahead.collision_checks == lazy.collision_checks
    assert len(ahead_calls) < 0.75 * len(lazy_calls)


@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("lookahead", [0, 6])
@pytest.mark.parametrize("seed", range(8))
def test_dprm_is_dijkstra_on_the_collision_free_graph_and_dfmt_never_beats_it(seed, lookahead,
                                                                              ties):
    graph, blocked, goal = random_graph(seed, ties=ties)
    plan = dprm(graph, 0, goal, checker_for(graph, blocked, []), lookahead=lookahead)
    src = np.repeat(np.arange(graph.num_nodes), np.diff(graph.indptr))
    free = np.array([(int(a), int(b)) not in blocked for a, b in
                     zip(src, graph.indices, strict=True)])
    M = csr_matrix((graph.cost[free], (src[free], graph.indices[free])),
                   shape=(graph.num_nodes,) * 2)
    dist = dijkstra(M, indices=0)
    best = dist[goal].min()
    ref = literal_dprm(graph, 0, goal, blocked)
    assert_same_run(plan, ref)
    if np.isfinite(best):
        assert plan.solved and plan.cost == pytest.approx(best, rel=1e-12)
        assert goal[plan.path[-1]]
        if not ties:  # settled: every node strictly closer than the goal, then the goal node
            assert plan.expanded == np.count_nonzero(dist < best) + 1
        fmt = dfmt(graph, 0, goal, checker_for(graph, blocked, []))
        if fmt.solved:
            assert fmt.cost >= plan.cost * (1 - 1e-12)
    else:
        assert plan.expanded == np.count_nonzero(np.isfinite(dist))
        assert_failed_plan(plan, f"not reachable in the graph ({ref.expanded} nodes settled)")


@pytest.mark.parametrize("planner", [dfmt, dprm])
def test_no_edge_is_checked_twice(planner):
    graph, blocked, goal = random_graph(3, N=200, p=0.1)
    calls = []
    planner(graph, 0, goal, checker_for(graph, blocked, calls))
    seen = [p for call in calls for p in call]
    assert len(seen) == len(set(seen))


def test_a_start_inside_the_goal_region_is_an_empty_solution():
    graph, blocked, goal = random_graph(1)
    goal[0] = True
    for planner in (dfmt, dprm):
        plan = planner(graph, 0, goal, checker_for(graph, blocked, []))
        assert plan.solved and plan.path.tolist() == [0] and plan.cost == 0.0


def test_an_unreachable_goal_is_a_failure_with_a_reason_never_a_partial_cost():
    graph, _, goal = random_graph(2)
    goal_nodes = set(np.flatnonzero(goal).tolist())
    src = np.repeat(np.arange(graph.num_nodes), np.diff(graph.indptr))
    blocked = {(int(a), int(b)) for a, b in zip(src, graph.indices, strict=True)
               if int(b) in goal_nodes}
    src_free = [(a, b) not in blocked for a, b in zip(src.tolist(), graph.indices.tolist(),
                                                      strict=True)]
    M = csr_matrix((graph.cost[src_free], (src[src_free], graph.indices[src_free])),
                   shape=(graph.num_nodes,) * 2)
    reachable = int(np.isfinite(dijkstra(M, indices=0)).sum())
    refs = {"dfmt": literal_algorithm_1(graph, 0, goal, blocked),
            "dprm": literal_dprm(graph, 0, goal, blocked)}
    assert reachable > 10  # a real search happened before giving up
    assert refs["dprm"].tree_size == refs["dprm"].expanded == reachable
    reasons = {  # the whole sentence a failed solve prints
        "dfmt": "the wavefront H emptied before reaching the goal region "
                f"({refs['dfmt'].expanded} nodes expanded)",
        "dprm": f"the goal region is not reachable in the graph ({reachable} nodes settled)"}
    for planner in (dfmt, dprm):
        plan = planner(graph, 0, goal, checker_for(graph, blocked, []))
        assert_failed_plan(plan, reasons[planner.__name__])
        assert plan.reason == reasons[planner.__name__]
        assert_same_run(plan, refs[planner.__name__])


def test_peek_lists_the_smallest_live_queue_entries_in_order_without_popping():
    rng = np.random.default_rng(0)
    heap = []
    for v in range(300):
        heapq.heappush(heap, (float(rng.integers(0, 50)), v))
    before = list(heap)
    assert peek(heap, 12) == sorted(heap)[:12]
    odd = [e for e in sorted(heap) if e[1] % 2][:7]
    assert peek(heap, 7, lambda c, v: v % 2 == 1) == odd
    assert heap == before and peek([], 5) == []


def test_the_compiled_wavefront_heap_pops_and_peeks_in_cost_then_index_order():
    """DFMT*'s compiled H (dfmt_jit): pops in (Cost, node) order, ties to the lowest index, and
    its look-ahead peek lists what plan.peek lists on a heapq heap of the same entries (a
    wrong peek changes no plan, only which edges are checked together: this is its test)."""
    from dfmt_cli.planning.planners import dfmt_jit

    rng = np.random.default_rng(1)
    costs = rng.integers(0, 40, 500).astype(float)  # many ties
    nodes = rng.permutation(500)
    key, node = np.empty(500), np.empty(500, dtype=np.int64)
    front, out = np.empty(14, dtype=np.int64), np.empty(12, dtype=np.int64)
    reference, size = [], 0
    for c, v in zip(costs, nodes, strict=True):
        size = dfmt_jit.push(key, node, size, c, v)
        heapq.heappush(reference, (float(c), int(v)))
        if size % 37 == 0:  # pops interleaved with pushes
            assert dfmt_jit.pop(key, node, size) == heapq.heappop(reference)[1]
            size -= 1
        k = int(rng.integers(0, 13))
        n = dfmt_jit.peek(key, node, size, k, front, out)
        assert out[:n].tolist() == [v for _, v in peek(reference, k)]
    popped = []
    while size:
        popped.append(dfmt_jit.pop(key, node, size))
        size -= 1
    assert popped == [v for _, v in sorted(reference)]


def graph_of(num_nodes, edges):
    """A NeighbourGraph from {(i, j): cost}."""
    src, dst = (np.array(v, dtype=np.int64) for v in zip(*edges, strict=True))
    cost = np.array(list(edges.values()))
    return NeighbourGraph.from_pairs(num_nodes, PairSet(src, dst, cost, 0.5 * cost))


@pytest.mark.parametrize("lookahead", [0, 6])
def test_two_nodes_joining_h_together_both_offer_a_parent_and_the_cheaper_one_wins(lookahead):
    """Line 8 over H after one iteration added two nodes at once: x = 3's edge from the start is
    in collision, so its y_min must be chosen among the new nodes 1 and 2 — node 1 (1 + 1 = 2)
    beats node 2 (1.5 + 0.75 = 2.25), whichever joined H last."""
    graph = graph_of(4, {(0, 1): 1.0, (0, 2): 1.5, (0, 3): 10.0, (1, 3): 1.0, (2, 3): 0.75})
    goal = np.array([False, False, False, True])
    blocked = {(0, 3)}
    plan = dfmt(graph, 0, goal, checker_for(graph, blocked, []), lookahead=lookahead)
    assert plan.solved and plan.path.tolist() == [0, 1, 3] and plan.cost == 2.0
    assert_same_run(plan, literal_algorithm_1(graph, 0, goal, blocked))


@pytest.mark.parametrize("seed", range(40))
def test_dfmt_equals_the_literal_algorithm_on_sparse_graphs(seed):
    """Sparse graphs, where X_near often holds just one or two nodes (the batched bookkeeping
    has special cases there)."""
    graph, blocked, goal = random_graph(100 + seed, N=60, p=0.06)
    plan = dfmt(graph, 0, goal, checker_for(graph, blocked, []))
    assert_same_run(plan, literal_algorithm_1(graph, 0, goal, blocked))
