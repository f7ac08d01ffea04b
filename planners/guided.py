"""The guided query: a UAV-rooted A* on the current weights from exact labels of lower ones.

D* Lite (:mod:`planners.dstar_lite`) keeps cost-to-go labels ``(gc, gh)`` (``(cost, moves)``
pairs, :mod:`planners.pair_kernels`) that are exact for weights ``wref``. When the weights to
plan on, ``w + pen``, are nowhere lower (reports that only raise P(S), and the §7 planning
penalty, which is >= 0), those labels are a lower bound of the true cost-to-go and a
*consistent* heuristic for pairs: ``g(u) <= (wref[v], 1) + g(v) <= (w[v] + pen[v], 1) + g(v)``
for every neighbour ``v``. An A* from the UAV with that heuristic settles cells in order of
``(pair from the UAV) + g``; and where the labelled route of a cell (best neighbours on
``wref``) enters no changed cell, its label is exact on the new weights too, so the first such
cell taken from the queue (or the target) ends the search: its pair from the UAV plus its
label is the least pair of any route. The work is the cells whose ``f`` is below the new
optimum, around the UAV and the changed cells, not the labels the change lifts (with
``c = 0`` and a rise near the target those are most of the map).

Scratch arrays are stamped with a query id, so nothing is reset between queries.
"""

from __future__ import annotations

import numba
import numpy as np

from .pair_kernels import cell_neighbor, key_heap_remove, key_heap_set, link_pair, pair_lt

__all__ = ["best_successor", "guided_path", "guided_query", "penalty_status"]


@numba.njit(cache=True)
def best_successor(s, wref, gc, gh, rows, cols, off):
    """The best neighbour of ``s`` on the labelled map (least ``(wref, 1) + g``), or -1."""
    bc = np.inf
    bh = np.inf
    best = -1
    for d in range(off.shape[1]):
        v = cell_neighbor(s, d, rows, cols, off)
        if v >= 0:
            cc, ch = link_pair(wref[v], gc[v], gh[v])
            if pair_lt(cc, ch, bc, bh):
                bc, bh, best = cc, ch, v
    return best


@numba.njit(cache=True)
def _clean(u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack):
    """Whether the labelled route from ``u`` (best neighbours of the labelled map) enters no
    changed cell, i.e. whether ``g(u)`` is also exact on the queried weights ``w + pen``.

    Verdicts are remembered for the query ``qid`` (``verdict[s]`` 1 clean, 2 not, valid where
    ``vstamp[s] == qid``), so the walks of one query share their tails.
    """
    k = 0
    s = u
    found = 1
    while s != target:
        if vstamp[s] == qid:
            found = verdict[s]
            break
        stack[k] = s
        k += 1
        v = best_successor(s, wref, gc, gh, rows, cols, off)
        if v < 0 or w[v] + pen[v] != wref[v]:
            found = 2
            break
        s = v
    for i in range(k):
        verdict[stack[i]] = found
        vstamp[stack[i]] = qid
    return found == 1


@numba.njit(cache=True)
def guided_query(
    start, target, w, pen, wref, gc, gh, rows, cols, off, ac, ah, pred, seen, closed, verdict,
    vstamp, qid, stack, hc, hk, pos, meta, max_expanded,
):  # fmt: skip
    """A* from ``start`` on weights ``w + pen`` guided by labels ``(gc, gh)`` exact for
    ``wref <= w + pen`` (``pen``: a planning penalty >= 0, all zeros for none).

    The labels of a map with lower weights are a consistent heuristic (of the ``(cost, moves)``
    pairs) on the current map, and where a cell's labelled route enters no changed cell its
    label is exact: the search ends at the first such cell it takes from the queue (or the
    target), whose ``(g from start) + label`` is then the least pair. Returns ``(meet,
    expanded)``: ``meet`` is that cell, -1 if the target is unreachable, -2 past
    ``max_expanded``. Scratch is valid per query: ``ac, ah, pred`` where ``seen == qid``,
    settled where ``closed == qid`` (so nothing is reset between queries). The queue is left
    empty.
    """
    degree = off.shape[1]
    ac[start] = 0.0
    ah[start] = 0.0
    seen[start] = qid
    key_heap_set(hc, hk, pos, meta, start, gc[start], gh[start], 0.0, 0.0)
    expanded = 0
    meet = -1
    while meta[0] > 0:
        u = hc[0]
        key_heap_remove(hc, hk, pos, meta, u)
        closed[u] = qid
        expanded += 1
        if _clean(u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack):
            meet = u
            break
        if expanded > max_expanded:
            meet = -2
            break
        for k in range(degree):
            v = cell_neighbor(u, k, rows, cols, off)
            if v < 0 or closed[v] == qid or not gc[v] < np.inf:
                continue  # off the grid, settled, or cut off from the target on the lower map
            cost, moves = link_pair(w[v] + pen[v], ac[u], ah[u])
            if not cost < np.inf:
                continue
            if seen[v] != qid or pair_lt(cost, moves, ac[v], ah[v]):
                seen[v] = qid
                ac[v] = cost
                ah[v] = moves
                pred[v] = u
                key_heap_set(hc, hk, pos, meta, v, cost + gc[v], moves + gh[v], 0.0, 0.0)
    for i in range(meta[0]):
        pos[hc[i]] = -1
    meta[0] = 0
    return meet, expanded


@numba.njit(cache=True)
def penalty_status(pen):
    """0: a valid penalty with a positive entry, 1: all zeros, 2: a NaN, inf or negative
    entry (one pass over the map, where numpy would make three)."""
    status = 1
    for i in range(pen.shape[0]):
        x = pen[i]
        if not (0.0 <= x < np.inf):
            return 2
        if x > 0.0:
            status = 0
    return status


@numba.njit(cache=True)
def guided_path(start, meet, target, pred, wref, gc, gh, rows, cols, off, path):
    """Cells from ``start`` to ``meet`` (the query's predecessors) then the labelled route on to
    the target; returns the length (0 on a broken chain, a bug)."""
    k = 0
    s = meet
    while s != start:
        path[k] = s
        k += 1
        s = pred[s]
        if s < 0 or k >= path.shape[0]:
            return 0
    path[k] = start
    k += 1
    path[:k] = path[:k][::-1].copy()
    s = meet
    while s != target:
        s = best_successor(s, wref, gc, gh, rows, cols, off)
        if s < 0 or k >= path.shape[0]:
            return 0
        path[k] = s
        k += 1
    return k
