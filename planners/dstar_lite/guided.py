"""The guided query: a UAV-rooted A* on the current weights from exact labels of lower ones.

D* Lite (:mod:`planners.dstar_lite`) keeps cost-to-go labels ``(gc, gh)`` (``(cost, moves)``
pairs, :mod:`planners.dstar_lite.pair_kernels`) that are exact for weights ``wref``. When the weights to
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

A plateau of free moves
-----------------------
With ``c = 0`` the zero-risk cells are free moves (weight 0), and a report that cuts a plateau
of them off its cheapest way out (a rise on a corridor, or on the cell where a UAV crossed a
teammate's penalised route) lifts the cost of every cell of the plateau above its label: the
A* must then settle all of them, hundreds of thousands on 1000x1000, one heap expansion each.
It floods the plateau instead (:func:`_flood`): every cell of a plateau costs the same from
the UAV (free moves join them, and the first one the search takes has the least cost of any,
the heuristic's cost part being the same on all of them), and their fewest moves are a
breadth-first search, from the plateau's ways in (the cells the A* reached, lowered in order of
moves, and ways in found later). The flood costs a small fraction of an expansion per cell;
the flooded cells are settled and never end the search (every route to the target leaves the
plateau, so the least queued key stays a lower bound of every route), and a clean-route check
that walks into the flood stops there (a clean route out of the flood would have ended the
search already). It starts when the search has taken many free cells of one cost without an
answer, either with keys growing in moves (it is filling the plateau with ever longer detours,
not following equal-cost routes along the labelled one) or as many as flooding every free cell
would cost; it is dropped when it reaches the target or meets a cell whose labelled route is
clean (the answer is then near).

Scratch arrays are stamped with a query id, so nothing is reset between queries.

(One file over 600 lines: the query's kernels share its invariants (the key order, the scratch
stamps, the clean-route verdicts, the previous route's rules and the flood's marks), which are
read best side by side.)
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import NO_NRT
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
    rsc, rsh, free, fep, flooded,
):  # fmt: skip
    """Whether the route :func:`labelled_walk` takes from ``u`` enters no changed cell before
    the target or a route-optimal cell, i.e. whether ``g(u)`` is also exact on the queried
    weights ``w + pen``.

    Verdicts are remembered for the query ``qid`` (``verdict[s]`` 1 clean, 2 not, valid where
    ``vstamp[s] == qid``), so the walks of one query share their tails.

    ``flooded``: after a complete flood (:func:`_flood`), a walk that enters a flooded cell
    (``free == fep``) is taken as not clean without walking on. Were the labelled route from a
    flooded cell ``z`` clean, the cell where it last leaves the flood would be clean with a key
    at most ``z``'s, below ``u``'s when ``u`` costs more from the UAV than the flood's cells (its
    label is at least ``z``'s): it would have ended the search already. Otherwise (and with
    rounding) a wrong "not clean" can only make the search go on: it ends only at a cell whose
    route is clean.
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
        if v < 0 or w[v] + pen[v] != wref[v] or (flooded and free[v] == fep):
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


@numba.njit(**NO_NRT, inline="always")
def _offer(
    u, v, uc, uh, u_route, w, pen, gc, gh, ac, ah, pred, seen, qid, hc, hk, pos, meta, rstamp,
    rid, rnear, fall, fcost, fmov, cols, kind, lowered,
):  # fmt: skip
    """Offer the move from the settled cell ``u`` (pair ``(uc, uh)`` from the start) into its
    unsettled neighbour ``v``: queued with key ``(pair from start) + heuristic`` and the
    tie-breaks of :func:`guided_query`."""
    hc_v, hh_v = gc[v], gh[v]
    if lowered:
        hc_v, hh_v = lower_label(v, gc, gh, fall, fcost, fmov, cols, kind)
    if not hc_v < np.inf:
        return  # cut off from the target
    cost, moves = link_pair(w[v] + pen[v], uc, uh)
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
            if rstamp[v] == rid:
                tie = 0.0
            elif rnear[v] == rid:
                tie = 0.5
        key_heap_set(hc, hk, pos, meta, v, cost + hc_v, moves + hh_v, tie, -moves)
    elif u_route and cost == ac[v] and moves == ah[v] and pred[v] >= 0 and rstamp[pred[v]] != rid:
        pred[v] = u  # an equally good step from the route: keep to the route


