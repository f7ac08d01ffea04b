"""Walks along D* Lite's labels, and the previous route they keep to among equal-cost ones.

Equal-cost routes: the previous route
-------------------------------------
On open ground many routes tie, and which one a replan returns decides how much of a team's
§7 penalties change (a teammate switching to a parallel route of the same cost moves its
penalty onto a whole new band of cells). ``DStarLite.plan(origin, prefer=route)`` returns a
least-cost path (the same cost as without it, within a relative ``1e-12``, the rounding of sums
of weights) that keeps to the UAV's previous route ``R``: the route itself if it is still
least-cost (and has the fewest moves among least-cost paths), else the path the search finds
that rejoins it where following it is least-cost, with ties taken on the route and next to it.
The choice is deterministic. Without ``prefer`` the path is the one the labels give (best
neighbour, ties in the grid's direction order).

:func:`route_suffix` stamps ``R`` with its pair cost to the target on the queried weights, cell
by cell. A cell ``s`` of ``R`` whose suffix pair on ``R`` is at most its label (within
:data:`ROUTE_TOL`) is *route-optimal* (:func:`route_optimal`): the label is a lower bound, so
following ``R`` from ``s`` is a least-cost route (fewest moves among them). Four rules then keep
``R`` wherever an equal-cost route allows it:

* the guided query ends at a route-optimal cell as at a clean one, and among queued cells of
  equal key those of ``R`` are taken first, then those next to ``R``; when it first finds a
  clean cell off ``R`` it goes on, for at most ``extra`` more cells of that same key, looking
  for a route-optimal one (:mod:`planners.dstar_lite.query`);
* a walk along the labels (:func:`labelled_walk`: after the query's meeting cell, or the whole
  trace of exact labels) switches to ``R`` at its first route-optimal cell;
* among equally good neighbours (exactly equal pairs) the walk takes a cell of ``R``
  (:func:`best_successor`);
* once no queued key is below the pair of ``R`` from the UAV, ``R`` itself is least-cost and
  returned.
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import NO_NRT, GridArgs
from .pair_kernels import cell_neighbor, link_pair, pair_lt
from .state import Route

__all__ = ["ROUTE_TOL", "best_successor", "labelled_walk", "route_optimal", "route_suffix"]

#: Relative tolerance of "equal cost" between a previous route and a label (rounding of sums).
ROUTE_TOL = 1e-12


@numba.njit(**NO_NRT, inline="always")
def best_successor(s, wref, lab, grid, route, rid):
    """The best neighbour of ``s`` on the labelled map (least ``(wref, 1) + g``; on an exact
    tie a cell of the previous route, ``route.stamp == rid``), or -1."""
    gc, gh, rstamp = lab.gc, lab.gh, route.stamp
    bc = np.inf
    bh = np.inf
    best = -1
    on_route = False
    for d in range(grid.off.shape[1]):
        v = cell_neighbor(s, d, grid)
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
def route_optimal(s, lab, route, rid):
    """Whether ``s`` is on the previous route and following it from ``s`` is least-cost."""
    gc = lab.gc
    return (
        route.stamp[s] == rid
        and route.cost[s] < np.inf
        and route.cost[s] <= gc[s] + ROUTE_TOL * (1.0 + abs(gc[s]))
        and route.moves[s] <= lab.gh[s]
    )


@numba.njit(**NO_NRT)
def route_suffix(cells, w, pen, grid, target, rid, route):
    """Stamp the route ``cells`` (ending at the target) with ``rid`` in ``route``: for each of
    its cells the next one and the pair (cost on ``w + pen``, moves) of the rest of the route,
    and its neighbours in ``route.near`` (cells next to the route, for the query's ties).
    Returns 0, or 1 when two consecutive cells are not adjacent, 2 when a cell repeats, 3 when
    it does not end at the target (the stamps are then partial: the caller drops ``rid``).
    Called from Python with ``grid`` and ``route`` as plain tuples (``planners.kernels``,
    "Crossing into numba")."""
    grid, route = GridArgs(*grid), Route(*route)
    n = cells.shape[0]
    if n == 0 or cells[n - 1] != target:
        return 3
    degree = grid.off.shape[1]
    for i in range(n - 1):
        ok = False
        for d in range(degree):
            if cell_neighbor(cells[i], d, grid) == cells[i + 1]:
                ok = True
                break
        if not ok:
            return 1
    cost = 0.0
    mv = 0.0
    for i in range(n - 1, -1, -1):
        s = cells[i]
        if route.stamp[s] == rid:
            return 2
        route.stamp[s] = rid
        route.cost[s] = cost
        route.moves[s] = mv
        route.next[s] = cells[i + 1] if i + 1 < n else -1
        cost = (w[s] + pen[s]) + cost  # the order of link_pair: weight of the move + the rest
        mv += 1.0
    for i in range(n):
        for d in range(degree):
            x = cell_neighbor(cells[i], d, grid)
            if x >= 0:
                route.near[x] = rid
    return 0


@numba.njit(**NO_NRT)
def labelled_walk(s, target, wref, lab, grid, route, rid, path, k):
    """Append the route from ``s`` (already at ``path[k - 1]``) to the target: best neighbours
    of the labels ``lab`` (exact for ``wref``), switching to the previous route ``rid`` at its
    first route-optimal cell. Returns the new length, 0 on a broken chain (a bug)."""
    n = path.shape[0]
    while s != target:
        if route_optimal(s, lab, route, rid):
            while s != target:
                s = route.next[s]
                if s < 0 or k >= n:
                    return 0
                path[k] = s
                k += 1
            return k
        s = best_successor(s, wref, lab, grid, route, rid)
        if s < 0 or k >= n:
            return 0
        path[k] = s
        k += 1
    return k
