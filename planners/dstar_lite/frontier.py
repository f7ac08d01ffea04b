"""The guided query's steps that its flood shares: a cell's key, a move's offer, the clean check.

* :func:`lower_label`: the heuristic at a cell, its label or less where a fallen cell may lower
  it ("A few fallen cells", :mod:`planners.dstar_lite.query`);
* :func:`offer`: a move into an unsettled cell, queued with its key and the tie-breaks;
* :func:`clean`: whether the labelled route from a cell enters no changed cell, i.e. whether the
  cell ends the search.

Arguments are the types of :mod:`planners.dstar_lite.state`: ``q`` the query's scalars, ``wts``
its weights, ``lab`` D* Lite's labels, ``scratch``, ``heap``, ``route`` and ``flood`` its
per-cell arrays, ``grid`` a ``planners.kernels.GridArgs``.
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import NO_NRT
from .pair_kernels import key_heap_set, link_pair, pair_lt
from .pair_kernels import moves as metric_moves
from .route import best_successor, route_optimal

__all__ = ["clean", "clean_call", "lower_label", "offer"]


@numba.njit(**NO_NRT, inline="always")
def lower_label(v, lab, wts, cols, metric):
    """The query's heuristic at ``v``: its label, or less where a fallen cell may lower it.

    ``wts.fall`` are cells whose weight fell below the labels' one (``fall_cost``: their weight
    now plus their label's cost, ``fall_moves``: their label's moves). A route from ``v`` that
    enters no fallen cell costs at least ``g(v)`` (its weights are at least the labels' ones);
    one whose last fallen cell is ``f`` costs at least ``(w(f) + g_c(f), moves(v, f) + g_h(f))``
    (entering ``f`` costs at least ``w(f)`` and takes at least the metric's moves, and the rest
    enters no fallen cell). The least of these is a lower bound, and consistent (each part is:
    the metric moves by 1 per move).
    """
    bc = lab.gc[v]
    bh = lab.gh[v]
    fc = wts.fall
    for i in range(fc.shape[0]):
        cc = wts.fall_cost[i]
        if cc <= bc:
            ch = wts.fall_moves[i] + metric_moves(v, fc[i], cols, metric)
            if pair_lt(cc, ch, bc, bh):
                bc = cc
                bh = ch
    return bc, bh


@numba.njit(**NO_NRT, inline="always")
def offer(u, v, uc, uh, wts, lab, grid, scratch, heap, route, q):
    """Offer the move from the settled cell ``u`` (pair ``(uc, uh)`` from the start) into its
    unsettled neighbour ``v``: queued with key ``(pair from start) + heuristic`` and the
    tie-breaks of :func:`planners.dstar_lite.query.guided_query`."""
    ac, ah, pred, seen = scratch.ac, scratch.ah, scratch.pred, scratch.seen
    qid, rid = q.qid, q.rid
    hc_v, hh_v = lab.gc[v], lab.gh[v]
    if wts.fall.shape[0] > 0:
        hc_v, hh_v = lower_label(v, lab, wts, grid.cols, q.metric)
    if not hc_v < np.inf:
        return  # cut off from the target
    cost, moves = link_pair(wts.w[v] + wts.pen[v], uc, uh)
    if not cost < np.inf:
        return
    if seen[v] != qid or pair_lt(cost, moves, ac[v], ah[v]):
        seen[v] = qid
        ac[v] = cost
        ah[v] = moves
        pred[v] = u
        # among equal keys: cells of the previous route first, then those next to it (the
        # search hugs the route, to meet it again after a detour), then the deepest (most moves
        # from start; on a plateau of ties, as with c = 0 on zero-risk ground, the search then
        # runs ahead to a clean cell instead of filling the plateau)
        tie = 1.0
        if rid >= 0:
            if route.stamp[v] == rid:
                tie = 0.0
            elif route.near[v] == rid:
                tie = 0.5
        key_heap_set(heap, v, cost + hc_v, moves + hh_v, tie, -moves)
    elif (
        route.stamp[u] == rid
        and cost == ac[v]
        and moves == ah[v]
        and pred[v] >= 0
        and route.stamp[pred[v]] != rid
    ):
        pred[v] = u  # an equally good step from the route: keep to the route


@numba.njit(**NO_NRT, inline="always")
def clean(u, wts, lab, grid, scratch, route, flood, flooded, q):
    """Whether the route :func:`planners.dstar_lite.route.labelled_walk` takes from ``u`` enters
    no changed cell before the target or a route-optimal cell, i.e. whether ``g(u)`` is also
    exact on the queried weights ``w + pen``.

    Verdicts are remembered for the query ``q.qid`` (``scratch.verdict[s]`` 1 clean, 2 not,
    valid where ``scratch.vstamp[s] == qid``), so the walks of one query share their tails.

    ``flooded``: after a complete flood (:mod:`planners.dstar_lite.flood`), a walk that enters a
    flooded cell (``flood.free == q.fep``) is taken as not clean without walking on. Were the
    labelled route from a flooded cell ``z`` clean, the cell where it last leaves the flood
    would be clean with a key at most ``z``'s, below ``u``'s when ``u`` costs more from the UAV
    than the flood's cells (its label is at least ``z``'s): it would have ended the search
    already. Otherwise (and with rounding) a wrong "not clean" can only make the search go on:
    it ends only at a cell whose route is clean.
    """
    verdict, vstamp, stack = scratch.verdict, scratch.vstamp, scratch.stack
    w, pen, wref, free = wts.w, wts.pen, wts.wref, flood.free
    qid, rid, fep, target = q.qid, q.rid, q.fep, q.target
    k = 0
    s = u
    found = 1
    while s != target:
        if vstamp[s] == qid:
            found = verdict[s]
            break
        stack[k] = s
        k += 1
        if route_optimal(s, lab, route, rid):
            break
        v = best_successor(s, wref, lab, grid, route, rid)
        if v < 0 or w[v] + pen[v] != wref[v] or (flooded and free[v] == fep):
            found = 2
            break
        s = v
    for i in range(k):
        verdict[stack[i]] = found
        vstamp[stack[i]] = qid
    return found == 1


@numba.njit(**NO_NRT)
def clean_call(u, wts, lab, grid, scratch, route, flood, q):
    """:func:`clean` as a call, before any flood is complete (kept out of the flood's loop,
    which it would slow down)."""
    return clean(u, wts, lab, grid, scratch, route, flood, False, q)
