"""Paths as the evaluators take them: one array of flat cell ids per UAV, checked against the
grid (:func:`as_path_cells`: ids on the grid, consecutive cells adjacent) and as a UAV would fly
them (:func:`check_flyable`: it arrives at its first visit of the target; with the mission,
from its origin to its target and through no cell with P(S) = 1).

The exact evaluation (:mod:`uavthreat_env.exact`), Monte Carlo
(:mod:`uavthreat_env.evaluation`) and the web page's given paths use these two checks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .grid import Grid
from .report import EvaluationError
from .validation import holds_bool, is_int, try_asarray

__all__ = ["as_path_cells", "check_flyable"]


def as_path_cells(grid: Grid, paths: object, name: str = "paths") -> list[NDArray[np.int64]]:
    """Validate ``paths`` (a list of ``Path`` or of sequences of flat ids, origin first).

    Every path must have at least 2 cells, ids on the grid, and consecutive cells adjacent.
    Returns one read-only int64 array per path.
    """
    if (
        isinstance(paths, (str, bytes))
        or not isinstance(paths, Sequence)
        and not (isinstance(paths, np.ndarray) and paths.ndim > 0)
    ):
        if hasattr(paths, "cells"):
            raise EvaluationError(
                f"{name}={paths!r} is a single path: give a list of paths, e.g. [{name}]."
            )
        raise EvaluationError(
            f"{name}={paths!r} is not a list of paths: give a list of Path objects or of "
            "sequences of flat cell ids (origin first)."
        )
    if len(paths) == 0:
        raise EvaluationError(f"{name} is empty: give at least one path (one per UAV).")
    out = []
    for k, p in enumerate(paths):
        raw = p.cells if hasattr(p, "cells") else p
        if is_int(raw):
            raise EvaluationError(
                f"{name}[{k}]={raw!r} is a single cell id: {name} looks like one path; "
                f"wrap it in a list ([{name}]) to evaluate one UAV."
            )
        # not check_cell_ids: these errors speak of path k of a team (origin first, adjacent)
        arr = try_asarray(raw)
        if arr is None:
            raise EvaluationError(f"{name}[{k}]={raw!r} is not a sequence of flat cell ids.")
        if holds_bool(raw):
            raise EvaluationError(
                f"{name}[{k}] holds a bool: give integer flat cell ids; True is not cell 1."
            )
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
            raise EvaluationError(
                f"{name}[{k}] has shape {arr.shape} and dtype {arr.dtype}: give a 1-D "
                "sequence of integer flat cell ids (origin first)."
            )
        given, arr = arr, arr.astype(np.int64)
        if arr.size < 2:
            raise EvaluationError(
                f"{name}[{k}]={arr.tolist()} has fewer than 2 cells: a path runs from the "
                "origin to the target."
            )
        if arr.min() < 0 or arr.max() >= grid.n_cells:
            bad = int(given[(arr < 0) | (arr >= grid.n_cells)][0])  # not the wrapped int64
            raise EvaluationError(
                f"{name}[{k}] has cell id {bad}, outside [0, {grid.n_cells}) of the "
                f"{grid.rows}x{grid.cols} grid."
            )
        adjacent = grid.adjacent(arr[:-1], arr[1:])  # no (n_cells, D) table on big maps
        if not adjacent.all():
            i = int(np.flatnonzero(~adjacent)[0])
            raise EvaluationError(
                f"{name}[{k}] moves from cell {int(arr[i])} to {int(arr[i + 1])} (positions "
                f"{i}, {i + 1}), which are not adjacent: consecutive cells must be neighbours."
            )
        arr.setflags(write=False)
        out.append(arr)
    return out


def check_flyable(
    cell_paths: Sequence[NDArray[np.int64]],
    *,
    origin: int | None = None,
    target: int | None = None,
    p_kill: NDArray[np.float64] | None = None,
    name: str = "paths",
) -> None:
    """Refuse a path that a UAV would not fly as given (the evaluators' one check).

    ``cell_paths`` are validated paths (:func:`as_path_cells`). Always: no path visits its
    last cell (its target) before its end, since a UAV arrives at its first visit of the
    target and flies no further. With ``origin`` and ``target`` (flat ids of the mission):
    every path starts at the origin and ends at the target. With ``p_kill`` (P(S) per cell):
    no path enters a cell with P(S) = 1, since the simulator masks that move (the exact
    evaluation scores such a path, with 0 arrivals). Raises :class:`EvaluationError` naming
    ``name[k]``.
    """
    for k, cells in enumerate(cell_paths):
        first, last = int(cells[0]), int(cells[-1])
        if origin is not None and target is not None and (first != origin or last != target):
            raise EvaluationError(
                f"{name}[{k}] runs from cell {first} to {last}: every path must start "
                f"at the origin {origin} and end at the target {target} of the mission."
            )
        early = np.flatnonzero(cells[:-1] == last)
        if early.size:
            raise EvaluationError(
                f"{name}[{k}] enters the target {last} before its last cell (at position "
                f"{int(early[0])} of {cells.size}): the UAV would arrive there; cut the path "
                "at its first visit of the target."
            )
        if p_kill is not None:
            dead = p_kill[cells[1:]] >= 1.0
            if dead.any():
                bad = int(cells[1:][dead][0])
                raise EvaluationError(
                    f"{name}[{k}] enters cell {bad}, which has P(S) = 1: no UAV survives it and "
                    "the simulator masks the move; route around it (exact_outcome gives 0 "
                    "arrivals)."
                )
