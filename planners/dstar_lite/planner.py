"""D* Lite: incremental replanning when the threat map changes (paper §6, §8 Figures 6.7/6.8).

Koenig & Likhachev (2002), "D* Lite", the optimised version (their Figure 4), on the implicit
grid digraph of §5.1: nodes are cells, a link joins adjacent cells and the weight of a move
into cell ``j`` is ``w[j]`` (Eq. 6/7, from :func:`planners.link_weights`; ``inf`` =
impassable). Adjacency is symmetric, so predecessors and successors of a cell are both its
neighbours.

The search runs *from the target toward the UAV*: ``g(s)`` and ``rhs(s)`` estimate the cost
to go from ``s`` to the target (the Bellman-Ford labels ``D_s`` of Eq. 8), and the goal of
the search is the UAV's current cell ``s_start``. When cells change, only the labels that
depend on them are repaired, and the repair stops as soon as the UAV's label is exact.

Heuristic
---------
``h(a, b) = w_min * moves(a, b)`` where ``moves`` is the least number of moves between the
two cells on an unbounded grid (hex distance on hex grids, Chebyshev distance on square-8,
Manhattan distance on square-4) and ``w_min`` is the least link weight of the map (so
``h = 0`` when some move is free, e.g. zero-risk cells with ``c = 0``).

*Admissible*: a walk from ``a`` to ``b`` makes at least ``moves(a, b)`` moves, each of weight
``>= w_min``. *Consistent*: ``moves`` is a metric in which adjacent cells are 1 apart, so for
adjacent ``a, a'`` ``moves(s, a) <= 1 + moves(s, a')`` and ``h(s, a) <= w_min + h(s, a') <=
w[a'] + h(s, a')``; the triangle inequality ``h(s, s'') <= h(s, s') + h(s', s'')`` holds for
the same reason, which is what the key modifier ``k_m`` needs when the UAV moves (keys in
the queue stay lower bounds). If an update lowers the least weight below ``w_min``, ``w_min``
is lowered and every queued key recomputed (``k_m`` restarts at 0), so ``h`` stays
admissible. ``w_min`` is scaled by ``1 - 1e-6`` so that rounding in sums of weights can never
make ``h`` exceed a true cost.

Zero-cost moves
---------------
D* Lite (like LPA*) needs positive link costs; with ``c = 0`` the zero-risk cells give links
of weight 0, and a zero-cost cycle of cells can then keep supporting its own stale labels
after a rise (each cell's rhs comes from a neighbour whose g came from it), so the repair
stops at a wrong, self-consistent state. The search therefore runs on the lexicographic
cost ``(w[j], 1)`` per move: ``g`` and ``rhs`` are pairs (risk cost, moves), compared first by
cost and then by number of moves, which is a positive cost in an ordered group, so D* Lite's
proofs apply. Its optimum is a least-cost path (Eq. 5), and among those one with fewest moves;
the heuristic gets the matching second part ``moves(a, b)``. The path is read off by
following the best neighbour, which cannot cycle because every step lowers the pair.

Rises and penalties: the guided query
-------------------------------------
With ``c = 0`` a report that raises P(S) on the route near the target lifts the fewest-moves
part of the labels of every cell routed past it (and a rise on a bottleneck lifts the cost of
most of the map), so repairing the target-rooted labels costs about a cold solve whatever the
stop criterion. When an update only raises weights and the labels are exact (D* Lite's queue
is empty), the labels are left as they are, exact for the lower weights, and the next plans are
answered by the guided query of :mod:`planners.dstar_lite.guided`: an A* from the UAV whose heuristic is
those labels, which stops at the first cell whose labelled route avoids every changed cell.
Its work is the cells around the UAV and the report, not the labels the report lifts. The §7
planning penalty (``plan(origin, penalty=...)``) is answered the same way. An update that lowers
some weights and raises others is split: the falls go to D* Lite's edge-cost update (their
repair stops at the UAV, as usual), the rises wait for the guided query. The query then needs
exact labels only where it can meet them: a cell whose true ``(cost from the UAV) + (cost to
go)`` is at most the query's answer ``C`` has a D* Lite key of cost part at most ``C + k_m``, so
the repair is run on until no queued key is that low, and the query rerun if the repair changed
the labels (``DStarLite._guided``). A guided query or a repair past its work bound relabels the
map (about one cold plan_path).

A few falls (at most eight cells since the labels were exact, e.g. a teammate leaving a cell
drops its §7 penalty there) are left out of the labels too, when no route through them can
cost less than the UAV's label: the guided query then lowers its heuristic where a route
through a fallen cell could be cheaper (:func:`planners.dstar_lite.guided.lower_label`, a consistent
lower bound) and ends only at a cell whose bound is its label. With ``c = 0`` the repair of
such a fall often changes the moves part of most of the map's labels (a relabelling); the
query only searches near the UAV. More falls, a fall that may lower the UAV's own label (with
``c = 0`` the bound would then lower a whole zero-risk plateau), or a bounded query past its
small work bound go to D* Lite's repair as above. When that repair, run for a query's answer,
changes no label the query read, the answer stands without a second query.

With ``c = 0`` a report can also cut a zero-risk plateau off its cheapest way out (a rise where
a UAV crossed a teammate's penalised route, or on a corridor), which lifts the cost of every
cell of the plateau: the guided query then floods the plateau breadth first instead of
expanding it cell by cell (:mod:`planners.dstar_lite.guided`, "A plateau of free moves"). The planner keeps
the free cells of its weights (``_free``) for it, updated with them.

A standing penalty (:meth:`DStarLite.set_penalty`: one UAV of a team keeping its §7 penalty on
its own planner) is part of the weights the labels are for; changing it is an update of the
cells whose penalty changed, like a report (:meth:`DStarLite.update_penalty` takes just those
cells, so a team's replan makes no pass over the map).

Equal-cost routes: the previous route
-------------------------------------
On open ground many routes tie. ``plan(origin, prefer=route)`` returns a least-cost path (the
same cost as without it, within a relative ``1e-12``, the rounding of sums of weights) that
keeps to the UAV's previous route: the route itself if it is still least-cost (and has the
fewest moves among least-cost paths), else the path the search finds that rejoins it where
following it is least-cost, with ties taken on the route and next to it (the rules are in
:mod:`planners.dstar_lite.guided`). The choice is deterministic. Without ``prefer`` the path is the one
the labels give (best neighbour, ties in the grid's direction order), as before.

The guided query's stop on the moves part: with ``c = 0`` the heuristic is 0 (``w_min = 0``)
and the repair run for a query goes on to the query's answer as a pair ``(cost, moves)``, not
only its cost (a plateau of zero-risk cells shares one cost; only the cells within the
answer's moves of the UAV and the target need exact labels).

All per-cell state (``g``, ``rhs``, a binary heap of queued cells with a position index for
decrease-key and removal) lives in numpy arrays of size ``n_cells``, driven by numba kernels
(the pair arithmetic and the heap in :mod:`planners.dstar_lite.pair_kernels`).

(One file over 600 lines: D* Lite's kernels and the driver share the key layout and the
invariants above, and the driver's states (fresh, exact, rises pending, mid-repair) are read
best side by side.)
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_cell_ids

from ..bellman_ford import cost_to_go
from ..buckets import bucket_pair_labels
from ..checks import check_passable_target, check_risk
from ..kernels import NO_NRT, grid_args
from ..path import NoPathError, Path, make_path
from ..weights import check_c, check_penalty, kill_weights, link_weights
from .guided import (
    ROUTE_TOL,
    guided_path,
    guided_query,
    labelled_walk,
    labels_read,
    penalty_status,
    route_suffix,
)
from .pair_kernels import (
    HEX,
    SQUARE4,
    SQUARE8,
    cell_neighbor,
    key_heap_remove,
    key_heap_set,
    key_lt,
    link_pair,
    moves,
    pair_lt,
    sift_down,
)

__all__ = ["DStarLite"]

_INF = np.inf
# Shrink of w_min: a safety margin against rounding (see the module docstring).
_H_SHRINK = 1.0 - 1e-6
# Cells a guided query goes on searching, past a clean cell off the previous route, for one of
# the route of the same key (planners.dstar_lite.guided): bounded so that a route that no least-cost
# path meets again costs little.
_ROUTE_EXTRA = 1024
# Falls of at most this many cells (in all, since the labels were exact) are left out of the
# labels and bounded in the guided query (``planners.dstar_lite.guided.lower_label``), as a teammate
# leaving a cell drops its §7 penalty there; more go to D* Lite's repair.
_MAX_DEFERRED_FALLS = 8
_NO_FALLS = np.zeros(0, dtype=np.int64)
# The guided query's flood of a plateau of free moves (weight 0: zero-risk cells with c = 0;
# planners.dstar_lite.guided). With c = 0, a report that cuts a zero-risk plateau off its cheapest way out
# lifts the cost of all of it, and the A* has to settle every cell of it, one expansion each; a
# breadth-first flood settles them for a small fraction of that. A query floods the plateau of
# the free cell it takes once it has taken, without an answer, free cells of one cost from the
# UAV (a plateau's cells all cost the same):
# * as many as 1/_FLOOD_RATIO of the free cells (at least _FLOOD_LEAST), the cost of flooding
#   all of them (an expansion costs about _FLOOD_RATIO flooded cells), so that it never spends
#   much more than twice what the better of the two would;
# * or _FLOOD_AFTER of them with keys _FLOOD_AHEAD moves above the first one's: their cost part
#   stays on the plateau, so moves growing past the labelled route's mean ever longer detours,
#   the search filling the plateau (keys that stay at the first one's moves are equal-cost
#   routes along the labelled one, which the A* follows far more cheaply than a flood).
# At _FLOOD_CHECK cells, twice, four times... as many, the flood looks for a clean labelled
# route (the answer is then near) and is dropped if it finds one.
_FLOOD_RATIO = 16
_FLOOD_LEAST = 64
_FLOOD_AFTER = 1024
_FLOOD_AHEAD = 32
_FLOOD_CHECK = 8192


@numba.njit(**NO_NRT)
def _calc_key(u, gc, gh, rc, rh, start, km, hscale, cols, kind):
    """CalculateKey(u) = [min(g, rhs) + h(s_start, u) + k_m; min(g, rhs)] as 4 floats."""
    if pair_lt(rc[u], rh[u], gc[u], gh[u]):
        mc, mh = rc[u], rh[u]
    else:
        mc, mh = gc[u], gh[u]
    mv = moves(start, u, cols, kind)
    return mc + hscale * mv + km[0], mh + mv + km[1], mc, mh


@numba.njit(**NO_NRT)
def _update_vertex(u, gc, gh, rc, rh, hc, hk, pos, meta, start, km, hscale, cols, kind):
    """UpdateVertex of D* Lite: ``u`` is queued with CalculateKey(u) iff it is inconsistent."""
    if gc[u] != rc[u] or gh[u] != rh[u]:
        k0, k1, k2, k3 = _calc_key(u, gc, gh, rc, rh, start, km, hscale, cols, kind)
        key_heap_set(hc, hk, pos, meta, u, k0, k1, k2, k3)
    elif pos[u] >= 0:
        key_heap_remove(hc, hk, pos, meta, u)


@numba.njit(**NO_NRT)
def _set_best_rhs(u, gc, gh, rc, rh, w, rows, cols, off):
    """rhs(u) = min over successors s' of ((w[s'], 1) + g(s')), its definition."""
    bc = np.inf
    bh = np.inf
    for k in range(off.shape[1]):
        v = cell_neighbor(u, k, rows, cols, off)
        if v >= 0:
            cc, ch = link_pair(w[v], gc[v], gh[v])
            if pair_lt(cc, ch, bc, bh):
                bc, bh = cc, ch
    rc[u] = bc
    rh[u] = bh


@numba.njit(**NO_NRT)
def _compute_shortest_path(
    start,
    target,
    gc,
    gh,
    rc,
    rh,
    w,
    hc,
    hk,
    pos,
    meta,
    km,
    hscale,
    rows,
    cols,
    off,
    kind,
    settle_all,
    max_expanded,
    stop_lo,
    stop_hi,
    stop_moves,
    log,
    log_meta,
):
    """ComputeShortestPath (optimised D* Lite); returns the number of cells expanded.

    ``settle_all`` empties the queue instead of stopping once the UAV's label is exact; it
    also goes on while the least queued key's first pair is at most ``(stop, stop_moves)``,
    the cost ``stop`` known within ``[stop_lo, stop_hi]`` (rounding): cost part ``< stop_lo``,
    or ``<= stop_hi`` with moves part ``<= stop_moves`` (``stop_lo = stop_hi = -inf``: D* Lite's
    own stop), so that every label whose key is below that pair is exact.
    Returns -1 (the labels left mid-repair, still a valid D* Lite state) once more than
    ``max_expanded`` cells are expanded.

    Every expanded cell (the only cells whose ``g`` changes) is written to ``log`` while it has
    room, ``log_meta = [cells written, 1 if some did not fit]``: the guided query then knows
    whether the labels it read were repaired.
    """
    degree = off.shape[1]
    expanded = 0
    while meta[0] > 0:
        s0, s1, s2, s3 = _calc_key(start, gc, gh, rc, rh, start, km, hscale, cols, kind)
        top_lt = key_lt(hk[0, 0], hk[0, 1], hk[0, 2], hk[0, 3], s0, s1, s2, s3)
        if not (
            settle_all
            or top_lt
            or gc[start] != rc[start]
            or gh[start] != rh[start]
            or hk[0, 0] < stop_lo
            or (hk[0, 0] <= stop_hi and hk[0, 1] <= stop_moves)
        ):
            break
        u = hc[0]
        k0, k1, k2, k3 = _calc_key(u, gc, gh, rc, rh, start, km, hscale, cols, kind)
        if key_lt(hk[0, 0], hk[0, 1], hk[0, 2], hk[0, 3], k0, k1, k2, k3):
            # k_old < k_new: the UAV moved since u was queued
            key_heap_set(hc, hk, pos, meta, u, k0, k1, k2, k3)
            continue
        expanded += 1
        if expanded > max_expanded:
            return -1
        if log_meta[0] < log.shape[0]:
            log[log_meta[0]] = u
            log_meta[0] += 1
        else:
            log_meta[1] = 1
        if pair_lt(rc[u], rh[u], gc[u], gh[u]):  # overconsistent: settle g = rhs
            gc[u] = rc[u]
            gh[u] = rh[u]
            key_heap_remove(hc, hk, pos, meta, u)
            vc, vh = link_pair(w[u], gc[u], gh[u])
            for k in range(degree):
                s = cell_neighbor(u, k, rows, cols, off)
                if s < 0:
                    continue
                if s != target and pair_lt(vc, vh, rc[s], rh[s]):
                    rc[s] = vc
                    rh[s] = vh
                _update_vertex(s, gc, gh, rc, rh, hc, hk, pos, meta, start, km, hscale, cols, kind)
        else:  # underconsistent: raise g to inf and re-derive what depended on it
            oc, oh = link_pair(w[u], gc[u], gh[u])
            gc[u] = np.inf
            gh[u] = np.inf
            for k in range(degree + 1):
                s = u if k == degree else cell_neighbor(u, k, rows, cols, off)
                if s < 0:
                    continue
                if s != target and (s == u or (rc[s] == oc and rh[s] == oh)):
                    _set_best_rhs(s, gc, gh, rc, rh, w, rows, cols, off)
                _update_vertex(s, gc, gh, rc, rh, hc, hk, pos, meta, start, km, hscale, cols, kind)
    return expanded


@numba.njit(**NO_NRT)
def _apply_changes(
    cells,
    new_w,
    target,
    gc,
    gh,
    rc,
    rh,
    w,
    hc,
    hk,
    pos,
    meta,
    start,
    km,
    hscale,
    rows,
    cols,
    off,
    kind,
):
    """The edge-cost update loop of D* Lite's main procedure, for changed cells.

    Changing ``w[j]`` changes every link ``(u, j)`` into ``j``: one link from each neighbour
    ``u``. Cells are handled one after another, so a repeated cell ends with its last weight.
    """
    degree = off.shape[1]
    for i in range(cells.shape[0]):
        j = cells[i]
        c_old = w[j]
        c_new = new_w[i]
        if c_old == c_new:
            continue
        oc, oh = link_pair(c_old, gc[j], gh[j])
        w[j] = c_new
        nc, nh = link_pair(c_new, gc[j], gh[j])
        for k in range(degree):
            u = cell_neighbor(j, k, rows, cols, off)
            if u < 0:
                continue
            if u != target:
                if c_old > c_new:
                    if pair_lt(nc, nh, rc[u], rh[u]):
                        rc[u] = nc
                        rh[u] = nh
                elif rc[u] == oc and rh[u] == oh:
                    _set_best_rhs(u, gc, gh, rc, rh, w, rows, cols, off)
            _update_vertex(u, gc, gh, rc, rh, hc, hk, pos, meta, start, km, hscale, cols, kind)


@numba.njit(**NO_NRT)
def _rekey(gc, gh, rc, rh, hc, hk, pos, meta, start, km, hscale, cols, kind):
    """Recompute every queued key (after ``w_min`` was lowered) and re-heapify."""
    size = meta[0]
    for i in range(size):
        hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3] = _calc_key(
            hc[i], gc, gh, rc, rh, start, km, hscale, cols, kind
        )
    for i in range(size // 2 - 1, -1, -1):
        sift_down(hc, hk, pos, size, i)


@numba.njit(**NO_NRT)
def _trace(start, target, gc, gh, w, rows, cols, off, path, rstamp, rid, rsc, rsh, rnext):
    """Follow the best neighbour (least ``(w, 1) + g``) from ``start``, switching to the
    previous route ``rid`` where that is least-cost (:func:`planners.dstar_lite.guided.labelled_walk`);
    returns the path length.

    Costs are pairs that fall by at least one move at every step, so the walk cannot cycle
    even on zero-cost plateaus. Returns 0 if it does not reach the target (a bug).
    """
    path[0] = start
    return labelled_walk(
        start, target, w, gc, gh, rows, cols, off, rstamp, rid, rsc, rsh, rnext, path, 1
    )


# --------------------------------------------------------------------------- driver
def _metric_kind(grid: Grid) -> int:
    if grid.kind == "hex":
        return HEX
    if grid.kind == "square":
        return SQUARE8 if grid.max_degree == 8 else SQUARE4
    raise ValueError(
        f"grid={grid!r} has kind {grid.kind!r}: D* Lite supports square and hex grids."
    )


class DStarLite:
    """D* Lite replanner for one target on a changing threat map (Koenig & Likhachev 2002).

    Parameters
    ----------
    risk : RiskMap
        The initial map; its link weights (Eq. 6/7) come from :func:`planners.link_weights`.
    target : (row, col) or int
        The mission target (0-based, or a flat id). The search grows from it.
    c : float
        Per-move constant of Eq. 7 (``0``: the pure minimum-risk weights of Eq. 6).

    Attributes
    ----------
    grid : Grid
    target : int
        Flat id of the target.
    c : float
    expanded : int
        Cells expanded by the last :meth:`plan` (a measure of the replanning work).

    Notes
    -----
    :meth:`plan` returns the same cost as a cold :func:`planners.plan_path` on the current
    map; :meth:`update` is cheap and the repair happens in the next :meth:`plan`. The UAV may
    jump between calls: the key modifier ``k_m`` accumulates ``h(s_last, s_start)`` on every
    move. See the module docstring for the heuristic and zero-cost moves.

    The first :meth:`plan` labels every cell exactly at once (the bucket queue of
    :mod:`planners.buckets`, about the cost of one cold :func:`planners.plan_path`) instead of
    searching only as far as the UAV's cost, as plain D* Lite does. Plain D* Lite would have to
    extend its search whenever a report raises the UAV's cost, which with a weak heuristic
    (``c`` small, UAV far from the target) costs as much as a cold search; with every label
    exact, a replan only repairs what the report affects (``benchmarks/bench_replanning.py``
    measures it). Updates before the first plan only change the weights. Reports that only
    raise P(S) are answered by the guided query (module docstring), with no repair of the
    labels. A report that changes the labels of much of the map is not repaired cell by cell:
    past a bound on the work the planner relabels the whole map (``_replan``), about one cold
    plan_path.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 3), [[0, 0, 0], [0, 0.9, 0], [0, 0, 0]])
    >>> planner = DStarLite(risk, target=(2, 2))
    >>> planner.plan((0, 0)).cost
    0.0
    >>> planner.update([1, 5], 0.5)       # the cells (0, 1) and (1, 2) get P(S) = 0.5
    >>> planner.plan((0, 0)).cells.tolist()
    [0, 3, 7, 8]
    """

    def __init__(self, risk: RiskMap, target: object, c: float = 0.0) -> None:
        risk = check_risk(risk)
        self.c = check_c(c)
        grid = risk.grid
        self.grid = grid
        self.target = check_passable_target(risk, grid.cell_of("target", target))
        self._kind = _metric_kind(grid)
        self._rows, self._cols, self._off = grid_args(grid)
        n = grid.n_cells
        self._risk0 = risk
        self._risk: RiskMap | None = risk
        self._p_kill = np.array(risk.p_kill, dtype=np.float64)
        self._changed = np.zeros(n, dtype=np.bool_)
        # The weights the labels are for (D* Lite's map) and the current ones: they differ only
        # by rises left to the guided query (see the class notes), so _w <= _w_now.
        self._w = np.ascontiguousarray(link_weights(risk, self.c), dtype=np.float64)
        self._w_now = self._w.copy()
        # Free moves of the current weights (not 0 where _w_now is 0: zero-risk cells with
        # c = 0), kept with _w_now for the guided query's flood (planners.dstar_lite.guided), which marks
        # the cells it floods with the query's own value (_fep).
        self._free = (self._w_now == 0.0).astype(np.uint8)
        self._n_free = int(np.count_nonzero(self._free))
        self._fep = 1  # the last guided query's flood mark (2..255; 1: free, never a mark)
        # A standing penalty (set_penalty): its values and the plain weights (Path.cost),
        # made at its first use; _w and _w_now then include it.
        self._pen: NDArray[np.float64] | None = None
        self._w_base: NDArray[np.float64] | None = None
        self._pending: list[NDArray[np.int64]] = []  # cells that rose since the labels
        self._scratch: tuple | None = None  # the guided query's per-cell arrays, made once
        self._qid = 0  # number of guided queries (their scratch stamps)
        self._rid = 0  # number of previous routes stamped (plan(prefer=...))
        self._w_min = self._least_weight(self._w)
        self._hscale = self._w_min * _H_SHRINK
        # g and rhs as (cost, moves) pairs, see the kernels.
        self._gc = np.full(n, _INF)
        self._gh = np.full(n, _INF)
        self._rc = np.full(n, _INF)
        self._rh = np.full(n, _INF)
        self._hc = np.empty(n, dtype=np.int64)  # heap of queued cells
        self._hk = np.empty((n, 4))  # their keys
        self._pos = np.full(n, -1, dtype=np.int64)  # heap position of each cell, -1 if not queued
        self._meta = np.zeros(1, dtype=np.int64)  # [heap size]
        self._trace_path = np.empty(n, dtype=np.int64)
        self._km = np.zeros(2)  # k_m as a (cost, moves) pair
        self._initialize()
        self.expanded = 0
        # Work bound of a replan [expanded cells]: a repair beyond it is abandoned for a
        # relabelling of the whole map by the bucket queue (about one cold plan_path); a D*
        # Lite expansion costs about 40 times a bucket-queue cell, so the bound is a fraction
        # of a cold solve.
        self._repair_budget = max(2000, n // 200)
        # The cells a repair expanded (its labels changed nowhere else), up to the bound.
        self._log = np.empty(min(n, self._repair_budget + 1), dtype=np.int64)
        self._log_meta = np.zeros(2, dtype=np.int64)
        # Work bound of a guided query [expanded cells]: past it the risen cells are folded
        # into a relabelling of the whole map (about one cold plan_path), and the next queries
        # start from exact labels again. A query expansion costs about 8 times a bucket-queue
        # cell, so a query within the bound costs under a relabelling; a large one is a rise
        # far ahead on the route with c = 0, where every zero-risk cell within the rise's cost
        # of the best route must be searched (tens of thousands of cells on 1000x1000).
        self._query_budget = max(2000, n // 16)
        # The same for a penalised plan, smaller: a §7 penalty on a teammate's whole route
        # often forces a long detour, and the cold solve it then falls back to does not reuse
        # the work of the query.
        self._penalty_budget = max(2000, n // 512)
        # The same for a query that bounds a few falls left out of the labels (``_guided``):
        # past it they go to D* Lite's repair. Small: on open ground with c = 0 the bound of a
        # fall lowers the keys of many cells that the repaired labels would not.
        self._fall_budget = max(1000, n // 1000)
        self._falls = _NO_FALLS  # cells whose fall is left to the guided query
        # No search has run yet: updates only change the weights, and the first plan() (or
        # settle()) labels every cell at once with the bucket queue (see the class notes).
        self._fresh = True

    # ----------------------------------------------------------------- helpers
    @staticmethod
    def _least_weight(w: NDArray[np.float64]) -> float:
        finite = w[np.isfinite(w)]
        return float(finite.min()) if finite.size else 0.0

    @property
    def risk(self) -> RiskMap:
        """The current map (the initial one with every :meth:`update` applied)."""
        if self._risk is None:
            idx = np.flatnonzero(self._changed)
            base = self._risk0
            if base.model is None:
                # A general four-probability map cannot be given a new P(S) cell by cell
                # without choosing which factor changes: take the latent model (P(E) = P(S)).
                base = RiskMap.from_kill_probability(self.grid, base.p_kill, "latent")
            self._risk = base.with_p_kill(idx, self._p_kill[idx])
        return self._risk

    @property
    def weights(self) -> NDArray[np.float64]:
        """Current link weights (weight of entering each cell, Eq. 6/7; without a standing
        :meth:`set_penalty`); read-only view."""
        view = (self._w_now if self._w_base is None else self._w_base).view()
        view.setflags(write=False)
        return view

    @property
    def penalty(self) -> NDArray[np.float64] | None:
        """The standing penalty (:meth:`set_penalty`, :meth:`update_penalty`) per cell, None if
        none was ever set; read-only view."""
        if self._pen is None:
            return None
        view = self._pen.view()
        view.setflags(write=False)
        return view

    def cost_to_go(self, cell: object) -> float:
        """``g`` of a cell: its cost to the target where exact (every cell after the first
        :meth:`plan` or a :meth:`settle`; after rises alone, every cell, by a guided query;
        after other updates, the cells the repairs reached), else an upper bound or inf."""
        i = self.grid.cell_of("cell", cell)
        if self._pending and self._meta[0] > 0:
            # falls mid-repair: every label exact before the query of a far cell
            work = self.expanded
            if not self._run(self._s_last, True, self._repair_budget):
                self._relabel()
            self.expanded += work
        if self._pending and i != self.target:
            try:
                found = self._query(i)
            except NoPathError:
                return math.inf
            if found is not None:
                return found[1]
            self._relabel()
        return float(self._gc[i])

    def _initialize(self) -> None:
        """D* Lite's Initialize(): every label unknown, rhs(target) = 0 and the target queued.

        The UAV's cell is not known yet, so keys start relative to the target itself; the
        next plan() adds h(target, origin) to k_m like any other move of the UAV.
        """
        self._gc.fill(_INF)
        self._gh.fill(_INF)
        self._rc.fill(_INF)
        self._rh.fill(_INF)
        self._pos[self._hc[: self._meta[0]]] = -1
        self._meta[0] = 0
        self._s_last = self.target
        self._km[:] = 0.0
        self._rc[self.target] = 0.0
        self._rh[self.target] = 0.0
        key_heap_set(self._hc, self._hk, self._pos, self._meta, self.target, 0.0, 0.0, 0.0, 0.0)

    def _move_to(self, o: int) -> None:
        if o != self._s_last:
            # k_m += h(s_last, s_start): the queued keys stay lower bounds after the move.
            mv = int(moves(self._s_last, o, self._cols, self._kind))
            self._km[0] += self._hscale * mv
            self._km[1] += mv
            self._s_last = o

    def _settle_fresh(self) -> None:
        """Label every cell exactly (D* Lite's ``(cost, moves)`` pairs) before any search.

        The bucket queue (:mod:`planners.buckets`) settles the whole map in about the time of
        one cold :func:`planners.plan_path`, far faster than D* Lite's own heap; afterwards
        every cell is consistent (``g = rhs``) and the queue is empty, a valid D* Lite state
        from which every later :meth:`plan` only repairs what an :meth:`update` changed. If
        the bucket queue gives up, D* Lite's own full search does the same job.
        """
        self._fresh = False
        if self._scratch is None:
            self._make_scratch()
        labels = bucket_pair_labels(self.grid, self._w, self.target)
        if labels is None:
            self._run(self._s_last, True)
            return
        cost, n_moves = labels
        self._gc[:] = cost
        self._gh[:] = n_moves
        self._rc[:] = cost
        self._rh[:] = n_moves
        self._pos[self._hc[: self._meta[0]]] = -1  # empty the queue (only the target was in it)
        self._meta[0] = 0
        self.expanded = int(np.count_nonzero(np.isfinite(cost)))

    def _run(
        self,
        start: int,
        settle_all: bool,
        budget: int = 2**62,
        stop: tuple[float, float, float] = (-_INF, -_INF, -_INF),
    ) -> bool:
        """D* Lite's search from ``start`` (on past keys up to ``stop = (cost_lo, cost_hi,
        moves)`` too, see the kernel); False (work so far in ``expanded``) past ``budget``."""
        self._log_meta[:] = 0
        done = int(
            _compute_shortest_path(
                start, self.target, self._gc, self._gh, self._rc, self._rh, self._w, self._hc,
                self._hk, self._pos, self._meta, self._km, self._hscale, self._rows, self._cols,
                self._off, self._kind, settle_all, budget, stop[0], stop[1], stop[2],
                self._log, self._log_meta,
            )
        )  # fmt: skip
        self.expanded = done if done >= 0 else budget
        return done >= 0

    def _replan(self, o: int) -> None:
        """Repair toward the UAV at ``o``, within a bound on the work (``_repair_budget``).

        A report can change the labels of most of the map (a rise next to the target lifts
        the cost of every cell behind it; with ``c = 0`` a rise changes the fewest-moves part
        of the labels of every cell routed past it), and repairing them cell by cell costs far
        more than labelling afresh: past the bound the bucket queue labels the whole map
        again, about the cost of a cold :func:`planners.plan_path`. Exact in either case.
        """
        if self._run(o, False, self._repair_budget):
            return
        work = self.expanded
        self._settle_fresh()
        self.expanded += work

    def _path(self, cells: NDArray[np.int64]) -> Path:
        # from the arrays kept here, so a replan does not pay for building a full RiskMap
        w = self._w_now if self._w_base is None else self._w_base  # Path.cost: no penalty
        return make_path(self.grid, cells, w[cells[1:]], self._p_kill[cells])

    def _fold(self) -> None:
        """Hand the changes left to the guided query (rises, and a few falls) to D* Lite."""
        self._falls = _NO_FALLS
        if not self._pending:
            return
        cells = np.unique(np.concatenate(self._pending))
        self._pending = []
        cells = cells[self._w_now[cells] != self._w[cells]]
        if cells.size:
            self._repair_weights(cells, self._w_now[cells])

    def _repair_weights(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """D* Lite's edge-cost update of distinct cells ``idx`` to ``new_w``: the affected
        labels are queued (a fall below the least weight first lowers the heuristic)."""
        finite = new_w[np.isfinite(new_w)]
        if finite.size and float(finite.min()) < self._w_min:
            # The heuristic would overestimate: lower w_min and re-key the queue.
            self._w_min = float(finite.min())
            self._hscale = self._w_min * _H_SHRINK
            self._km[:] = 0.0
            _rekey(
                self._gc, self._gh, self._rc, self._rh, self._hc, self._hk, self._pos, self._meta,
                self._s_last, self._km, self._hscale, self._cols, self._kind,
            )  # fmt: skip
        _apply_changes(
            idx, new_w, self.target, self._gc, self._gh, self._rc, self._rh, self._w, self._hc,
            self._hk, self._pos, self._meta, self._s_last, self._km, self._hscale, self._rows,
            self._cols, self._off, self._kind,
        )  # fmt: skip

    def _deferred_falls(self, pen: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
        """The deferred falls still below the labels' weights (``+ pen``)."""
        f = self._falls
        if f.size == 0:
            return f
        w = self._w_now[f] if pen is None else self._w_now[f] + pen[f]
        return f[w < self._w[f]]

    def _flush_falls(self) -> None:
        """Hand the deferred falls to D* Lite's repair."""
        f = self._deferred_falls()
        self._falls = _NO_FALLS
        if f.size:
            self._repair_weights(f, self._w_now[f])

    def _guided(self, o: int, rid: int = -1) -> tuple[NDArray[np.int64], float] | None:
        """The guided query from ``o`` while falls may be mid-repair in D* Lite's queue.

        The query is exact when every label it can meet is exact for the labels' weights: a
        cell whose true ``(cost from o) + (cost to go)`` is at most the query's answer
        ``(C, M)`` (a pair) has a D* Lite key whose first pair is ``<= (C, M) + k_m``, so once
        no queued key is that low (D* Lite run on to that key) the labels of every such cell
        are exact, the others are upper bounds that the query never settles before ``C``. (The
        moves part matters with ``c = 0``: a plateau of zero-risk cells shares one cost, and
        only the cells near the line from the UAV to the target are within ``M`` moves.) An
        answer found before that point is checked, and the query rerun on the repaired labels
        (at most a few times); None past the work bounds. ``rid``: the previous route.
        """
        work = 0
        fell = self._deferred_falls()
        if fell.size:
            # A few falls left out of the labels. If none of them can make a route cheaper
            # than the UAV's label (the least a route through a fallen cell costs, ``w + g``
            # there, is at least it: e.g. a teammate leaving a cell next to the UAV), a small
            # query bounds them (with c = 0 their repair would often reach the moves of most of
            # the map); past its bound, or when a fall may lower the UAV's own label (with
            # c = 0 on open ground the bound would then lower a whole plateau, while D* Lite's
            # repair stops at the UAV), they go to the repair and the loop below runs as for
            # any fall.
            least = float((self._w_now[fell] + self._gc[fell]).min())
            label = float(self._gc[o])
            if least >= label - 1e-12 * (1.0 + abs(label)):
                found = self._query(o, budget=self._fall_budget, rid=rid)
                work += self.expanded
                if found is not None:
                    return found
            self._flush_falls()
        for _ in range(8):
            try:
                found = self._query(o, rid=rid)
            except NoPathError:
                if self._meta[0] == 0:
                    raise
                found = None  # a cell cut off before a fall may be open now: repair first
                work += self.expanded
                if not self._run(o, True, self._repair_budget):
                    break
                work += self.expanded
                continue
            work += self.expanded
            if found is None:
                break
            if self._meta[0] == 0:
                self.expanded = work
                return found
            if not math.isfinite(found[1]):
                # met a cell whose label is still unknown mid-repair (cut off before a fall):
                # finish the repair first, as for a cut-off UAV
                if not self._run(o, True, self._repair_budget):
                    break
                work += self.expanded
                continue
            cost = found[1] + self._km[0]
            moves = len(found[0]) - 1 + self._km[1]
            lo = cost - 1e-12 * (1.0 + abs(cost))  # rounding margins
            hi = cost + 1e-9 * abs(cost) + 1e-12
            top = self._hk[0]
            if top[0] > hi or (top[0] >= lo and top[1] > moves):
                self.expanded = work
                return found
            ok = self._run(o, False, self._repair_budget, (lo, hi, moves))
            work += self.expanded
            if not ok:
                break
            if self._log_meta[1] == 0 and not self._read_by_query(self._log[: self._log_meta[0]]):
                # The repair changed no label the query read (its cells, their neighbours and
                # the walks of its clean-route checks), so rerun on the repaired labels it
                # would do the same steps to the same answer; and no queued key is now below
                # that answer (the repair's stop), so it is exact.
                self.expanded = work
                return found
        self.expanded = work
        return None

    def _read_by_query(self, cells: NDArray[np.int64]) -> bool:
        """Whether the last guided query read the label of any of ``cells``."""
        _, _, _, seen, closed, _, vstamp = self._scratch[:7]
        return bool(
            labels_read(cells, seen, closed, vstamp, self._qid, self._rows, self._cols, self._off)
        )

    def _relabel(self) -> None:
        """Exact labels of the current map for every cell (the rises folded in first, so the
        D* Lite state stays valid if the bucket queue gives up)."""
        work = self.expanded
        self._fold()
        self._settle_fresh()
        self.expanded += work

    def _make_scratch(self) -> None:
        """The guided query's per-cell arrays; made with the first labelling (a cold cost), so
        a replan does not pay for allocating and zeroing them."""
        n = self.grid.n_cells
        self._no_penalty = np.zeros(n)
        # a flood's cells (and the moves out of it, from the top) and their levels
        self._fq = np.zeros(n, dtype=np.int64)
        self._flev = np.zeros(n, dtype=np.int32)
        self._fs = np.zeros(n, dtype=np.int64)  # its other ways in
        self._scratch = (
            np.empty(n), np.empty(n), np.empty(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),  # stamps: no query yet
            np.empty(n, dtype=np.int8), np.zeros(n, dtype=np.int64), np.empty(n, dtype=np.int64),
            # the query's own heap: D* Lite's may hold a repair in progress
            np.empty(n, dtype=np.int64), np.empty((n, 4)), np.full(n, -1, dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            # the previous route (route_suffix): stamps, next cell, suffix cost and moves, and
            # the stamps of the cells next to it
            np.zeros(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n), np.empty(n),
            np.zeros(n, dtype=np.int64),
        )  # fmt: skip
        # Write every page now: np.zeros / np.empty only reserve them, and a query's walks
        # along the labelled routes touch a page per row of the map, whose first-touch faults
        # would cost a replan more than the query (tens of ms on 1000x1000).
        # (Zeros are a valid start for every array but the heap positions, made full of -1.)
        self._no_penalty.fill(0.0)
        self._fq.fill(0)
        self._flev.fill(0)
        self._fs.fill(0)
        for i, a in enumerate(self._scratch):
            if i != 10:
                a.fill(0)

    def _set_route(self, prefer: ArrayLike | None, pen: NDArray[np.float64] | None) -> int:
        """Stamp the previous route ``prefer`` for the next searches (costs on the current
        weights ``+ pen``); returns its id, -1 for none."""
        if prefer is None:
            return -1
        route = check_cell_ids("prefer", prefer, self.grid.n_cells, ndim=1)
        if self._scratch is None:
            self._make_scratch()
        rstamp, rnext, rsc, rsh, rnear = self._scratch[12:]
        self._rid += 1
        status = int(
            route_suffix(
                route, self._w_now, self._no_penalty if pen is None else pen, self._rows,
                self._cols, self._off, self.target, rstamp, self._rid, rnext, rsc, rsh, rnear,
            )
        )  # fmt: skip
        if status:
            self._rid += 1  # drop the partial stamps
            why = {
                1: "two consecutive cells are not adjacent",
                2: "a cell repeats",
                3: f"it does not end at the target {self.grid.row_col(self.target)}",
            }[status]
            raise ValueError(
                f"prefer={route.tolist()[:8]}{'...' if route.size > 8 else ''} is not a route "
                f"to the target: {why}. Give the cells of a previous plan (Path.cells) from "
                "any of its cells on, or None."
            )
        return self._rid

    def _query(
        self,
        o: int,
        pen: NDArray[np.float64] | None = None,
        budget: int | None = None,
        rid: int = -1,
    ) -> tuple[NDArray[np.int64], float] | None:
        """The guided query from ``o`` on the current weights (``+ pen``) while the labels are
        exact for lower ones: ``(cells, cost)``, or None past the work bound. Raises
        NoPathError when the target is unreachable. ``rid``: the previous route to keep to
        among equal-cost routes (:mod:`planners.dstar_lite.guided`), -1 for none."""
        if self._scratch is None:
            self._make_scratch()
        ac, ah, pred, seen, closed, verdict, vstamp, stack, qc, qk, qpos, qmeta = self._scratch[:12]
        rstamp, rnext, rsc, rsh, rnear = self._scratch[12:]
        self._qid += 1
        fc = self._deferred_falls(pen)
        if pen is None:
            pen = self._no_penalty
        fcost = self._w_now[fc] + pen[fc] + self._gc[fc]
        fmov = self._gh[fc]
        # A plateau of free moves (weight 0: zero-risk ground with c = 0) is flooded when the
        # search fills it (planners.dstar_lite.guided); ``free`` is for the planner's own weights, so not
        # with a penalty of this plan only.
        flood_most = 0
        if self._n_free and pen is self._no_penalty:
            flood_most = max(_FLOOD_LEAST, self._n_free // _FLOOD_RATIO)
        # this query's flood mark: the marks of earlier ones (older values) are stale
        self._fep += 1
        if self._fep > 255:
            self._free[self._free != 0] = 1
            self._fep = 2
        meet, expanded, on_route, flooded = guided_query(
            o, self.target, self._w_now, pen, self._w, self._gc, self._gh, self._rows, self._cols,
            self._off, ac, ah, pred, seen, closed, verdict, vstamp, self._qid, stack, qc, qk, qpos,
            qmeta,
            self._query_budget if budget is None else budget,
            rstamp, rid, rsc, rsh, rnear, _ROUTE_EXTRA, fc, fcost, fmov, self._kind,
            self._free, self._fep, self._fq, self._flev, self._fs, _FLOOD_AFTER, _FLOOD_AHEAD,
            flood_most,
            _FLOOD_CHECK,
        )  # fmt: skip
        self.expanded = int(expanded)
        if meet == -1:
            grid = self.grid
            raise NoPathError(
                f"no path from origin {grid.row_col(o)} to target {grid.row_col(self.target)}: cells "
                "with P(S) = 1 cut them apart. Lower those kill probabilities or move the UAV."
            )
        if meet < 0:
            return None
        k = int(
            guided_path(
                o, meet, self.target, pred, self._w, self._gc, self._gh, self._rows, self._cols,
                self._off, self._trace_path, rstamp, rid, rsc, rsh, rnext, on_route, self._free,
                self._fep, self._flev,
            )
        )  # fmt: skip
        if k == 0:  # pragma: no cover - would be a bug in the kernels
            raise RuntimeError("D* Lite's guided query left a broken chain of cells")
        cells = self._trace_path[:k].copy()
        if rid < 0:
            return cells, float(ac[meet] + self._gc[meet])
        if np.unique(cells).size != k:  # pragma: no cover - ties within rounding made a loop
            return self._query(o, pen, budget)
        return cells, float((self._w_now[cells[1:]] + pen[cells[1:]]).sum())

    def _plan_penalised(self, o: int, pen: NDArray[np.float64], prefer: ArrayLike | None) -> Path:
        """``plan(o, penalty)``: the guided query on ``weights + pen`` from exact labels."""
        if self._fresh:
            self._settle_fresh()
        elif self._meta[0] > 0:  # D* Lite stopped at the UAV: finish its repair (bounded)
            work = self.expanded
            if not self._run(self._s_last, True, self._repair_budget):
                self._settle_fresh()
            self.expanded += work
        rid = self._set_route(prefer, pen)
        found = self._query(o, pen, self._penalty_budget, rid)
        if found is None:  # past the work bound: a cold solve of the penalised map
            lab = cost_to_go(self.grid, self._w_now + pen, self.target)
            best = float(lab.distance[o])
            if not math.isfinite(best):
                raise NoPathError(
                    f"no path from origin {self.grid.row_col(o)} to target "
                    f"{self.grid.row_col(self.target)}: cells with P(S) = 1 cut them apart."
                )
            cells = lab.path_from(o)
            if rid >= 0:
                route = self._route_from(o, rid)
                if route is not None and route.size <= cells.size:
                    cost = float((self._w_now[route[1:]] + pen[route[1:]]).sum())
                    if cost <= best + ROUTE_TOL * (1.0 + abs(best)):
                        cells = route  # the previous route is still least-cost: keep it
            return self._path(cells)
        return self._path(found[0])

    def _route_from(self, o: int, rid: int) -> NDArray[np.int64] | None:
        """The previous route ``rid`` from ``o`` on, or None if ``o`` is not on it."""
        rstamp, rnext = self._scratch[12], self._scratch[13]
        if rstamp[o] != rid:
            return None
        cells = [o]
        while cells[-1] != self.target:
            cells.append(int(rnext[cells[-1]]))
        return np.array(cells, dtype=np.int64)

    # ----------------------------------------------------------------- public API
    def update(self, cells: ArrayLike, p_kill: ArrayLike) -> None:
        """Report new kill probabilities P(S) (Eq. 2) of some cells.

        Parameters
        ----------
        cells : array_like of int
            Flat cell ids; a repeated cell takes its last value.
        p_kill : float or array_like
            New P(S) per cell (broadcast to ``cells``), in [0, 1]; 1 makes a cell impassable.

        The link weights of the moves into these cells change (Eq. 6/7); the affected labels
        are queued now and repaired by the next :meth:`plan`.
        """
        idx, p = self._cell_values(cells, p_kill, "p_kill", 1.0)
        if idx.size == 0:
            return
        new_w = np.ascontiguousarray(kill_weights(p) + self.c)  # Eq. 6/7, as link_weights
        self._p_kill[idx] = p
        self._changed[idx] = True
        self._risk = None
        if self._w_base is not None:  # a standing penalty: it rides on the new weights
            self._w_base[idx] = new_w
            new_w = new_w + self._pen[idx]
        self._change_weights(idx, new_w)

    def _cell_values(
        self, cells: ArrayLike, values: ArrayLike, name: str, hi: float
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Distinct cells and their values (a repeated cell takes its last value), checked:
        finite, in ``[0, hi]``."""
        idx = check_cell_ids("cells", cells, self.grid.n_cells, ndim=None).reshape(-1)
        what = "probabilities in [0, 1]" if hi == 1.0 else "penalties >= 0"
        try:
            p = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name}={values!r} is not numeric: give {what}.") from None
        if p.ndim > 0 and p.size != idx.size:
            raise ValueError(
                f"{name} has {p.size} values for {idx.size} cells: give one {'P(S)' if hi == 1.0 else 'penalty'} per cell or a scalar."
            )
        p = np.broadcast_to(p.reshape(-1) if p.ndim else p, idx.shape).copy()
        bad = ~np.isfinite(p) | (p < 0.0) | (p > hi)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            kind = "kill probabilities must be finite and in [0, 1]" if hi == 1.0 else (
                "penalties must be finite and >= 0"
            )  # fmt: skip
            raise ValueError(f"{name} for cell {int(idx[k])} is {float(p[k])!r}: {kind}.")
        if idx.size > 1:
            _, last = np.unique(idx[::-1], return_index=True)
            keep = idx.size - 1 - last
            idx, p = idx[keep], p[keep]
        return idx, p

    def update_penalty(self, cells: ArrayLike, penalty: ArrayLike) -> None:
        """Change the standing penalty (:meth:`set_penalty`) on some cells only.

        Parameters
        ----------
        cells : array_like of int
            Flat cell ids; a repeated cell takes its last value.
        penalty : float or array_like
            Their new penalty (broadcast to ``cells``), finite and >= 0.

        The same as :meth:`set_penalty` of the whole map with these cells changed, in time
        proportional to the cells given (no pass over the map): a team's replan knows which
        cells its teammates' routes left or took up.
        """
        idx, pen = self._cell_values(cells, penalty, "penalty", math.inf)
        if idx.size == 0:
            return
        if self._w_base is None:
            if not pen.any():
                return
            self._start_penalty()
        moved = pen != self._pen[idx]
        idx, pen = idx[moved], pen[moved]
        if idx.size == 0:
            return
        self._pen[idx] = pen
        self._change_weights(idx, np.ascontiguousarray(self._w_base[idx] + pen))

    def _start_penalty(self) -> None:
        self._w_base = self._w_now.copy()  # the plain weights, for Path.cost
        self._pen = np.zeros(self.grid.n_cells)
        self._pen.fill(0.0)  # write its pages now (see _make_scratch)

    def set_penalty(self, penalty: ArrayLike | None) -> None:
        """Keep a planning penalty on the map: every later :meth:`plan` is on weights + penalty.

        Parameters
        ----------
        penalty : array of shape ``(n_cells,)``, or None
            Extra weight >= 0 of entering each cell (the §7 team penalty of one UAV, kept by
            that UAV's own planner); None removes it. ``Path.cost`` stays the plain Eq. 6/7
            cost; :meth:`cost_to_go` and the labels are those of the penalised map.

        Only the cells whose penalty changes are updated, like the cells of a report (a
        penalty that rises only is answered by the guided query, one that falls by D* Lite's
        repair), so a team replanned after a report keeps one exact labelling per UAV and
        repairs only what the report and the teammates' new routes changed.
        """
        n = self.grid.n_cells
        if penalty is None:
            pen = np.zeros(n)
        else:
            pen = np.asarray(penalty)
            if pen.dtype != np.float64 or pen.shape != (n,) or penalty_status(pen) == 2:
                pen = check_penalty(penalty, n)  # converts, or raises naming the problem
        if self._w_base is None:
            if not pen.any():
                return
            self._start_penalty()
        idx = np.flatnonzero(pen != self._pen)
        if idx.size == 0:
            return
        self._pen[idx] = pen[idx]
        self._change_weights(idx, np.ascontiguousarray(self._w_base[idx] + pen[idx]))

    def _change_weights(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """New link weights of distinct cells ``idx``: queued for repair, or left to the
        guided query when they only rise (see the class notes)."""
        moved = new_w != self._w_now[idx]
        if not moved.all():  # unchanged weights need no repair
            idx, new_w = idx[moved], new_w[moved]
            if idx.size == 0:
                return
        self._w_now[idx] = new_w
        self._n_free -= int(np.count_nonzero(self._free[idx]))
        self._free[idx] = new_w == 0.0  # 1 for free (never a flood mark)
        self._n_free += int(np.count_nonzero(self._free[idx]))
        if self._fresh:
            # Nothing searched yet: the first plan() labels the map with these weights.
            self._w[idx] = new_w
            self._w_min = self._least_weight(self._w)
            self._hscale = self._w_min * _H_SHRINK
            return
        falls = new_w < self._w[idx]
        if not falls.all():
            # Rises (against the weights the labels are for) are left to the guided query: the
            # labels stay exact for a map of lower weights (class notes); falls go to D* Lite's
            # repair, which the query then runs as far as its answer needs (``_guided``).
            self._pending.append(idx[~falls])
            if not falls.any():
                return
            idx, new_w = idx[falls], new_w[falls]
        if self._meta[0] == 0:
            # A few falls while the labels are exact are left out of them too: the guided query
            # bounds what they can lower (``planners.dstar_lite.guided.lower_label``), where their repair
            # (with c = 0 often the moves of most of the map) would cost a relabelling.
            merged = np.union1d(self._deferred_falls(), idx)
            if merged.size <= _MAX_DEFERRED_FALLS:
                self._falls = merged
                self._pending.append(idx)
                return
        # Too many: every fall, the deferred ones too, goes to D* Lite's repair.
        f = self._deferred_falls()
        self._falls = _NO_FALLS
        if f.size:
            f = np.setdiff1d(f, idx, assume_unique=True)
            idx = np.concatenate([idx, f])
            new_w = np.concatenate([new_w, self._w_now[f]])
        self._repair_weights(idx, new_w)

    def settle(self) -> int:
        """Make every label exact now; returns the cells expanded (labelled, before any plan).

        Before the first :meth:`plan` this is the labelling that plan would do anyway (no
        need to call it). Later, replans repair only the labels that the UAV's cost depends
        on; :meth:`settle` repairs the rest too (D* Lite's search run until its queue is
        empty), e.g. before reading :meth:`cost_to_go` of cells far from the UAV.
        """
        if self._fresh:
            self._settle_fresh()
        elif self._pending:
            self._relabel()
        else:
            self._run(self._s_last, True)
        return self.expanded

    def plan(
        self, origin: object, penalty: ArrayLike | None = None, *, prefer: ArrayLike | None = None
    ) -> Path:
        """Least-cost path from the UAV's current cell to the target on the current map.

        Parameters
        ----------
        origin : (row, col) or int
            The UAV's current cell (0-based, or a flat id).
        penalty : array, optional
            Extra per-cell weight >= 0 for this plan only (the §7 team penalty, as
            :func:`planners.plan_path`'s ``penalty``); ``Path.cost`` stays the plain Eq. 6/7
            cost. The labels of the unpenalised map guide the search (a penalty only raises
            weights); a penalty kept over many plans is :meth:`set_penalty`'s.
        prefer : array of int, optional
            The UAV's previous route (flat cells ending at the target, e.g. the rest of its last
            plan). The cost is the same least cost; among the least-cost paths (equal within a
            relative 1e-12, the rounding of sums) the plan keeps to this route: it returns the
            route itself when it is still least-cost, and otherwise rejoins it at a cell from
            which following it is least-cost, where the search meets such a cell (rules in
            :mod:`planners.dstar_lite.guided`). Deterministic. A team replanned after a report then moves
            its §7 penalties only where the routes really change.

        Returns
        -------
        Path
            ``cells`` origin first, ``cost`` (Eq. 6/7 weights of its moves), ``survival``
            (Eq. 3, origin included) and ``length`` [m], as :func:`planners.path_from_cells`.

        Raises
        ------
        NoPathError
            Impassable cells (P(S) = 1) cut the origin off the target.
        ValueError
            The origin is outside the grid or is the target.
        """
        grid = self.grid
        o = grid.cell_of("origin", origin)
        if o == self.target:
            raise ValueError(
                f"origin {grid.row_col(o)} is the target: the UAV has arrived, there is nothing to plan."
            )
        self._move_to(o)
        if penalty is not None:
            pen = np.asarray(penalty)
            if pen.dtype != np.float64 or pen.shape != (grid.n_cells,):
                pen = check_penalty(penalty, grid.n_cells)
            pen = np.ascontiguousarray(pen)
            status = penalty_status(pen)
            if status == 2:
                check_penalty(pen, grid.n_cells)  # raises, naming the problem
            if status == 0:
                return self._plan_penalised(o, pen, prefer)
        rid = self._set_route(prefer, None)
        if self._fresh:
            self._settle_fresh()
        elif self._pending:
            found = self._guided(o, rid)
            if found is not None:
                return self._path(found[0])
            self._relabel()  # past the work bound: exact labels again, then the trace below
        else:
            self._replan(o)
        if not math.isfinite(self._gc[o]):
            raise NoPathError(
                f"no path from origin {grid.row_col(o)} to target {grid.row_col(self.target)}: cells "
                "with P(S) = 1 cut them apart. Lower those kill probabilities or move the UAV."
            )
        rstamp, rnext, rsc, rsh, rnear = self._scratch[12:]
        k = int(
            _trace(
                o, self.target, self._gc, self._gh, self._w, self._rows, self._cols, self._off,
                self._trace_path, rstamp, rid, rsc, rsh, rnext,
            )
        )  # fmt: skip
        if k == 0:  # pragma: no cover - would be a bug in the kernels
            raise RuntimeError(
                "D* Lite labels are inconsistent: the best-neighbour walk does not reach the target"
            )
        cells = self._trace_path[:k].copy()
        if rid >= 0:
            # D* Lite stops once the UAV's label is exact; the walk's switch to the route relies
            # on the labels of the cells it passes: check the result against the UAV's label.
            cost, best = float(self._w[cells[1:]].sum()), float(self._gc[o])
            if k - 1 > self._gh[o] or cost > best + 1e-9 * (1.0 + abs(best)):
                k = int(
                    _trace(
                        o, self.target, self._gc, self._gh, self._w, self._rows, self._cols,
                        self._off, self._trace_path, rstamp, -1, rsc, rsh, rnext,
                    )
                )  # fmt: skip
                cells = self._trace_path[:k].copy()
        return self._path(cells)
