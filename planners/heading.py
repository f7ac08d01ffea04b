"""Heading-aware minimum-risk planning on the (cell, heading) state graph (paper §9).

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
A hard limit ``max_turn`` forbids heading changes of more than ``max_turn`` direction steps
(of ``360° / D``: 45° on square-8, 90° on square-4, 60° on hex, the unit of
:mod:`planners.turns`) at any cell. When ``r_min`` [m] is given instead, the allowed turns
are those the refinement can smooth with arcs of radius ``r_min`` inside the vertex cell
(§6.2, Eq. 9-10; :func:`planners.turns.allowed_turns`, per pair of directions), so the
refined curve of a plan keeps the refinement's condition.

What is returned: the minimum-cost *walk* of the state graph, with its loops cut wherever
that keeps it feasible. Without a turn limit the result is always a simple path (no repeated
cell, the paper's definition of a path, §2 and §4) and optimal among all simple paths:
cutting a loop ``... a, i, ..., i, b ...`` to ``... a, i, b ...`` removes non-negative
weights, and the single turn at ``i`` is never larger than the sum of the turns it replaces
(angles between headings obey the triangle inequality). With a turn limit, an optimal walk
may have to fly a loop to turn around (as a fixed-wing UAV does). The result is then still
optimal among all heading-feasible walks, hence never worse than the best simple path; it
repeats a cell only when no simple path is as cheap (or, in an exact tie, by the order of
the search). ``Path.cost`` and ``Path.survival`` (Eq. 3) count a cell entered twice twice,
as independent entries.

The kernel is Dijkstra's algorithm (binary heap) on the implicit state graph, made an A*
search by a consistent heuristic: the plain cost-to-go of the cell (Bellman-Ford labels; the
risk still to be entered can be no less) plus a bound on the turns still needed (the
heading must swing to the bearing of the target). Without the turn bound, zero-risk plateaus
(``c = 0``) would leave the search uninformed over most of the map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.kinematics import check_initial_heading, move_directions
from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_cell_ids, is_int

from .bellman_ford import cost_to_go
from .checks import check_endpoints, check_risk, check_turn_penalty
from .kernels import heap_pop, heap_push
from .path import NoPathError, Path, path_from_cells
from .turns import allowed_turns, check_grid, check_length
from .weights import check_c, link_weights

__all__ = [
    "HeadingPlan",
    "plan_heading",
    "heading_sequence",
    "count_heading_changes",
    "turn_angles",
    "turn_cost",
    "allowed_turn_table",
    "turn_steps_table",
]

_MAX_STATES = 2**31 - 1  # state ids and predecessors are int32 in the kernel


# ----------------------------------------------------------------------- validation
def _check_heading(grid: Grid, initial_heading: object) -> int:
    """Direction index in ``[0, D)``, or ``-1`` for None (no heading before the first move).

    Unlike the simulator, where None means "toward the target", here None leaves the first
    move free; a given heading is checked by :func:`uavthreat_env.kinematics.check_initial_heading`.
    """
    if initial_heading is None:
        return -1
    return check_initial_heading(grid, initial_heading, 0, 1)


def _turns_for_r_min(grid: Grid, r_min: float) -> NDArray[np.bool_]:
    """``(D, D)`` table of the turns ``k_in -> k_out`` flyable with turn radius ``r_min`` [m].

    The derivation belongs to the turn geometry of the refinement (§6.2, Eq. 9-10,
    :mod:`planners.turns`). The per-pair table is finer than
    :func:`planners.turns.max_turn_for_r_min`: on square-8 a 90° turn between two diagonal
    moves admits a larger radius than one between two edge moves.
    """
    return np.asarray(allowed_turns(grid, r_min), dtype=np.bool_)


def turn_steps_table(grid: Grid) -> NDArray[np.int64]:
    """``(D, D)`` heading change from direction ``k_in`` to ``k_out`` [direction steps]."""
    k = np.arange(grid.max_degree)
    dk = np.abs(k[:, None] - k[None, :])
    return np.minimum(dk, grid.max_degree - dk)


def allowed_turn_table(
    grid: Grid, max_turn: object = None, r_min: object = None
) -> NDArray[np.bool_]:
    """``(D, D)`` table: may a UAV arriving in direction ``k_in`` leave in direction ``k_out``?

    Parameters
    ----------
    grid : Grid
    max_turn : int, optional
        Largest heading change at a cell, in direction steps of ``360° / D`` (1 = 45° on
        square-8, 90° on square-4, 60° on hex), an int in ``[0, D // 2]``; ``D // 2`` allows
        reversals, i.e. no limit. None: no limit.
    r_min : float, optional
        Minimum turn radius [m]: allow the turns the refinement can smooth (§6.2). Give
        ``max_turn`` or ``r_min``, not both.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid
    >>> allowed_turn_table(SquareGrid(2, 2), max_turn=1)[0].astype(int).tolist()  # from east
    [1, 1, 0, 0, 0, 0, 0, 1]
    """
    d = grid.max_degree
    if max_turn is not None and r_min is not None:
        raise ValueError(
            f"max_turn={max_turn!r} and r_min={r_min!r} were both given: give one of them "
            "(r_min derives the allowed turns by the refinement's condition of §6.2)."
        )
    if r_min is not None:
        return _turns_for_r_min(grid, check_length("r_min", r_min))
    if max_turn is None:
        return np.ones((d, d), dtype=np.bool_)
    if not is_int(max_turn) or not 0 <= int(max_turn) <= d // 2:  # type: ignore[call-overload]
        raise ValueError(
            f"max_turn={max_turn!r} is not a number of direction steps: give an int in "
            f"[0, {d // 2}] (one step is {360 // d}° on this grid; e.g. 1 allows {360 // d}° "
            "turns), or None for no limit."
        )
    return turn_steps_table(grid) <= int(max_turn)


# ---------------------------------------------------------------- path measurements
def heading_sequence(grid: Grid, cells: ArrayLike) -> NDArray[np.int64]:
    """Direction index of each move of ``cells``, shape ``(len(cells) - 1,)``.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid
    >>> heading_sequence(SquareGrid(3, 3), [0, 1, 5, 8]).tolist()   # east, north-east, north
    [0, 1, 2]
    """
    grid = check_grid(grid)
    idx = check_cell_ids("cells", cells, grid.n_cells, ndim=None).reshape(-1)
    if idx.size < 2:
        return np.zeros(0, dtype=np.int64)

    def not_adjacent(k: int) -> ValueError:
        return ValueError(
            f"cells {int(idx[k])} and {int(idx[k + 1])} (positions {k}, {k + 1}) are not adjacent: "
            "consecutive cells must be neighbours."
        )

    return move_directions(grid, idx, not_adjacent=not_adjacent)


def _turn_steps(grid: Grid, headings: NDArray[np.int64], initial_heading: int) -> NDArray[np.int64]:
    """Heading change at each vertex in direction steps (the initial one first if given)."""
    h = np.asarray(headings, dtype=np.int64)
    if initial_heading >= 0:
        h = np.concatenate([[initial_heading], h])
    return turn_steps_table(grid)[h[:-1], h[1:]]


def turn_angles(
    grid: Grid, cells: ArrayLike, initial_heading: int | None = None
) -> NDArray[np.float64]:
    """Heading change [deg] at each vertex of ``cells`` (and at the origin if ``initial_heading``)."""
    h0 = _check_heading(grid, initial_heading)
    steps = _turn_steps(grid, heading_sequence(grid, cells), h0)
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
    tp = check_turn_penalty(turn_penalty)
    return float(tp * np.sum(turn_angles(grid, cells, initial_heading)) / 45.0)


# ------------------------------------------------------------------------- kernel
@numba.njit(cache=True)
def _turn_bound_steps(r, c, k, t_row, t_col, d, hex_layout):
    """Lower bound on the heading change still needed from state (cell (r, c), heading k).

    Any walk from there to the target moves by a positive combination of the headings it
    uses; for that combination to point at the target, the headings it turns through must
    reach the bearing of the target, ``delta`` away from ``k``. Its turns thus add up to at
    least ``ceil(delta / step)`` direction steps. The bound is consistent: a straight move
    never decreases ``delta``, and a turn of ``s`` steps lowers it by at most ``s``.
    """
    if r == t_row and c == t_col:
        return 0
    # Centre offsets in units of the cell spacing (only the bearing matters).
    if hex_layout:
        dx = (t_col + 0.5 * (t_row % 2)) - (c + 0.5 * (r % 2))
        dy = (t_row - r) * 0.8660254037844386  # sqrt(3) / 2
    else:
        dx = float(t_col - c)
        dy = float(t_row - r)
    step = 2.0 * np.pi / d
    delta = abs(np.arctan2(dy, dx) - k * step) % (2.0 * np.pi)
    delta = min(delta, 2.0 * np.pi - delta)
    # The tolerance keeps exact alignments (delta a multiple of the step) from rounding up.
    return int(np.ceil(delta / step - 1e-9))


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
    allowed,  # (D, D) bool, allowed[k_in, k_out]: the turn limit
    turn_costs,  # (D, D) float64, turn cost of k_in -> k_out [link-weight units]
    turn_bound_cost,  # cost of one direction step in the A* turn bound (0: no bound)
    hex_layout,  # bool: centres of odd rows shifted by half a cell (HexGrid)
):
    """A* on the implicit (cell, incoming heading) graph; returns (cells, cost, n_expanded).

    The A* key of a state is ``g + heuristic[cell] + turn_bound_cost * turn bound``: both
    parts are consistent lower bounds (risk still to enter, turns still to make), and so is
    their sum, so a state is final when it is popped and the first target state popped is
    optimal.
    """
    d = offsets.shape[1]
    t_row, t_col = target // cols, target % cols
    n_states = rows * cols * d
    dist = np.full(n_states, np.inf)
    pred = np.full(n_states, -1, dtype=np.int32)
    closed = np.zeros(n_states, dtype=np.bool_)

    # Successor directions of each heading as short lists, so the inner loop visits only the
    # allowed turns.
    n_succ = np.zeros(d, dtype=np.int64)
    succ_dir = np.empty((d, d), dtype=np.int64)
    for k in range(d):
        for k2 in range(d):
            if allowed[k, k2]:
                succ_dir[k, n_succ[k]] = k2
                n_succ[k] += 1

    # The indexed heap shared with Dijkstra and Bellman-Ford (planners.kernels): decrease-key
    # in place, so no stale entries.
    hkey = np.empty(n_states, dtype=np.float64)
    hnode = np.empty(n_states, dtype=np.int32)
    hpos = np.full(n_states, -1, dtype=np.int32)
    size = 0

    orow, ocol = origin // cols, origin % cols
    if initial_heading >= 0:
        s0 = origin * d + initial_heading
        dist[s0] = 0.0
        h = heuristic[origin] + turn_bound_cost * _turn_bound_steps(
            orow, ocol, initial_heading, t_row, t_col, d, hex_layout
        )
        size = heap_push(hkey, hnode, hpos, size, s0, h)
    else:
        # No heading before the first move: every first move is free of turn cost.
        for k in range(d):
            nr = orow + offsets[orow % 2, k, 0]
            nc = ocol + offsets[orow % 2, k, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            j = nr * cols + nc
            g = weights[j]
            h = heuristic[j] + turn_bound_cost * _turn_bound_steps(
                nr, nc, k, t_row, t_col, d, hex_layout
            )
            if g + h < np.inf and g < dist[j * d + k]:
                dist[j * d + k] = g
                size = heap_push(hkey, hnode, hpos, size, j * d + k, g + h)

    found = -1
    n_expanded = 0
    while size > 0:
        s, size = heap_pop(hkey, hnode, hpos, size)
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
        for t in range(n_succ[k]):
            k2 = succ_dir[k, t]
            nr = r + offsets[par, k2, 0]
            nc = c + offsets[par, k2, 1]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            j = nr * cols + nc
            s2 = j * d + k2
            if closed[s2]:
                continue
            g = g0 + weights[j] + turn_costs[k, k2]
            if g < dist[s2]:
                h = heuristic[j] + turn_bound_cost * _turn_bound_steps(
                    nr, nc, k2, t_row, t_col, d, hex_layout
                )
                if g + h < np.inf:
                    dist[s2] = g
                    pred[s2] = s
                    size = heap_push(hkey, hnode, hpos, size, s2, g + h)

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
    allowed_turns : ndarray of bool, shape ``(D, D)``
        The turn limit that was applied: ``allowed_turns[k_in, k_out]``.
    n_expanded : int
        States the search closed (a measure of its work).
    """

    path: Path
    turn_cost: float
    n_turns: int
    allowed_turns: NDArray[np.bool_]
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
    cells: NDArray[np.int64], grid: Grid, initial_heading: int, allowed: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """Cut every loop ``i ... i`` of a walk whose shortcut keeps the turn at ``i`` allowed.

    Never raises the cost (see the module docstring), so an optimal walk stays optimal.
    """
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
            if h_in >= 0 and q + 1 < len(walk) and not allowed[h_in, int(headings[q])]:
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


# The public signature with a numpy docstring: alike in shape to plan_path's (which passes
# these keywords on, and keeps its own as its contract) and the evaluators' only.
def plan_heading(
    risk: RiskMap,
    origin: object,
    target: object,
    c: float = 0.0,
    turn_penalty: float = 0.0,
    max_turn: int | None = None,
    initial_heading: int | None = None,
    r_min: float | None = None,
) -> HeadingPlan:
    """Minimum of risk + turn cost from ``origin`` to ``target`` (paper §9).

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
    max_turn : int, optional
        Hard limit on the heading change at a cell, in direction steps of ``360° / D`` (an int
        in ``[0, D // 2]``, as in :mod:`planners.turns`); see :func:`allowed_turn_table`.
        With ``initial_heading`` it applies to the first move too.
    initial_heading : int, optional
        Direction index the UAV flies before the first move; the first move then pays for
        (and is limited in) its heading change.
    r_min : float, optional
        Minimum turn radius [m]: allow only the turns the refinement can smooth with arcs of
        this radius inside their cells (§6.2). Give ``max_turn`` or ``r_min``, not both.

    Returns
    -------
    HeadingPlan
        ``plan.path`` is a :class:`Path` whose ``cost`` excludes the turn cost. A walk that
        turns around may enter a cell twice: the search weighs each entry (the independent
        model's risk, a bound on the risk of latent maps from above), and ``path.survival``
        is the exact one of :meth:`RiskMap.survival`.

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
    risk = check_risk(risk)
    grid = risk.grid
    # an impassable target is reported by the search ("impassable"), as any cut-off target
    o, t = check_endpoints(risk, origin, target, passable_target=False)
    c = check_c(c)
    tp = check_turn_penalty(turn_penalty)
    h0 = _check_heading(grid, initial_heading)
    allowed = allowed_turn_table(grid, max_turn, r_min)
    d = grid.max_degree
    if grid.n_cells * d > _MAX_STATES:
        raise ValueError(
            f"a {grid.rows}x{grid.cols} grid has {grid.n_cells * d} (cell, heading) states, more "
            f"than {_MAX_STATES}: plan on a coarser grid."
        )
    w = link_weights(risk, c)
    h = _heuristic(w, grid, t)
    turn_costs = tp * turn_steps_table(grid) * (360.0 / d) / 45.0  # [link-weight units]
    offsets = np.ascontiguousarray(grid.offsets, dtype=np.int64)
    step_cost = tp * (360.0 / d) / 45.0  # [link-weight units per direction step]
    hex_layout = grid.kind == "hex"
    cells, _, n_expanded = _heading_search(
        w, h, offsets, grid.rows, grid.cols, o, t, h0, allowed, turn_costs, step_cost, hex_layout
    )
    if cells.size == 0:
        _raise_no_path(w, grid, o, t, offsets, allowed)
    cells = _cut_loops(cells, grid, h0, allowed)
    path = path_from_cells(risk, cells, c)
    allowed.setflags(write=False)
    return HeadingPlan(
        path=path,
        turn_cost=turn_cost(grid, cells, tp, initial_heading),
        n_turns=count_heading_changes(grid, cells, initial_heading),
        allowed_turns=allowed,
        n_expanded=int(n_expanded),
    )


def _raise_no_path(w, grid: Grid, o: int, t: int, offsets, allowed: NDArray[np.bool_]) -> None:
    d = grid.max_degree
    if not allowed.all():
        free, _, _ = _heading_search(
            w,
            np.zeros(grid.n_cells),
            offsets,
            grid.rows,
            grid.cols,
            o,
            t,
            -1,
            np.ones((d, d), dtype=np.bool_),
            np.zeros((d, d)),
            0.0,
            grid.kind == "hex",
        )
        if free.size:
            raise NoPathError(
                f"no path from cell {o} to cell {t} keeps every heading change within the turn "
                "limit, though an unlimited one exists: raise max_turn, lower r_min, or drop "
                "initial_heading."
            )
    raise NoPathError(
        f"no path from cell {o} to cell {t}: every route crosses a cell with P(S) = 1 "
        "(impassable) or leaves the grid. Move the origin or target, or lower those P(S)."
    )
