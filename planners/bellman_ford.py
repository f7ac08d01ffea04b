"""Bellman-Ford cost-to-go labels toward the target (paper §5.2, Eq. 8), compiled with numba.

The digraph of §5.1 has one weight per entered cell (``d_ij = w[j]``, see
:mod:`planners.weights`), and adjacency is symmetric, so the labels ``D_i`` (the least cost
from cell ``i`` to the target) satisfy Eq. 8, ``D_i = min_j (w[j] + D_j)`` for ``i != T`` with
``D_T = 0``.

How it is computed
------------------
*Cold start.* The labels are settled outward from the target with a bucket queue
(:mod:`planners.buckets`, Dial's algorithm with buckets as wide as the least link weight):
the label-setting form of the same label-correcting method, which takes each cell about once
and needs no heap. If the bucket queue gives up (weights spanning many orders of magnitude),
the sweeps below do the cold start instead.

*Sweeps.* Eq. 8 is iterated in place (Gauss–Seidel): each sweep visits every cell and
replaces ``D_i`` by ``min(D_i, min_j w[j] + D_j)`` using the labels already updated in this sweep.
Successive sweeps alternate between four visiting orders (rows up/down x columns left/right),
so information travels along every direction of the grid within a few sweeps; the iteration
stops as soon as a sweep changes nothing (early exit), which is the fixed point of Eq. 8.
When sweeps stop paying (few labels change per sweep, as on maze-like maps), the iteration
continues as a FIFO label-correcting queue (Bellman-Ford-Moore) seeded with the cells changed
in the last sweep, which is the asynchronous form of the same iteration.

*Successors.* A cell's successor is set only when its label strictly decreases, which keeps
the successor graph a tree rooted at the target even on zero-weight plateaus (where Eq. 8
has ties and zero-length cycles), and makes every finite label exactly ``w[succ] + D[succ]``.

*Warm start.* §5.2's point is that the labels survive changes of the link weights. After a
weight **falls**, old labels are upper bounds and relaxing from the changed cells is correct.
After a weight **rises**, the old labels of every cell whose successor chain enters the risen
cell are too low, and the plain min-update would keep them (a wrong answer); so those cells
(the risen cells' subtrees of the successor tree) are invalidated first, re-seeded from their
valid neighbours, and relaxed with the queue. Work is proportional to the affected region.
Given bare labels (without successors and the weights they were computed for), the labels
are first checked against Eq. 8 on the new weights: every cell whose chain of best neighbours
meets a label that is too low, or loops, is invalidated, so any initial labels give the
exact answer.

Length: a little over 600 lines. The sweep kernels, the warm-start repair and the label checks
share the Eq. 8 right-hand side and the invalidation of risen subtrees, and are read together;
``cost_to_go`` and the repair call each other, so a split would make an import cycle.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_cell_ids

from .buckets import bucket_cost_to_go
from .kernels import grid_args, heap_pop, heap_push, neighbor, new_heap, relax_neighbours
from .weights import as_reals, check_weights

__all__ = ["Labels", "check_labels_match", "cost_to_go", "repair_labels", "IncrementalBellmanFord"]

_INF = np.inf
# Relative improvement below which a label is not updated. Labels end within about
# (path length) * _RTOL of the exact least cost: far below any physical meaning of a risk,
# and it stops ulp-sized "improvements" between equal-cost routes from driving extra sweeps.
_RTOL = 1e-13
# The Labels the planners computed: exact for their weights, so a warm start repairs them. A
# Labels built by hand (or unpickled) is not in it: its distances are checked as bare labels.
_EXACT: weakref.WeakSet[Labels] = weakref.WeakSet()


@dataclass(frozen=True, eq=False)
class Labels:
    """Cost-to-go labels toward ``target`` (Eq. 8) and the weights they are exact for.

    Attributes
    ----------
    distance : (n_cells,) float64
        ``D_i``, least cost from cell i to the target; ``inf`` where the target is unreachable.
    successor : (n_cells,) int32
        Next cell on a least-cost path; ``-1`` at the target and where unreachable.
    weights : (n_cells,) float64
        The link weights (weight of entering each cell) the labels were computed for.
    target : int
        Flat id of the target.
    sweeps : int
        Gauss–Seidel sweeps of the last computation (0 for the bucket queue or a queue repair).
    relaxations : int
        Label updates done by the queue (bucket or heap) of the last computation.
    """

    distance: NDArray[np.float64]
    successor: NDArray[np.int32]
    weights: NDArray[np.float64]
    target: int
    grid: Grid
    sweeps: int = 0
    relaxations: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise ValueError(f"Labels grid={self.grid!r} is not a SquareGrid or HexGrid.")
        n = self.grid.n_cells
        object.__setattr__(self, "target", self.grid.check_cell("target", self.target))
        for name, kinds in (("distance", "f"), ("successor", "iu"), ("weights", "f")):
            arr = getattr(self, name)
            if not (isinstance(arr, np.ndarray) and arr.shape == (n,) and arr.dtype.kind in kinds):
                raise ValueError(
                    f"Labels {name} is {type(arr).__name__} of shape {np.shape(arr)}: give a "
                    f"({n},) {'int' if kinds == 'iu' else 'float'} array, one entry per cell; "
                    "labels are made by cost_to_go or a plan (path.labels)."
                )

    def path_from(self, origin: int) -> NDArray[np.int64]:
        """Cells of the least-cost path from ``origin`` (flat id) to the target."""
        return _follow(self.successor, int(origin), int(self.target))


_LABEL_FIELDS = ("distance", "successor", "weights", "target", "grid", "sweeps", "relaxations")


def exact_labels(*fields: object) -> Labels:
    """``Labels(*fields)`` of a planner's own computation, known exact for its weights.

    Its fields are the planner's, already checked: built without the constructor's checks of a
    user's fields (3 us of a team search's many queries)."""
    labels = object.__new__(Labels)
    for name, value in zip(_LABEL_FIELDS, fields, strict=True):
        object.__setattr__(labels, name, value)
    _EXACT.add(labels)
    return labels


# --------------------------------------------------------------------------- kernels
@numba.njit(cache=True, inline="always")
def _best_offer(r, c, bound, w, dist, off, rows, cols):
    """Eq. 8's right-hand side at cell (r, c) if below ``bound``: ``(min_j w[j] + D_j, argmin)``,
    or ``(bound, -1)`` when no neighbour offers less than ``bound``."""
    best = bound
    bj = -1
    for k in range(off.shape[1]):
        j = neighbor(r, c, k, off, rows, cols)
        if j < 0:
            continue
        cand = w[j] + dist[j]
        if cand < best:
            best = cand
            bj = j
    return best, bj


@numba.njit(cache=True)
def _sweeps(w, grid, target, dist, succ, stamp, max_sweeps, stall_ratio):
    """Gauss–Seidel sweeps of Eq. 8 in place on ``grid`` (a ``GridArgs``).

    Returns ``(sweeps, pending)``: the number of sweeps done and the number of cells of the
    last sweep stamped ``stamp[j] == sweeps - 1`` because they changed *after* a neighbour
    that could use them had been visited in that sweep. Those are the only places where
    Eq. 8 may still be violated: every other neighbour saw the final value of the sweep.
    ``pending == 0`` is the fixed point (early exit). Sweeping also stops when a sweep fails
    to cut ``pending`` below ``stall_ratio`` times its previous value (the sweeps have
    stalled, as on maps whose least-cost routes zigzag through per-cell noise) or after
    ``max_sweeps``; the caller then finishes from the stamped cells with the label-ordered queue.
    """
    rows, cols, off = grid
    ndir = off.shape[1]
    # flat offsets of the neighbours of an interior cell, which need no bounds checks
    flat = np.empty((2, ndir), dtype=np.int64)
    for p in range(2):
        for k in range(ndir):
            flat[p, k] = off[p, k, 0] * cols + off[p, k, 1]
    s = 0
    pending = 0
    previous = rows * cols
    while s < max_sweeps:
        order = s % 4
        row_up = order == 0 or order == 2
        col_up = order == 0 or order == 3
        pending = 0
        for ri in range(rows):
            r = ri if row_up else rows - 1 - ri
            par = r & 1
            for ci in range(cols):
                c = ci if col_up else cols - 1 - ci
                i = r * cols + c
                if i == target:
                    continue
                if 0 < r < rows - 1 and 0 < c < cols - 1:
                    best = dist[i]
                    bj = -1
                    for k in range(ndir):
                        j = i + flat[par, k]
                        cand = w[j] + dist[j]
                        if cand < best:
                            best = cand
                            bj = j
                else:
                    best, bj = _best_offer(r, c, dist[i], w, dist, off, rows, cols)
                # Accept only improvements beyond rounding (see _RTOL): equal-cost routes summed
                # in another order differ in the last bits and would keep sweeps going.
                if bj >= 0 and best < dist[i] - _RTOL * best:
                    dist[i] = best
                    succ[i] = bj
                    if s == 0 and max_sweeps > 1:
                        continue  # the first sweep is never the last: its stamps are not needed
                    # Neighbours visited earlier in this sweep read the old label: if one of
                    # them can use the new one, Eq. 8 is violated there until the next pass.
                    offer = w[i] + best
                    for k in range(ndir):
                        nr = r + off[par, k, 0]
                        nc = c + off[par, k, 1]
                        if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                            continue
                        if nr == r:
                            earlier = (nc < c) == col_up
                        else:
                            earlier = (nr < r) == row_up
                        if earlier:
                            j = nr * cols + nc
                            if j != target and offer < dist[j] - _RTOL * offer:
                                stamp[i] = s
                                pending += 1
                                break
        s += 1
        if s == 1 and max_sweeps > 1:
            continue  # pending was not counted in the first sweep
        # stalled: many cells still pending and not falling fast (a rough map); a few pending
        # cells are worth another sweep, since their corrections can reach far downstream
        if pending == 0 or (pending > stall_ratio * previous and pending > rows * cols // 64):
            break
        previous = pending
    return s, pending


@numba.njit(cache=True)
def _ordered_relax(w, grid, target, dist, succ, heap, size):
    """Label-correcting relaxation from the ``size`` cells queued in ``heap``, least label first.

    A queued cell ``u`` offers ``w[u] + D_u`` to each neighbour; improved neighbours are
    queued. Taking the least label first (the best-first selection rule of the generic
    label-correcting method) settles each cell about once, where FIFO order (Bellman-Ford-
    Moore) re-corrects labels many times on rough maps. Returns the number of label updates.
    """
    hkey, hnode, pos = heap
    updates = 0
    while size > 0:
        u, size = heap_pop(hkey, hnode, pos, size)
        cand = w[u] + dist[u]
        if not cand < _INF:
            continue
        size, changed = relax_neighbours(u, cand, grid, target, dist, succ, heap, size, _RTOL)
        updates += changed
    return updates


@numba.njit(cache=True)
def _seed_from_stamp(stamp, last_sweep, dist, heap):
    """Queue the cells stamped in the last sweep; returns the heap's size."""
    n = stamp.shape[0]
    size = 0
    for i in range(n):
        if stamp[i] == last_sweep:
            size = heap_push(heap.key, heap.node, heap.pos, size, i, dist[i])
    return size


