"""D* Lite's kernels: the labels toward the target and their repair after weight changes.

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
is lowered and every queued key recomputed (``k_m`` restarts at 0, :func:`rekey`), so ``h``
stays admissible. ``w_min`` is scaled by ``1 - 1e-6`` (``tuning.H_SHRINK``) so that rounding
in sums of weights can never make ``h`` exceed a true cost.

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
following the best neighbour (:func:`trace`), which cannot cycle because every step lowers the
pair.

All per-cell state (:class:`~planners.dstar_lite.state.PairLabels`, and a
:class:`~planners.dstar_lite.state.KeyHeap` of queued cells with a slot index for decrease-key
and removal) lives in numpy arrays of size ``n_cells``; the kernels allocate nothing (compiled
without numba's runtime, :data:`planners.kernels.NO_NRT`).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from uavthreat_env.grid import Grid

from ..buckets import bucket_pair_labels
from ..kernels import NO_NRT, GridArgs, grid_args
from ..path import NoPathError
from . import tuning
from .pair_kernels import (
    cell_neighbor,
    key_heap_remove,
    key_heap_set,
    key_lt,
    link_pair,
    metric_kind,
    moves,
    pair_lt,
    sift_down,
)
from .route import labelled_walk
from .state import KeyHeap, KeyTerms, PairLabels, RepairLog, RepairStop, Route, new_key_heap

__all__ = ["Labelling", "apply_changes", "compute_shortest_path", "rekey", "trace"]


@numba.njit(**NO_NRT)
def _calc_key(u, lab, terms, cols):
    """CalculateKey(u) = [min(g, rhs) + h(s_start, u) + k_m; min(g, rhs)] as 4 floats."""
    if pair_lt(lab.rc[u], lab.rh[u], lab.gc[u], lab.gh[u]):
        mc, mh = lab.rc[u], lab.rh[u]
    else:
        mc, mh = lab.gc[u], lab.gh[u]
    mv = moves(terms.start, u, cols, terms.metric)
    km = terms.km
    return mc + terms.hscale * mv + km[0], mh + mv + km[1], mc, mh


@numba.njit(**NO_NRT)
def _update_vertex(u, lab, heap, terms, cols):
    """UpdateVertex of D* Lite: ``u`` is queued with CalculateKey(u) iff it is inconsistent."""
    if lab.gc[u] != lab.rc[u] or lab.gh[u] != lab.rh[u]:
        k0, k1, k2, k3 = _calc_key(u, lab, terms, cols)
        key_heap_set(heap, u, k0, k1, k2, k3)
    elif heap.slot[u] >= 0:
        key_heap_remove(heap, u)


@numba.njit(**NO_NRT)
def _set_best_rhs(u, lab, w, grid):
    """rhs(u) = min over successors s' of ((w[s'], 1) + g(s')), its definition."""
    bc = np.inf
    bh = np.inf
    for k in range(grid.off.shape[1]):
        v = cell_neighbor(u, k, grid)
        if v >= 0:
            cc, ch = link_pair(w[v], lab.gc[v], lab.gh[v])
            if pair_lt(cc, ch, bc, bh):
                bc, bh = cc, ch
    lab.rc[u] = bc
    lab.rh[u] = bh


@numba.njit(**NO_NRT)
def compute_shortest_path(lab, w, heap, terms, target, grid, stop, log):
    """ComputeShortestPath (optimised D* Lite) toward ``terms.start``; returns the number of
    cells expanded, or -1 (the labels left mid-repair, still a valid D* Lite state) once more
    than ``stop.max_expanded`` cells are expanded.

    ``lab`` are the labels for the weights ``w``, ``heap`` D* Lite's queue. ``stop`` (a
    ``RepairStop``): ``settle_all`` empties the queue instead of stopping once the UAV's label
    is exact; the search also goes on while the least queued key's first pair is at most
    ``(cost, stop.moves)``, the cost known within ``[cost_lo, cost_hi]`` (rounding): cost part
    ``< cost_lo``, or ``<= cost_hi`` with moves part ``<= stop.moves`` (``-inf``: D* Lite's own
    stop), so that every label whose key is below that pair is exact.

    Every expanded cell (the only cells whose ``g`` changes) is written to ``log`` while it has
    room (a ``RepairLog``): the guided query then knows whether the labels it read were
    repaired. Called from Python with the state as plain tuples (``planners.kernels``,
    "Crossing into numba").
    """
    lab, heap, terms = PairLabels(*lab), KeyHeap(*heap), KeyTerms(*terms)
    grid, stop, log = GridArgs(*grid), RepairStop(*stop), RepairLog(*log)
    gc, gh, rc, rh = lab
    hk, meta = heap.keys, heap.size
    start, cols = terms.start, grid.cols
    degree = grid.off.shape[1]
    expanded = 0
    while meta[0] > 0:
        s0, s1, s2, s3 = _calc_key(start, lab, terms, cols)
        top_lt = key_lt(hk[0, 0], hk[0, 1], hk[0, 2], hk[0, 3], s0, s1, s2, s3)
        if not (
            stop.settle_all
            or top_lt
            or gc[start] != rc[start]
            or gh[start] != rh[start]
            or hk[0, 0] < stop.cost_lo
            or (hk[0, 0] <= stop.cost_hi and hk[0, 1] <= stop.moves)
        ):
            break
        u = heap.cells[0]
        k0, k1, k2, k3 = _calc_key(u, lab, terms, cols)
        if key_lt(hk[0, 0], hk[0, 1], hk[0, 2], hk[0, 3], k0, k1, k2, k3):
            # k_old < k_new: the UAV moved since u was queued
            key_heap_set(heap, u, k0, k1, k2, k3)
            continue
        expanded += 1
        if expanded > stop.max_expanded:
            return -1
        if log.meta[0] < log.cells.shape[0]:
            log.cells[log.meta[0]] = u
            log.meta[0] += 1
        else:
            log.meta[1] = 1
        if pair_lt(rc[u], rh[u], gc[u], gh[u]):  # overconsistent: settle g = rhs
            gc[u] = rc[u]
            gh[u] = rh[u]
            key_heap_remove(heap, u)
            vc, vh = link_pair(w[u], gc[u], gh[u])
            for k in range(degree):
                s = cell_neighbor(u, k, grid)
                if s < 0:
                    continue
                if s != target and pair_lt(vc, vh, rc[s], rh[s]):
                    rc[s] = vc
                    rh[s] = vh
                _update_vertex(s, lab, heap, terms, cols)
        else:  # underconsistent: raise g to inf and re-derive what depended on it
            oc, oh = link_pair(w[u], gc[u], gh[u])
            gc[u] = np.inf
            gh[u] = np.inf
            for k in range(degree + 1):
                s = u if k == degree else cell_neighbor(u, k, grid)
                if s < 0:
                    continue
                if s != target and (s == u or (rc[s] == oc and rh[s] == oh)):
                    _set_best_rhs(s, lab, w, grid)
                _update_vertex(s, lab, heap, terms, cols)
    return expanded


@numba.njit(**NO_NRT)
def apply_changes(cells, new_w, lab, w, heap, terms, target, grid):
    """The edge-cost update loop of D* Lite's main procedure: ``w[cells[i]] = new_w[i]``.

    Changing ``w[j]`` changes every link ``(u, j)`` into ``j``: one link from each neighbour
    ``u``. Cells are handled one after another, so a repeated cell ends with its last weight.
    Called from Python with the state as plain tuples.
    """
    lab, heap, terms, grid = PairLabels(*lab), KeyHeap(*heap), KeyTerms(*terms), GridArgs(*grid)
    gc, gh, rc, rh = lab
    degree = grid.off.shape[1]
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
            u = cell_neighbor(j, k, grid)
            if u < 0:
                continue
            if u != target:
                if c_old > c_new:
                    if pair_lt(nc, nh, rc[u], rh[u]):
                        rc[u] = nc
                        rh[u] = nh
                elif rc[u] == oc and rh[u] == oh:
                    _set_best_rhs(u, lab, w, grid)
            _update_vertex(u, lab, heap, terms, grid.cols)


@numba.njit(**NO_NRT)
def rekey(lab, heap, terms, cols):
    """Recompute every queued key (after ``w_min`` was lowered) and re-heapify. Called from
    Python with the state as plain tuples."""
    lab, heap, terms = PairLabels(*lab), KeyHeap(*heap), KeyTerms(*terms)
    size = heap.size[0]
    hk = heap.keys
    for i in range(size):
        hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3] = _calc_key(heap.cells[i], lab, terms, cols)
    for i in range(size // 2 - 1, -1, -1):
        sift_down(heap, size, i)


@numba.njit(**NO_NRT)
def trace(start, target, lab, w, grid, route, rid, path):
    """Follow the best neighbour (least ``(w, 1) + g``) from ``start``, switching to the
    previous route ``rid`` where that is least-cost
    (:func:`planners.dstar_lite.route.labelled_walk`); returns the path length.

    Costs are pairs that fall by at least one move at every step, so the walk cannot cycle
    even on zero-cost plateaus. Returns 0 if it does not reach the target (a bug). Called from
    Python with the state as plain tuples.
    """
    lab, grid, route = PairLabels(*lab), GridArgs(*grid), Route(*route)
    path[0] = start
    return labelled_walk(start, target, w, lab, grid, route, rid, path, 1)


# --------------------------------------------------------------------------- driver
class Labelling:
    """D* Lite's labels of one target and weights, and their search and repair.

    Parameters
    ----------
    grid : Grid
    target : int
        Flat id of the target.
    w : (n_cells,) float64
        The link weights to label (kept, and changed by :meth:`repair_weights`).
    repair_budget : int
        Work bound of a repair [expanded cells]: the log of expanded cells holds one more.

    Attributes
    ----------
    labels : PairLabels
    heap : KeyHeap
        D* Lite's queue (empty when every label is exact).
    w : (n_cells,) float64
        The weights the labels are for.
    km : (2,) float64
        The key modifier ``k_m`` as a pair.
    s_last : int
        The cell the keys were last computed toward (D* Lite's ``s_last``).
    log : RepairLog
        The cells the last :meth:`run` expanded.
    """

    def __init__(self, grid: Grid, target: int, w: NDArray[np.float64], repair_budget: int):
        n = grid.n_cells
        self.grid = grid
        self.grid_args = grid_args(grid)
        self.metric = metric_kind(grid)
        self.target = target
        self.w = w
        self.w_min = _least_weight(w)
        self.hscale = self.w_min * tuning.H_SHRINK
        self.labels = PairLabels(
            np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf)
        )
        self.heap = new_key_heap(n)
        self.km = np.zeros(2)
        self.log = RepairLog(
            np.empty(min(n, repair_budget + 1), dtype=np.int64), np.zeros(2, dtype=np.int64)
        )
        # the same as they cross into numba (planners.kernels, "Crossing into numba")
        self._plain = tuple(self.labels), tuple(self.heap), tuple(self.grid_args), tuple(self.log)
        self.initialize()

    @property
    def queued(self) -> int:
        """Cells in D* Lite's queue (0: every label exact)."""
        return int(self.heap.size[0])

    def _terms(self, start: int) -> tuple:
        """The plain tuple of the ``KeyTerms`` toward ``start``."""
        return tuple(KeyTerms(start, self.km, self.hscale, self.metric))

    def initialize(self) -> None:
        """D* Lite's Initialize(): every label unknown, rhs(target) = 0 and the target queued.

        The UAV's cell is not known yet, so keys start relative to the target itself; the
        next plan() adds h(target, origin) to k_m like any other move of the UAV.
        """
        for a in self.labels:
            a.fill(np.inf)
        self._empty_queue()
        self.s_last = self.target
        self.km[:] = 0.0
        self.labels.rc[self.target] = 0.0
        self.labels.rh[self.target] = 0.0
        key_heap_set(self.heap, self.target, 0.0, 0.0, 0.0, 0.0)

    def _empty_queue(self) -> None:
        heap = self.heap
        heap.slot[heap.cells[: heap.size[0]]] = -1
        heap.size[0] = 0

    def set_weights(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """New weights before any search (nothing to repair: the labels are still unknown)."""
        self.w[idx] = new_w
        self.w_min = _least_weight(self.w)
        self.hscale = self.w_min * tuning.H_SHRINK

    def move_to(self, o: int) -> None:
        """The UAV is at ``o``: ``k_m += h(s_last, o)``, so queued keys stay lower bounds."""
        if o != self.s_last:
            mv = int(moves(self.s_last, o, self.grid.cols, self.metric))
            self.km[0] += self.hscale * mv
            self.km[1] += mv
            self.s_last = o

    def label_all(self) -> int | None:
        """Label every cell exactly by the bucket queue (:mod:`planners.buckets`, about one
        cold :func:`planners.plan_path`, far faster than D* Lite's own heap): afterwards every
        cell is consistent (``g = rhs``) and the queue is empty, a valid D* Lite state. Returns
        the cells labelled, or None when the bucket queue gave up (the labels unchanged)."""
        pairs = bucket_pair_labels(self.grid, self.w, self.target)
        if pairs is None:
            return None
        cost, n_moves = pairs
        gc, gh, rc, rh = self.labels
        gc[:] = cost
        gh[:] = n_moves
        rc[:] = cost
        rh[:] = n_moves
        self._empty_queue()  # only the target was in it
        return int(np.count_nonzero(np.isfinite(cost)))

    def run(
        self, start: int, settle_all: bool, budget: int, stop: tuple[float, float, float]
    ) -> int:
        """D* Lite's search toward ``start`` (on past keys up to ``stop = (cost_lo, cost_hi,
        moves)`` too, see :func:`compute_shortest_path`); the cells expanded, -1 past
        ``budget`` (the labels mid-repair, a valid state)."""
        self.log.meta[:] = 0
        halt = RepairStop(bool(settle_all), int(budget), stop[0], stop[1], stop[2])
        lab, heap, grid, log = self._plain
        terms = self._terms(start)
        return int(
            compute_shortest_path(lab, self.w, heap, terms, self.target, grid, tuple(halt), log)
        )

    def repair_weights(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """D* Lite's edge-cost update of distinct cells ``idx`` to ``new_w``: the affected
        labels are queued (a fall below the least weight first lowers the heuristic)."""
        finite = new_w[np.isfinite(new_w)]
        if finite.size and float(finite.min()) < self.w_min:
            # The heuristic would overestimate: lower w_min and re-key the queue.
            self.w_min = float(finite.min())
            self.hscale = self.w_min * tuning.H_SHRINK
            self.km[:] = 0.0
            rekey(self._plain[0], self._plain[1], self._terms(self.s_last), self.grid.cols)
        lab, heap, grid, _ = self._plain
        apply_changes(idx, new_w, lab, self.w, heap, self._terms(self.s_last), self.target, grid)

    def walk(self, o: int, route: Route, rid: int, path: NDArray[np.int64]) -> NDArray[np.int64]:
        """The cells of the labelled walk from ``o`` (:func:`trace`, the labels exact for the
        UAV at ``o``), keeping to the previous route ``rid`` where that is least-cost; ``path``
        is a buffer of ``n_cells`` cells. Raises NoPathError when ``o`` is cut off."""
        gc, gh = self.labels.gc, self.labels.gh
        if not math.isfinite(gc[o]):
            raise NoPathError(
                f"no path from origin {self.grid.row_col(o)} to target "
                f"{self.grid.row_col(self.target)}: cells with P(S) = 1 cut them apart. Lower "
                "those kill probabilities or move the UAV."
            )
        lab, _, grid, _ = self._plain
        route = tuple(route)
        k = int(trace(o, self.target, lab, self.w, grid, route, rid, path))
        if k == 0:  # pragma: no cover - would be a bug in the kernels
            raise RuntimeError(
                "D* Lite labels are inconsistent: the best-neighbour walk does not reach the target"
            )
        cells = path[:k].copy()
        if rid >= 0:
            # D* Lite stops once the UAV's label is exact; the walk's switch to the route relies
            # on the labels of the cells it passes: check the result against the UAV's label.
            cost, best = float(self.w[cells[1:]].sum()), float(gc[o])
            if k - 1 > gh[o] or cost > best + 1e-9 * (1.0 + abs(best)):
                k = int(trace(o, self.target, lab, self.w, grid, route, -1, path))
                cells = path[:k].copy()
        return cells


def _least_weight(w: NDArray[np.float64]) -> float:
    finite = w[np.isfinite(w)]
    return float(finite.min()) if finite.size else 0.0
