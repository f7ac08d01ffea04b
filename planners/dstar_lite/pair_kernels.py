"""Lexicographic ``(cost, moves)`` pairs, the move metric and an indexed min-heap of 4-float keys.

The kernels of D* Lite (:mod:`planners.dstar_lite.labelling`) and of its guided query
(:mod:`planners.dstar_lite.query`) share these. A cost is a pair (risk cost, moves) compared
lexicographically (first the Eq. 6/7 cost, then the number of moves); every link costs
``(w[j], 1)``, and unreachable is ``(inf, inf)``: :func:`link_pair` keeps the moves inf whenever
the cost is. Keys are 4 floats compared lexicographically (D* Lite's two-part key, each part a
pair).

The heap is a :class:`~planners.dstar_lite.state.KeyHeap`: cells and their keys (inline, for
contiguous sifting) in heap order, each cell's slot (-1 if not queued) and the size;
:func:`key_heap_set` inserts or changes a key, :func:`key_heap_remove` takes any cell out.
"""

from __future__ import annotations

import numba
import numpy as np

from uavthreat_env.grid import Grid

from ..kernels import NO_NRT, neighbor

__all__ = [
    "HEX", "SQUARE4", "SQUARE8", "cell_neighbor", "key_heap_remove", "key_heap_set", "key_lt",
    "key_lt_rows", "link_pair", "metric_kind", "moves", "pair_lt", "sift_down",
]  # fmt: skip

# Kinds of move metric for :func:`moves`.
SQUARE4, SQUARE8, HEX = 0, 1, 2


def metric_kind(grid: Grid) -> int:
    """The move metric of a grid (:func:`moves`), or a ValueError for a kind D* Lite lacks."""
    if grid.kind == "hex":
        return HEX
    if grid.kind == "square":
        return SQUARE8 if grid.max_degree == 8 else SQUARE4
    raise ValueError(
        f"grid={grid!r} has kind {grid.kind!r}: D* Lite supports square and hex grids."
    )


# A cost is a pair (risk cost, moves) compared lexicographically; every link costs
# (w[j], 1). Unreachable is (inf, inf): _add keeps the moves inf whenever the cost is.
@numba.njit(**NO_NRT)
def moves(a, b, cols, kind):
    """Least number of moves between cells ``a`` and ``b`` on the unbounded grid."""
    ra, ca = a // cols, a % cols
    rb, cb = b // cols, b % cols
    dr = abs(ra - rb)
    if kind == SQUARE4:
        return dr + abs(ca - cb)
    if kind == SQUARE8:
        return max(dr, abs(ca - cb))
    # odd-r offset -> axial coordinates (q, r); hex distance = (|dq| + |dr| + |dq + dr|) / 2
    qa = ca - (ra - (ra & 1)) // 2
    qb = cb - (rb - (rb & 1)) // 2
    dq = qa - qb
    drr = ra - rb
    return (abs(dq) + abs(drr) + abs(dq + drr)) // 2


@numba.njit(**NO_NRT, inline="always")
def cell_neighbor(cell, k, grid):
    """:func:`planners.kernels.neighbor` of a flat cell id on ``grid`` (a ``GridArgs``)."""
    cols = grid.cols
    r = cell // cols
    return neighbor(r, cell - r * cols, k, grid.off, grid.rows, cols)


@numba.njit(**NO_NRT)
def pair_lt(a1, a2, b1, b2):
    return a1 < b1 or (a1 == b1 and a2 < b2)


@numba.njit(**NO_NRT)
def key_lt(a0, a1, a2, a3, b0, b1, b2, b3):
    """Lexicographic ``a < b`` of two keys of 4 floats."""
    if a0 != b0:
        return a0 < b0
    if a1 != b1:
        return a1 < b1
    if a2 != b2:
        return a2 < b2
    return a3 < b3


@numba.njit(**NO_NRT)
def key_lt_rows(hk, i, j):
    """Whether row ``i`` of the keys ``hk`` is below row ``j``."""
    return key_lt(hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3], hk[j, 0], hk[j, 1], hk[j, 2], hk[j, 3])


@numba.njit(**NO_NRT)
def link_pair(wv, gcv, ghv):
    """Cost ``(w[v], 1) + g(v)`` of reaching the target through neighbour ``v``."""
    cost = wv + gcv
    return cost, (np.inf if cost == np.inf else ghv + 1.0)


@numba.njit(**NO_NRT)
def _move_row(heap, dst, src):
    hc, hk = heap.cells, heap.keys
    hc[dst] = hc[src]
    for q in range(4):
        hk[dst, q] = hk[src, q]
    heap.slot[hc[dst]] = dst


@numba.njit(**NO_NRT, inline="always")
def _put_row(heap, i, cell, k0, k1, k2, k3):
    """Put ``cell`` with key ``(k0, k1, k2, k3)`` in slot ``i`` (where a sift ends)."""
    heap.cells[i] = cell
    hk = heap.keys
    hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3] = k0, k1, k2, k3
    heap.slot[cell] = i


@numba.njit(**NO_NRT)
def _sift(heap, size, i, up):
    """Move the row of slot ``i`` toward the root (``up``) or down among the first ``size``
    slots, until the heap order holds around it."""
    hc, hk = heap.cells, heap.keys
    cell = hc[i]
    k0, k1, k2, k3 = hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3]
    while True:
        if up:
            if i == 0:
                break
            nxt = (i - 1) >> 1
            if not key_lt(k0, k1, k2, k3, hk[nxt, 0], hk[nxt, 1], hk[nxt, 2], hk[nxt, 3]):
                break
        else:
            nxt = 2 * i + 1
            if nxt >= size:
                break
            if nxt + 1 < size and key_lt_rows(hk, nxt + 1, nxt):
                nxt += 1
            if not key_lt(hk[nxt, 0], hk[nxt, 1], hk[nxt, 2], hk[nxt, 3], k0, k1, k2, k3):
                break
        _move_row(heap, i, nxt)
        i = nxt
    _put_row(heap, i, cell, k0, k1, k2, k3)


@numba.njit(**NO_NRT)
def sift_down(heap, size, i):
    """Sift slot ``i`` down among the first ``size`` slots."""
    _sift(heap, size, i, False)


@numba.njit(**NO_NRT)
def key_heap_set(heap, cell, k0, k1, k2, k3):
    """Insert ``cell`` with key ``(k0, k1, k2, k3)``, or change its key if it is queued."""
    hk, pos, meta = heap.keys, heap.slot, heap.size
    i = pos[cell]
    if i < 0:
        i = meta[0]
        meta[0] = i + 1
        heap.cells[i] = cell
        pos[cell] = i
        up = True
    else:
        up = key_lt(k0, k1, k2, k3, hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3])
    hk[i, 0], hk[i, 1], hk[i, 2], hk[i, 3] = k0, k1, k2, k3
    _sift(heap, meta[0], i, up)


@numba.njit(**NO_NRT)
def key_heap_remove(heap, cell):
    """Take ``cell`` out of the heap if it is queued."""
    pos, meta = heap.slot, heap.size
    i = pos[cell]
    if i < 0:
        return
    pos[cell] = -1
    last = meta[0] - 1
    meta[0] = last
    if i == last:
        return
    _move_row(heap, i, last)
    _sift(heap, last, i, i > 0 and key_lt_rows(heap.keys, i, (i - 1) >> 1))
