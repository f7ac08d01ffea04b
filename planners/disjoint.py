"""Node-disjoint team paths of minimum total cost (the ``disjoint`` strategy, paper §7).

A min-cost flow of value m on the node-split digraph, by successive shortest paths with
Johnson potentials; each shortest path is a Dijkstra of :mod:`scipy.sparse.csgraph` on the
residual graph. The residual graph of each step is written straight into canonical CSR
arrays (rows ascending, columns ascending within a row: what ``scipy.sparse.csr_matrix``
makes of the edge list), and the flow is pushed along each shortest path by a compiled walk,
so a step costs about one Dijkstra. How many disjoint paths exist is counted first (unit
augmenting paths, breadth-first), so a team larger than that fails at once, with the count.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra as _csgraph_dijkstra

from uavthreat_env.risk import RiskMap

from .checks import check_endpoints, check_n_uavs, check_passable_target, check_risk
from .path import NoPathError, Path, make_path
from .weights import check_c, link_weights

__all__ = ["disjoint_paths", "disjoint_cells"]


@numba.njit(cache=True)
def _split_digraph(nb, w, o, t):  # pragma: no cover - compiled
    """The node-split digraph's edges ``(tail, head, cost, n_split)`` and its adjacency.

    Split edges ``in(v) -> out(v)`` (cost ``w_v``) of passable cells other than ``o`` and
    ``t``, ascending, then moves ``out(u) -> in(v)`` (cost 0) in neighbour-table order.
    Also ``order`` (edges by ``(tail, head)``), ``out_ptr`` (its row starts), ``by_head``
    (edges by head, stably) and ``in_ptr``.
    """
    n, ndir = nb.shape
    n_nodes = 2 * n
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
    tail, head, cost = tail[:e], head[:e], cost[:e]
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
        j = fo[tail[q]]
        fo[tail[q]] += 1
        while j > out_ptr[tail[q]] and head[order[j - 1]] > head[q]:  # heads ascending
            order[j] = order[j - 1]
            j -= 1
        order[j] = q
        by_head[fi[head[q]]] = q
        fi[head[q]] += 1
    return tail, head, cost, n_split, order, out_ptr, by_head, in_ptr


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


@numba.njit(cache=True)
def _residual_csr(tail, head, cost, flow, pot, n_nodes):  # pragma: no cover
    """CSR ``(data, indices, indptr)`` of the residual graph with reduced costs.

    Unused edges forward at ``cost + pot[tail] - pot[head]``, used ones backward at
    ``-cost + pot[head] - pot[tail]``, clipped at 0 (the rounding of exact zeros); the same
    sums, in the same order, as the edge list they replace.
    """
    n_edges = tail.size
    indptr = np.zeros(n_nodes + 1, dtype=np.int32)
    for e in range(n_edges):
        indptr[(head[e] if flow[e] else tail[e]) + 1] += 1
    for i in range(n_nodes):
        indptr[i + 1] += indptr[i]
    fill = indptr[:-1].copy()
    indices = np.empty(n_edges, dtype=np.int32)
    data = np.empty(n_edges)
    for e in range(n_edges):
        if flow[e]:
            r, col, val = head[e], tail[e], (-cost[e] + pot[head[e]]) - pot[tail[e]]
        else:
            r, col, val = tail[e], head[e], (cost[e] + pot[tail[e]]) - pot[head[e]]
        if val < 0.0:
            val = 0.0
        j = fill[r]
        fill[r] += 1
        while j > indptr[r] and indices[j - 1] > col:  # insertion: rows have a few edges
            indices[j] = indices[j - 1]
            data[j] = data[j - 1]
            j -= 1
        indices[j] = col
        data[j] = val
    return data, indices, indptr


@numba.njit(cache=True)
def _push(pred, src, snk, skey, order, n_nodes, flow):  # pragma: no cover
    """Push one unit along the predecessor chain ``snk -> src``: forward edges gain the flow,
    backward ones cancel the flow of the edge they reverse."""
    v = snk
    while v != src:
        u = pred[v]
        pos = np.searchsorted(skey, u * n_nodes + v)
        if pos < skey.size and skey[pos] == u * n_nodes + v:
            flow[order[pos]] = True
        else:
            flow[order[np.searchsorted(skey, v * n_nodes + u)]] = False
        v = u


@numba.njit(cache=True)
def _prepare(nb, w, o, t, want):  # pragma: no cover - compiled
    """:func:`_split_digraph` and :func:`_count_paths` (up to ``want``, if > 0) in one call."""
    tail, head, cost, n_split, order, out_ptr, by_head, in_ptr = _split_digraph(nb, w, o, t)
    n = nb.shape[0]
    found = want  # want = 0: not counted
    if want > 0:
        found = _count_paths(tail, head, out_ptr, order, in_ptr, by_head, 2 * n, n + o, t, want)
    return tail, head, cost, n_split, order, found


@numba.njit(cache=True)
def _advance(
    tail, head, cost, flow, pot, n_nodes, dist, pred, src, snk, skey, order, step, residual
):  # pragma: no cover
    """After a Dijkstra (``step``): potentials ``pot += min(dist, dist[snk])`` and the flow
    pushed along ``pred``; then (``residual``) the residual CSR for the next one
    (:func:`_residual_csr`)."""
    if step:
        cap = dist[snk]
        for i in range(n_nodes):
            pot[i] += min(dist[i], cap)
        _push(pred, src, snk, skey, order, n_nodes, flow)
    if not residual:
        return np.zeros(0), np.zeros(0, dtype=np.int32), np.zeros(1, dtype=np.int32)
    return _residual_csr(tail, head, cost, flow, pot, n_nodes)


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
    capacity 1): successive shortest paths with Johnson potentials, each a Dijkstra of
    :mod:`scipy.sparse.csgraph` on the residual graph. Moves are edges of capacity 1, so if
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
    n = grid.n_cells
    c = check_c(c)
    w = link_weights(risk, c)
    check_passable_target(risk, t)
    # Node ids: in(v) = v, out(v) = n + v. Source out(o), sink in(t).
    nb = np.ascontiguousarray(grid.neighbors, dtype=np.int64)
    # Each path leaves the origin and enters the target by its own move: when the passable
    # moves allow m paths, the search finds out (and the count) itself; else count first.
    leave = np.count_nonzero((nb[o] >= 0) & np.isfinite(w[nb[o]]))
    enter = np.count_nonzero((nb[t] >= 0) & (np.isfinite(w[nb[t]]) | (nb[t] == o)))
    count = m if m > min(leave, enter) else 0
    tail, head, cost, n_split, order, found = _prepare(nb, w, o, t, count)
    n_nodes = 2 * n
    src, snk = n + o, t
    if count and found < m:
        raise _too_few(grid, o, t, found, m)
    skey = tail[order] * n_nodes + head[order]
    flow = np.zeros(tail.size, dtype=bool)
    pot = np.zeros(n_nodes)
    dist, pred = np.zeros(0), np.zeros(0, dtype=np.int32)
    for step in range(m + 1):
        csr = _advance(
            tail, head, cost, flow, pot, n_nodes, dist, pred, src, snk, skey, order, step > 0,
            step < m,
        )  # fmt: skip
        if step == m:
            break
        g = sp.csr_matrix(csr, shape=(n_nodes, n_nodes))
        dist, pred = _csgraph_dijkstra(g, directed=True, indices=src, return_predecessors=True)
        if not np.isfinite(dist[snk]):
            raise _too_few(grid, o, t, step, m)
    # Decompose the flow into m paths: node capacities make every inner cell's successor unique.
    mv_flow = flow[n_split:]
    mu, mv = tail[n_split:] - n, head[n_split:]
    succ = np.full(n, -1, dtype=np.int64)
    starts = []
    for a, b in zip(mu[mv_flow], mv[mv_flow], strict=True):
        if a == o:
            starts.append(int(b))
        else:
            succ[a] = b
    paths = []
    for first in starts:
        cells = [o, first]
        while cells[-1] != t:
            cells.append(int(succ[cells[-1]]))
        paths.append(np.asarray(cells, dtype=np.int64))  # moves of the neighbour table: adjacent
    paths.sort(key=lambda idx: (float(np.sum(w[idx[1:]])), len(idx)))  # Path.cost, length
    return paths, w
