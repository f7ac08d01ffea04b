"""UAV kinematics on a cell grid: headings, turn-limited relative actions, paths to action tables.

Directions are the neighbour slots of the grid (``grid.neighbors[cell, k]``); direction ``k`` has
heading ``k * 360 / D`` degrees counter-clockwise from east (``D = grid.max_degree``).
Under ``"free"`` kinematics action ``k`` moves in direction ``k``; under ``"turn-limited"`` the
actions are :data:`TURN_ACTIONS`, relative to the current heading (a fixed-wing UAV turns by at
most one direction step per move). The simulator (``uavthreat_env.sim``) and the heading-aware
planner (``planners.heading``) both use these helpers.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import SimError
from .grid import Grid
from .validation import check_cell_ids, is_int

__all__ = [
    "KINEMATICS",
    "TURN_ACTIONS",
    "check_initial_heading",
    "check_kinematics",
    "heading_toward",
    "move_directions",
    "paths_to_actions",
    "relative_actions",
]

KINEMATICS = ("free", "turn-limited")
#: The relative actions of turn-limited kinematics, by index: a turn of +1 direction step
#: (counter-clockwise, as directions are numbered), none, -1 step.
TURN_ACTIONS = ("left", "straight", "right")


def check_kinematics(kinematics: object) -> str:
    """Validate ``kinematics`` (one of :data:`KINEMATICS`)."""
    if not isinstance(kinematics, str) or kinematics not in KINEMATICS:  # an array: no ==-test
        raise SimError(
            f"kinematics={kinematics!r} is unknown: use 'free' (any neighbour, hovering allowed) or "
            "'turn-limited' (left / straight / right relative to the heading, no hovering)."
        )
    return str(kinematics)


def heading_toward(grid: Grid, origin: int, target: int) -> int:
    """The direction index nearest the bearing from the centre of ``origin`` to that of ``target``.

    The default initial heading of turn-limited UAVs: they enter the region flying toward the
    target. Ties go to the lower index.
    """
    o, t = grid.check_cell("origin", origin), grid.check_cell("target", target)
    dx, dy = (grid.center_of([t]) - grid.center_of([o]))[0]
    bearing = math.atan2(dy, dx)
    gap = np.abs(np.angle(np.exp(1j * (grid.direction_angles - bearing))))
    return int(np.argmin(np.round(gap, 9)))


def check_initial_heading(grid: Grid, initial_heading: object, origin: int, target: int) -> int:
    """A direction index in ``[0, D)``; None gives :func:`heading_toward` the target."""
    if initial_heading is None:
        return heading_toward(grid, origin, target)
    d = grid.max_degree
    if not is_int(initial_heading) or not 0 <= int(initial_heading) < d:  # type: ignore[call-overload]
        raise SimError(
            f"initial_heading={initial_heading!r} is not a direction index: give an int k in [0, {d}) "
            f"(heading k*{360 // d}° counter-clockwise from east) or None (toward the target)."
        )
    return int(initial_heading)


def move_directions(
    grid: Grid,
    cells: NDArray[np.int64],
    name: str = "cells",
    not_adjacent: Callable[[int], Exception] | None = None,
) -> NDArray[np.int64]:
    """Direction index of each move of a walk of flat ids ``cells`` (validated ids), ``(len - 1,)``.

    Computed from the grid's row/column offsets (:attr:`Grid.offsets`), not from the (n, D)
    :attr:`Grid.neighbors` table, which a path of a large map would otherwise build
    (256 MB on a 2000 x 2000 square grid). Moves between cells that are not adjacent raise
    :class:`SimError` naming ``name``, the step and the cells, or ``not_adjacent(step)``.
    """
    r, c = np.divmod(cells, grid.cols)
    dr, dc = np.diff(r), np.diff(c)
    off = np.asarray(grid.offsets)[r[:-1] % 2]  # (s, D, 2) by the row parity of each start
    hit = (off[..., 0] == dr[:, None]) & (off[..., 1] == dc[:, None])
    ok = hit.any(axis=1)
    if not ok.all():
        s = int(np.flatnonzero(~ok)[0])
        if not_adjacent is not None:
            raise not_adjacent(s)
        raise SimError(
            f"{name} moves from cell {int(cells[s])} to {int(cells[s + 1])} at step {s}, which are "
            "not adjacent: give a path of adjacent cells."
        )
    return hit.argmax(axis=1).astype(np.int64)


def _path_cells(grid: Grid, paths: object) -> list[NDArray[np.int64]]:
    """``paths`` as a non-empty list of non-empty int64 walks of valid flat ids (SimError)."""
    if isinstance(paths, np.ndarray) and paths.ndim == 2:  # one row per UAV
        paths = list(paths)
    if not isinstance(paths, (list, tuple)):
        raise SimError(
            f"paths={paths!r} is not a list of paths: give one sequence of flat cell ids per UAV."
        )
    if len(paths) == 0:
        raise SimError("paths is empty: give one sequence of cells per UAV.")
    out = []
    for u, p in enumerate(paths):
        c = check_cell_ids(
            f"paths[{u}]", getattr(p, "cells", p), grid.n_cells, ndim=None, error=SimError
        ).reshape(-1)
        if c.size == 0:
            raise SimError(f"paths[{u}] is empty: give the cells of the path, origin first.")
        out.append(c)
    return out


def relative_actions(grid: Grid, cells: ArrayLike, initial_heading: int) -> NDArray[np.int64]:
    """The turn-limited actions (:data:`TURN_ACTIONS`) that fly ``cells`` from ``initial_heading``.

    ``cells`` is a walk of adjacent cells starting where the UAV is; ``initial_heading`` the
    direction index it flies now. Action ``a`` of a move in direction ``k`` after heading ``h``
    is ``h + 1 - k`` (mod D): 0 = left, 1 = straight, 2 = right. A heading change of more than
    one direction step (what ``planners.plan_heading(..., max_turn=1, initial_heading=h)``
    never returns) raises :class:`SimError`.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid
    >>> g = SquareGrid(3, 3)
    >>> relative_actions(g, [0, 1, 5, 8], initial_heading=0).tolist()  # E, NE, N from east
    [1, 0, 0]
    """
    idx = check_cell_ids("cells", cells, grid.n_cells, ndim=None, error=SimError).reshape(-1)
    d = grid.max_degree
    if initial_heading is None:
        raise SimError("initial_heading=None: give the direction index the UAV flies now.")
    h = check_initial_heading(grid, initial_heading, 0, 1)
    out = np.zeros(max(idx.size - 1, 0), dtype=np.int64)
    if idx.size < 2:
        return out
    for s, k in enumerate(move_directions(grid, idx).tolist()):
        a = (h + 1 - k) % d
        if a > 2:
            raise SimError(
                f"cells turns from heading {h} to {k} at step {s} (cell {int(idx[s])}): more than one "
                f"direction step ({360 // d}°). Plan with planners.plan_heading(..., max_turn=1, "
                "initial_heading=...) for turn-limited kinematics."
            )
        out[s] = a
        h = k
    return out


def paths_to_actions(
    grid: Grid,
    paths: list[ArrayLike] | tuple[ArrayLike, ...],
    kinematics: str = "free",
    initial_heading: int | None = None,
) -> NDArray[np.int64]:
    """Open-loop action table for fixed paths: ``actions[s, u]`` moves UAV u along ``paths[u]``.

    Each path starts at the origin. Its shape is ``(T, m)`` with ``T`` the most moves of any
    path; after its last move a UAV has arrived (inactive), and its padding entries (0) are ignored.
    ``kinematics="free"``: directions; ``"turn-limited"``: :func:`relative_actions` from
    ``initial_heading`` (default :func:`heading_toward` from the path's first to its last cell,
    the simulator's default).
    """
    check_kinematics(kinematics)
    cells = _path_cells(grid, paths)
    if kinematics == "turn-limited":
        rel = []
        for u, c in enumerate(cells):
            move_directions(grid, c, f"paths[{u}]")  # a non-adjacent move names the path
            h0 = (
                heading_toward(grid, int(c[0]), int(c[-1]))
                if initial_heading is None and c.size > 1 and c[0] != c[-1]
                else initial_heading
            )
            rel.append(relative_actions(grid, c, 0 if h0 is None else h0))
    else:
        rel = [move_directions(grid, c, f"paths[{u}]") for u, c in enumerate(cells)]
    out = np.zeros((max(len(r) for r in rel), len(rel)), dtype=np.int64)
    for u, r in enumerate(rel):
        out[: len(r), u] = r
    return out
