"""Which turns a UAV of minimum turn radius ``r_min`` can fly on a grid (paper §6.2, Eq. 9-10).

The refinement (:mod:`planners.refine`) replaces the corner at a cell centre by the arc of
radius ``r_min`` tangent to both legs; the arc must fit inside the vertex's cell, which
needs ``r_min tan(phi / 2) <= b`` for the deflection ``phi`` and the budget ``b`` of the legs
(half of a centre-to-centre move; see the module docstring of :mod:`planners.refine` for the
derivation and the table of values per grid kind). This module turns that condition into
tables over the grid's move directions, for the refinement and for turn-limited
(heading-aware) planning (:mod:`planners.heading`):

* :func:`allowed_turns` -- per pair of directions ``(k_in, k_out)``, can the turn be smoothed;
* :func:`max_r_min` -- the largest ``r_min`` for which every turn of up to ``max_turn``
  direction steps can be smoothed (Eq. 10 per grid kind);
* :func:`max_turn_for_r_min` -- its inverse, the hard turn limit of a given ``r_min``.

Turns are counted in direction steps of ``360° / D`` (``D = grid.max_degree``): 45° on
square-8, 90° on square-4, 60° on hex.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_real, is_int

__all__ = [
    "COLLINEAR",
    "SLACK",
    "allowed_turns",
    "check_grid",
    "check_length",
    "check_max_turn",
    "default_max_turn",
    "max_r_min",
    "max_turn_for_r_min",
]

#: A turn smaller than this is treated as straight (no arc) [rad].
COLLINEAR = 1e-9
#: Relative slack on the budget test, so ``r_min == max_r_min(grid)`` passes despite rounding.
SLACK = 1e-9


# --------------------------------------------------------------------------- validation
def check_grid(grid: object) -> Grid:
    """``grid`` if it is a :class:`~uavthreat_env.grid.Grid`, else a ValueError naming it."""
    if not isinstance(grid, Grid):
        raise ValueError(f"grid={grid!r} is not a Grid: pass a SquareGrid or HexGrid.")
    return grid


def check_length(name: str, value: object) -> float:
    """``value`` as a finite length in metres > 0 (bool, str, NaN, inf and <= 0 refused)."""
    hint = "give a finite length in metres > 0"
    x = check_real(name, value, lo=0.0, hint=hint)
    if x <= 0.0:
        raise ValueError(f"{name}={value!r} is not > 0: {hint}.")
    return x


def default_max_turn(grid: Grid) -> int:
    """Every turn but the reversal [direction steps]: ``D / 2 - 1``."""
    return grid.max_degree // 2 - 1


def check_max_turn(grid: Grid, max_turn: object) -> int:
    """``max_turn`` as an int in ``1 .. D/2 - 1`` direction steps; None gives every turn."""
    top = default_max_turn(grid)
    if max_turn is None:
        return top
    if not is_int(max_turn):
        raise ValueError(f"max_turn={max_turn!r} is not an int number of direction steps.")
    if not 1 <= int(max_turn) <= top:  # type: ignore[call-overload]
        raise ValueError(
            f"max_turn={int(max_turn)} is outside 1..{top}: on this grid a turn is 1 to {top} "  # type: ignore[call-overload]
            f"direction steps of {360 / grid.max_degree:g}° (a reversal revisits a cell)."
        )
    return int(max_turn)  # type: ignore[call-overload]


# --------------------------------------------------------------------------- turn limits
def _turn_limits(grid: Grid) -> NDArray[np.float64]:
    """``(D, D)`` largest r_min [m] for turning from move ``k_in`` to ``k_out`` at a centre.

    ``inf`` for going straight, ``0`` for a reversal (it would revisit a cell).
    """
    ang = grid.direction_angles
    half = grid.step_lengths / 2.0  # budget a centre-to-centre move gives each end [m]
    phi = np.abs(np.angle(np.exp(1j * (ang[None, :] - ang[:, None]))))  # deflection [rad]
    budget = np.minimum(half[:, None], half[None, :])
    with np.errstate(divide="ignore"):
        limit = budget / np.tan(phi / 2.0)  # Eq. 9: d = r tan(phi / 2) <= budget
    limit[phi < COLLINEAR] = np.inf
    limit[phi > np.pi - COLLINEAR] = 0.0
    return limit


def allowed_turns(grid: Grid, r_min: float) -> NDArray[np.bool_]:
    """``(D, D)`` table: can the turn from direction ``k_in`` to ``k_out`` be smoothed?

    Entry ``[k_in, k_out]`` is true when a vertex at a cell centre, entered by a move in
    direction ``k_in`` and left by a move in ``k_out`` (both between centres), can carry the
    arc of radius ``r_min`` inside its cell (the condition of :mod:`planners.refine`). Finer
    than :func:`max_turn_for_r_min` on square-8 grids, where a 90° turn between two diagonal
    moves allows a larger radius than one between two edge moves.
    """
    grid = check_grid(grid)
    r = check_length("r_min", r_min)
    return r <= _turn_limits(grid) * (1.0 + SLACK)


def max_r_min(grid: Grid, max_turn: int | None = None) -> float:
    """Largest ``r_min`` [m] for which every turn of up to ``max_turn`` steps can be smoothed.

    A turn of ``k`` direction steps (``k * 360° / D``) between moves of half-lengths ``h_in``
    and ``h_out`` needs ``r_min <= min(h_in, h_out) / tan(k * 180° / D)`` (Eq. 9-10 as
    re-derived in :mod:`planners.refine`). ``max_turn`` defaults to every turn the grid allows
    (all but the reversal): square-4 ``s / 2``, square-8 ``(sqrt 2 - 1) s / 2`` (the 135°
    turn), hex ``s / (2 sqrt 3)`` (the 120° turn), with ``s = grid.cell_size``.

    >>> from uavthreat_env.grid import HexGrid
    >>> round(max_r_min(HexGrid(2, 2)), 4), round(max_r_min(HexGrid(2, 2), max_turn=1), 4)
    (0.2887, 0.866)
    """
    grid = check_grid(grid)
    k_max = check_max_turn(grid, max_turn)
    limit = _turn_limits(grid)
    d = grid.max_degree
    k_in, k_out = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    steps = np.minimum((k_out - k_in) % d, (k_in - k_out) % d)
    return float(np.min(limit[(steps >= 1) & (steps <= k_max)]))


def max_turn_for_r_min(grid: Grid, r_min: float) -> int:
    """Largest turn, in direction steps, such that every turn up to it can be smoothed.

    Returns ``k`` in ``0 .. D/2 - 1``: every heading change of at most ``k * 360° / D`` between
    two centre-to-centre moves can carry the arc of radius ``r_min`` inside its cell. ``0``
    means only straight moves are flyable. The heading-aware planner uses it as its hard
    turn limit; :func:`allowed_turns` gives the per-pair table.

    >>> from uavthreat_env.grid import SquareGrid
    >>> [max_turn_for_r_min(SquareGrid(2, 2), r) for r in (0.2, 0.5, 1.0, 1.3)]
    [3, 2, 1, 0]
    """
    grid = check_grid(grid)
    r = check_length("r_min", r_min)
    for k in range(default_max_turn(grid), 0, -1):
        if r <= max_r_min(grid, k) * (1.0 + SLACK):
            return k
    return 0