@numba.njit(cache=True, inline="always")
def _mark_children(j, grid, succ, stack, count, mark):
    """Append the unmarked children of ``j`` (neighbours with ``succ == j``) to ``stack``."""
    rows, cols, off = grid
    r = j // cols
    c = j - r * cols
    for k in range(off.shape[1]):
        i = neighbor(r, c, k, off, rows, cols)
        if i >= 0 and succ[i] == j and not mark[i]:
            mark[i] = True
            stack[count] = i
            count += 1
    return count


@numba.njit(cache=True)
def _invalidate_subtrees(grid, dist, succ, roots, nroots, stack, mark):
    """Set ``D = inf`` on every cell whose successor chain enters one of ``roots``.

    The children of a cell ``j`` are its neighbours ``i`` with ``succ[i] == j``; found locally,
    so the work is proportional to the invalidated region. Marked cells get ``mark[i] = True``
    and are left in ``stack[:count]``; returns ``count``.
    """
    count = 0
    for q in range(nroots):
        count = _mark_children(roots[q], grid, succ, stack, count, mark)
    top = 0  # stack[:count] holds every invalidated cell; top walks it as a work list
    while top < count:
        count = _mark_children(stack[top], grid, succ, stack, count, mark)
        top += 1
    for q in range(count):
        i = stack[q]
        dist[i] = _INF
        succ[i] = -1
    return count


