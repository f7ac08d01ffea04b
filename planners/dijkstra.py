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

from .bellman_ford import Labels, _check_weights, _grid_args

__all__ = ["dijkstra_cost_to_go"]

_INF = np.inf


@numba.njit(cache=True)
def _sift_up(heap, pos, key, k):
    node = heap[k]
    kv = key[node]
    while k > 0:
        parent = (k - 1) >> 1
        pn = heap[parent]
        if key[pn] <= kv:
            break
        heap[k] = pn
        pos[pn] = k
        k = parent
    heap[k] = node
    pos[node] = k


@numba.njit(cache=True)
def _sift_down(heap, pos, key, k, size):
    node = heap[k]
    kv = key[node]
    while True:
        child = 2 * k + 1
        if child >= size:
            break
        if child + 1 < size and key[heap[child + 1]] < key[heap[child]]:
            child += 1
        cn = heap[child]
        if key[cn] >= kv:
            break
        heap[k] = cn
        pos[cn] = k
        k = child
    heap[k] = node
    pos[node] = k


@numba.njit(cache=True)
def _dijkstra(w, rows, cols, off, target, stop_at, dist, succ):
    """Settle cells in order of D from the target; stop after settling ``stop_at`` (>= 0)."""
    n = rows * cols
    ndir = off.shape[1]
    heap = np.empty(n, dtype=np.int32)
    pos = np.full(n, -1, dtype=np.int32)  # -1 never queued, -2 settled
    size = 0
    dist[target] = 0.0
    heap[0] = target
    pos[target] = 0
    size = 1
    settled = 0
    while size > 0:
        u = heap[0]
        size -= 1
        if size > 0:
            heap[0] = heap[size]
            pos[heap[0]] = 0
            _sift_down(heap, pos, dist, 0, size)
        pos[u] = -2
        settled += 1
        if u == stop_at:
            break
        cand = w[u] + dist[u]
        if not cand < _INF:
            continue
        r = u // cols
        c = u - r * cols
        par = r & 1
        for k in range(ndir):
            nr = r + off[par, k, 0]
            nc = c + off[par, k, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            i = nr * cols + nc
            p = pos[i]
            if p == -2:
                continue
            if cand < dist[i]:
                dist[i] = cand
                succ[i] = u
                if p == -1:
                    heap[size] = i
                    pos[i] = size
                    size += 1
                    _sift_up(heap, pos, dist, size - 1)
                else:
                    _sift_up(heap, pos, dist, p)
    return settled


def dijkstra_cost_to_go(
    grid: Grid, weights: ArrayLike, target: int, stop_at: int | None = None
) -> Labels:
    """Cost-to-go labels toward ``target`` by Dijkstra; exact for every cell settled.

    With ``stop_at`` (a flat id) the search ends once that cell is settled: its label and
    successor chain are exact, labels of cells not yet settled are upper bounds (or inf).
    """
    w = _check_weights(grid, weights)
    target = grid.check_cell("target", target)
    stop = -1 if stop_at is None else grid.check_cell("origin", stop_at)
    rows, cols, off = _grid_args(grid)
    n = grid.n_cells
    dist = np.full(n, _INF)
    succ = np.full(n, -1, dtype=np.int32)
    settled = _dijkstra(w, rows, cols, off, target, stop, dist, succ)
    return Labels(dist, succ, w.copy(), target, grid, 0, int(settled))
