"""The guided query: a UAV-rooted A* on the current weights from exact labels of lower ones.

D* Lite (:mod:`planners.dstar_lite.labelling`) keeps cost-to-go labels ``(gc, gh)``
(``(cost, moves)`` pairs, :mod:`planners.dstar_lite.pair_kernels`) that are exact for weights
``wref``. When the weights to plan on, ``w + pen``, are nowhere lower (reports that only raise
P(S), and the §7 planning penalty, which is >= 0), those labels are a lower bound of the true
cost-to-go and a *consistent* heuristic for pairs: ``g(u) <= (wref[v], 1) + g(v) <= (w[v] +
pen[v], 1) + g(v)`` for every neighbour ``v``. An A* from the UAV with that heuristic settles
cells in order of ``(pair from the UAV) + g``; and where the labelled route of a cell (best
neighbours on ``wref``) enters no changed cell, its label is exact on the new weights too, so
the first such cell taken from the queue (or the target) ends the search: its pair from the UAV
plus its label is the least pair of any route. The work is the cells whose ``f`` is below the
new optimum, around the UAV and the changed cells, not the labels the change lifts (with
``c = 0`` and a rise near the target those are most of the map).

The previous route (:mod:`planners.dstar_lite.route`) decides among equal keys and may end the
search; a plateau of free moves is flooded (:mod:`planners.dstar_lite.flood`).

A few fallen cells
------------------
A fall (a weight now below the labels' one) breaks the lower bound only for routes through the
fallen cell. With a few such cells left out of the labels, the heuristic is the least of the
label and, per fallen cell ``f``, the least pair a route through ``f`` can have
(:func:`planners.dstar_lite.frontier.lower_label`); it stays consistent, and a cell whose bound
is below its label is expanded but never ends the search.

Scratch arrays are stamped with a query id, so nothing is reset between queries.
:class:`GuidedQueries` holds them and drives the kernels for :class:`planners.DStarLite`.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_cell_ids

from ..kernels import NO_NRT, GridArgs, grid_args
from ..path import NoPathError
from . import tuning
from .flood import flood_plateau, flood_step, lower_flood
from .frontier import clean, lower_label, offer
from .pair_kernels import cell_neighbor, key_heap_remove, key_heap_set, metric_kind
from .route import ROUTE_TOL, labelled_walk, route_optimal, route_suffix
from .state import (
    Flood,
    KeyHeap,
    PairLabels,
    Query,
    QueryScratch,
    QueryWeights,
    Route,
    query_arrays,
)

__all__ = ["GuidedQueries", "guided_path", "guided_query", "labels_read"]


@numba.njit(**NO_NRT)
def guided_query(wts, lab, grid, scratch, heap, route, flood, q):
    """A* from ``q.start`` on weights ``w + pen`` guided by labels ``lab`` exact for
    ``wref <= w + pen`` (``pen``: a planning penalty >= 0, all zeros for none).

    The labels of a map with lower weights are a consistent heuristic (of the ``(cost, moves)``
    pairs) on the current map, and where a cell's labelled route enters no changed cell its
    label is exact: the search ends at the first such cell it takes from the queue (or the
    target), whose ``(g from start) + label`` is then the least pair; among equal keys the
    deepest cell is taken first (any order is exact). With a previous route (``q.rid >= 0``,
    stamped by :func:`~planners.dstar_lite.route.route_suffix`) it ends at a route-optimal cell
    too, takes route cells first among equal keys, and past a clean cell off the route goes on
    for up to ``q.extra`` cells of the same key to meet the route; and once no queued key is
    below the pair of the route from ``start`` itself, that route is least-cost. Scratch is
    valid per query: ``ac, ah, pred`` where ``seen == qid``, settled where ``closed == qid`` (so
    nothing is reset between queries). The queue is left empty.

    ``wts.fall``: cells whose weight fell below the labels' one (a few, left out of the labels).
    The heuristic is then the lower bound :func:`~planners.dstar_lite.frontier.lower_label`
    gives, and a cell ends the search only where that bound is its label (a clean route from it
    then costs its label, the least any route from it can).

    Free moves (``flood.free``: 0 where ``w + pen`` is not 0, else a mark other than ``q.fep``,
    the flood mark of this query; zero-risk ground with ``c = 0``): the search may flood a
    plateau of free moves breadth first (:func:`~planners.dstar_lite.flood.flood_plateau`, a
    small fraction of an expansion per cell), once it has taken, without an answer, free cells
    at one cost from ``start`` (the plateau's: its cells all cost the same) either
    ``q.flood_most`` times (about what flooding every free cell costs, so the search never
    spends much more than twice the better of the two), or ``q.flood_after`` times with the key
    taken ``q.flood_ahead`` moves or more above the first such key (the cost part cannot grow
    on the plateau: the search is no longer following equal-cost routes along the labelled one
    but filling the plateau with ever longer detours). One flood at most; ``flood_most <= 0``:
    none. A move into a flooded cell with fewer moves at the flood's cost, found later, lowers
    it (:func:`~planners.dstar_lite.flood.lower_flood`). The flooded cells are settled at their
    least pairs and never end the search (every route to the target leaves the flood, so the
    least queued key stays a lower bound of every route); they do not count toward
    ``q.max_expanded``.

    Returns ``(meet, expanded, on_route, flooded)``: ``meet`` is the cell that ends the search
    (``start`` when the whole route is kept), -1 if the target is unreachable, -2 past
    ``q.max_expanded``; ``on_route`` is 1 when the path goes on along the route from ``meet``;
    ``flooded`` the cells of a complete flood, whose marks (``free == fep`` on
    ``flood.cells[:flooded]``, levels in ``flood.level``) stay for :func:`guided_path`.
    """
    ac, ah, closed = scratch.ac, scratch.ah, scratch.closed
    hk, meta, free = heap.keys, heap.size, flood.free
    start, qid, rid, fep = q.start, q.qid, q.rid, q.fep
    ac[start] = 0.0
    ah[start] = 0.0
    scratch.seen[start] = qid
    scratch.pred[start] = -1
    h0c, h0h = lower_label(start, lab, wts, grid.cols, q.metric)
    key_heap_set(heap, start, h0c, h0h, 0.0, 0.0)
    lowered = wts.fall.shape[0] > 0
    expanded = 0
    flooded = 0  # cells of a complete flood
    g_flood = np.inf  # its cost from start
    can_flood = q.flood_most > 0
    lvl_c = np.inf  # the cost of the free cells last taken, how many, the first one's key moves
    lvl_n = 0
    lvl_m0 = 0.0
    n_pop = 0
    meet = -1
    on_route = 0
    # the previous route from start, if it starts there: its pair (cost, moves) to the target
    if rid >= 0 and route.stamp[start] == rid and route.cost[start] < np.inf:
        r0c = route.cost[start]
        r0h = route.moves[start]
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
        u = heap.cells[0]
        if free[u] == fep:  # settled by the flood since it was queued
            key_heap_remove(heap, u)
            continue
        uc = hk[0, 0]
        uh = hk[0, 1]
        if r0c < np.inf and r0c <= uc + ROUTE_TOL * (1.0 + abs(uc)) and r0h <= uh:
            # every route left costs at least the least key: the previous one is least-cost
            meet = start
            on_route = 1
            fallback = -1
            break
        key_heap_remove(heap, u)
        closed[u] = qid
        expanded += 1
        if can_flood and fallback < 0 and free[u] != 0:
            if ac[u] != lvl_c:
                lvl_c = ac[u]
                lvl_n = 0
                lvl_m0 = uh
            lvl_n += 1
            flood.ways[n_pop] = u  # free cells taken: the flood's ways in, if it comes
            n_pop += 1
            if lvl_n >= q.flood_most or (lvl_n >= q.flood_after and uh >= lvl_m0 + q.flood_ahead):
                can_flood = False
                got = flood_plateau(u, n_pop, wts, lab, grid, scratch, heap, route, flood, q)
                if got > 0:
                    flooded = got
                    g_flood = lvl_c
                    expanded += got
                    continue  # u is flooded: settled, its moves offered
        exact = True  # the heuristic at u is its label (no fallen cell may lower it)
        if lowered:
            lc, lh = lower_label(u, lab, wts, grid.cols, q.metric)
            exact = lc == lab.gc[u] and lh == lab.gh[u]
        if exact and rid >= 0 and route_optimal(u, lab, route, rid):
            meet = u
            on_route = 1
            break
        if (
            exact
            and fallback < 0
            and clean(u, wts, lab, grid, scratch, route, flood, flooded > 0, q)
        ):
            if rid < 0 or q.extra <= 0:
                meet = u
                break
            fallback = u
            fc = uc
            fh = uh
            limit = expanded + q.extra
        if expanded - flooded > q.max_expanded and fallback < 0:
            meet = -2
            break
        _expand(u, g_flood, wts, lab, grid, scratch, heap, route, flood, q)
    if meet < 0 and fallback >= 0:
        meet = fallback
    for i in range(meta[0]):
        heap.slot[heap.cells[i]] = -1
    meta[0] = 0
    return meet, expanded, on_route, flooded


@numba.njit(**NO_NRT, inline="always")
def _expand(u, g_flood, wts, lab, grid, scratch, heap, route, flood, q):
    """Offer the moves out of the settled cell ``u``: into unsettled neighbours, and into
    flooded ones only as a way in with fewer moves at the flood's cost ``g_flood``."""
    uc = scratch.ac[u]
    uh = scratch.ah[u]
    free, flev, fep = flood.free, flood.level, q.fep
    for k in range(grid.off.shape[1]):
        v = cell_neighbor(u, k, grid)
        if v < 0 or scratch.closed[v] == q.qid:
            continue  # off the grid, or settled
        if free[v] == fep:  # flooded: settled, unless this is a way in with fewer moves
            if uc == g_flood and wts.w[v] + wts.pen[v] == 0.0 and uh + 1.0 < flev[v]:
                scratch.pred[v] = u
                lv = np.int32(uh + 1.0)
                lower_flood(v, lv, g_flood, wts, lab, grid, scratch, heap, route, flood, q)
            continue
        offer(u, v, uc, uh, wts, lab, grid, scratch, heap, route, q)


@numba.njit(**NO_NRT)
def labels_read(cells, scratch, qid, grid):
    """Whether the query ``qid`` read the label ``(gc, gh)`` of any of ``cells``.

    It reads the labels of the cells it queued (``seen``), settled (``closed``) or walked in a
    clean-route check (``vstamp``: the walks after its meeting cell are among them), and of
    the neighbours of settled and walked cells (the skip of cut-off cells, best successors).
    Called from Python with ``scratch`` and ``grid`` as plain tuples.
    """
    scratch, grid = QueryScratch(*scratch), GridArgs(*grid)
    seen, closed, vstamp = scratch.seen, scratch.closed, scratch.vstamp
    for i in range(cells.shape[0]):
        u = cells[i]
        if seen[u] == qid or closed[u] == qid or vstamp[u] == qid:
            return True
        for d in range(grid.off.shape[1]):
            x = cell_neighbor(u, d, grid)
            if x >= 0 and (closed[x] == qid or vstamp[x] == qid):
                return True
    return False


@numba.njit(**NO_NRT)
def guided_path(meet, on_route, wref, lab, grid, scratch, route, flood, path, q):
    """Cells from ``q.start`` to ``meet`` (the query's predecessors; through a flood, a
    neighbour one level nearer the start, a cell of the previous route first) then the
    previous route (``on_route``) or :func:`~planners.dstar_lite.route.labelled_walk` on to the
    target, written to ``path``; returns the length (0 on a broken chain, a bug)."""
    start, target, rid, fep = q.start, q.target, q.rid, q.fep
    pred = scratch.pred
    k = 0
    s = meet
    while s != start:
        path[k] = s
        k += 1
        if flood.free[s] == fep:
            s = flood_step(s, pred, flood, fep, grid, route, rid)
        else:
            s = pred[s]
        if s < 0 or k >= path.shape[0]:
            return 0
    path[k] = start
    k += 1
    for i in range(k // 2):  # start first
        path[i], path[k - 1 - i] = path[k - 1 - i], path[i]
    if on_route:
        s = meet
        while s != target:
            s = route.next[s]
            if s < 0 or k >= path.shape[0]:
                return 0
            path[k] = s
            k += 1
        return k
    return labelled_walk(meet, target, wref, lab, grid, route, rid, path, k)


@numba.njit(**NO_NRT)
def answer_query(wts, lab, grid, scratch, heap, route, flood, path, q):
    """:func:`guided_query`, then :func:`guided_path` into ``path`` when it found a route: one
    call from Python, the state as plain tuples (:mod:`planners.kernels`, "Crossing into
    numba"). Returns ``(meet, expanded, on_route, flooded, length)`` (length 0 when
    ``meet < 0``)."""
    q, wts, lab, grid = Query(*q), QueryWeights(*wts), PairLabels(*lab), GridArgs(*grid)
    scratch, heap, route, flood = (
        QueryScratch(*scratch),
        KeyHeap(*heap),
        Route(*route),
        Flood(*flood),
    )
    meet, expanded, on_route, flooded = guided_query(wts, lab, grid, scratch, heap, route, flood, q)
    k = 0
    if meet >= 0:
        k = guided_path(meet, on_route, wts.wref, lab, grid, scratch, route, flood, path, q)
    return meet, expanded, on_route, flooded, k


# --------------------------------------------------------------------------- driver
class GuidedQueries:
    """The guided query's arrays for one :class:`planners.DStarLite`, and its calls.

    Parameters
    ----------
    grid : Grid
    target : int
        Flat id of the planner's target.
    free : (n_cells,) uint8
        The planner's free moves (``state.Flood.free``), kept with its weights
        (:meth:`set_free`).
    path : (n_cells,) int64
        A buffer for the cells of a path.

    The per-cell arrays are made by :meth:`make_arrays` (with the first labelling, a cold
    cost, so a replan does not pay for them); ``qid``, ``rid`` and ``fep`` count the queries,
    the previous routes stamped and the flood marks; ``expanded`` is the last query's work.
    """

    def __init__(
        self, grid: Grid, target: int, free: NDArray[np.uint8], path: NDArray[np.int64]
    ) -> None:
        self.grid = grid
        self.grid_args = grid_args(grid)
        self.metric = metric_kind(grid)
        self.target = target
        self.free = free
        self.n_free = int(np.count_nonzero(free))
        self.path = path
        self.fep = 1  # the last query's flood mark (2..255; 1: free, never a mark)
        self.qid = 0
        self.rid = 0
        self.expanded = 0
        self.arrays: tuple[QueryScratch, KeyHeap, Route, Flood] | None = None
        self.no_penalty: NDArray[np.float64] | None = None

    def make_arrays(self) -> None:
        """Make the per-cell arrays, if not made yet."""
        if self.arrays is not None:
            return
        n = self.grid.n_cells
        self.no_penalty = np.empty(n)
        self.no_penalty.fill(0.0)  # write its pages now (see state.query_arrays)
        self.arrays = query_arrays(n, self.free)
        # the same as they cross into numba (planners.kernels, "Crossing into numba")
        self._plain = (tuple(self.grid_args), *(tuple(a) for a in self.arrays))

    def set_free(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """Cells ``idx`` now weigh ``new_w``: free (1) where 0, never a flood mark."""
        self.n_free -= int(np.count_nonzero(self.free[idx]))
        self.free[idx] = new_w == 0.0
        self.n_free += int(np.count_nonzero(self.free[idx]))

    def set_route(
        self, prefer: ArrayLike | None, w: NDArray[np.float64], pen: NDArray[np.float64] | None
    ) -> int:
        """Stamp the previous route ``prefer`` for the next searches (costs on ``w + pen``);
        returns its id, -1 for none."""
        if prefer is None:
            return -1
        grid = self.grid
        cells = check_cell_ids("prefer", prefer, grid.n_cells, ndim=1)
        self.make_arrays()
        self.rid += 1
        pen = self.no_penalty if pen is None else pen
        grid_t, _, _, route_t, _ = self._plain
        status = int(route_suffix(cells, w, pen, grid_t, self.target, self.rid, route_t))
        if status:
            self.rid += 1  # drop the partial stamps
            why = {
                1: "two consecutive cells are not adjacent",
                2: "a cell repeats",
                3: f"it does not end at the target {grid.row_col(self.target)}",
            }[status]
            raise ValueError(
                f"prefer={cells.tolist()[:8]}{'...' if cells.size > 8 else ''} is not a route "
                f"to the target: {why}. Give the cells of a previous plan (Path.cells) from "
                "any of its cells on, or None."
            )
        return self.rid

    def run(
        self,
        start: int,
        lab: PairLabels,
        w: NDArray[np.float64],
        wref: NDArray[np.float64],
        pen: NDArray[np.float64] | None,
        fall: NDArray[np.int64],
        *,
        budget: int,
        rid: int,
    ) -> tuple[NDArray[np.int64], float] | None:
        """One query from ``start`` on ``w + pen`` (``pen`` None: no penalty), guided by the
        labels ``lab`` exact for ``wref`` but at the fallen cells ``fall``: ``(cells, cost)``,
        or None past ``budget`` expanded cells (:attr:`expanded`). Raises NoPathError when the
        target is unreachable. ``rid``: the previous route to keep to among equal-cost routes
        (:meth:`set_route`), -1 for none."""
        self.make_arrays()
        self.qid += 1
        if pen is None:
            pen = self.no_penalty
        wts = QueryWeights(w, pen, wref, fall, w[fall] + pen[fall] + lab.gc[fall], lab.gh[fall])
        # A plateau of free moves (weight 0: zero-risk ground with c = 0) is flooded when the
        # search fills it; ``free`` is for the planner's own weights, so not with a penalty of
        # this plan only.
        flood_most = 0
        if self.n_free and pen is self.no_penalty:
            flood_most = max(tuning.FLOOD_LEAST, self.n_free // tuning.FLOOD_RATIO)
        # this query's flood mark: the marks of earlier ones (older values) are stale
        self.fep += 1
        if self.fep > 255:
            self.free[self.free != 0] = 1
            self.fep = 2
        q = Query(
            start, self.target, self.qid, rid, self.fep, self.metric, budget, tuning.ROUTE_EXTRA,
            tuning.FLOOD_AFTER, tuning.FLOOD_AHEAD, flood_most, tuning.FLOOD_CHECK,
        )  # fmt: skip
        meet, expanded, _, _, k = answer_query(
            tuple(wts), tuple(lab), *self._plain, self.path, tuple(q)
        )
        self.expanded = int(expanded)
        if meet == -1:
            g = self.grid
            raise NoPathError(
                f"no path from origin {g.row_col(start)} to target {g.row_col(self.target)}: cells "
                "with P(S) = 1 cut them apart. Lower those kill probabilities or move the UAV."
            )
        if meet < 0:
            return None
        if k == 0:  # pragma: no cover - would be a bug in the kernels
            raise RuntimeError("D* Lite's guided query left a broken chain of cells")
        cells = self.path[:k].copy()
        if rid < 0:
            return cells, float(self.arrays[0].ac[meet] + lab.gc[meet])
        if np.unique(cells).size != k:  # pragma: no cover - ties within rounding made a loop
            return self.run(start, lab, w, wref, pen, fall, budget=budget, rid=-1)
        return cells, float((w[cells[1:]] + pen[cells[1:]]).sum())

    def read(self, cells: NDArray[np.int64]) -> bool:
        """Whether the last query read the label of any of ``cells``."""
        return bool(labels_read(cells, self._plain[1], self.qid, self._plain[0]))

    def route_from(self, o: int, rid: int) -> NDArray[np.int64] | None:
        """The previous route ``rid`` from ``o`` on, or None if ``o`` is not on it."""
        route = self.arrays[2]
        if route.stamp[o] != rid:
            return None
        cells = [o]
        while cells[-1] != self.target:
            cells.append(int(route.next[cells[-1]]))
        return np.array(cells, dtype=np.int64)
