"""Node-disjoint team paths of minimum total cost (the ``disjoint`` strategy, paper §7).

A min-cost flow of value m on the node-split digraph, by successive shortest paths with
Johnson potentials; each shortest path is a compiled Dijkstra (:func:`residual_dijkstra`) on
the residual graph, read straight from the edge arrays (no sparse matrix is built), and the
whole flow is one compiled call. How many disjoint paths exist is counted first (unit
augmenting paths, breadth-first) when the origin's or the target's moves cannot carry the
team, so a team larger than that fails at once, with the count.

Ties. Equal-cost paths are common here (reduced costs are 0 along every shortest path of the
previous step), so which one a Dijkstra returns is part of the result. :func:`residual_dijkstra`
settles nodes by least distance, the highest node id first among equal distances
(:func:`planners.kernels.heap_pop` with ``by_node``), and keeps a node's first predecessor of least
distance: the order of ``scipy.sparse.csgraph.dijkstra`` (scipy >= 1.16, a priority queue of
``(-distance, node)`` pairs) on the residual matrices this module built before, so the paths
are those it gave.

numba's on-disk cache is checked against this file only: after changing the tie heap of
:mod:`planners.kernels`, delete ``planners/team/__pycache__/disjoint.*.nb*`` so it is compiled
again.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from uavthreat_env.risk import RiskMap

from ..checks import check_endpoints, check_n_uavs, check_passable_target, check_risk
from ..kernels import NO_NRT, HeapArrays, heap_pop, heap_push
from ..path import NoPathError, Path, make_path
from ..weights import check_c, link_weights

__all__ = [
    "EdgeGraph",
    "SearchTree",
    "disjoint_paths",
    "disjoint_cells",
    "edge_adjacency",
    "residual_dijkstra",
    "NO_PRED",
]

#: ``residual_dijkstra``'s predecessor of the source and of nodes not reached (scipy's).
NO_PRED = -9999


class EdgeGraph(NamedTuple):
    """A digraph's edge list ``tail -> head`` with its costs, indexed by tail and by head
    (:func:`edge_adjacency`)."""

    tail: NDArray[np.int64]  # (e,) [node]
    head: NDArray[np.int64]  # (e,) [node]
    cost: NDArray[np.float64]  # (e,) [cost] Eq. 6/7 weight of a split edge, 0 for a move
    order: NDArray[np.int64]  # (e,) edges by tail: those leaving x at out_ptr[x]:out_ptr[x + 1]
    out_ptr: NDArray[np.int64]  # (n_nodes + 1,)
    by_head: NDArray[np.int64]  # (e,) edges by head: those entering x at in_ptr[x]:in_ptr[x + 1]
    in_ptr: NDArray[np.int64]  # (n_nodes + 1,)


class SearchTree(NamedTuple):
    """A :func:`residual_dijkstra`'s result: distances and the tree of least reduced costs."""

    dist: NDArray[
        np.float64
    ]  # (n_nodes,) [cost] least reduced cost from the source, inf not reached
    pred: NDArray[
        np.int64
    ]  # (n_nodes,) [node] the node before, NO_PRED at the source or not reached
    via: NDArray[np.int64]  # (n_nodes,) the edge used: e forward, -1 - e backward


@numba.njit(cache=True)
def edge_adjacency(tail, head, n_nodes):  # pragma: no cover - compiled
    """``(order, out_ptr, by_head, in_ptr)`` of the edge list ``tail -> head``.

    ``order[out_ptr[x]:out_ptr[x + 1]]`` are the edges leaving x and
    ``by_head[in_ptr[x]:in_ptr[x + 1]]`` those entering x, each in edge order. (The order
    within a node does not change any result: no two edges join the same pair of nodes in
    one direction, so a Dijkstra's predecessors and a count of paths do not depend on it.)
    """
    e = tail.size
    out_ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    in_ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    for q in range(e):
        out_ptr[tail[q] + 1] += 1
        in_ptr[head[q] + 1] += 1
    for i in range(n_nodes):
        out_ptr[i + 1] += out_ptr[i]
        in_ptr[i + 1] += in_ptr[i]
    order = np.empty(e, dtype=np.int64)
    by_head = np.empty(e, dtype=np.int64)
    fo = out_ptr[:-1].copy()
    fi = in_ptr[:-1].copy()
    for q in range(e):
        order[fo[tail[q]]] = q
        fo[tail[q]] += 1
        by_head[fi[head[q]]] = q
        fi[head[q]] += 1
    return order, out_ptr, by_head, in_ptr


