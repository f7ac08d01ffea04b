"""The disjoint strategy's compiled Dijkstra (planners.team.disjoint.residual_dijkstra).

Distances against scipy's and networkx's Dijkstras; the order among equal distances (which
picks the paths among equal-cost ones) against a plain heapq Dijkstra keyed by
``(distance, -node)``, the rule of ``scipy.sparse.csgraph.dijkstra`` since scipy 1.16.
"""

from __future__ import annotations

import heapq

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

from planners.kernels import HeapArrays
from planners.team.disjoint import (
    NO_PRED,
    EdgeGraph,
    SearchTree,
    edge_adjacency,
    residual_dijkstra,
)
from tests.fuzzing import examples


def random_residual(seed: int, ties: bool):
    """A digraph without parallel edges, a random flow and potentials: ``(tail, head, cost,
    flow, pot, n_nodes)``. With ``ties`` the costs are small integers (many equal distances,
    zero reduced costs), else continuous."""
    rng = np.random.default_rng(seed)
    n_nodes = int(rng.integers(2, 40))
    pairs = {(int(a), int(b)) for a, b in rng.integers(0, n_nodes, (4 * n_nodes, 2)) if a != b}
    pairs = {(a, b) for a, b in pairs if not ((b, a) in pairs and a > b)}  # no 2-cycles
    pairs = sorted(pairs, key=lambda _: rng.random())
    tail = np.array([a for a, _ in pairs], dtype=np.int64)
    head = np.array([b for _, b in pairs], dtype=np.int64)
    if ties:  # reduced costs below 0 are clipped to 0
        cost = rng.integers(0, 3, tail.size).astype(float)
        pot = rng.integers(0, 2, n_nodes).astype(float)
    else:
        cost = rng.uniform(0.1, 2.0, tail.size)
        pot = rng.uniform(0, 0.05, n_nodes)
    flow = rng.random(tail.size) < 0.2
    return tail, head, cost, flow, pot, n_nodes


def residual_arcs(tail, head, cost, flow, pot):
    """The residual graph's arcs ``{(x, y): reduced cost}``, as the module defines them."""
    arcs = {}
    for e in range(tail.size):
        if flow[e]:
            x, y, val = head[e], tail[e], (-cost[e] + pot[head[e]]) - pot[tail[e]]
        else:
            x, y, val = tail[e], head[e], (cost[e] + pot[tail[e]]) - pot[head[e]]
        assert (int(x), int(y)) not in arcs  # no parallel arcs
        arcs[int(x), int(y)] = max(float(val), 0.0)
    return arcs


def run(tail, head, cost, flow, pot, n_nodes, src, stop=-1):
    graph = EdgeGraph(tail, head, cost, *edge_adjacency(tail, head, n_nodes))
    dist = np.empty(n_nodes)
    pred = np.empty(n_nodes, dtype=np.int64)
    via = np.empty(n_nodes, dtype=np.int64)
    scratch = HeapArrays(
        np.empty(n_nodes), np.empty(n_nodes, np.int64), np.empty(n_nodes, np.int64)
    )
    residual_dijkstra(graph, flow, pot, src, stop, SearchTree(dist, pred, via), scratch)
    return dist, pred, via


def heapq_dijkstra(arcs, n_nodes, src):
    """Dijkstra by heapq on ``(distance, -node)``, a predecessor per strict decrease."""
    out = {x: [] for x in range(n_nodes)}
    for (x, y), val in arcs.items():
        out[x].append((y, val))
    dist = [np.inf] * n_nodes
    pred = [NO_PRED] * n_nodes
    dist[src] = 0.0
    queue = [(0.0, -src)]
    while queue:
        d, neg = heapq.heappop(queue)
        x = -neg
        if dist[x] < d:
            continue  # stale
        for y, val in out[x]:
            if dist[y] > d + val:
                dist[y] = d + val
                pred[y] = x
                heapq.heappush(queue, (d + val, -y))
    return dist, pred