@numba.njit(cache=True)
def _reseed(w, grid, target, dist, succ, cells, ncells, heap, size):
    """Give each of ``cells[:ncells]`` its best label from its neighbours and queue it in
    ``heap`` (``size`` queued) if finite; returns the heap's new size."""
    rows, cols, off = grid
    for q in range(ncells):
        i = cells[q]
        if i == target:
            continue
        r = i // cols
        c = i - r * cols
        best, bj = _best_offer(r, c, dist[i], w, dist, off, rows, cols)
        if bj >= 0:
            dist[i] = best
            succ[i] = bj
        if dist[i] < _INF:
            size = heap_push(heap.key, heap.node, heap.pos, size, i, dist[i])
    return size


@numba.njit(cache=True)
def _queue_cells(dist, cells, heap, size):
    """Queue the ``cells`` of finite label; returns the heap's new size."""
    for q in range(cells.shape[0]):
        i = cells[q]
        if dist[i] < _INF:
            size = heap_push(heap.key, heap.node, heap.pos, size, i, dist[i])
    return size


@numba.njit(cache=True)
def _validate_bare(w, grid, target, dist, succ, state):
    """Check bare labels against Eq. 8 on weights ``w``; invalidate the untrustworthy ones.

    For each cell the best neighbour (successor) is recomputed. A label is kept only if every
    cell on its chain of successors has a label no lower than its Eq. 8 right-hand side and the
    chain reaches the target without a loop; such a label is the cost of a real path or more,
    an upper bound, which the queue can then lower to the exact value. Returns the number of
    invalidated cells.
    """
    rows, cols, off = grid
    n = rows * cols
    # state: 0 unknown, 1 trusted, 2 invalid, 3 on the current chain
    dist[target] = 0.0
    for i in range(n):
        state[i] = 0
        succ[i] = -1
    for i in range(n):
        if i == target:
            continue
        if not dist[i] < _INF:
            state[i] = 2
            dist[i] = _INF
            continue
        r = i // cols
        c = i - r * cols
        best, bj = _best_offer(r, c, _INF, w, dist, off, rows, cols)
        if bj < 0 or dist[i] < best:  # too low for Eq. 8 (or nothing reachable): not trusted
            state[i] = 2
        else:
            succ[i] = bj
    state[target] = 1
    succ[target] = -1
    invalid = 0
    for i0 in range(n):
        if state[i0] != 0:
            continue
        # walk the chain, marking it; then assign the verdict along it
        i = i0
        while state[i] == 0:
            state[i] = 3
            i = succ[i]
        verdict = 1 if state[i] == 1 else 2  # a 3 here means a loop
        i = i0
        while state[i] == 3:
            state[i] = verdict
            i = succ[i]
    for i in range(n):
        if state[i] == 2:
            dist[i] = _INF
            succ[i] = -1
            invalid += 1
    return invalid


