"""The result of a planner: a :class:`Path` of cells with its cost and survival (Eq. 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap, survival_probability
from uavthreat_env.validation import check_cell_ids, holds_bool, try_asarray

from .checks import NoPathError, check_risk

__all__ = ["Path", "NoPathError", "path_from_cells", "make_path"]


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


@dataclass(frozen=True, eq=False)
class Path:
    """A path of adjacent cells from the origin to the target.

    Attributes
    ----------
    cells : ndarray of int64
        Flat cell ids, origin first, target last.
    cost : float
        Sum of the link weights (Eq. 6/7, without any §7 penalty) of its moves: every entry
        counts, so a walk that enters a cell twice (a heading plan's turn-around) pays twice.
    survival : float
        Eq. 3: probability that one UAV flying it survives, the origin cell included; a cell
        entered twice counts as :meth:`RiskMap.survival` says (exactly: its presence is drawn
        once), which on latent maps is more than the product over the entries.
    length : float
        Length of the polygon through the cell centres [m].
    labels : object, optional
        The planner's cost-to-go labels, to warm-start the next call (Bellman-Ford).
    """

    cells: NDArray[np.int64]
    cost: float
    survival: float
    length: float
    labels: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        raw = try_asarray(self.cells)
        if raw is None or raw.ndim != 1 or raw.size < 1 or raw.dtype.kind not in "iu":
            raise ValueError(
                f"Path cells={self.cells!r} is not a 1-D sequence of integer flat cell ids: "
                "build paths with path_from_cells(risk, cells), which checks them on the grid."
            )
        if holds_bool(self.cells) or raw.min() < 0:
            raise ValueError(
                f"Path cells={self.cells!r} holds a bool or a negative id: give flat cell ids."
            )
        for name, lo, hi in (("cost", 0.0, math.inf), ("survival", 0.0, 1.0)):
            value = getattr(self, name)
            if not (_is_number(value) and lo <= value <= hi):
                raise ValueError(f"Path {name}={value!r} is not a number in [{lo}, {hi}].")
        if not (_is_number(self.length) and 0 <= self.length < math.inf):
            raise ValueError(f"Path length={self.length!r} is not a finite number >= 0 [m].")
        cells = raw.astype(np.int64)  # a copy: the caller's array stays its own
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)

    @property
    def origin(self) -> int:
        return int(self.cells[0])

    @property
    def target(self) -> int:
        return int(self.cells[-1])

    @property
    def n_moves(self) -> int:
        return len(self.cells) - 1

    def __len__(self) -> int:
        return len(self.cells)

    def __repr__(self) -> str:
        return (
            f"Path(cells={len(self.cells)} cells {self.cells[0]}->{self.cells[-1]}, cost={self.cost:.6g}, "
            f"survival={self.survival:.6g}, length={self.length:.6g})"
        )


def path_from_cells(risk: RiskMap, cells, c: float = 0.0, labels: object | None = None) -> Path:
    """Build a :class:`Path` from a sequence of cells, checking adjacency, and compute its numbers."""
    from .weights import link_weights_of

    grid = check_risk(risk).grid
    idx = check_cell_ids("cells", cells, grid.n_cells, ndim=None).reshape(-1)
    if idx.size < 2:
        raise ValueError(
            f"cells={idx.tolist()} has fewer than 2 cells: a path runs from origin to target."
        )
    if idx.min() < 0 or idx.max() >= grid.n_cells:
        raise ValueError(f"cells has ids outside [0, {grid.n_cells}): {idx.tolist()[:10]}...")
    adjacent = grid.adjacent(idx[:-1], idx[1:])
    if not adjacent.all():
        k = int(np.flatnonzero(~adjacent)[0])
        raise ValueError(
            f"cells {int(idx[k])} and {int(idx[k + 1])} (positions {k}, {k + 1}) are not adjacent: "
            "consecutive cells of a path must be neighbours."
        )
    early = np.flatnonzero(idx[:-1] == idx[-1])
    if early.size:
        raise ValueError(
            f"cells enters its last cell {int(idx[-1])} (the target) at position "
            f"{int(early[0])} of {idx.size}: a UAV arrives at its first visit of the target; "
            "cut the path there."
        )
    w = link_weights_of(risk, idx[1:], c)
    return make_path(grid, idx, w, risk.p_kill[idx], labels, survival=risk.survival(idx))


def make_path(
    grid: Grid,
    cells: NDArray[np.int64],
    move_weights: NDArray[np.float64],
    cell_p_kill: NDArray[np.float64],
    labels: object | None = None,
    centers: NDArray[np.float64] | None = None,
    *,
    survival: float | None = None,
) -> Path:
    """A :class:`Path` of already-checked ``cells`` with its numbers.

    ``move_weights`` are the link weights of entering ``cells[1:]`` (Eq. 6/7), ``cell_p_kill``
    the P(S) of every cell of the path, origin included (Eq. 3). Planners that keep their own
    weight arrays (D* Lite, warm starts) build their paths here, so no full map is rebuilt.
    ``centers`` (optional) is ``grid.centers``, for callers that build many paths.
    ``survival`` (optional) replaces Eq. 3 over ``cell_p_kill``: a walk that enters a cell
    twice survives as :meth:`RiskMap.survival` says, not as the product of its entries.
    """
    ctr = grid.center_of(cells) if centers is None else centers[cells]
    length = float(np.sum(np.hypot(*np.diff(ctr, axis=0).T)))
    if survival is None:
        survival = survival_probability(cell_p_kill)
    # the fields are the planner's own, checked: built without Path's checks of a user's
    # fields (3 us of a team search's thousands of paths)
    path = object.__new__(Path)
    own = np.array(cells, dtype=np.int64)  # a copy: the caller's array stays its own
    own.setflags(write=False)
    fields = (own, float(np.sum(move_weights)), float(survival), length, labels)
    for name, value in zip(("cells", "cost", "survival", "length", "labels"), fields, strict=True):
        object.__setattr__(path, name, value)
    return path
