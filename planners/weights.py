"""Link weights of the digraph (paper §5.1, Eq. 6 and Eq. 7).

Every link into cell ``j`` has the same weight, ``d_ij = -log(1 - P(S_j)) + c``, so the
digraph is stored as one weight per cell: ``weights[j]`` is the cost of entering ``j``.
A cell with P(S) = 1 gets weight ``inf`` and is impassable. Every planner of the project
(Bellman-Ford, Dijkstra, D* Lite, the heading-aware planner, the team planners) takes its
weights from :func:`link_weights`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap, exposure

from .checks import check_risk
from .turns import check_grid

__all__ = [
    "link_weights",
    "link_weights_of",
    "check_c",
    "check_weights",
    "kill_weights",
    "MAX_C",
    "MAX_PENALTY",
    "PENALTY_HINT",
]

# Ceilings of the per-move constant c (Eq. 7) and of a penalty per cell [link-weight units].
# A path's cost sums at most one link weight per state a planner labels (MAX_CELLS = 1e8 cells,
# times a few headings or time steps), each weight the exposure (at most ~37 for P(S) < 1)
# plus c plus the penalties of up to n_uavs earlier UAVs: with c and the penalty at most 1e200
# every such sum stays below 1e300, far from float overflow (~1.8e308), so an infinite label
# always means a cell with P(S) = 1. Above ~1e16 either already outweighs every kill
# probability (the planner then only counts moves or avoids penalised cells), so the ceiling
# takes nothing away.
MAX_C = 1e200
MAX_PENALTY = 1e200
PENALTY_HINT = (
    f"give a link-weight penalty, a finite number in [0, {MAX_PENALTY:g}] (MAX_PENALTY: a "
    "larger one lets a path's cost overflow to inf)"
)


def check_c(c: object) -> float:
    """Validate the per-move constant ``c`` of Eq. 7: a real number in ``[0, MAX_C]``.

    Strings and bools are refused; so is ``c > MAX_C`` (1e200), which could make the cost of a
    path (c per move, up to ``MAX_CELLS`` moves) overflow to ``inf``.
    """
    if isinstance(c, str | bytes | bool | np.bool_) or not isinstance(c, numbers.Real):
        raise ValueError(
            f"c={c!r} is not a number: give the per-move cost of Eq. 7 as a float >= 0."
        )
    try:
        value = float(c)
    except (TypeError, ValueError):
        raise ValueError(
            f"c={c!r} is not a number: give the per-move cost of Eq. 7 as a float >= 0."
        ) from None
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(
            f"c={c!r} must be finite and >= 0: a negative per-move cost makes cycles of "
            "zero-risk cells negative, and no shortest path exists."
        )
    if value > MAX_C:
        raise ValueError(
            f"c={c!r} is above MAX_C = {MAX_C:g}: c is added on every move, and a path's cost "
            "must stay finite (a larger c lets it overflow to inf); give c in "
            f"[0, {MAX_C:g}] (from about 1e16 on, c outweighs every kill probability and "
            "the planner only counts moves)."
        )
    return value


def as_reals(name: str, values: object) -> NDArray[np.float64]:
    """``values`` as a C-contiguous float64 array; text, bytes, complex, bool, object refused.

    ``np.asarray(x, dtype=float)`` would raise TypeError on objects and parse strings; the
    planners refuse them by name instead.
    """
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        kind = "ragged" if raw is None else str(raw.dtype)
        raise ValueError(
            f"{name}={values!r} is not an array of real numbers ({kind}): give floats."
        )
    return np.asarray(raw, dtype=np.float64, order="C")  # 0-d stays 0-d


def check_penalty(penalty: object, n_cells: int) -> NDArray[np.float64]:
    """A per-cell penalty (scalar or one per cell) in ``[0, MAX_PENALTY]``, as float64 ``(n_cells,)``.

    ``MAX_PENALTY`` (1e200) keeps the cost of a path (a penalty on each of up to ``MAX_CELLS``
    cells, for each earlier UAV of a team) finite.
    """
    pen = as_reals("penalty", penalty)
    pen = np.broadcast_to(pen, (n_cells,)) if pen.ndim == 0 else pen.reshape(-1)
    if pen.shape != (n_cells,):
        raise ValueError(f"penalty has {pen.size} entries: give one per cell ({n_cells}).")
    bad = ~((pen >= 0) & (pen <= MAX_PENALTY))  # NaN fails both, inf the second
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"penalty[{i}] is {float(pen[i])!r}: penalty must be finite and >= 0 in every cell, "
            f"and at most MAX_PENALTY = {MAX_PENALTY:g} (a larger one lets a path's cost "
            f"overflow to inf); give numbers in [0, {MAX_PENALTY:g}]."
        )
    return pen


def check_weights(grid: Grid, weights: ArrayLike) -> NDArray[np.float64]:
    """Link weights given to a planner as a C-contiguous float64 array, one per cell, >= 0.

    ``inf`` (impassable) is allowed; NaN, negative weights and a wrong shape are refused.
    """
    check_grid(grid)
    w = as_reals("weights", weights)
    if w.shape != (grid.n_cells,):
        raise ValueError(
            f"weights has shape {w.shape}: give one link weight per cell ({grid.n_cells},)."
        )
    if np.isnan(w).any() or (w < 0).any():
        bad = int(np.flatnonzero(np.isnan(w) | (w < 0))[0])
        raise ValueError(
            f"weights[{bad}] is {float(w[bad])!r}: link weights must be >= 0 (inf = impassable); "
            "build them with planners.link_weights."
        )
    return w


def kill_weights(p_kill: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. 6: ``-log(1 - P(S_j))`` per cell, ``inf`` where P(S) = 1 (the cells' exposure)."""
    return exposure(p_kill)


def link_weights(
    risk: RiskMap, c: float = 0.0, penalty: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Weight of entering each cell: Eq. 6 (``c = 0``) or Eq. 7, plus an optional penalty.

    Parameters
    ----------
    risk : RiskMap
    c : float
        Constant added to every move (Eq. 7), >= 0.
    penalty : array_like, optional
        Extra per-cell weight (>= 0, finite), e.g. the §7 penalty on earlier vehicles' paths.

    Returns
    -------
    ndarray, shape ``(n_cells,)``, C-contiguous float64.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(1, 3), [0.0, 0.5, 1.0])
    >>> link_weights(risk, c=0.1).round(4).tolist()
    [0.1, 0.7931, inf]
    """
    risk = check_risk(risk)
    w = risk.exposure + check_c(c)  # the map's exposure is computed once per RiskMap
    if penalty is not None:
        w = w + check_penalty(penalty, w.size)
    return np.ascontiguousarray(w)


def link_weights_of(risk: RiskMap, cells: ArrayLike, c: float = 0.0) -> NDArray[np.float64]:
    """The Eq. 6/7 weights of entering the given cells only (no full-map array)."""
    idx = np.asarray(cells, dtype=np.int64)
    return risk.exposure[idx] + check_c(c)
