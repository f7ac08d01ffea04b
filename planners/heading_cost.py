"""Heading-aware cost-to-go: the least cost from every (cell, heading) state to one target (§9).

:func:`planners.plan_heading` searches the (cell, incoming heading) state graph forward, from
one origin. A policy that may find itself in any state (a closed-loop expert, the labels of
imitation learning) needs the other direction: the cost-to-go of *every* state, one search
backwards from the target. For a UAV in cell ``i`` flying heading ``h`` (the direction of its
last move), the next move in direction ``k`` (allowed after ``h``: ``allowed[h, k]``) enters
``j = neighbour(i, k)`` and costs ``w_j + turn_cost[h, k]``, so

    D(i, h) = min_{k : allowed[h, k]} ( w_j + turn_cost[h, k] + D(j, k) ),    D(target, .) = 0,

the Bellman equation (Eq. 8) of the state graph. A state from which no allowed walk reaches the
target (a dead end of a turn-limited UAV: a corner it cannot turn out of) has ``D = inf``.
:func:`heading_cost_to_go` solves it by Dijkstra's algorithm on the reversed state graph (the
predecessor of ``(j, k)`` is ``(neighbour(j, opposite(k)), h)`` for every ``h`` with
``allowed[h, k]``), ``n_cells * D`` states, with the planners' indexed heap.

The heading-aware expert label of a state is then the argmin of the bracket over the allowed
moves (:mod:`baselines.imitation.heading_expert`).

Examples
--------
>>> import numpy as np
>>> from uavthreat_env import SquareGrid
>>> g = SquareGrid(1, 3)            # three cells in a row, target on the left
>>> lab = heading_cost_to_go(g, np.ones(3), target=0, max_turn=1)
>>> float(lab.distance[2, 4]), float(lab.distance[2, 0])  # west: 2 moves; east: a dead end
(2.0, inf)
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid

from .checks import check_turn_penalty
from .heading import allowed_turn_table, turn_steps_table
from .kernels import grid_args, heap_pop, heap_push, neighbor
from .weights import check_weights

__all__ = ["HeadingLabels", "heading_cost_to_go", "heading_distances"]


@dataclass(frozen=True)
class HeadingLabels:
    """The cost-to-go of every (cell, heading) state to ``target``.

    Attributes
    ----------
    distance : (n_cells, D) float64
        ``D(i, h)``: least cost [link-weight units] of a heading-feasible walk from cell ``i``
        flying heading ``h`` to the target (0 at the target; ``inf``: no such walk).
    allowed : (D, D) bool
        The turn limit: ``allowed[h, k]``, may a UAV flying ``h`` move in direction ``k``.
    target : int
    """

    distance: NDArray[np.float64]
    allowed: NDArray[np.bool_]
    target: int


# A numba kernel's typed parameters: alike in shape to value_kernels.value_rounds' only.
@numba.njit(cache=True)
def heading_distances(
    weights: NDArray[np.float64],
    offsets: NDArray[np.int64],
    rows: int,
    cols: int,
    targets: NDArray[np.bool_],
    allowed: NDArray[np.bool_],
    turn_costs: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The kernel of :func:`heading_cost_to_go`: ``(n_cells, D)`` cost-to-go of every state.

    ``weights`` (n,) cost of entering each cell (inf: impassable), ``offsets`` (2, D, 2) the
    grid's (d_row, d_col) by row parity and direction, ``targets`` (n,) bool the cells whose
    states have cost 0, ``allowed`` / ``turn_costs`` (D, D) the turn limit and the turn cost
    of ``h -> k``. Direction ``(k + D / 2) mod D`` is the opposite of ``k`` on every grid of
    the project (square-4, square-8, hex).
    """
    n = rows * cols
    d = offsets.shape[1]
    half = d // 2
    n_states = n * d
    dist = np.full(n_states, np.inf)
    done = np.zeros(n_states, dtype=np.bool_)
    hkey = np.empty(n_states, dtype=np.float64)
    hnode = np.empty(n_states, dtype=np.int64)
    pos = np.full(n_states, -1, dtype=np.int64)
    size = 0
    for i in range(n):
        if targets[i]:
            for h in range(d):
                dist[i * d + h] = 0.0
                size = heap_push(hkey, hnode, pos, size, i * d + h, 0.0)
    while size > 0:
        s, size = heap_pop(hkey, hnode, pos, size)
        done[s] = True
        j = s // d
        k = s - j * d
        if not weights[j] < np.inf:
            continue
        # the cell i whose move in direction k enters j: j's neighbour in the opposite one
        i = neighbor(j // cols, j % cols, (k + half) % d, offsets, rows, cols)
        if i < 0 or targets[i]:
            continue
        base = dist[s] + weights[j]
        for h in range(d):
            if not allowed[h, k]:
                continue
            p = i * d + h
            if done[p]:
                continue
            cand = base + turn_costs[h, k]
            if cand < dist[p]:
                dist[p] = cand
                size = heap_push(hkey, hnode, pos, size, p, cand)
    return dist.reshape(n, d)


def heading_cost_to_go(
    grid: Grid,
    weights: ArrayLike,
    target: int,
    max_turn: int | None = 1,
    turn_penalty: float = 0.0,
) -> HeadingLabels:
    """The cost-to-go ``D(i, h)`` of every (cell, heading) state to ``target`` (module doc).

    Parameters
    ----------
    grid, weights, target
        The map and the target, as for :func:`planners.cost_to_go` (the plain labels).
    max_turn : int or None
        Largest heading change per move in direction steps (1: the simulator's turn-limited
        kinematics, :mod:`uavthreat_env.kinematics`); None: no limit
        (:func:`planners.heading.allowed_turn_table`).
    turn_penalty : float
        Cost of a 45° heading change [link-weight units], as in :func:`planners.plan_heading`.
    """
    w = check_weights(grid, weights)
    target = grid.check_cell("target", target)
    allowed = allowed_turn_table(grid, max_turn)
    turn_penalty = check_turn_penalty(turn_penalty)
    d = grid.max_degree
    turn_costs = float(turn_penalty) * turn_steps_table(grid) * (360.0 / d) / 45.0
    rows, cols, offsets = grid_args(grid)
    targets = np.zeros(grid.n_cells, dtype=np.bool_)
    targets[target] = True
    dist = heading_distances(
        np.ascontiguousarray(w, dtype=np.float64),
        offsets,
        rows,
        cols,
        targets,
        np.ascontiguousarray(allowed),
        np.ascontiguousarray(turn_costs, dtype=np.float64),
    )
    dist.setflags(write=False)
    allowed.setflags(write=False)
    return HeadingLabels(dist, allowed, target)
