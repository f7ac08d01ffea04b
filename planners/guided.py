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

The previous route
------------------
On open ground many routes tie, and which one a replan returns decides how much of a team's
§7 penalties change (a teammate switching to a parallel route of the same cost moves its
penalty onto a whole new band of cells). A replan may therefore be given the UAV's previous
route ``R`` (:func:`route_suffix` stamps it with its pair cost to the target on the queried
weights, cell by cell). A cell ``s`` of ``R`` whose suffix pair on ``R`` is at most its label
(within a relative ``1e-12``, the rounding of sums of weights) is *route-optimal*: the label
is a lower bound, so following ``R`` from ``s`` is a least-cost route (fewest moves among
them). Three rules then keep ``R`` wherever an equal-cost route allows it, all deterministic:

* the query ends at a route-optimal cell as at a clean one, and among queued cells of equal
  key those of ``R`` are taken first, then those next to ``R``; when it first finds a clean
  cell off ``R`` it goes on, for at most ``extra`` more cells of that same key, looking for a
  route-optimal one;
* a walk along the labels (after the query's meeting cell, or the whole trace of exact labels)
  switches to ``R`` at its first route-optimal cell;
* among equally good neighbours (exactly equal pairs) the walk takes a cell of ``R``;
* once no queued key is below the pair of ``R`` from the UAV, ``R`` itself is least-cost and
  returned.

A few fallen cells
------------------
A fall (a weight now below the labels' one) breaks the lower bound only for routes through the
fallen cell. With a few such cells left out of the labels, the heuristic is the least of the
label and, per fallen cell ``f``, the least pair a route through ``f`` can have
(:func:`lower_label`); it stays consistent, and a cell whose bound is below its label is
expanded but never ends the search.

Scratch arrays are stamped with a query id, so nothing is reset between queries.
"""

from __future__ import annotations

import numba
import numpy as np

from .kernels import NO_NRT
from .pair_kernels import cell_neighbor, key_heap_remove, key_heap_set, link_pair, pair_lt
from .pair_kernels import moves as metric_moves

__all__ = [
    "ROUTE_TOL", "best_successor", "guided_path", "guided_query", "labelled_walk",
    "labels_read", "lower_label", "penalty_status", "route_suffix",
]  # fmt: skip

#: Relative tolerance of "equal cost" between a previous route and a label (rounding of sums).
ROUTE_TOL = 1e-12


@numba.njit(**NO_NRT, inline="always")
def best_successor(s, wref, gc, gh, rows, cols, off, rstamp, rid):
    """The best neighbour of ``s`` on the labelled map (least ``(wref, 1) + g``; on an exact
    tie a cell of the previous route, ``rstamp == rid``), or -1."""
    bc = np.inf
    bh = np.inf
    best = -1
    on_route = False
    for d in range(off.shape[1]):
        v = cell_neighbor(s, d, rows, cols, off)
        if v >= 0:
            cc, ch = link_pair(wref[v], gc[v], gh[v])
            if pair_lt(cc, ch, bc, bh):
                bc, bh, best = cc, ch, v
                on_route = rstamp[v] == rid
            elif not on_route and best >= 0 and cc == bc and ch == bh and rstamp[v] == rid:
                best = v
                on_route = True
    return best


@numba.njit(**NO_NRT, inline="always")
def route_optimal(s, gc, gh, rstamp, rid, rsc, rsh):
    """Whether ``s`` is on the previous route and following it from ``s`` is least-cost."""
    return (
        rstamp[s] == rid
        and rsc[s] < np.inf
        and rsc[s] <= gc[s] + ROUTE_TOL * (1.0 + abs(gc[s]))
        and rsh[s] <= gh[s]
    )


@numba.njit(**NO_NRT)
def route_suffix(route, w, pen, rows, cols, off, target, rstamp, rid, rnext, rsc, rsh, rnear):
    """Stamp ``route`` (cells ending at the target) with ``rid``: for each of its cells the next
    one and the pair (cost on ``w + pen``, moves) of the rest of the route, and its neighbours
    in ``rnear`` (cells next to the route, for the query's ties). Returns 0, or 1
    when two consecutive cells are not adjacent, 2 when a cell repeats, 3 when it does not end
    at the target (the stamps are then partial: the caller drops ``rid``)."""
    n = route.shape[0]
    if n == 0 or route[n - 1] != target:
        return 3
    for i in range(n - 1):
        ok = False
        for d in range(off.shape[1]):
            if cell_neighbor(route[i], d, rows, cols, off) == route[i + 1]:
                ok = True
                break
        if not ok:
            return 1
    cost = 0.0
    mv = 0.0
    for i in range(n - 1, -1, -1):
        s = route[i]
        if rstamp[s] == rid:
            return 2
        rstamp[s] = rid
        rsc[s] = cost
        rsh[s] = mv
        rnext[s] = route[i + 1] if i + 1 < n else -1
        cost = (w[s] + pen[s]) + cost  # the order of link_pair: weight of the move + the rest
        mv += 1.0
    for i in range(n):
        for d in range(off.shape[1]):
            x = cell_neighbor(route[i], d, rows, cols, off)
            if x >= 0:
                rnear[x] = rid
    return 0


@numba.njit(**NO_NRT)
def labelled_walk(s, target, wref, gc, gh, rows, cols, off, rstamp, rid, rsc, rsh, rnext, path, k):
    """Append the route from ``s`` (already at ``path[k - 1]``) to the target: best neighbours
    of the labels, switching to the previous route at its first route-optimal cell. Returns
    the new length, 0 on a broken chain (a bug)."""
    n = path.shape[0]
    while s != target:
        if route_optimal(s, gc, gh, rstamp, rid, rsc, rsh):
            while s != target:
                s = rnext[s]
                if s < 0 or k >= n:
                    return 0
                path[k] = s
                k += 1
            return k
        s = best_successor(s, wref, gc, gh, rows, cols, off, rstamp, rid)
        if s < 0 or k >= n:
            return 0
        path[k] = s
        k += 1
    return k


@numba.njit(**NO_NRT, inline="always")
def _clean(
    u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack, rstamp, rid,
    rsc, rsh,
):  # fmt: skip
    """Whether the route :func:`labelled_walk` takes from ``u`` enters no changed cell before
    the target or a route-optimal cell, i.e. whether ``g(u)`` is also exact on the queried
    weights ``w + pen``.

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
        if route_optimal(s, gc, gh, rstamp, rid, rsc, rsh):
            break
        v = best_successor(s, wref, gc, gh, rows, cols, off, rstamp, rid)
        if v < 0 or w[v] + pen[v] != wref[v]:
            found = 2
            break
        s = v
    for i in range(k):
        verdict[stack[i]] = found
        vstamp[stack[i]] = qid
    return found == 1


@numba.njit(**NO_NRT, inline="always")
def lower_label(v, gc, gh, fc, fcost, fmov, cols, kind):
    """The query's heuristic at ``v``: its label, or less where a fallen cell may lower it.

    ``fc`` are cells whose weight fell below the labels' one (``fcost[i]``: their weight now
    plus their label's cost, ``fmov[i]``: their label's moves). A route from ``v`` that enters
    no fallen cell costs at least ``g(v)`` (its weights are at least the labels' ones); one
    whose last fallen cell is ``f`` costs at least ``(w(f) + g_c(f), moves(v, f) + g_h(f))``
    (entering ``f`` costs at least ``w(f)`` and takes at least the metric's moves, and the rest
    enters no fallen cell). The least of these is a lower bound, and consistent (each part is:
    the metric moves by 1 per move).
    """
    bc = gc[v]
    bh = gh[v]
    for i in range(fc.shape[0]):
        cc = fcost[i]
        if cc <= bc:
            ch = fmov[i] + metric_moves(v, fc[i], cols, kind)
            if pair_lt(cc, ch, bc, bh):
                bc = cc
                bh = ch
    return bc, bh


@numba.njit(**NO_NRT)
def guided_query(
    start, target, w, pen, wref, gc, gh, rows, cols, off, ac, ah, pred, seen, closed, verdict,
    vstamp, qid, stack, hc, hk, pos, meta, max_expanded, rstamp, rid, rsc, rsh, rnear, extra,
    fall, fcost, fmov, kind,
):  # fmt: skip
    """A* from ``start`` on weights ``w + pen`` guided by labels ``(gc, gh)`` exact for
    ``wref <= w + pen`` (``pen``: a planning penalty >= 0, all zeros for none).

    The labels of a map with lower weights are a consistent heuristic (of the ``(cost, moves)``
    pairs) on the current map, and where a cell's labelled route enters no changed cell its
    label is exact: the search ends at the first such cell it takes from the queue (or the
    target), whose ``(g from start) + label`` is then the least pair; among equal keys the
    deepest cell is taken first (any order is exact). With a previous route
    (``rid >= 0``, stamped by :func:`route_suffix`) it ends at a route-optimal cell too, takes
    route cells first among equal keys, and past a clean cell off the route goes on for up to
    ``extra`` cells of the same key to meet the route (module docstring); and once no queued
    key is below the pair of the route from ``start`` itself, that route is least-cost.
    Returns ``(meet, expanded, on_route)``: ``meet`` is that cell (``start`` when the whole
    route is kept), -1 if the target is unreachable, -2 past ``max_expanded``; ``on_route``
    is 1 when the path goes on along the route from ``meet``. Scratch is valid per query:
    ``ac, ah, pred`` where ``seen == qid``, settled where ``closed == qid`` (so nothing is
    reset between queries). The queue is left empty.

    ``fall, fcost, fmov``: cells whose weight fell below the labels' one (a few, left out of the
    labels; :func:`lower_label`, ``kind`` the move metric). The heuristic is then the lower
    bound :func:`lower_label` gives, and a cell ends the search only where that bound is its
    label (a clean route from it then costs its label, the least any route from it can).
    """
    degree = off.shape[1]
    ac[start] = 0.0
    ah[start] = 0.0
    seen[start] = qid
    pred[start] = -1
    h0c, h0h = lower_label(start, gc, gh, fall, fcost, fmov, cols, kind)
    key_heap_set(hc, hk, pos, meta, start, h0c, h0h, 0.0, 0.0)
    lowered = fall.shape[0] > 0
    expanded = 0
    meet = -1
    on_route = 0
    # the previous route from start, if it starts there: its pair (cost, moves) to the target
    if rid >= 0 and rstamp[start] == rid and rsc[start] < np.inf:
        r0c = rsc[start]
        r0h = rsh[start]
    else:
        r0c = np.inf  # no route from start: never kept whole
        r0h = np.inf
    fallback = -1  # a clean cell off the previous route, while looking on for the route
    fc = np.inf
    fh = np.inf
    limit = 0
    while meta[0] > 0:
        if fallback >= 0 and (
            expanded >= limit
            or not (hk[0, 0] <= fc + ROUTE_TOL * (1.0 + abs(fc)) and hk[0, 1] <= fh)
        ):
            break
        u = hc[0]
        uc = hk[0, 0]
        uh = hk[0, 1]
        if r0c < np.inf and r0c <= uc + ROUTE_TOL * (1.0 + abs(uc)) and r0h <= uh:
            # every route left costs at least the least key: the previous one is least-cost
            meet = start
            on_route = 1
            fallback = -1
            break
        key_heap_remove(hc, hk, pos, meta, u)
        closed[u] = qid
        expanded += 1
        exact = True  # the heuristic at u is its label (no fallen cell may lower it)
        if lowered:
            lc, lh = lower_label(u, gc, gh, fall, fcost, fmov, cols, kind)
            exact = lc == gc[u] and lh == gh[u]
        if exact and rid >= 0 and route_optimal(u, gc, gh, rstamp, rid, rsc, rsh):
            meet = u
            on_route = 1
            break
        if exact and fallback < 0 and _clean(
            u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack,
            rstamp, rid, rsc, rsh,
        ):  # fmt: skip
            if rid < 0 or extra <= 0:
                meet = u
                break
            fallback = u
            fc = uc
            fh = uh
            limit = expanded + extra
        if expanded > max_expanded and fallback < 0:
            meet = -2
            break
        u_route = rstamp[u] == rid
        for k in range(degree):
            v = cell_neighbor(u, k, rows, cols, off)
            if v < 0 or closed[v] == qid:
                continue  # off the grid, or settled
            hc_v, hh_v = gc[v], gh[v]
            if lowered:
                hc_v, hh_v = lower_label(v, gc, gh, fall, fcost, fmov, cols, kind)
            if not hc_v < np.inf:
                continue  # cut off from the target
            cost, moves = link_pair(w[v] + pen[v], ac[u], ah[u])
            if not cost < np.inf:
                continue
            if seen[v] != qid or pair_lt(cost, moves, ac[v], ah[v]):
                seen[v] = qid
                ac[v] = cost
                ah[v] = moves
                pred[v] = u
                # among equal keys: cells of the previous route first, then those next to it
                # (the search hugs the route, to meet it again after a detour), then the
                # deepest (most moves from start; on a plateau of ties, as with c = 0 on
                # zero-risk ground, the search then runs ahead to a clean cell instead of
                # filling the plateau)
                tie = 1.0
                if rid >= 0:
                    if rstamp[v] == rid:
                        tie = 0.0
                    elif rnear[v] == rid:
                        tie = 0.5
                key_heap_set(hc, hk, pos, meta, v, cost + hc_v, moves + hh_v, tie, -moves)
            elif (
                u_route
                and cost == ac[v]
                and moves == ah[v]
                and pred[v] >= 0
                and rstamp[pred[v]] != rid
            ):
                pred[v] = u  # an equally good step from the route: keep to the route
    if meet < 0 and fallback >= 0:
        meet = fallback
    for i in range(meta[0]):
        pos[hc[i]] = -1
    meta[0] = 0
    return meet, expanded, on_route


@numba.njit(**NO_NRT)
def labels_read(cells, seen, closed, vstamp, qid, rows, cols, off):
    """Whether the query ``qid`` read the label ``(gc, gh)`` of any of ``cells``.

    It reads the labels of the cells it queued (``seen``), settled (``closed``) or walked in a
    clean-route check (``vstamp``: the walks after its meeting cell are among them), and of
    the neighbours of settled and walked cells (the skip of cut-off cells, best successors).
    """
    for i in range(cells.shape[0]):
        u = cells[i]
        if seen[u] == qid or closed[u] == qid or vstamp[u] == qid:
            return True
        for d in range(off.shape[1]):
            x = cell_neighbor(u, d, rows, cols, off)
            if x >= 0 and (closed[x] == qid or vstamp[x] == qid):
                return True
    return False


@numba.njit(**NO_NRT)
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
def guided_path(
    start, meet, target, pred, wref, gc, gh, rows, cols, off, path, rstamp, rid, rsc, rsh, rnext,
    on_route,
):  # fmt: skip
    """Cells from ``start`` to ``meet`` (the query's predecessors) then the previous route
    (``on_route``) or :func:`labelled_walk` on to the target; returns the length (0 on a
    broken chain, a bug)."""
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
    if on_route:
        s = meet
        while s != target:
            s = rnext[s]
            if s < 0 or k >= path.shape[0]:
                return 0
            path[k] = s
            k += 1
        return k
    return labelled_walk(
        meet, target, wref, gc, gh, rows, cols, off, rstamp, rid, rsc, rsh, rnext, path, k
    )
