"""The single-UAV planning entry point :func:`plan_path` (§5-§6; teams: :mod:`planners.team`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_choice

from .bellman_ford import Labels, cost_to_go
from .checks import check_endpoints, check_risk, check_turn_penalty
from .dijkstra import dijkstra_cost_to_go
from .path import NoPathError, Path, make_path
from .weights import check_c, link_weights

__all__ = ["plan_path", "METHODS"]

METHODS = ("bellman-ford", "dijkstra")


# The planners' shared keywords and a numpy docstring: alike in shape to plan_heading's and
# the evaluators' signatures (batch_evaluation, evaluation, strategy_eval) only.
def plan_path(
    risk: RiskMap,
    origin,
    target,
    c: float = 0.0,
    method: str = "bellman-ford",
    *,
    labels: Labels | ArrayLike | None = None,
    penalty: ArrayLike | None = None,
    turn_penalty: float = 0.0,
    max_turn: int | None = None,
    initial_heading: int | None = None,
    r_min: float | None = None,
) -> Path:
    """Minimum-risk path from ``origin`` to ``target`` (Problem 1, Eq. 4/5; weights Eq. 6/7).

    Parameters
    ----------
    risk : RiskMap
    origin, target : (row, col) or int
        0-based cells (or flat ids).
    c : float
        Per-move constant of Eq. 7 (``0`` gives the pure minimum-risk path of Eq. 6).
    method : {"bellman-ford", "dijkstra"}
        Bellman-Ford (the labels of Eq. 8 for every cell, by a bucket queue as wide as the
        least link weight, :mod:`planners.buckets`; returned in ``path.labels`` for warm
        starts) or Dijkstra (binary heap; stops when the origin is settled). Among routes of
        equal cost Bellman-Ford keeps straight moves on square-8 grids.
    labels : Labels or array, optional
        Bellman-Ford warm start, e.g. ``previous_path.labels``; exact after any rise or fall
        of the weights.
    penalty : array, optional
        Extra per-cell weight used for planning only (the §7 team penalty); ``path.cost``
        is always the plain Eq. 6/7 cost.
    turn_penalty, max_turn, initial_heading, r_min
        Heading-aware planning (§9): see :func:`planners.heading.plan_heading`.

    Returns
    -------
    Path
        ``cells`` origin first, ``cost`` (sum of link weights), ``survival`` (Eq. 3, origin
        included), ``length`` [m], ``labels``.

    Raises
    ------
    NoPathError
        The target is unreachable from the origin (impassable cells with P(S) = 1 cut it off).
    ValueError
        Origin or target outside the grid, origin == target, bad ``c`` or ``method``.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 3), [[0, 0, 0], [0, 0.9, 0], [0, 0, 0]])
    >>> p = plan_path(risk, (0, 0), (2, 2), c=0.1)   # three moves around the threat
    >>> p.cells.tolist(), round(p.cost, 3), p.survival
    ([0, 3, 7, 8], 0.3, 1.0)
    """
    risk = check_risk(risk)
    c = check_c(c)
    check_choice("method", method, METHODS)
    turn_penalty = check_turn_penalty(turn_penalty)  # before its truth value is read
    if turn_penalty or max_turn is not None or initial_heading is not None or r_min is not None:
        from .heading import plan_heading

        if labels is not None or penalty is not None:
            raise ValueError(
                "labels and penalty are not supported with heading-aware planning (turn_penalty, max_turn, initial_heading, r_min)."
            )
        # the Path alone: its cost is the link-weight sum, the turns are in plan_heading's plan
        return plan_heading(
            risk,
            origin,
            target,
            c=c,
            turn_penalty=turn_penalty,
            max_turn=max_turn,
            initial_heading=initial_heading,
            r_min=r_min,
        ).path
    o, t = check_endpoints(risk, origin, target)
    grid = risk.grid
    w_plain = link_weights(risk, c)
    w = w_plain if penalty is None else link_weights(risk, c, penalty)
    if method == "dijkstra":
        if labels is not None:
            raise ValueError(
                "labels (warm start) is a Bellman-Ford feature: use method='bellman-ford'."
            )
        lab = dijkstra_cost_to_go(grid, w, t, stop_at=o)
        keep = None
    else:
        lab = cost_to_go(grid, w, t, init=labels)  # refuses labels toward another target
        keep = lab
    if not np.isfinite(lab.distance[o]):
        if np.isfinite(w).all():  # no impassable cell: the sums overflowed (check_c bounds c)
            raise NoPathError(
                f"no path from origin {grid.row_col(o)} to target {grid.row_col(t)} has a "
                f"finite cost: with c={c!r} (and the penalty) the link-weight sums overflow "
                "to inf, though no cell has P(S) = 1; give a smaller c or penalty."
            )
        raise NoPathError(
            f"no path from origin {grid.row_col(o)} to target {grid.row_col(t)}: cells with P(S) = 1 cut them apart. "
            "Lower those kill probabilities or move the origin or target."
        )
    cells = lab.path_from(o)
    return make_path(grid, cells, w_plain[cells[1:]], risk.p_kill[cells], keep)
