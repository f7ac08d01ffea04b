"""The guided query's flood of a plateau of free moves, breadth first.

A plateau of free moves
-----------------------
With ``c = 0`` the zero-risk cells are free moves (weight 0), and a report that cuts a plateau
of them off its cheapest way out (a rise on a corridor, or on the cell where a UAV crossed a
teammate's penalised route) lifts the cost of every cell of the plateau above its label: the
A* must then settle all of them, hundreds of thousands on 1000x1000, one heap expansion each.
It floods the plateau instead (:func:`flood_plateau`): every cell of a plateau costs the same
from the UAV (free moves join them, and the first one the search takes has the least cost of
any, the heuristic's cost part being the same on all of them), and their fewest moves are a
breadth-first search, from the plateau's ways in (the cells the A* reached, lowered in order of
moves, and ways in found later, :func:`lower_flood`). The flood costs a small fraction of an
expansion per cell; the flooded cells are settled and never end the search (every route to the
target leaves the plateau, so the least queued key stays a lower bound of every route), and a
clean-route check that walks into the flood stops there (a clean route out of the flood would
have ended the search already). It starts when the search has taken many free cells of one
cost without an answer, either with keys growing in moves (it is filling the plateau with ever
longer detours, not following equal-cost routes along the labelled one) or as many as flooding
every free cell would cost (:mod:`planners.dstar_lite.tuning`); it is dropped when it reaches
the target or meets a cell whose labelled route is clean (the answer is then near).

The planner keeps the free cells of its weights in ``Flood.free`` (1), updated with them; a
query marks the cells it floods with its own value ``q.fep`` (2..255), so the next query's mark
makes them stale and no pass undoes a flood. Arguments are the types of
:mod:`planners.dstar_lite.state`, as in :mod:`planners.dstar_lite.frontier`.
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import NO_NRT
from .frontier import clean_call, offer
from .pair_kernels import cell_neighbor

__all__ = ["flood_plateau", "flood_step", "lower_flood", "unflood"]


@numba.njit(**NO_NRT)
def flood_plateau(src, npop, wts, lab, grid, scratch, heap, route, flood, q):
    """Flood the plateau of free moves (``flood.free != 0``, weight 0) around the cell ``src``
    the search just took, at cost ``G = scratch.ac[src]`` from the start: every cell of the
    plateau costs ``G`` (free moves join them, and the first one taken has the least cost of
    any, the heuristic's cost part being the same on all of them). Their moves,
    ``flood.level``: breadth first from ``src`` (from its first predecessor on the plateau),
    then lowered from every flooded cell the A* had reached with fewer moves (its other ways
    in: among the ``npop`` free cells it took, listed in ``flood.ways``, and the cells in its
    queue, those of cost ``G``), in order of moves, so each is the least (a later way in is
    :func:`lower_flood`'s). Flooded cells are marked ``free = q.fep`` (the query's flood mark)
    and listed in ``flood.cells``.

    When it has reached ``q.flood_check``, twice, four times... as many cells, it tests whether
    the last cell reached has a clean labelled route (``frontier.clean``): then a route of that
    cost is at hand and the A* should find its answer nearby, so the flood is dropped (its marks
    undone) and ``-cells`` returned; so it is when the flood reaches the target. A complete
    flood offers the moves out of it (``frontier.offer``, into cells the A* has not settled, in
    breadth-first order), listed as it goes in the top of ``flood.cells`` (or, when they do not
    fit, found by a second pass over the flooded cells), and returns the number of cells
    flooded.
    """
    ac, ah, pred, closed = scratch.ac, scratch.ah, scratch.pred, scratch.closed
    free, fq, flev = flood.free, flood.cells, flood.level
    rows, cols, off = grid
    qid, fep, target, check = q.qid, q.fep, q.target, q.flood_check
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
            ok = not clean_call(fq[tail - 1], wts, lab, grid, scratch, route, flood, q)
        if not ok:
            break
    if not ok:
        unflood(flood, fep, tail)
        return -tail
    _lower_from_ways_in(g0, npop, fep, grid, scratch, heap, flood)
    if spill:
        for i in range(tail):
            u = fq[i]
            for k in range(degree):
                v = cell_neighbor(u, k, grid)
                if v >= 0 and free[v] == 0 and closed[v] != qid:
                    offer(u, v, g0, float(flev[u]), wts, lab, grid, scratch, heap, route, q)
        return tail
    for i in range(n - 1, ob - 1, -1):
        x = fq[i]
        u = x // n
        v = x - u * n
        offer(u, v, g0, float(flev[u]), wts, lab, grid, scratch, heap, route, q)
    return tail


@numba.njit(**NO_NRT)
def _lower_from_ways_in(g0, npop, fep, grid, scratch, heap, flood):
    """Lower a complete flood's moves from the flooded cells the A* reached with fewer moves
    (taken: ``flood.ways[:npop]``; queued: its heap), in order of moves."""
    ac, ah = scratch.ac, scratch.ah
    free, flev, fs = flood.free, flood.level, flood.ways
    ns = 0
    for i in range(npop):
        v = fs[i]
        if free[v] == fep and ac[v] == g0 and ah[v] < flev[v]:
            fs[ns] = v
            ns += 1
    for i in range(heap.size[0]):
        v = heap.cells[i]
        if free[v] == fep and ac[v] == g0 and ah[v] < flev[v]:
            fs[ns] = v
            ns += 1
    if ns:
        _sort_by_moves(fs, ns, ah)
        _lower_levels(ns, fep, grid, scratch, flood)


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
def _lower_levels(m, fep, grid, scratch, flood):
    """Lower the flood's moves from its other ways in, ``flood.ways[:m]`` (sorted by
    ``scratch.ah``, the moves the A* reached them with): a breadth-first search from all of
    them, merged in order of moves, so each flooded cell is lowered once, to its least. The
    cells lowered from a flooded neighbour are listed in ``scratch.stack[:returned]``."""
    fs, free, flev = flood.ways, flood.free, flood.level
    ah, queue = scratch.ah, scratch.stack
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
        for k in range(grid.off.shape[1]):
            y = cell_neighbor(x, k, grid)
            if y >= 0 and free[y] == fep and flev[y] > nl and qt < queue.shape[0]:
                flev[y] = nl  # (in order of moves each cell is lowered once: qt < n)
                queue[qt] = y
                qt += 1
    return qt


@numba.njit(**NO_NRT)
def lower_flood(v, lv, g0, wts, lab, grid, scratch, heap, route, flood, q):
    """A later way into the flood: the flooded cell ``v`` is reached with ``lv < level[v]``
    moves at the flood's cost ``g0``. Lower it and the flooded cells whose least moves it lowers
    (:func:`_lower_levels`, from ``v`` alone), and offer the moves out of each of them
    (:func:`~planners.dstar_lite.frontier.offer`)."""
    free, closed, fep = flood.free, scratch.closed, q.fep
    scratch.ah[v] = lv  # (a flooded cell's pair is read nowhere else)
    flood.ways[0] = v
    k = _lower_levels(1, fep, grid, scratch, flood)
    for i in range(k + 1):
        x = v if i == k else scratch.stack[i]
        for d in range(grid.off.shape[1]):
            y = cell_neighbor(x, d, grid)
            if y >= 0 and free[y] != fep and closed[y] != q.qid:
                offer(x, y, g0, float(flood.level[x]), wts, lab, grid, scratch, heap, route, q)


@numba.njit(**NO_NRT)
def unflood(flood, fep, flooded):
    """Undo a dropped flood's marks (``free`` back to 1 on the first ``flooded`` cells)."""
    free, fq = flood.free, flood.cells
    for i in range(flooded):
        if free[fq[i]] == fep:
            free[fq[i]] = 1


@numba.njit(**NO_NRT)
def flood_step(s, pred, flood, fep, grid, route, rid):
    """The step back from the flooded cell ``s``: a flooded neighbour with one move fewer (a
    cell of the previous route if one is), else ``pred[s]`` (``s`` is a way into the flood,
    reached by the A* from that cell)."""
    free, flev = flood.free, flood.level
    best = -1
    want = flev[s] - 1
    for d in range(grid.off.shape[1]):
        v = cell_neighbor(s, d, grid)
        if v >= 0 and free[v] == fep and flev[v] == want:
            if route.stamp[v] == rid:
                return v
            if best < 0:
                best = v
    return best if best >= 0 else pred[s]
