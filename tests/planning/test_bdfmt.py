"""BDFMT* is its pseudocode exactly (bdfmt.py's docstring); without obstacles its best path is
the Near graph's shortest path (DPRM*'s cost), which rests on c*'s triangle inequality."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from dfmt_cli.planning.graph import NeighbourGraph
from dfmt_cli.planning.neighbours import PairSet
from dfmt_cli.planning.planners import bdfmt, dfmt, dprm
from dfmt_cli.planning.roadmap import build_roadmap
from dfmt_cli.planning.solver import solve
from dfmt_cli.world.spec import problem_from_dict

from .test_planners import checker_for, random_graph

INF = float("inf")


def literal_bdfmt(graph, start, goal, blocked, first=False):
    """The pseudocode of bdfmt.py transcribed line by line, one x at a time, with sets (the
    reference): path, cost, the distinct edges that reached CollisionFree, the number of nodes
    in either tree and the number of expansions (path and cost None on failure)."""
    N = graph.num_nodes
    asked = set()

    def out(v):  # Near⁺(v) with c*
        sl = graph.forward(v)
        return list(zip(graph.indices[sl].tolist(), graph.cost[sl].tolist(), strict=True))

    def into(v):  # Near⁻(v) with c*
        sl = graph.backward(v)
        return list(zip(graph.bwd_indices[sl].tolist(), graph.bwd_cost[sl].tolist(),
                        strict=True))

    def side(roots):
        return {"cost": dict.fromkeys(roots, 0.0), "parent": {}, "W": set(range(N)) - set(roots),
                "H": set(roots), "z": min(roots) if roots else None}

    def top(S):
        return INF if S["z"] is None else S["cost"][S["z"]]

    def expand(S, other, forward, mu):  # Algorithm 1, lines 4–15 and 19, on one side
        z, H_new = S["z"], []
        X_near = [x for x, _ in (out(z) if forward else into(z)) if x in S["W"]]
        for x in X_near:
            Y = [(S["cost"][y] + c, y) for y, c in (into(x) if forward else out(x))
                 if y in S["H"]]
            best, y_min = min(Y)
            if mu < INF and best + other["cost"].get(x, top(other)) >= mu:
                continue  # line 7: no meeting through x can beat μ
            edge = (y_min, x) if forward else (x, y_min)
            asked.add(edge)
            if edge not in blocked:
                S["parent"][x], S["cost"][x] = y_min, best
                H_new.append(x)
                S["W"].discard(x)
        S["H"] = (S["H"] | set(H_new)) - {z}
        S["z"] = min(S["H"], key=lambda v: (S["cost"][v], v)) if S["H"] else None
        return H_new

    F, B = side([start]), side(np.flatnonzero(goal).tolist())  # lines 2–3
    mu, meet = (0.0, start) if goal[start] else (INF, None)  # line 4
    expanded = 0
    while not (top(F) == top(B) == INF or (meet is not None and (first or mu <= top(F) + top(B)))):
        forward = top(F) <= top(B)  # line 6
        expanded += 1
        for x in expand(*((F, B) if forward else (B, F)), forward, mu):  # lines 7, 9
            if x in F["cost"] and x in B["cost"] and F["cost"][x] + B["cost"][x] < mu:
                mu, meet = F["cost"][x] + B["cost"][x], x  # line 8
    reached = len(set(F["cost"]) | set(B["cost"]))
    if meet is None:
        return None, None, asked, reached, expanded
    head, tail = [meet], [meet]
    while head[-1] in F["parent"]:
        head.append(F["parent"][head[-1]])
    while tail[-1] in B["parent"]:
        tail.append(B["parent"][tail[-1]])
    return head[::-1] + tail[1:], mu, asked, reached, expanded


def dijkstra_cost(graph, start, goal, blocked=frozenset()):
    src = np.repeat(np.arange(graph.num_nodes), np.diff(graph.indptr))
    free = np.array([(a, b) not in blocked for a, b in
                     zip(src.tolist(), graph.indices.tolist(), strict=True)], dtype=bool)
    M = csr_matrix((graph.cost[free], (src[free], graph.indices[free])),
                   shape=(graph.num_nodes,) * 2)
    return float(dijkstra(M, indices=start)[goal].min())


def check_plan_against_graph(plan, graph, goal, start=0):
    """The path is a chain of graph edges from the start into the goal region, its cost their
    sum, and both trees are trees of graph edges with consistent costs."""
    assert plan.path[0] == start and goal[plan.path[-1]]
    edges = {(a, b): (c, t) for a, b, c, t in zip(graph.src.tolist(), graph.indices.tolist(),
                                                  graph.cost.tolist(), graph.tau.tolist(),
                                                  strict=True)}
    hops = list(zip(plan.path[:-1].tolist(), plan.path[1:].tolist(), strict=True))
    assert [edges[h][0] for h in hops] == plan.edge_cost.tolist()
    assert [edges[h][1] for h in hops] == plan.edge_tau.tolist()
    assert plan.cost == pytest.approx(plan.edge_cost.sum(), rel=1e-12)
    forward = np.flatnonzero(plan.parent >= 0)
    for v in forward.tolist():  # Cost⁺[v] = Cost⁺[parent] + c*(parent, v)
        p = int(plan.parent[v])
        assert plan.cost_to_come[v] == plan.cost_to_come[p] + edges[(p, v)][0]
        assert plan.tree_cost[v] == edges[(p, v)][0] and plan.tree_tau[v] == edges[(p, v)][1]
    back = plan.backward
    for v in np.flatnonzero(back.parent >= 0).tolist():  # Cost⁻[v] = c*(v, succ) + Cost⁻[succ]
        s = int(back.parent[v])
        assert back.cost[v] == back.cost[s] + edges[(v, s)][0]
        assert back.edge_cost[v] == edges[(v, s)][0] and back.edge_tau[v] == edges[(v, s)][1]
    assert np.all(back.cost[goal] == 0.0)
    both = np.isfinite(plan.cost_to_come) | np.isfinite(back.cost)
    assert plan.tree_size == int(both.sum())


@pytest.mark.parametrize("termination", ["best", "first"])
@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("lookahead", [0, 6])
@pytest.mark.parametrize("seed", range(8))
def test_bdfmt_equals_its_literal_pseudocode(seed, lookahead, ties, termination):
    graph, blocked, goal = random_graph(seed, ties=ties)
    calls = []
    plan = bdfmt(graph, 0, goal, checker_for(graph, blocked, calls), lookahead=lookahead,
                 termination=termination)
    path, cost, asked, reached, expanded = literal_bdfmt(graph, 0, goal, blocked,
                                                         first=termination == "first")
    assert plan.tree_size == reached and plan.expanded == expanded
    assert plan.collision_checks == len(asked)  # the pseudocode's count, whatever was guessed
    assert asked <= {p for call in calls for p in call}
    if path is None:
        assert plan.status == "failed" and "emptied before the trees met" in plan.reason
        assert plan.path.size == 0 and plan.cost == INF
    else:
        assert plan.solved and plan.reason == "" and plan.path.tolist() == path
        assert plan.cost == pytest.approx(cost, rel=1e-12)
        check_plan_against_graph(plan, graph, goal)
        assert plan.cost >= dijkstra_cost(graph, 0, goal, blocked) * (1 - 1e-12)


def test_bdfmt_solves_whenever_dfmt_does():
    """Before the first meeting nothing is skipped, so the forward tree grows as DFMT*'s does
    and reaches the goal node DFMT* pops, a root of the backward tree. Small dense graphs with
    many blocked edges exhaust one tree early (a skip rule applied then loses such paths)."""
    solved = 0
    for seed in range(6000):
        rng = np.random.default_rng(seed)
        mask = rng.random((7, 7)) < 0.35
        np.fill_diagonal(mask, False)
        src, dst = np.nonzero(mask)
        cost = rng.integers(1, 6, src.size).astype(float)
        graph = NeighbourGraph.from_pairs(7, PairSet(src, dst, cost, cost))
        blocked = {(int(a), int(b)) for a, b, k in
                   zip(src, dst, rng.random(src.size) < 0.4, strict=True) if k}
        goal = np.zeros(7, dtype=bool)
        goal[rng.choice(np.arange(1, 7), 2, replace=False)] = True
        check = checker_for(graph, blocked, [])
        if dfmt(graph, 0, goal, check).solved:
            solved += 1
            for termination in ("best", "first"):
                assert bdfmt(graph, 0, goal, check, termination=termination).solved, seed
    assert solved > 1000


def quasi_metric_graph(seed, N=160, ties=False):
    """A random Near graph of a directed cost with the triangle inequality, like c*: nodes in
    the plane, c(x, y) = |y − x| + φ(y) − φ(x) with φ = x₀/2 (positive, asymmetric; the φ terms
    telescope along a path), an edge when c < r. With ties, integer points and the L1 norm, so
    every cost is an exact multiple of 0.5 and many paths cost the same."""
    rng = np.random.default_rng(seed)
    if ties:
        cells = rng.choice(24 * 24, N, replace=False)
        pts = np.stack([cells // 24, cells % 24], axis=1).astype(float)
        dist = np.abs(pts[:, None] - pts[None]).sum(axis=2)
        r = 5.0
    else:
        pts = rng.random((N, 2))
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        r = 0.22
    phi = 0.5 * pts[:, 0]
    cost = dist + phi[None] - phi[:, None]
    mask = (cost < r) & ~np.eye(N, dtype=bool)
    src, dst = np.nonzero(mask)
    pairs = PairSet(src.astype(np.int64), dst.astype(np.int64), cost[src, dst],
                    0.5 * cost[src, dst])
    goal = np.zeros(N, dtype=bool)
    far = np.argsort(-(pts[:, 0] + pts[:, 1]), kind="stable")
    goal[far[:3]] = True
    start = int(np.argmin(pts[:, 0] + pts[:, 1]))
    return NeighbourGraph.from_pairs(N, pairs), start, goal


@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("seed", range(10))
def test_without_obstacles_the_best_path_is_the_shortest_path_of_the_graph(seed, ties):
    graph, start, goal = quasi_metric_graph(seed, ties=ties)
    exact = dijkstra_cost(graph, start, goal)
    free = checker_for(graph, set(), [])
    best = bdfmt(graph, start, goal, free)
    first = bdfmt(graph, start, goal, free, termination="first")
    if not np.isfinite(exact):
        assert not best.solved and not first.solved
        return
    assert best.solved and best.cost == pytest.approx(exact, rel=1e-12)
    check_plan_against_graph(best, graph, goal, start)
    # DPRM* is Dijkstra; DFMT* is exact here too (step (b) of the proof)
    for planner in (dprm, dfmt):
        assert planner(graph, start, goal, free).cost == pytest.approx(exact, rel=1e-12)
    assert first.solved and first.cost >= best.cost * (1 - 1e-12)
    assert first.expanded <= best.expanded


def test_the_claim_needs_the_triangle_inequality():
    """s→a→b→g costs 3, but c(s, b) = 10 > c(s, a) + c(a, b): both trees connect b (and a) by
    their first wavefront node, as Algorithm 1 does, and the best meeting costs 11."""
    s, a, b, g = range(4)
    arcs = [(s, a, 1.0), (s, b, 10.0), (a, b, 1.0), (a, g, 10.0), (b, g, 1.0)]
    src, dst, cost = (np.array(v) for v in zip(*arcs, strict=True))
    graph = NeighbourGraph.from_pairs(4, PairSet(src, dst, cost.astype(float), cost * 0.5))
    goal = np.array([False, False, False, True])
    free = checker_for(graph, set(), [])
    assert dijkstra_cost(graph, s, goal) == 3.0 == dprm(graph, s, goal, free).cost
    assert bdfmt(graph, s, goal, free).cost == 11.0 == dfmt(graph, s, goal, free).cost


def _free_problem(name: str, goal: dict | None = None) -> object:
    """A shipped problem without its obstacles (and optionally another goal)."""
    data = yaml.safe_load(Path(f"problems/{name}.yaml").read_text(encoding="utf-8"))
    data["workspace"]["obstacles"] = []
    data.pop("planner", None)
    if goal is not None:
        data["goal"] = goal
    return problem_from_dict(data, default_name=name)


@pytest.mark.parametrize(("name", "goal"), [
    ("free_di2", None),  # a point goal: one backward root
    ("maze_di", {"center": [0.85, 0.85, 0, 0], "radius": 0.5}),  # many roots in a large ball
    ("unstable_saddle", None),  # unstable A, c ≠ 0, the general τ* search
])
@pytest.mark.parametrize("seed", range(3))
def test_obstacle_free_problems_give_dprm_cost_on_the_same_samples(name, goal, seed):
    problem = _free_problem(name, goal).with_planner(samples=300, seed=seed)
    roadmap = build_roadmap(problem)
    results = {a: solve(problem.with_planner(algorithm=a), roadmap=roadmap)
               for a in ("bdfmt", "dprm")}
    assert results["dprm"].solved
    assert results["bdfmt"].plan.cost == pytest.approx(results["dprm"].plan.cost, rel=1e-9)
    g = roadmap.graph
    nodes_goal = problem.goal.contains(roadmap.nodes)
    assert results["bdfmt"].plan.cost == pytest.approx(
        dijkstra_cost(g, roadmap.start, nodes_goal), rel=1e-9)
    if goal is not None:
        assert nodes_goal.sum() > 5  # the backward tree really had several roots
    assert results["bdfmt"].verification.collision_free


def test_no_edge_is_checked_twice_though_both_trees_ask_about_edges():
    graph, blocked, goal = random_graph(3, N=300, p=0.06)
    calls = []
    plan = bdfmt(graph, 0, goal, checker_for(graph, blocked, calls))
    seen = [p for call in calls for p in call]
    assert len(seen) == len(set(seen))
    forward = {(int(plan.parent[v]), v) for v in np.flatnonzero(plan.parent >= 0).tolist()}
    back = plan.backward
    backward = {(v, int(back.parent[v])) for v in np.flatnonzero(back.parent >= 0).tolist()}
    assert forward and backward  # both trees grew, over edges of one shared verdict table


def test_ties_and_everything_else_are_deterministic():
    graph, blocked, goal = random_graph(4, ties=True)
    runs = [bdfmt(graph, 0, goal, checker_for(graph, blocked, [])) for _ in range(2)]
    a, b = runs
    assert a.path.tolist() == b.path.tolist() and a.cost == b.cost
    assert np.array_equal(a.parent, b.parent) and np.array_equal(a.backward.parent,
                                                                  b.backward.parent)


def test_a_start_inside_the_goal_region_is_an_empty_solution():
    graph, blocked, goal = random_graph(1)
    goal[0] = True
    for termination in ("best", "first"):
        plan = bdfmt(graph, 0, goal, checker_for(graph, blocked, []), termination=termination)
        assert plan.solved and plan.path.tolist() == [0] and plan.cost == 0.0
        assert plan.expanded == 0 and plan.collision_checks == 0


def test_no_path_is_a_failure_after_both_trees_are_exhausted():
    graph, _, goal = random_graph(2)
    goal_nodes = set(np.flatnonzero(goal).tolist())
    blocked = {(a, b) for a, b in zip(graph.src.tolist(), graph.indices.tolist(), strict=True)
               if b in goal_nodes}
    _, _, asked, reached, expanded = literal_bdfmt(graph, 0, goal, blocked)
    plan = bdfmt(graph, 0, goal, checker_for(graph, blocked, []))
    assert plan.status == "failed" and "emptied before the trees met" in plan.reason
    assert plan.path.size == 0 and plan.cost == INF
    assert plan.tree_size == reached > 10 and plan.expanded == expanded
    assert plan.collision_checks == len(asked)
    # the forward tree reached everything reachable without entering the goal region
    reachable = dijkstra(csr_matrix((graph.cost, (graph.src, graph.indices)),
                                    shape=(graph.num_nodes,) * 2), indices=0)
    assert np.isfinite(plan.cost_to_come).sum() <= np.isfinite(reachable).sum()
    assert not np.isfinite(plan.cost_to_come[goal]).any()
    with pytest.raises(ValueError, match="termination"):
        bdfmt(graph, 0, goal, checker_for(graph, blocked, []), termination="last")


def test_the_transposed_graph_swaps_near_sets_and_maps_edges_back():
    graph, _, _ = random_graph(0)
    rev = graph.reversed()
    for e in range(rev.num_edges):
        orig = graph.bwd_edge[e]
        assert (rev.src[e], rev.indices[e]) == (graph.indices[orig], graph.src[orig])
        assert rev.cost[e] == graph.cost[orig] and rev.tau[e] == graph.tau[orig]
    twice = rev.reversed()
    for name in ("indptr", "src", "indices", "cost", "tau", "bwd_indptr", "bwd_indices",
                 "bwd_cost", "bwd_edge"):
        assert np.array_equal(getattr(twice, name), getattr(graph, name)), name