@numba.njit(cache=True)
def _split_digraph(nb, w, o, t):  # pragma: no cover - compiled
    """The node-split digraph's edges ``(tail, head, cost, n_split)``.

    Split edges ``in(v) -> out(v)`` (cost ``w_v``) of passable cells other than ``o`` and
    ``t``, ascending, then moves ``out(u) -> in(v)`` (cost 0) in neighbour-table order.
    """
    n, ndir = nb.shape
    cap = n + n * ndir
    tail = np.empty(cap, dtype=np.int64)
    head = np.empty(cap, dtype=np.int64)
    cost = np.zeros(cap)
    e = 0
    for v in range(n):
        if w[v] < np.inf and v != o and v != t:
            tail[e], head[e], cost[e] = v, n + v, w[v]
            e += 1
    n_split = e
    for u in range(n):
        if u == t:
            continue
        for d in range(ndir):
            v = nb[u, d]
            if v >= 0 and w[v] < np.inf and v != o:
                tail[e], head[e] = n + u, v
                e += 1
    return tail[:e], head[:e], cost[:e], n_split


@numba.njit(cache=True)
def _count_paths(
    tail, head, out_ptr, out_edges, in_ptr, in_edges, n_nodes, src, snk, want
):  # pragma: no cover
    """Augmenting paths of unit capacity from ``src`` to ``snk``, at most ``want`` (the
    number of edge-disjoint paths, node-disjoint on the split digraph, if below ``want``)."""
    flow = np.zeros(tail.size, dtype=np.bool_)
    prev = np.empty(n_nodes, dtype=np.int64)
    seen = np.empty(n_nodes, dtype=np.bool_)
    queue = np.empty(n_nodes, dtype=np.int64)
    found = 0
    while found < want:
        seen[:] = False
        seen[src] = True
        queue[0] = src
        lo, hi = 0, 1
        while lo < hi and not seen[snk]:
            x = queue[lo]
            lo += 1
            for q in range(out_ptr[x], out_ptr[x + 1]):
                e = out_edges[q]
                if not flow[e] and not seen[head[e]]:
                    seen[head[e]] = True
                    prev[head[e]] = e
                    queue[hi] = head[e]
                    hi += 1
            for q in range(in_ptr[x], in_ptr[x + 1]):
                e = in_edges[q]
                if flow[e] and not seen[tail[e]]:
                    seen[tail[e]] = True
                    prev[tail[e]] = -1 - e  # reached backwards along e
                    queue[hi] = tail[e]
                    hi += 1
        if not seen[snk]:
            break
        v = snk
        while v != src:
            e = prev[v]
            if e >= 0:
                flow[e] = True
                v = tail[e]
            else:
                flow[-1 - e] = False
                v = head[-1 - e]
        found += 1
    return found


@numba.njit(**NO_NRT, inline="always")
def _offer(x, y, d, c, e, pot, tree, heap, size):
    """Offer ``y`` the distance through ``x`` (at ``d``) along a residual edge of cost ``c``
    (reduced by the potentials, clamped at 0 against rounding); ``e``: the edge, ``-1 - e``
    for a reverse one. Returns the heap's new size."""
    val = (c + pot[x]) - pot[y]
    if val < 0.0:
        val = 0.0
    cand = d + val
    if tree.dist[y] > cand:
        tree.dist[y] = cand
        tree.pred[y] = x
        tree.via[y] = e
        size = heap_push(heap.key, heap.node, heap.pos, size, y, cand, True)
    return size


