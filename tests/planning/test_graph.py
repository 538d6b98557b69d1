"""The Near graph's CSR arrays, built by counting sorts, equal those of numpy's stable sorts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dfmt_cli.planning.graph import NeighbourGraph
from dfmt_cli.planning.neighbours import PairSet, by_source


def _random_pairs(num_nodes: int, count: int, seed: int) -> PairSet:
    rng = np.random.default_rng(seed)
    keys = rng.choice(num_nodes * num_nodes, size=count, replace=False)  # distinct edges
    src, dst = keys // num_nodes, keys % num_nodes
    return PairSet(src, dst, rng.random(count), rng.random(count))


def _parts(pairs: PairSet, cuts: list[int]) -> list[PairSet]:
    bounds = [0, *cuts, len(pairs)]
    return [PairSet(pairs.src[a:b], pairs.dst[a:b], pairs.cost[a:b], pairs.tau[a:b])
            for a, b in itertools.pairwise(bounds)]


def _expected(num_nodes: int, pairs: PairSet) -> dict[str, np.ndarray]:
    """The graph's arrays from numpy's sorts: forward by (source, target), backward by target
    then source, bwd_edge the forward position of each backward entry."""
    order = np.lexsort((pairs.dst, pairs.src))
    src, dst, cost = pairs.src[order], pairs.dst[order], pairs.cost[order]
    border = np.argsort(dst, kind="stable")
    return {"indptr": np.searchsorted(src, np.arange(num_nodes + 1)), "src": src,
            "indices": dst, "cost": cost, "tau": pairs.tau[order],
            "bwd_indptr": np.searchsorted(dst[border], np.arange(num_nodes + 1)),
            "bwd_indices": src[border], "bwd_cost": cost[border], "bwd_edge": border}


@pytest.mark.parametrize("presorted", [True, False])
@pytest.mark.parametrize("cuts", [[], [1], [700, 2000, 2001]])
def test_a_graph_of_parts_in_any_order_equals_numpys_sorts(presorted, cuts):
    num_nodes = 150
    pairs = _random_pairs(num_nodes, 3000, seed=len(cuts) + 7 * presorted)
    if presorted:  # near_forward's order: the counting sort alone
        order = np.lexsort((pairs.dst, pairs.src))
        pairs = PairSet(pairs.src[order], pairs.dst[order], pairs.cost[order], pairs.tau[order])
    graph = NeighbourGraph.from_parts(num_nodes, _parts(pairs, cuts))
    for name, expected in _expected(num_nodes, pairs).items():
        assert np.array_equal(getattr(graph, name), expected), name
    assert graph.num_nodes == num_nodes and graph.num_edges == len(pairs)


def test_blocks_of_sources_in_any_block_order_come_out_sorted_by_source():
    """near_forward's blocks: each source's pairs in one block, sorted by target, the blocks in
    a spatial order of the sources; then the start's pairs and the pairs into the goal node."""
    num_nodes = 60
    pairs = _random_pairs(num_nodes - 2, 800, seed=3)
    order = np.lexsort((pairs.dst, pairs.src))
    pairs = PairSet(pairs.src[order], pairs.dst[order], pairs.cost[order], pairs.tau[order])
    blocks = []
    for first in np.random.default_rng(4).permutation(np.arange(0, num_nodes - 2, 8)):
        k = (pairs.src >= first) & (pairs.src < first + 8)
        blocks.append(PairSet(pairs.src[k], pairs.dst[k], pairs.cost[k], pairs.tau[k], 5))
    start = PairSet(np.full(3, 58), np.array([1, 4, 9]), np.ones(3), np.ones(3))
    into_goal = PairSet(np.array([2, 40, 7]), np.full(3, 59), np.ones(3), np.ones(3))
    indptr, placed = by_source([*blocks, start, into_goal], num_nodes)
    every = PairSet(*(np.concatenate([getattr(p, a) for p in (pairs, start, into_goal)])
                      for a in ("src", "dst", "cost", "tau")))
    expected = _expected(num_nodes, every)
    assert np.array_equal(placed.src, expected["src"])
    assert np.array_equal(placed.dst, expected["indices"])
    assert np.array_equal(placed.cost, expected["cost"])
    assert np.array_equal(indptr, expected["indptr"])
    assert placed.evaluated == 5 * len(blocks)


def test_an_empty_graph_has_nodes_and_no_edges():
    graph = NeighbourGraph.from_parts(4, [])
    assert graph.num_edges == 0 and np.array_equal(graph.indptr, np.zeros(5))
    assert np.array_equal(graph.bwd_indptr, np.zeros(5))


def test_the_sortedness_check_sees_a_target_out_of_order_in_any_row():
    from dfmt_cli.planning.sort_jit import targets_sorted

    indptr = np.array([0, 3, 3, 6])
    assert targets_sorted(indptr, np.array([1, 4, 9, 0, 2, 5]))  # rows restart: still sorted
    assert not targets_sorted(indptr, np.array([1, 4, 9, 0, 5, 2]))
    assert not targets_sorted(indptr, np.array([1, 4, 4, 0, 2, 5]))  # an edge twice