@numba.njit(cache=True)
def _follow_kernel(succ, origin, target, out):
    n = succ.shape[0]
    i = origin
    k = 0
    out[k] = i
    while i != target:
        i = succ[i]
        if i < 0 or k + 1 >= n:
            return -1
        k += 1
        out[k] = i
    return k + 1


def _follow(successor: NDArray[np.int32], origin: int, target: int) -> NDArray[np.int64]:
    out = np.empty(successor.shape[0], dtype=np.int64)
    k = _follow_kernel(successor, origin, target, out)
    if k < 0:
        raise RuntimeError("successor chain does not reach the target")  # labels are inconsistent
    return out[:k].copy()


# --------------------------------------------------------------------------- drivers
def _solve(w, grid, target, dist, succ, max_sweeps=4):
    """Run sweeps then the queue on prepared arrays; returns (sweeps, relaxations)."""
    g = grid_args(grid)
    n = grid.n_cells
    stamp = np.full(n, -1, dtype=np.int32)
    # Switch to the queue once a sweep changes under 1/4 of the cells: sweeps then mostly
    # re-read settled labels, while the queue touches only the changing frontier.
    sweeps, last = _sweeps(w, g, target, dist, succ, stamp, max_sweeps, max(1, n // 4))
    relax = 0
    if last > 0:
        heap = new_heap(n)
        size = _seed_from_stamp(stamp, sweeps - 1, dist, heap)
        relax = _ordered_relax(w, g, target, dist, succ, heap, size)
    return sweeps, relax


def check_labels_match(labels: Labels, grid: Grid, target: int) -> Labels:
    """``labels`` if they are toward ``target`` (a flat id) on ``grid``; else a ValueError.

    A warm start from labels toward another target would silently answer for that target.
    """
    if labels.grid != grid or labels.target != target:
        raise ValueError(
            f"the warm-start labels were computed for target {labels.grid.row_col(labels.target)} "
            f"on {labels.grid!r}, not for target {grid.row_col(target)} on {grid!r}: warm-start "
            "only with labels of the same grid and target."
        )
    return labels


def _bare_labels(init: object, n: int) -> NDArray[np.float64]:
    """Warm-start distances ``init`` as a float64 copy of ``n`` entries, or a ValueError."""
    try:
        raw = np.asarray(init)
    except (TypeError, ValueError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise ValueError(
            f"init (warm-start labels)={init!r} is not an array of reals: give a Labels object "
            f"or one float label per cell ({n}), inf for unknown."
        )
    dist = raw.astype(np.float64).reshape(-1)
    if dist.shape != (n,):
        raise ValueError(
            f"init (the warm start): labels has {dist.size} entries: give one label per cell ({n})."
        )
    return dist


def cost_to_go(
    grid: Grid, weights: ArrayLike, target: int, init: ArrayLike | Labels | None = None
) -> Labels:
    """Bellman-Ford labels ``D_i`` (least cost from each cell to ``target``) by Eq. 8.

    Parameters
    ----------
    grid : Grid
    weights : (n_cells,) array
        Weight of entering each cell (:func:`planners.link_weights`); ``inf`` is impassable.
    target : int
        Flat id of the target cell.
    init : Labels or array, optional
        Warm start. A :class:`Labels` (e.g. ``path.labels`` of an earlier plan) of the same
        grid and target is repaired locally from the difference between its weights and
        ``weights`` (labels toward another target are refused); bare distances are validated
        against Eq. 8 first. The result is exact either way.

    Examples
    --------
    >>> import numpy as np
    >>> from uavthreat_env import SquareGrid
    >>> lab = cost_to_go(SquareGrid(3, 3, connectivity=4), np.ones(9), target=0)
    >>> lab.distance.reshape(3, 3).tolist()
    [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0], [2.0, 3.0, 4.0]]
    """
    w = check_weights(grid, weights)
    target = grid.check_cell("target", target)
    if isinstance(init, Labels):
        check_labels_match(init, grid, target)
        if init in _EXACT:
            return repair_labels(init, w)
        init = init.distance  # labels not computed here: checked against Eq. 8 as bare ones
    n = grid.n_cells
    if init is None:
        settled = bucket_cost_to_go(grid, w, target)
        if settled is not None:
            dist, succ, updates = settled
            return exact_labels(dist, succ, w.copy(), target, grid, 0, updates)
    succ = np.full(n, -1, dtype=np.int32)
    if init is None:
        dist = np.full(n, _INF)
        dist[target] = 0.0
    else:
        dist = _bare_labels(init, n)
        if np.isnan(dist).any():
            raise ValueError("init (warm-start labels) contain NaN: give finite labels or inf.")
        _validate_bare(w, grid_args(grid), target, dist, succ, np.empty(n, dtype=np.int8))
    sweeps, relax = _solve(w, grid, target, dist, succ)
    return exact_labels(dist, succ, w.copy(), target, grid, sweeps, relax)


class IncrementalBellmanFord:
    """Bellman-Ford labels kept up to date in place while link weights change (§5.2).

    ``update(cells, weights)`` changes the weights of some cells and repairs the labels
    locally: risen cells' subtrees are invalidated and re-seeded, fallen cells are relaxed
    from; the queue then restores Eq. 8 exactly. Work is proportional to the affected region.
    """

    def __init__(
        self, grid: Grid, weights: ArrayLike, target: int, labels: Labels | None = None
    ) -> None:
        w = check_weights(grid, weights)
        target = grid.check_cell("target", target)
        if labels is None:
            labels = cost_to_go(grid, w, target)
        elif not isinstance(labels, Labels) or labels.grid != grid or labels.target != target:
            raise ValueError(
                "labels must be a Labels object of the same grid and target (e.g. path.labels)."
            )
        elif labels not in _EXACT:  # not computed here: its distances as checked bare labels
            labels = cost_to_go(grid, w, target, init=labels.distance)
        self.grid = grid
        self._grid_args = grid_args(grid)
        n = grid.n_cells
        self.target = labels.target
        self.weights = labels.weights.copy()
        self.distance = labels.distance.copy()
        self.successor = labels.successor.copy()
        self._heap = new_heap(n)
        self._mark = np.zeros(n, dtype=np.bool_)
        self._stack = np.empty(n, dtype=np.int32)
        self.relaxations = 0
        self.invalidated = 0
        changed = np.flatnonzero(w != self.weights)
        if changed.size:
            self.update(changed, w[changed])

    def update(self, cells: ArrayLike, weights: ArrayLike) -> None:
        """Set ``weights[cells]`` and repair the labels.

        ``cells`` are integer flat ids (floats are refused, not truncated); ``weights`` a
        scalar or one weight per cell, >= 0 (inf = impassable).
        """
        idx = check_cell_ids("cells", cells, self.grid.n_cells, ndim=None).reshape(-1)
        try:
            neww = np.broadcast_to(as_reals("weights", weights), idx.shape).copy()
        except ValueError as exc:
            if "weights=" in str(exc):
                raise
            raise ValueError(
                f"weights has shape {np.shape(weights)}: give a scalar or one weight per cell "
                f"of cells {idx.shape}."
            ) from None
        if np.isnan(neww).any() or (neww < 0).any():
            raise ValueError("weights must be >= 0 (inf = impassable) for every changed cell.")
        # last write wins for duplicated cells, as with numpy fancy assignment
        _, last = np.unique(idx[::-1], return_index=True)
        keep = idx.size - 1 - last
        idx, neww = idx[keep], neww[keep]
        old = self.weights[idx]
        rose = idx[neww > old].astype(np.int32)
        fell = idx[neww < old].astype(np.int32)
        if rose.size == 0 and fell.size == 0:
            return
        self.weights[idx] = neww
        self._repair(rose, fell)

    def _repair(self, rose: NDArray[np.int32], fell: NDArray[np.int32]) -> None:
        g, heap = self._grid_args, self._heap
        dist, succ, w = self.distance, self.successor, self.weights
        size = 0
        inval = 0
        if rose.size:
            inval = _invalidate_subtrees(g, dist, succ, rose, rose.size, self._stack, self._mark)
            self._mark[self._stack[:inval]] = False
            if inval > self.grid.n_cells // 32:
                # A rise near the target invalidates much of the map: labelling it afresh with
                # the bucket queue costs less than rebuilding that region with the heap (or
                # sweeps, the fallback; every remaining label is still an upper bound, and a
                # sweep visits every cell, fallen ones included).
                fresh = bucket_cost_to_go(self.grid, w, self.target)
                if fresh is not None:
                    dist[:], succ[:], self.relaxations = fresh
                else:
                    _, self.relaxations = _solve(w, self.grid, self.target, dist, succ)
                self.invalidated = int(inval)
                return
            size = _reseed(w, g, self.target, dist, succ, self._stack, inval, heap, 0)
        if fell.size:
            # A fallen cell offers a cheaper entry to its neighbours: queue it.
            size = _queue_cells(dist, fell, heap, size)
        self.relaxations = int(_ordered_relax(w, g, self.target, dist, succ, heap, size))
        self.invalidated = int(inval)

    def labels(self) -> Labels:
        """A snapshot of the current labels."""
        return exact_labels(
            self.distance.copy(),
            self.successor.copy(),
            self.weights.copy(),
            self.target,
            self.grid,
            0,
            self.relaxations,
        )

    def path_from(self, origin: int) -> NDArray[np.int64]:
        return _follow(self.successor, int(origin), self.target)


def repair_labels(labels: Labels, weights: ArrayLike) -> Labels:
    """Exact labels for new ``weights``, repaired locally from ``labels`` (which is not modified)."""
    if not isinstance(labels, Labels):
        raise ValueError(
            f"labels={labels!r} is not a Labels object (e.g. path.labels of a Bellman-Ford plan)."
        )
    inc = IncrementalBellmanFord(labels.grid, weights, labels.target, labels=labels)
    return exact_labels(
        inc.distance, inc.successor, inc.weights, inc.target, inc.grid, 0, inc.relaxations
    )