@numba.njit(**NO_NRT)
def residual_dijkstra(graph, flow, pot, src, stop, tree, heap):  # pragma: no cover - compiled
    """Least reduced costs from ``src`` on the residual graph of ``flow`` (one Dijkstra).

    The residual graph of the :class:`EdgeGraph` ``graph`` has each unused edge forward at
    ``cost + pot[tail] - pot[head]`` and each used one (``flow[e]``) backward at ``-cost +
    pot[head] - pot[tail]``, both clipped at 0 (the rounding of exact zeros). Nodes are
    settled by least distance, the highest id first among equal ones (see the module
    docstring); a node's predecessor changes only on a strict decrease of its distance. Fills
    the :class:`SearchTree` ``tree``. With ``stop >= 0`` the search ends once node ``stop`` is
    settled: the nodes settled so far (its predecessors among them) have their final values,
    and every other node's ``dist`` (an upper bound) and final distance are both
    ``>= dist[stop]``, as nodes are settled in order of distance. ``heap`` (n_nodes entries,
    int64 nodes) is scratch.
    """
    tail, head, cost, order, out_ptr, by_head, in_ptr = graph
    dist, pos = tree.dist, heap.pos
    n_nodes = dist.size
    for i in range(n_nodes):
        dist[i] = np.inf
        tree.pred[i] = NO_PRED
        pos[i] = -1
    dist[src] = 0.0
    size = heap_push(heap.key, heap.node, pos, 0, src, 0.0, True)
    while size > 0:
        x, size = heap_pop(heap.key, heap.node, pos, size, True)
        if x == stop:
            return
        d = dist[x]
        for q in range(out_ptr[x], out_ptr[x + 1]):
            e = order[q]
            if flow[e]:
                continue
            y = head[e]
            size = _offer(x, y, d, cost[e], e, pot, tree, heap, size)
        for q in range(in_ptr[x], in_ptr[x + 1]):
            e = by_head[q]
            if not flow[e]:
                continue
            y = tail[e]
            size = _offer(x, y, d, -cost[e], -1 - e, pot, tree, heap, size)


@numba.njit(cache=True)
def _min_cost_flow(nb, w, o, t, m, count):  # pragma: no cover - compiled
    """The flow of value ``m`` from out(o) to in(t) as paths: ``(steps, flat, bounds)``.

    ``steps`` < m when only that many disjoint paths exist: counted first (up to m, when
    ``count``), or met as an unreachable sink. Else the flow is cut into its m paths, in the
    order of their first moves (node capacities make every inner cell's successor unique);
    path j is ``flat[bounds[j]:bounds[j + 1]]``. Each step is a :func:`residual_dijkstra`, then
    the potentials ``pot += min(dist, dist[sink])`` (Johnson's, so reduced costs stay >= 0;
    the search stops at the sink, which leaves these the same) and one unit pushed back along
    the predecessors (forward edges gain the flow, backward
    ones cancel the flow of the edge they reverse).
    """
    tail, head, cost, n_split = _split_digraph(nb, w, o, t)
    n = nb.shape[0]
    n_nodes = 2 * n
    src, snk = n + o, t
    order, out_ptr, by_head, in_ptr = edge_adjacency(tail, head, n_nodes)
    graph = EdgeGraph(tail, head, cost, order, out_ptr, by_head, in_ptr)
    flow = np.zeros(tail.size, dtype=np.bool_)
    if count:
        found = _count_paths(tail, head, out_ptr, order, in_ptr, by_head, n_nodes, src, snk, m)
        if found < m:
            return found, np.zeros(0, np.int64), np.zeros(1, np.int64)
    pot = np.zeros(n_nodes)
    tree = SearchTree(
        np.empty(n_nodes), np.empty(n_nodes, dtype=np.int64), np.empty(n_nodes, dtype=np.int64)
    )
    dist, pred, via = tree
    heap = HeapArrays(
        np.empty(n_nodes), np.empty(n_nodes, dtype=np.int64), np.empty(n_nodes, dtype=np.int64)
    )
    for step in range(m):
        residual_dijkstra(graph, flow, pot, src, snk, tree, heap)
        cap = dist[snk]
        if not cap < np.inf:
            return step, np.zeros(0, np.int64), np.zeros(1, np.int64)
        for i in range(n_nodes):
            pot[i] += min(dist[i], cap)
        v = snk
        while v != src:
            e = via[v]
            if e >= 0:
                flow[e] = True
            else:
                flow[-1 - e] = False
            v = pred[v]
    succ = np.full(n, -1, dtype=np.int64)
    starts = np.empty(m, dtype=np.int64)
    n_starts = 0
    for e in range(n_split, tail.size):  # moves out(a) -> in(b) carrying the flow
        if flow[e]:
            a, b = tail[e] - n, head[e]
            if a == o:
                starts[n_starts] = b
                n_starts += 1
            else:
                succ[a] = b
    flat = np.empty(n_starts * (n + 1), dtype=np.int64)
    bounds = np.zeros(n_starts + 1, dtype=np.int64)
    top = 0
    for j in range(n_starts):
        flat[top] = o
        v = starts[j]
        top += 1
        while True:  # moves of the neighbour table: adjacent cells
            flat[top] = v
            top += 1
            if v == t:
                break
            v = succ[v]
        bounds[j + 1] = top
    return m, flat[:top], bounds


