"""Dijkstra's algorithm on the implicit grid digraph (paper §5.2's comparison), compiled with numba.

Searches from the target outward with the same link weights as Bellman-Ford (weight of
entering a cell, :mod:`planners.weights`), so its labels are the same cost-to-go ``D_i`` of
Eq. 8. An indexed binary heap with decrease-key keeps memory at a few bytes per cell. The
search stops as soon as the origin is settled when only one path is wanted.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike

from uavthreat_env.grid import Grid

from .bellman_ford import Labels, exact_labels
from .kernels import grid_args, heap_pop, heap_push, new_heap, relax_neighbours
from .weights import check_weights

__all__ = ["dijkstra_cost_to_go"]

_INF = np.inf


@numba.njit(cache=True)
def _dijkstra(w, grid, target, stop_at, dist, succ, heap):
    """Settle cells in order of D from the target; stop after settling ``stop_at`` (>= 0).

    ``grid`` a ``GridArgs``, ``heap`` an empty ``HeapArrays`` (``pos`` all -1). No settled set:
    with weights >= 0 a cell's label is final when it leaves the heap (every later offer is
    at least that label, also in floating point), so relaxing never lowers it again.
    """
    hkey, hnode, pos = heap
    dist[target] = 0.0
    size = heap_push(hkey, hnode, pos, 0, target, 0.0)
    settled = 0
    while size > 0:
        u, size = heap_pop(hkey, hnode, pos, size)
        settled += 1
        if u == stop_at:
            break
        cand = w[u] + dist[u]
        if not cand < _INF:
            continue
        size, _ = relax_neighbours(u, cand, grid, target, dist, succ, heap, size, 0.0)
    return settled


def dijkstra_cost_to_go(
    grid: Grid, weights: ArrayLike, target: int, stop_at: int | None = None
) -> Labels:
    """Cost-to-go labels toward ``target`` by Dijkstra; exact for every cell settled.

    With ``stop_at`` (a flat id) the search ends once that cell is settled: its label and
    successor chain are exact, labels of cells not yet settled are upper bounds (or inf).
    """
    w = check_weights(grid, weights)
    target = grid.check_cell("target", target)
    stop = -1 if stop_at is None else grid.check_cell("stop_at", stop_at)
    n = grid.n_cells
    dist = np.full(n, _INF)
    succ = np.full(n, -1, dtype=np.int32)
    # scratch allocated here, not in the kernel, so memory profilers see it
    settled = _dijkstra(w, grid_args(grid), target, stop, dist, succ, new_heap(n))
    if stop < 0:  # every label settled: exact, a warm start repairs them
        return exact_labels(dist, succ, w.copy(), target, grid, 0, int(settled))
    return Labels(dist, succ, w.copy(), target, grid, 0, int(settled))  # checked if reused
