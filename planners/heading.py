"""Heading-aware minimum-risk planning on the (cell, heading) state graph (paper §9, issue 7).

§9 proposes a penalty on sharp heading changes and fears that the search "tree expands
exponentially". It does not: the turn cost of a move depends only on the heading the UAV
arrived with, so it suffices to plan on the state graph whose nodes are the pairs
``(cell, incoming heading)``, ``n_cells * D`` states for a grid with ``D`` directions
(``D = grid.max_degree``; direction ``k`` has heading ``k * 360° / D``, see
:mod:`uavthreat_env.grid`).

A move from state ``(i, k)`` to the neighbour ``j`` of ``i`` in direction ``k'`` costs

    w_j + turn_penalty * theta(k, k') / 45°,

where ``w = link_weights(risk, c)`` is the weight of entering ``j`` (Eq. 6/7) and
``theta`` the heading change [deg] (0, 45, ..., 180 on square-8; multiples of 90 on square-4
and of 60 on hex). The first move is free of turn cost unless ``initial_heading`` is given.
A hard limit ``max_turn`` [deg] forbids heading changes larger than it at any cell; it is
derived from the minimum turn radius by the refinement's condition (§6.2, Eq. 9-10) when
``r_min`` is given.

What is returned: the minimum-cost *walk* of the state graph, with its loops cut wherever
that keeps it feasible. Without a turn limit the result is always a simple path (no repeated
cell, the paper's definition of a path, §2 and §4) and optimal among all simple paths:
cutting a loop ``... a, i, ..., i, b ...`` to ``... a, i, b ...`` removes non-negative
weights, and the single turn at ``i`` is never larger than the sum of the turns it replaces
(angles between headings obey the triangle inequality). With a turn limit, an optimal walk
may have to fly a loop to turn around (as a fixed-wing UAV does); such a walk is returned
only when it is cheaper than every heading-feasible simple path (or none exists), and its
``Path.cost`` / survival count the cells it enters twice twice.

The kernel is Dijkstra's algorithm (binary heap) on the implicit state graph, made an A*
search by a consistent heuristic: the plain cost-to-go of a cell (turn costs are >= 0, so the
plain minimum risk to the target is a lower bound on the heading-aware one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap

from .bellman_ford import cost_to_go
from .path import NoPathError, Path, path_from_cells
from .weights import check_c, link_weights

__all__ = [
    "HeadingPlan",
    "plan_heading",
    "plan_heading_path",
    "heading_sequence",
    "count_heading_changes",
    "turn_angles",
    "turn_cost",
    "turn_limit_steps",
]

_MAX_STATES = 2**31 - 1  # state ids and predecessors are int32 in the kernel


# ----------------------------------------------------------------------- validation
def _check_turn_penalty(turn_penalty: object) -> float:
    try:
        value = float(turn_penalty)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(
            f"turn_penalty={turn_penalty!r} is not a number: give the cost of a 45° heading "
            "change in link-weight units, a float >= 0."
        ) from None
    if isinstance(turn_penalty, bool) or not math.isfinite(value) or value < 0.0:
        raise ValueError(
            f"turn_penalty={turn_penalty!r} must be a finite float >= 0 (the cost of a 45° heading "
            "change in link-weight units); a negative penalty would reward zig-zags without bound."
        )
    return value


def _check_initial_heading(grid: Grid, initial_heading: object) -> int:
    """Direction index in ``[0, D)``, or ``-1`` for None (no heading before the first move)."""
    if initial_heading is None:
        return -1
    d = grid.max_degree
    if (
        isinstance(initial_heading, bool)
        or not isinstance(initial_heading, (int, np.integer))
        or not 0 <= int(initial_heading) < d
    ):
        raise ValueError(
            f"initial_heading={initial_heading!r} is not a direction index of this grid: give an "
            f"int k in [0, {d}) (heading k*{360 // d}° counter-clockwise from east) or None."
        )
    return int(initial_heading)


def _max_turn_for_r_min(grid: Grid, r_min: float) -> float:
    """Largest heading change [deg] the refinement (§6.2) can fly with radius ``r_min``.

    The derivation belongs to the refinement (:mod:`planners.refine`); this is the one call
    through which the heading-aware planner reaches it.
    """
    from . import refine  # the refinement owns Eq. 9-10; import late to keep the layers loose

    return float(refine.max_turn_for_r_min(grid, r_min))


def turn_limit_steps(grid: Grid, max_turn: object = None, r_min: object = None) -> int:
    """Largest allowed heading change at a cell, in direction steps of ``360° / D``.

    Parameters
    ----------
    grid : Grid
    max_turn : float, optional
        Hard limit on the heading change at a cell [deg], in ``[0, 180]``. Turns of angle
        ``theta <= max_turn`` are allowed (so ``max_turn=45`` allows only straight moves on
        hex, whose smallest turn is 60°). None: no limit.
    r_min : float, optional
        Minimum turn radius [m]; the limit is then the refinement's (§6.2, Eq. 9-10). Give
        ``max_turn`` or ``r_min``, not both.

    Returns
    -------
    int
        ``m`` in ``[0, D // 2]``; ``D // 2`` means no limit.
    """
    d = grid.max_degree
    if max_turn is not None and r_min is not None:
        raise ValueError(
            f"max_turn={max_turn!r} and r_min={r_min!r} were both given: give one of them "
            "(r_min derives the turn limit by the refinement's condition of §6.2)."
        )
    if r_min is not None:
        try:
            r = float(r_min)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            r = math.nan
        if isinstance(r_min, bool) or not math.isfinite(r) or r <= 0.0:
            raise ValueError(f"r_min={r_min!r} is not a turn radius: give a finite length > 0 [m].")
        max_turn = _max_turn_for_r_min(grid, r)
    if max_turn is None:
        return d // 2
    try:
        limit = float(max_turn)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        limit = math.nan
    if isinstance(max_turn, bool) or not math.isfinite(limit) or not 0.0 <= limit <= 180.0:
        raise ValueError(
            f"max_turn={max_turn!r} is not a heading change: give degrees in [0, 180] "
            f"(this grid turns in steps of {360 // d}°), or None for no limit."
        )
    # A tolerance so that e.g. 3 * 60° = 180° passes a limit of 180 exactly.
    return min(d // 2, int(math.floor(limit / (360.0 / d) + 1e-9)))


# ---------------------------------------------------------------- path measurements
def heading_sequence(grid: Grid, cells: ArrayLike) -> NDArray[np.int64]:
    """Direction index of each move of ``cells``, shape ``(len(cells) - 1,)``.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid
    >>> heading_sequence(SquareGrid(3, 3), [0, 1, 5, 8]).tolist()   # east, north-east, north
    [0, 1, 2]
    """
    if not isinstance(grid, Grid):
        raise ValueError(f"grid={grid!r} is not a SquareGrid or HexGrid.")
    idx = np.asarray(cells, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= grid.n_cells):
        raise ValueError(f"cells has ids outside [0, {grid.n_cells}): {idx.tolist()[:10]}")
    if idx.size < 2:
        return np.zeros(0, dtype=np.int64)
    # Match each move's (d_row, d_col) against the offsets table of its row parity: no
    # (n_cells, D) neighbour table is built, which matters on 1000x1000 grids.
    r, c = np.divmod(idx, grid.cols)
    off = grid.offsets[r[:-1] % 2]  # (moves, D, 2)
    hit = (off[:, :, 0] == np.diff(r)[:, None]) & (off[:, :, 1] == np.diff(c)[:, None])
    ok = hit.any(axis=1)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise ValueError(
            f"cells {int(idx[k])} and {int(idx[k + 1])} (positions {k}, {k + 1}) are not adjacent: "
            "consecutive cells must be neighbours."
        )
    return np.argmax(hit, axis=1).astype(np.int64)


def _turn_steps(headings: NDArray[np.int64], d: int, initial_heading: int) -> NDArray[np.int64]:
    """Heading change at each vertex in direction steps (the initial one first if given)."""
    h = np.asarray(headings, dtype=np.int64)
    if initial_heading >= 0:
        h = np.concatenate([[initial_heading], h])
    dk = np.abs(np.diff(h)) % d
    return np.minimum(dk, d - dk)


def turn_angles(
    grid: Grid, cells: ArrayLike, initial_heading: int | None = None
) -> NDArray[np.float64]:
    """Heading change [deg] at each vertex of ``cells`` (and at the origin if ``initial_heading``)."""
    h0 = _check_initial_heading(grid, initial_heading)
    steps = _turn_steps(heading_sequence(grid, cells), grid.max_degree, h0)
    return steps * (360.0 / grid.max_degree)


def count_heading_changes(grid: Grid, cells: ArrayLike, initial_heading: int | None = None) -> int:
    """Number of vertices of ``cells`` where the heading changes (§9's proxy for manoeuvres).

    A change from ``initial_heading`` at the first move counts when it is given.
    """
    return int(np.count_nonzero(turn_angles(grid, cells, initial_heading)))


def turn_cost(
    grid: Grid, cells: ArrayLike, turn_penalty: float, initial_heading: int | None = None
) -> float:
    """Turn cost of ``cells``: ``turn_penalty * sum(theta) / 45°`` over its heading changes."""
    tp = _check_turn_penalty(turn_penalty)
    return float(tp * np.sum(turn_angles(grid, cells, initial_heading)) / 45.0)


# ------------------------------------------------------------------------- kernel
@numba.njit(cache=True)
def _heap_push(keys, items, size, key, item):
    if size == keys.shape[0]:
        nk = np.empty(2 * size, dtype=keys.dtype)
        ni = np.empty(2 * size, dtype=items.dtype)
        nk[:size] = keys
        ni[:size] = items
        keys, items = nk, ni
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= key:
            break
        keys[i] = keys[p]
        items[i] = items[p]
        i = p
    keys[i] = key
    items[i] = item
    return keys, items, size + 1


@numba.njit(cache=True)
def _heap_pop(keys, items, size):
    key, item = keys[0], items[0]
    size -= 1
    lk, li = keys[size], items[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= lk:
            break
        keys[i] = keys[child]
        items[i] = items[child]
        i = child
    if size > 0:
        keys[i] = lk
        items[i] = li
    return key, item, size


@numba.njit(cache=True)
def _heading_search(
    weights,  # (n_cells,) float64, weight of entering each cell, inf = impassable
    heuristic,  # (n_cells,) float64, consistent lower bound on the cost to the target
    offsets,  # (2, D, 2) int64, (d_row, d_col) by row parity and direction
    rows,
    cols,
    origin,
    target,
    initial_heading,  # direction index, or -1 for none
    max_steps,  # largest allowed heading change [direction steps]
    step_cost,  # turn cost of one direction step [link-weight units]
):
    """A* / Dijkstra on the implicit (cell, incoming heading) graph; returns (cells, cost, n_expanded)."""
    d = offsets.shape[1]
    n_states = rows * cols * d
    dist = np.full(n_states, np.inf)
    pred = np.full(n_states, -1, dtype=np.int32)
    closed = np.zeros(n_states, dtype=np.bool_)

    # Successor directions of a state with heading k: k + dk for |dk| <= max_steps, each
    # direction once (dk = -D/2 and +D/2 coincide when D is even).
    n_succ = 0
    dks = np.empty(d, dtype=np.int64)
    for dk in range(-max_steps, max_steps + 1):
        if 2 * max_steps == d and dk == -max_steps:
            continue
        dks[n_succ] = dk
        n_succ += 1

    keys = np.empty(4096, dtype=np.float64)
    items = np.empty(4096, dtype=np.int32)
    size = 0

    orow, ocol = origin // cols, origin % cols
    if initial_heading >= 0:
        s0 = origin * d + initial_heading
        dist[s0] = 0.0
        keys, items, size = _heap_push(keys, items, size, heuristic[origin], s0)
    else:
        # No heading before the first move: every first move is free of turn cost.
        for k in range(d):
            nr = orow + offsets[orow % 2, k, 0]
            nc = ocol + offsets[orow % 2, k, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            j = nr * cols + nc
            g = weights[j]
            h = heuristic[j]
            if g + h < np.inf and g < dist[j * d + k]:
                dist[j * d + k] = g
                keys, items, size = _heap_push(keys, items, size, g + h, j * d + k)

    found = -1
    n_expanded = 0
    while size > 0:
        _, s, size = _heap_pop(keys, items, size)
        if closed[s]:
            continue  # a stale heap entry (lazy deletion)
        closed[s] = True
        n_expanded += 1
        i = s // d
        if i == target:
            found = s
            break
        k = s - i * d
        g0 = dist[s]
        r, c = i // cols, i % cols
        par = r % 2
        for t in range(n_succ):
            dk = dks[t]
            k2 = (k + dk) % d
            nr = r + offsets[par, k2, 0]
            nc = c + offsets[par, k2, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            j = nr * cols + nc
            s2 = j * d + k2
            if closed[s2]:
                continue
            g = g0 + weights[j] + step_cost * abs(dk)
            if g < dist[s2]:
                h = heuristic[j]
                if g + h < np.inf:
                    dist[s2] = g
                    pred[s2] = s
                    keys, items, size = _heap_push(keys, items, size, g + h, s2)

    if found < 0:
        return np.zeros(0, dtype=np.int64), np.inf, n_expanded
    n = 1
    s = found
    while pred[s] >= 0:
        s = pred[s]
        n += 1
    first_cell = s // d
    extra = 1 if first_cell != origin else 0  # free first moves start at a neighbour of the origin
    cells = np.empty(n + extra, dtype=np.int64)
    s = found
    for p in range(n + extra - 1, extra - 1, -1):
        cells[p] = s // d
        s = pred[s]
    if extra:
        cells[0] = origin
    return cells, dist[found], n_expanded


# ----------------------------------------------------------------------- planner
@dataclass(frozen=True, eq=False)
class HeadingPlan:
    """A heading-aware plan: the :class:`Path` and what its turns cost.

    Attributes
    ----------
    path : Path
        Its ``cost`` is the link-weight sum (Eq. 6/7) only, as for every planner.
    turn_cost : float
        ``turn_penalty * sum(theta) / 45°`` over its heading changes [link-weight units].
    n_turns : int
        Number of heading changes (the first move counts only with ``initial_heading``).
    max_turn : float or None
        The hard limit that was applied [deg] (None: no limit).
    n_expanded : int
        States the search closed (a measure of its work).
    """

    path: Path
    turn_cost: float
    n_turns: int
    max_turn: float | None
    n_expanded: int

    @property
    def total_cost(self) -> float:
        """The objective the planner minimised: ``path.cost + turn_cost``."""
        return self.path.cost + self.turn_cost

    @property
    def is_simple(self) -> bool:
        """Whether no cell is entered twice (a path in the sense of §2/§4)."""
        return len(np.unique(self.path.cells)) == len(self.path.cells)


def _cut_loops(
    cells: NDArray[np.int64], grid: Grid, initial_heading: int, max_steps: int
) -> NDArray[np.int64]:
    """Cut every loop ``i ... i`` of a walk whose shortcut keeps the turn at ``i`` within the limit.

    Never raises the cost (see the module docstring), so an optimal walk stays optimal.
    """
    d = grid.max_degree
    walk = [int(x) for x in cells]
    changed = True
    while changed:
        changed = False
        headings = heading_sequence(grid, walk)  # headings[p] is the move walk[p] -> walk[p + 1]
        last = {cell: p for p, cell in enumerate(walk)}
        for p, cell in enumerate(walk):
            q = last[cell]
            if q == p:
                continue
            h_in = int(headings[p - 1]) if p > 0 else initial_heading
            if h_in >= 0 and q + 1 < len(walk):
                dk = abs(int(headings[q]) - h_in) % d
                if min(dk, d - dk) > max_steps:
                    continue  # this loop is how the walk turns around within the limit
            walk = walk[: p + 1] + walk[q + 1 :]
            changed = True
            break
    return np.asarray(walk, dtype=np.int64)


def _heuristic(weights: NDArray[np.float64], grid: Grid, target: int) -> NDArray[np.float64]:
    """Consistent A* heuristic: the plain minimum cost from each cell to the target (Eq. 8).

    A lower bound on the heading-aware cost-to-go, since turn costs are >= 0 and a turn limit
    only removes walks; ``inf`` marks cells from which the target is unreachable.
    """
    return np.ascontiguousarray(cost_to_go(grid, weights, target).distance, dtype=np.float64)


def plan_heading(
    risk: RiskMap,
    origin: object,
    target: object,
    c: float = 0.0,
    turn_penalty: float = 0.0,
    max_turn: float | None = None,
    initial_heading: int | None = None,
    r_min: float | None = None,
) -> HeadingPlan:
    """Minimum of risk + turn cost from ``origin`` to ``target`` (paper §9, issue 7).

    Parameters
    ----------
    risk : RiskMap
    origin, target : (row, col) or int
        0-based cell coordinates or flat ids; they must differ (§4).
    c : float
        Per-move constant of Eq. 7 (>= 0).
    turn_penalty : float
        Cost of a 45° heading change [link-weight units]; a change of ``theta`` costs
        ``turn_penalty * theta / 45°``.
    max_turn : float, optional
        Hard limit on the heading change at a cell [deg], in [0, 180]; see :func:`turn_limit_steps`.
        With ``initial_heading`` it applies to the first move too.
    initial_heading : int, optional
        Direction index the UAV flies before the first move; the first move then pays for
        (and is limited in) its heading change.
    r_min : float, optional
        Minimum turn radius [m]; derives ``max_turn`` by the refinement's condition (§6.2).

    Returns
    -------
    HeadingPlan
        ``plan.path`` is a :class:`Path` whose ``cost`` excludes the turn cost.

    Raises
    ------
    NoPathError
        When no heading-feasible walk reaches the target; the message says what to change.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 3, connectivity=4), 0.0)
    >>> plan = plan_heading(risk, (0, 0), (2, 2), c=1.0, turn_penalty=0.5)
    >>> plan.path.cost, plan.n_turns, plan.turn_cost    # 4 moves, one 90° turn
    (4.0, 1, 1.0)
    """
    if not isinstance(risk, RiskMap):
        raise ValueError(
            f"risk={risk!r} is not a RiskMap: build one with RiskMap(...) or RiskMap.from_kill_probability."
        )
    grid = risk.grid
    o = grid.cell_of("origin", origin)
    t = grid.cell_of("target", target)
    if o == t:
        raise ValueError(f"origin and target are the same cell {o}: a mission needs T != O (§4).")
    c = check_c(c)
    tp = _check_turn_penalty(turn_penalty)
    h0 = _check_initial_heading(grid, initial_heading)
    m = turn_limit_steps(grid, max_turn, r_min)
    d = grid.max_degree
    if grid.n_cells * d > _MAX_STATES:
        raise ValueError(
            f"a {grid.rows}x{grid.cols} grid has {grid.n_cells * d} (cell, heading) states, more "
            f"than {_MAX_STATES}: plan on a coarser grid."
        )
    w = link_weights(risk, c)
    h = _heuristic(w, grid, t)
    step_cost = tp * (360.0 / d) / 45.0  # [link-weight units per direction step]
    offsets = np.ascontiguousarray(grid.offsets, dtype=np.int64)
    cells, _, n_expanded = _heading_search(
        w, h, offsets, grid.rows, grid.cols, o, t, h0, m, step_cost
    )
    limit_deg = None if m == d // 2 else m * 360.0 / d
    if cells.size == 0:
        _raise_no_path(w, grid, o, t, offsets, m)
    cells = _cut_loops(cells, grid, h0, m)
    path = path_from_cells(risk, cells, c)
    return HeadingPlan(
        path=path,
        turn_cost=turn_cost(grid, cells, tp, initial_heading),
        n_turns=count_heading_changes(grid, cells, initial_heading),
        max_turn=limit_deg,
        n_expanded=int(n_expanded),
    )


def _raise_no_path(w, grid: Grid, o: int, t: int, offsets, m: int) -> None:
    d = grid.max_degree
    if m < d // 2:
        free, _, _ = _heading_search(
            w, np.zeros(grid.n_cells), offsets, grid.rows, grid.cols, o, t, -1, d // 2, 0.0
        )
        if free.size:
            raise NoPathError(
                f"no path from cell {o} to cell {t} keeps every heading change within "
                f"{m * 360 // d}°, though an unlimited one exists: raise max_turn, lower r_min, "
                "or drop initial_heading."
            )
    raise NoPathError(
        f"no path from cell {o} to cell {t}: every route crosses a cell with P(S) = 1 "
        "(impassable) or leaves the grid. Move the origin or target, or lower those P(S)."
    )


def plan_heading_path(
    risk: RiskMap,
    origin: object,
    target: object,
    c: float = 0.0,
    turn_penalty: float = 0.0,
    max_turn: float | None = None,
    initial_heading: int | None = None,
    r_min: float | None = None,
) -> Path:
    """:func:`plan_heading`, returning only the :class:`Path` (what ``planners.plan_path`` returns).

    ``Path.cost`` is the link-weight sum without turn costs; use :func:`turn_cost` /
    :func:`count_heading_changes` on its cells, or :func:`plan_heading`, for the turns.
    """
    return plan_heading(
        risk, origin, target, c, turn_penalty, max_turn, initial_heading, r_min
    ).path
