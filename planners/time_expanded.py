"""The minimum-risk walk of at most T moves on a map that changes with time (Eq. 5, Eq. 8 with h = T).

:func:`plan_time_expanded` is the Bellman-Ford iteration of Eq. 8 run forward over time: after
h rounds it holds, for every cell, the least risk of a walk of at most h moves from the origin
that ends there, each entry weighed by the map of the step at which it is made. Its h-limited
labels are what the paper's D_i^h are (the shortest <= h walk), so a time limit of T moves is
h = T rounds, and a map that changes at step t (a moving threat, a scripted event) is simply a
different weight row from round t on. It is the planner of the clairvoyant ceiling
(:mod:`uavthreat.rlbench.ceiling`), which knows the true map of every step; on a static map
and with enough moves it finds the same least risk as :func:`planners.api.plan_path` (c = 0).

Staying in a cell (re-entering it, exposed again) is allowed by default: the simulator lets a
UAV stay only by a masked move, so with ``stay=True`` the walks searched are a superset of the
ones a UAV can fly, which keeps the result an upper bound on survival.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_bool, check_int, check_probabilities

__all__ = ["TimedPath", "plan_time_expanded"]


@dataclass(frozen=True)
class TimedPath:
    """A walk of :func:`plan_time_expanded`.

    ``cells`` (L + 1,) flat ids from the origin to the target, a stay repeating its cell
    (empty when the target cannot be reached within the moves); ``survival`` the probability
    of surviving every entry, the origin's included (Eq. 3 with the map of each step); ``moves``
    the moves flown (L, -1 when unreachable).
    """

    cells: NDArray[np.int64]
    survival: float
    moves: int


def _log_survival(p_kill: ArrayLike, n: int) -> NDArray[np.float64]:
    # real numbers in [0, 1] (a bool, complex or string map is refused, not cast)
    p = check_probabilities("p_kill", p_kill)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != n or p.shape[0] < 1:
        raise ValueError(
            f"p_kill has shape {p.shape}: give ({n},) for a static map or (T, {n}), "
            "row t the P(S) of an entry made while the world is in its state t."
        )
    with np.errstate(divide="ignore"):
        return np.log1p(-p)  # -inf where an entry kills surely


# (grid, p_kill, origin, target) and a numpy docstring: alike in shape to other map functions'
# signatures (simulate_async_bellman_ford, expert.team_expert_tables) only.
def plan_time_expanded(
    grid: Grid,
    p_kill: ArrayLike,
    origin: int,
    target: int,
    max_moves: int,
    *,
    start: int = 0,
    stay: bool = True,
) -> TimedPath:
    """The safest walk from ``origin`` to ``target`` arriving within ``max_moves`` steps.

    Parameters
    ----------
    grid : Grid
    p_kill : (n,) or (T, n) array
        P(S) of one entry (Eq. 2) per cell; row t holds the map while the world is in its
        state t (the origin is entered at reset in state 0; move j, j = 1, 2, ..., enters its
        cell in state j - 1). Rows past the last repeat it.
    origin, target : int
        Flat cell ids.
    max_moves : int
        The time limit T [steps]: the walk arrives at step T or before. Any size: the
        search ends n steps after the map's last row applies (no later arrival is safer).
    start : int
        The step at which the UAV takes off (a staggered launch); it waits in the origin
        until then without being exposed again.
    stay : bool
        Allow staying in a cell (exposed again), as a masked move does in the simulator.

    Returns
    -------
    TimedPath

    Examples
    --------
    >>> from uavthreat_env import SquareGrid
    >>> g = SquareGrid(3, 3)
    >>> p = np.zeros(9); p[4] = 1.0   # the centre kills
    >>> w = plan_time_expanded(g, p, 0, 8, 4)
    >>> w.survival, w.moves, int(w.cells[0]), int(w.cells[-1])
    (1.0, 3, 0, 8)
    >>> plan_time_expanded(g, p, 0, 8, 2).survival   # two moves must cross the centre
    0.0
    """
    if not isinstance(grid, Grid):
        raise ValueError(f"grid={grid!r} is not a Grid: pass a SquareGrid or HexGrid.")
    n = grid.n_cells
    ls = _log_survival(p_kill, n)
    stay = check_bool("stay", stay)
    origin = check_int("origin", origin, 0, n - 1, hint="give a flat cell id")
    target = check_int("target", target, 0, n - 1, hint="give a flat cell id")
    max_moves = check_int("max_moves", max_moves, 0, hint="give the time limit in steps")
    start = check_int("start", start, 0, hint="give the take-off step")
    if origin == target:
        raise ValueError(f"origin == target == {origin}: give two different cells.")
    nb = grid.neighbors  # (n, D), -1 off the grid: the cells that reach c (adjacency is symmetric)
    if stay:
        nb = np.concatenate([nb, np.arange(n, dtype=np.int64)[:, None]], axis=1)
    best = np.full(n + 1, -np.inf)  # slot n: the -inf that -1 (off the grid) reads
    best[origin] = ls[0, origin]
    parents = []
    arrive, arrive_at = -np.inf, -1
    # Once the map is static (entries at t >= T use its last row), a walk that arrives more
    # than n moves later repeats a cell, and cutting the cycle out loses no survival: the
    # search stops there, so a huge max_moves costs no more than n extra steps.
    last = min(max_moves, max(ls.shape[0], start + 1) + n)
    for t in range(start + 1, last + 1):
        cand = best[nb]  # (n, D'): the label of every predecessor
        j = np.argmax(cand, axis=1)
        new = cand[np.arange(n), j] + ls[min(t - 1, ls.shape[0] - 1)]
        parents.append(nb[np.arange(n), j])
        if new[target] > arrive:  # the first arrival of the best risk: the fewest moves
            arrive, arrive_at = float(new[target]), t
        new[target] = -np.inf  # a UAV that enters the target has arrived: no walk goes on
        best[:n] = new
        if not np.isfinite(best[:n]).any():
            break
    if arrive_at < 0 or arrive == -np.inf:
        return TimedPath(np.zeros(0, dtype=np.int64), 0.0, -1)
    cells = [target]
    for t in range(arrive_at, start, -1):
        cells.append(int(parents[t - start - 1][cells[-1]]))
    cells = cells[::-1]
    return TimedPath(np.asarray(cells, dtype=np.int64), float(np.exp(arrive)), arrive_at - start)
