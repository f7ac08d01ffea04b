"""Building blocks of the planners' numba kernels: grid neighbours and an indexed min-heap.

:func:`neighbor` finds the neighbour of a cell on the implicit grid from the offsets table
(``grid.offsets``), so kernels need no materialised neighbour table; :func:`grid_args` gives a
grid's shape and offsets in the form the kernels take (:class:`GridArgs`).

The heap is an indexed binary min-heap of cells with their keys stored inline.

``hkey[:size]`` / ``hnode[:size]`` hold the keys and cell ids in heap order; ``pos[cell]`` is
the cell's slot, or -1 when it is not queued (the three travel together as a
:class:`HeapArrays`; the size is the kernels' own variable). Keeping the keys inline (rather
than reading them from the label array through the cell id) makes sifting touch contiguous memory,
about 1.6x faster on 10^6 cells. :func:`heap_push` of a queued cell with a smaller key is a
decrease-key. Used by Dijkstra, the label-ordered phase of Bellman-Ford, the heading planner
and the disjoint strategy's Dijkstra; one implementation for all. :func:`relax_neighbours` is
the neighbour loop of the first two (:func:`new_heap` their heap).

Crossing into numba
-------------------
The kernels take NamedTuples of arrays (:class:`GridArgs`, :class:`HeapArrays`, the state
types of :mod:`planners.dstar_lite.state`, :class:`planners.buckets.BucketArgs`): compiled,
attribute access costs nothing. But numba's dispatcher types a NamedTuple argument in about a
microsecond (its class and field names go into the type's fingerprint), ten times a plain
tuple of the same arrays; a replan of D* Lite or a plan on the §8 map takes a few hundred
microseconds, so there it shows. The kernels called from Python that often take their state as
plain tuples (``tuple(labels)``, kept by the drivers for the state that lasts) and name it again
on their first line (``lab = PairLabels(*lab)``), which costs nothing compiled; the others, and
kernels called from kernels, take the NamedTuples.

With ``by_node=True`` the heap is ordered by ``(key, -node)``: among equal keys the highest
node id leaves first. That order is total, so the order nodes
leave the heap does not depend on the order they came in; the disjoint strategy's Dijkstra
(:mod:`planners.team.disjoint`) settles nodes in it, which is the order of
``scipy.sparse.csgraph.dijkstra`` (a priority queue of ``(-distance, node)`` pairs) that the
strategy used before, so its paths among equal-cost ones stay the same.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

#: ``numba.njit`` options of kernels that allocate no arrays. Compiled without numba's runtime
#: (NRT), they pass their array arguments on without reference counting: in the guided query's
#: loop (helper calls per cell and neighbour) the counting was an atomic increment and decrement
#: per array and call, about half of its time. An allocation in such a kernel fails to compile.
NO_NRT = {"cache": True, "_nrt": False}


@numba.njit(cache=True, inline="always")
def neighbor(r, c, k, off, rows, cols):
    """Flat id of the neighbour of cell (r, c) in direction k, or -1 off the grid."""
    par = r & 1
    nr = r + off[par, k, 0]
    nc = c + off[par, k, 1]
    if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
        return -1
    return nr * cols + nc


@numba.njit(cache=True, inline="always")
def _first(key_a, node_a, key_b, node_b, by_node):
    """Whether ``(key_a, node_a)`` leaves the heap before ``(key_b, node_b)``: the smaller key,
    and with ``by_node`` among equal keys the higher node (``(key, -node)`` order)."""
    return key_a < key_b or (by_node and key_a == key_b and node_a > node_b)


@numba.njit(cache=True, inline="always")
def _place(hkey, hnode, pos, slot, key, node):
    """Put ``node`` with ``key`` in heap slot ``slot`` (the one write of the sifts)."""
    hkey[slot] = key
    hnode[slot] = node
    pos[node] = slot


@numba.njit(cache=True, inline="always")
def heap_push(hkey, hnode, pos, size, node, key, by_node=False):
    """Insert ``node`` with ``key``, or lower its key if queued; returns the new size.
    ``by_node``: equal keys leave highest node first (else in no set order)."""
    p = pos[node]
    if p < 0:
        p = size
        size += 1
    while p > 0:
        parent = (p - 1) >> 1
        if not _first(key, node, hkey[parent], hnode[parent], by_node):
            break
        _place(hkey, hnode, pos, p, hkey[parent], hnode[parent])
        p = parent
    _place(hkey, hnode, pos, p, key, node)
    return size


@numba.njit(cache=True, inline="always")
def heap_pop(hkey, hnode, pos, size, by_node=False):
    """Remove the cell of least key; returns ``(cell, new size)``; ``pos[cell]`` becomes -1.
    ``by_node``: as :func:`heap_push`."""
    u = hnode[0]
    pos[u] = -1
    size -= 1
    if size > 0:
        key = hkey[size]
        node = hnode[size]
        k = 0
        while True:
            child = 2 * k + 1
            if child >= size:
                break
            if child + 1 < size and _first(
                hkey[child + 1], hnode[child + 1], hkey[child], hnode[child], by_node
            ):
                child += 1
            if not _first(hkey[child], hnode[child], key, node, by_node):
                break
            _place(hkey, hnode, pos, k, hkey[child], hnode[child])
            k = child
        _place(hkey, hnode, pos, k, key, node)
    return u, size


@numba.njit(cache=True, inline="always")
def relax_neighbours(u, cand, grid, target, dist, succ, heap, size, rtol):
    """Offer ``cand`` (``w[u] + D_u``, finite) to every neighbour ``i`` of cell ``u`` but ``target``.

    A neighbour takes the offer when ``cand < dist[i] - rtol * cand`` (``rtol = 0``: any
    decrease), setting ``succ[i] = u`` and queueing ``i`` on ``heap`` (a :class:`HeapArrays`,
    ``size`` cells queued) with key ``cand``. ``grid`` is a :class:`GridArgs`. Returns
    ``(size, updates)``. The neighbour loop of Dijkstra and of Bellman-Ford's label-ordered
    queue, which differ only by the tolerance.
    """
    rows, cols, off = grid
    hkey, hnode, pos = heap
    r = u // cols
    c = u - r * cols
    updates = 0
    for k in range(off.shape[1]):
        i = neighbor(r, c, k, off, rows, cols)
        if i < 0 or i == target:
            continue
        if cand < dist[i] - rtol * cand:
            dist[i] = cand
            succ[i] = u
            updates += 1
            size = heap_push(hkey, hnode, pos, size, i, cand)
    return size, updates


class HeapArrays(NamedTuple):
    """The arrays of an indexed min-heap of :func:`heap_push` / :func:`heap_pop` (its size is
    kept by the kernel that uses it)."""

    key: NDArray[np.float64]  # (n,) keys in heap order, [:size]
    node: NDArray[np.integer]  # (n,) [node] their nodes or cells (int64, or int32)
    pos: NDArray[np.integer]  # (n,) slot of each node, -1 if not queued (as node)


def new_heap(n: int) -> HeapArrays:
    """An empty heap of ``n`` cells (int32 ids, as the cost-to-go labels' successors)."""
    return HeapArrays(
        np.empty(n, dtype=np.float64), np.empty(n, dtype=np.int32), np.full(n, -1, dtype=np.int32)
    )


class GridArgs(NamedTuple):
    """A grid as the kernels see it (flat cell id ``r * cols + c``); unpacks as
    ``rows, cols, off``."""

    rows: int
    cols: int
    off: NDArray[np.int64]  # (2, D, 2): (row, col) step of direction k from a row of parity p


def grid_args(grid) -> GridArgs:
    """The :class:`GridArgs` of a grid (offsets C-contiguous int64)."""
    return GridArgs(grid.rows, grid.cols, np.ascontiguousarray(grid.offsets, dtype=np.int64))