@numba.njit(**NO_NRT)
def _clean_call(
    u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack, rstamp, rid,
    rsc, rsh, free, fep,
):  # fmt: skip
    """:func:`_clean` as a call, before any flood is complete (kept out of the flood's loop,
    which it would slow down)."""
    return _clean(
        u, target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid, stack, rstamp,
        rid, rsc, rsh, free, fep, False,
    )  # fmt: skip


@numba.njit(**NO_NRT)
def _flood(
    src, target, w, pen, wref, gc, gh, rows, cols, off, ac, ah, pred, seen, closed, verdict,
    vstamp, qid, stack, hc, hk, pos, meta, rstamp, rid, rsc, rsh, rnear, fall, fcost, fmov,
    kind, lowered, free, fep, fq, flev, fs, npop, check,
):  # fmt: skip
    """Flood the plateau of free moves (``free != 0``, weight 0) around the cell ``src`` the
    search just took, at cost ``G = ac[src]`` from the start: every cell of the plateau costs
    ``G`` (free moves join them, and the first one taken has the least cost of any, the
    heuristic's cost part being the same on all of them). Their moves, ``flev``: breadth first
    from ``src`` (from its first predecessor on the plateau), then lowered from every flooded
    cell the A* had reached with fewer moves (its other ways in: among the ``npop`` free cells
    it took, listed in ``fs``, and the cells in its queue, those of cost ``G``), in order of
    moves, so each is the least (a later way in is :func:`_lower_flood`'s). Flooded cells are
    marked ``free = fep`` (the query's flood mark) and listed in ``fq``.

    When it has reached ``check``, twice, four times... as many cells, it tests whether the last
    cell reached has a clean labelled route (:func:`_clean`): then a route of that cost is at
    hand and the A* should find its answer nearby, so the flood is dropped (its marks undone)
    and ``-cells`` returned; so it is when the flood reaches the target. A complete flood offers
    the moves out of it (:func:`_offer`, into cells the A* has not settled, in breadth-first
    order), listed as it goes in the top of ``fq`` (or, when they do not fit, found by a second
    pass over the flooded cells), and returns the number of cells flooded.
    """
    n = fq.shape[0]
    degree = off.shape[1]
    g0 = ac[src]
    # breadth first from the way in along src's predecessors (fewer moves: less to lower)
    while pred[src] >= 0 and free[pred[src]] != 0 and ac[pred[src]] == g0:
        src = pred[src]
    fq[0] = src
    flev[src] = np.int32(ah[src])
    free[src] = fep
    head = 0
    tail = 1
    ob = n  # moves out of the flood, packed u * n + v, from the top of fq down
    spill = False
    ok = True
    while head < tail:
        u = fq[head]
        head += 1
        lv = flev[u] + 1
        r = u // cols
        c = u - r * cols
        par = r & 1
        for k in range(degree):
            nr = r + off[par, k, 0]
            nc = c + off[par, k, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            v = nr * cols + nc
            f = free[v]
            if f != 0 and f != fep:
                if tail >= ob:
                    spill = True  # the moves out listed so far give way to the second pass
                    ob = n
                free[v] = fep
                flev[v] = lv
                fq[tail] = v
                tail += 1
                if v == target:
                    ok = False
            elif f == 0 and closed[v] != qid and not spill:
                if ob - 1 <= tail:
                    spill = True  # no room left: a second pass finds them
                    ob = n
                else:
                    ob -= 1
                    fq[ob] = u * n + v
            if not ok:
                break
        if ok and tail >= check:
            check *= 2
            ok = not _clean_call(
                fq[tail - 1], target, w, pen, wref, gc, gh, rows, cols, off, verdict, vstamp, qid,
                stack, rstamp, rid, rsc, rsh, free, fep,
            )  # fmt: skip
        if not ok:
            break
    if not ok:
        unflood(free, fep, fq, tail)
        return -tail
    # the flooded cells the A* reached with fewer moves (taken: fs[:npop]; queued: its heap)
    ns = 0
    for i in range(npop):
        v = fs[i]
        if free[v] == fep and ac[v] == g0 and ah[v] < flev[v]:
            fs[ns] = v
            ns += 1
    for i in range(meta[0]):
        v = hc[i]
        if free[v] == fep and ac[v] == g0 and ah[v] < flev[v]:
            fs[ns] = v
            ns += 1
    if ns:
        _sort_by_moves(fs, ns, ah)
        _lower_levels(fs, ns, ah, free, fep, flev, stack, rows, cols, off)
    if spill:
        for i in range(tail):
            u = fq[i]
            u_route = rstamp[u] == rid
            for k in range(degree):
                v = cell_neighbor(u, k, rows, cols, off)
                if v >= 0 and free[v] == 0 and closed[v] != qid:
                    _offer(
                        u, v, g0, float(flev[u]), u_route, w, pen, gc, gh, ac, ah, pred, seen,
                        qid, hc, hk, pos, meta, rstamp, rid, rnear, fall, fcost, fmov, cols, kind,
                        lowered,
                    )  # fmt: skip
        return tail
    for i in range(n - 1, ob - 1, -1):
        x = fq[i]
        u = x // n
        v = x - u * n
        _offer(
            u, v, g0, float(flev[u]), rstamp[u] == rid, w, pen, gc, gh, ac, ah, pred, seen, qid,
            hc, hk, pos, meta, rstamp, rid, rnear, fall, fcost, fmov, cols, kind, lowered,
        )  # fmt: skip
    return tail


@numba.njit(**NO_NRT)
def _sort_by_moves(fs, m, ah):
    """Sort ``fs[:m]`` by ``ah`` in place (heapsort: no allocation)."""
    for start in range(m // 2 - 1, -1, -1):
        _sift(fs, start, m, ah)
    for end in range(m - 1, 0, -1):
        t = fs[0]
        fs[0] = fs[end]
        fs[end] = t
        _sift(fs, 0, end, ah)


@numba.njit(**NO_NRT, inline="always")
def _sift(fs, i, m, ah):
    while True:
        big = i
        a = 2 * i + 1
        b = a + 1
        if a < m and ah[fs[a]] > ah[fs[big]]:
            big = a
        if b < m and ah[fs[b]] > ah[fs[big]]:
            big = b
        if big == i:
            return
        t = fs[i]
        fs[i] = fs[big]
        fs[big] = t
        i = big


@numba.njit(**NO_NRT)
def _lower_levels(fs, m, ah, free, fep, flev, queue, rows, cols, off):
    """Lower the flood's moves from its other ways in, ``fs[:m]`` (sorted by ``ah``, the moves
    the A* reached them with): a breadth-first search from all of them, merged in order of
    moves, so each flooded cell is lowered once, to its least. The cells lowered from a
    flooded neighbour are listed in ``queue[:returned]``."""
    qh = 0
    qt = 0
    si = 0
    while si < m or qh < qt:
        if si < m and (qh >= qt or ah[fs[si]] <= flev[queue[qh]]):
            x = fs[si]
            si += 1
            lv = np.int32(ah[x])
            if lv >= flev[x]:
                continue  # lowered already, as far
            flev[x] = lv  # a way in: its pred is the A*'s
        else:
            x = queue[qh]
            qh += 1
        nl = flev[x] + 1
        for k in range(off.shape[1]):
            y = cell_neighbor(x, k, rows, cols, off)
            if y >= 0 and free[y] == fep and flev[y] > nl and qt < queue.shape[0]:
                flev[y] = nl  # (in order of moves each cell is lowered once: qt < n)
                queue[qt] = y
                qt += 1
    return qt


@numba.njit(**NO_NRT)
def _lower_flood(
    v, lv, g0, w, pen, gc, gh, rows, cols, off, ac, ah, pred, seen, closed, qid, stack, hc, hk,
    pos, meta, rstamp, rid, rnear, fall, fcost, fmov, kind, lowered, free, fep, flev, fs,
):  # fmt: skip
    """A later way into the flood: the flooded cell ``v`` is reached with ``lv < flev[v]`` moves
    at the flood's cost ``g0``. Lower it and the flooded cells whose least moves it lowers
    (:func:`_lower_levels`, from ``v`` alone), and offer the moves out of each of them
    (:func:`_offer`)."""
    ah[v] = lv  # (a flooded cell's pair is read nowhere else)
    fs[0] = v
    k = _lower_levels(fs, 1, ah, free, fep, flev, stack, rows, cols, off)
    for i in range(k + 1):
        x = v if i == k else stack[i]
        x_route = rstamp[x] == rid
        for d in range(off.shape[1]):
            y = cell_neighbor(x, d, rows, cols, off)
            if y >= 0 and free[y] != fep and closed[y] != qid:
                _offer(
                    x, y, g0, float(flev[x]), x_route, w, pen, gc, gh, ac, ah, pred, seen, qid, hc,
                    hk, pos, meta, rstamp, rid, rnear, fall, fcost, fmov, cols, kind, lowered,
                )  # fmt: skip


@numba.njit(**NO_NRT)
def unflood(free, fep, fq, flooded):
    """Undo a dropped flood's marks (``free`` back to 1 on the ``flooded`` cells of ``fq``)."""
    for i in range(flooded):
        if free[fq[i]] == fep:
            free[fq[i]] = 1


@numba.njit(**NO_NRT)
def guided_query(
    start, target, w, pen, wref, gc, gh, rows, cols, off, ac, ah, pred, seen, closed, verdict,
    vstamp, qid, stack, hc, hk, pos, meta, max_expanded, rstamp, rid, rsc, rsh, rnear, extra,
    fall, fcost, fmov, kind, free, fep, fq, flev, fs, flood_after, flood_ahead, flood_most,
    flood_check,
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

    Free moves (``free``: 0 where ``w + pen`` is not 0, else a mark other than ``fep``, the
    flood mark of this query; zero-risk ground with ``c = 0``):
    the search may flood a plateau of free moves breadth first (:func:`_flood`, a small
    fraction of an expansion per cell; from ``flood_check`` cells on it looks for a clean
    route, which drops the flood), once it has taken, without an answer, free cells at one cost
    from ``start`` (the plateau's: its cells all cost the same) either ``flood_most`` times
    (about what flooding every free cell costs, so the search never spends much more than twice
    the better of the two), or ``flood_after`` times with the key taken ``flood_ahead`` moves
    or more above the first such key (the cost part cannot grow on the plateau: the search is
    no longer following equal-cost routes along the labelled one but filling the plateau with
    ever longer detours). One flood at most; ``flood_most <= 0``: none. A move into a flooded
    cell with fewer moves at the flood's cost, found later, lowers it (:func:`_lower_flood`). The
    flooded cells are settled at their least pairs and never end the search (every route to
    the target leaves the flood, so the least queued key stays a lower bound of every route);
    they do not count toward ``max_expanded``. Returns ``(meet, expanded, on_route,
    flooded)``; the flood's marks (``free == fep`` on ``fq[:flooded]``, levels in ``flev``) stay
    for :func:`guided_path`, and the next query's mark makes them stale (no pass to undo them).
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
    flooded = 0  # cells of a complete flood
    g_flood = np.inf  # its cost from start
    can_flood = flood_most > 0
    lvl_c = np.inf  # the cost of the free cells last taken, how many, the first one's key moves
    lvl_n = 0
    lvl_m0 = 0.0
    n_pop = 0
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
        if free[u] == fep:  # settled by the flood since it was queued
            key_heap_remove(hc, hk, pos, meta, u)
            continue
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
        if can_flood and fallback < 0 and free[u] != 0:
            if ac[u] != lvl_c:
                lvl_c = ac[u]
                lvl_n = 0
                lvl_m0 = uh
            lvl_n += 1
            fs[n_pop] = u  # free cells taken: the flood's ways in, if it comes
            n_pop += 1
            if lvl_n >= flood_most or (lvl_n >= flood_after and uh >= lvl_m0 + flood_ahead):
                can_flood = False
                got = _flood(
                    u, target, w, pen, wref, gc, gh, rows, cols, off, ac, ah, pred, seen, closed,
                    verdict, vstamp, qid, stack, hc, hk, pos, meta, rstamp, rid, rsc, rsh, rnear,
                    fall, fcost, fmov, kind, lowered, free, fep, fq, flev, fs, n_pop, flood_check,
                )  # fmt: skip
                if got > 0:
                    flooded = got
                    g_flood = lvl_c
                    expanded += got
                    continue  # u is flooded: settled, its moves offered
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
            rstamp, rid, rsc, rsh, free, fep, flooded > 0,
        ):  # fmt: skip
            if rid < 0 or extra <= 0:
                meet = u
                break
            fallback = u
            fc = uc
            fh = uh
            limit = expanded + extra
        if expanded - flooded > max_expanded and fallback < 0:
            meet = -2
            break
        u_route = rstamp[u] == rid
        uc = ac[u]
        uh = ah[u]
        for k in range(degree):
            v = cell_neighbor(u, k, rows, cols, off)
            if v < 0 or closed[v] == qid:
                continue  # off the grid, or settled
            if free[v] == fep:  # flooded: settled, unless this is a way in with fewer moves
                if uc == g_flood and w[v] + pen[v] == 0.0 and uh + 1.0 < flev[v]:
                    pred[v] = u
                    _lower_flood(
                        v, np.int32(uh + 1.0), g_flood, w, pen, gc, gh, rows, cols, off, ac, ah,
                        pred, seen, closed, qid, stack, hc, hk, pos, meta, rstamp, rid, rnear,
                        fall, fcost, fmov, kind, lowered, free, fep, flev, fs,
                    )  # fmt: skip
                continue
            _offer(
                u, v, uc, uh, u_route, w, pen, gc, gh, ac, ah, pred, seen, qid, hc, hk, pos, meta,
                rstamp, rid, rnear, fall, fcost, fmov, cols, kind, lowered,
            )  # fmt: skip
    if meet < 0 and fallback >= 0:
        meet = fallback
    for i in range(meta[0]):
        pos[hc[i]] = -1
    meta[0] = 0
    return meet, expanded, on_route, flooded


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


@numba.njit(**NO_NRT)
def _flood_step(s, pred, free, fep, flev, rows, cols, off, rstamp, rid):
    """The step back from the flooded cell ``s``: a flooded neighbour with one move fewer (a
    cell of the previous route if one is), else ``pred[s]`` (``s`` is a way into the flood,
    reached by the A* from that cell)."""
    best = -1
    want = flev[s] - 1
    for d in range(off.shape[1]):
        v = cell_neighbor(s, d, rows, cols, off)
        if v >= 0 and free[v] == fep and flev[v] == want:
            if rstamp[v] == rid:
                return v
            if best < 0:
                best = v
    return best if best >= 0 else pred[s]


@numba.njit(cache=True)
def guided_path(
    start, meet, target, pred, wref, gc, gh, rows, cols, off, path, rstamp, rid, rsc, rsh, rnext,
    on_route, free, fep, flev,
):  # fmt: skip
    """Cells from ``start`` to ``meet`` (the query's predecessors; through a flood, a
    neighbour one level nearer ``start``, a cell of the previous route first) then the
    previous route (``on_route``) or :func:`labelled_walk` on to the target; returns the length
    (0 on a broken chain, a bug)."""
    k = 0
    s = meet
    while s != start:
        path[k] = s
        k += 1
        if free[s] == fep:
            s = _flood_step(s, pred, free, fep, flev, rows, cols, off, rstamp, rid)
        else:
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