@settings(max_examples=examples(60), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), ties=st.booleans())
def test_residual_dijkstra__distances_are_scipys_and_networkxs(seed, ties):
    tail, head, cost, flow, pot, n_nodes = random_residual(seed, ties)
    arcs = residual_arcs(tail, head, cost, flow, pot)
    src = int(np.random.default_rng(seed).integers(n_nodes))
    dist, pred, via = run(tail, head, cost, flow, pot, n_nodes, src)
    rows = np.array([x for x, _ in arcs], dtype=np.int64)
    cols = np.array([y for _, y in arcs], dtype=np.int64)
    vals = np.array(list(arcs.values()))
    # explicit zeros are edges of a csr_matrix built from (data, (row, col))
    mat = sp.csr_matrix((vals, (rows, cols)), shape=(n_nodes, n_nodes))
    want, want_pred = scipy_dijkstra(mat, directed=True, indices=src, return_predecessors=True)
    assert dist.tolist() == want.tolist()
    g = nx.DiGraph()
    g.add_nodes_from(range(n_nodes))
    g.add_weighted_edges_from((x, y, v) for (x, y), v in arcs.items())
    nx_dist = nx.single_source_dijkstra_path_length(g, src)
    for x in range(n_nodes):
        assert dist[x] == pytest.approx(nx_dist.get(x, np.inf), abs=1e-12)
    for y in range(n_nodes):  # a tree of shortest paths; via names the edge of each arc
        if y == src or not np.isfinite(dist[y]):
            assert pred[y] == NO_PRED
            continue
        x = int(pred[y])
        assert dist[y] == dist[x] + arcs[x, y]
        e = int(via[y])
        if e >= 0:  # an unused edge x -> y, forward
            assert (tail[e], head[e], flow[e]) == (x, y, False)
        else:  # a used edge y -> x, backward
            assert (tail[-1 - e], head[-1 - e], flow[-1 - e]) == (y, x, True)
    if not ties:  # a unique shortest-path tree: every Dijkstra agrees
        assert pred.tolist() == [int(p) for p in want_pred]


@settings(max_examples=examples(60), deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_residual_dijkstra__equal_distances_settle_highest_node_first(seed):
    tail, head, cost, flow, pot, n_nodes = random_residual(seed, ties=True)
    src = int(np.random.default_rng(seed + 1).integers(n_nodes))
    dist, pred, _ = run(tail, head, cost, flow, pot, n_nodes, src)
    want_dist, want_pred = heapq_dijkstra(residual_arcs(tail, head, cost, flow, pot), n_nodes, src)
    assert dist.tolist() == want_dist and pred.tolist() == want_pred


def test_residual_dijkstra__the_tie_rule_on_a_diamond():
    # 0 -> 1 and 0 -> 2 at cost 1, both -> 3 at cost 0: node 2 is settled first (higher id at
    # the same distance), so it gives node 3 its distance first and stays its predecessor.
    tail = np.array([0, 0, 1, 2], dtype=np.int64)
    head = np.array([1, 2, 3, 3], dtype=np.int64)
    cost = np.array([1.0, 1.0, 0.0, 0.0])
    dist, pred, _ = run(tail, head, cost, np.zeros(4, bool), np.zeros(4), 4, 0)
    assert dist.tolist() == [0.0, 1.0, 1.0, 1.0] and pred.tolist() == [NO_PRED, 0, 0, 2]


@settings(max_examples=examples(60), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), ties=st.booleans())
def test_residual_dijkstra__stopped_at_a_node_gives_the_same_potentials_and_path(seed, ties):
    # The flow's step stops at the sink: the potentials min(dist, dist[sink]) and the sink's
    # chain of predecessors must be those of the full search.
    tail, head, cost, flow, pot, n_nodes = random_residual(seed, ties)
    rng = np.random.default_rng(seed + 2)
    src, stop = (int(x) for x in rng.integers(n_nodes, size=2))
    dist, pred, via = run(tail, head, cost, flow, pot, n_nodes, src)
    got, got_pred, got_via = run(tail, head, cost, flow, pot, n_nodes, src, stop)
    cap = dist[stop]
    assert np.minimum(got, cap).tolist() == np.minimum(dist, cap).tolist()
    v = stop
    while np.isfinite(cap) and v != src:
        assert (got_pred[v], got_via[v]) == (pred[v], via[v])
        v = int(pred[v])