def _too_few(grid, o: int, t: int, found: int, m: int) -> NoPathError:
    return NoPathError(
        f"only {found} node-disjoint paths join origin {grid.row_col(o)} and target "
        f"{grid.row_col(t)}, not n_uavs={m}: use fewer UAVs or another strategy "
        "('sequential-penalty' or 'optimize' allow shared cells)."
    )


def disjoint_paths(risk: RiskMap, origin, target, n_uavs: int, *, c: float = 0.0) -> list[Path]:
    """``n_uavs`` node-disjoint paths (origin and target excepted) of minimum total cost.

    The cost of a path is the sum of its Eq. 6/7 link weights (``Path.cost``), so for
    ``c = 0`` the paths minimise ``-sum log`` of the single-UAV survivals (Eq. 5) jointly.
    Solved as a min-cost flow of value m on the node-split digraph (every cell v becomes
    ``in(v) -> out(v)`` with capacity 1 and cost ``w_v``; every move ``out(u) -> in(v)`` has
    capacity 1): successive shortest paths with Johnson potentials, each a Dijkstra
    (:func:`residual_dijkstra`) on the residual graph. Moves are edges of capacity 1, so if
    origin and target are adjacent the direct move is used by at most one path.

    Paths are returned cheapest first.

    Raises
    ------
    NoPathError
        Fewer than ``n_uavs`` disjoint paths exist (the message gives how many do).
    """
    cells, w = disjoint_cells(risk, origin, target, n_uavs, c=c)
    return [make_path(risk.grid, idx, w[idx[1:]], risk.p_kill[idx]) for idx in cells]


def disjoint_cells(
    risk: RiskMap, origin, target, n_uavs: int, *, c: float = 0.0
) -> tuple[list[NDArray[np.int64]], NDArray[np.float64]]:
    """The cells of :func:`disjoint_paths` (same order) and the link weights, without
    ``Path`` objects (the ``optimize`` strategy scores them as cells)."""
    risk = check_risk(risk)
    m = check_n_uavs(n_uavs)
    o, t = check_endpoints(risk, origin, target, passable_target=False)
    grid = risk.grid
    c = check_c(c)
    w = link_weights(risk, c)
    check_passable_target(risk, t)
    # Node ids: in(v) = v, out(v) = n + v. Source out(o), sink in(t).
    nb = np.ascontiguousarray(grid.neighbors, dtype=np.int64)
    # Each path leaves the origin and enters the target by its own move: when the passable
    # moves allow m paths, the search finds out (and the count) itself; else count first.
    leave = np.count_nonzero((nb[o] >= 0) & np.isfinite(w[nb[o]]))
    enter = np.count_nonzero((nb[t] >= 0) & (np.isfinite(w[nb[t]]) | (nb[t] == o)))
    count = m > min(leave, enter)
    steps, flat, bounds = _min_cost_flow(nb, w, o, t, m, count)
    if steps < m:
        raise _too_few(grid, o, t, steps, m)
    b = bounds.tolist()
    paths = [flat[b[j] : b[j + 1]] for j in range(len(b) - 1)]
    paths.sort(key=lambda idx: (float(np.sum(w[idx[1:]])), len(idx)))  # Path.cost, length
    return paths, w
