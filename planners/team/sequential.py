"""The §7 team planner: UAVs planned one after another, each with penalties on the earlier paths."""

from __future__ import annotations

import numpy as np

from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_choice, check_real

from ..api import METHODS, plan_path
from ..checks import check_endpoints, check_n_uavs, check_risk
from ..path import Path
from ..weights import MAX_PENALTY, PENALTY_HINT
from .queries import TargetPlanner

__all__ = ["plan_team"]


def plan_team(
    risk: RiskMap,
    origin,
    target,
    n_uavs: int,
    penalty: float,
    c: float = 0.0,
    method: str = "bellman-ford",
) -> list[Path]:
    """Paths for ``n_uavs`` UAVs planned one after another with penalties (paper §7).

    i) plan vehicle 1 on the map; ii) add ``penalty`` (link-weight units) to every cell of
    its path, origin and target excepted; iii) plan vehicle 2 on the penalised map; iv)
    repeat. Penalties accumulate: a cell on two earlier paths carries ``2 * penalty``.
    ``penalty = 0`` gives every UAV the same path. Each ``Path.cost`` and ``survival`` is on
    the plain map. With Bellman-Ford the map's weights are built once and each vehicle is a
    cold bucket-queue solve (:class:`planners.team.queries.TargetPlanner`): a penalty on a whole
    path invalidates too many labels for a warm start to pay.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 4), 0.1)
    >>> [p.cells.tolist() for p in plan_team(risk, (1, 0), (1, 3), 2, penalty=1.0)]
    [[4, 5, 6, 7], [4, 9, 10, 7]]
    """
    risk = check_risk(risk)
    check_choice("method", method, METHODS)
    n_uavs = check_n_uavs(n_uavs)
    pen = check_real("penalty", penalty, lo=0.0, hi=MAX_PENALTY, hint=PENALTY_HINT)
    o, t = check_endpoints(risk, origin, target)
    if method == "bellman-ford":
        return TargetPlanner(risk, t, c).plan_team(o, n_uavs, pen)
    extra = np.zeros(risk.grid.n_cells)
    paths: list[Path] = []
    for _ in range(int(n_uavs)):
        p = plan_path(risk, o, t, c, method, penalty=extra if extra.any() else None)
        paths.append(p)
        extra[p.cells[1:-1]] += pen
    return paths
