"""Routing a team (paper §7, §9): sequential penalties, the team strategies, disjoint paths.

- :mod:`~planners.team.sequential`: :func:`plan_team`, the §7 heuristic (plan one UAV after
  another with penalties on the cells of the earlier paths).
- :mod:`~planners.team.strategies`: :data:`STRATEGIES` and :func:`team_paths` (``same``,
  ``sequential-penalty`` with its penalty sweep, ``disjoint``, ``optimize``).
- :mod:`~planners.team.disjoint`: :func:`disjoint_paths`, node-disjoint routes of least total
  risk by min-cost flow.
- :mod:`~planners.team.queries`: :class:`TargetPlanner`, many plans toward one target of one map
  from shared weights and remembered labels (the strategies' inner loop).
- :mod:`~planners.team.search`: the compiled loops of the penalty sweep and the local search.
- :mod:`~planners.team.scores`: the work kept per map (exact team scores, planners, tables).
"""

from .disjoint import disjoint_paths
from .queries import TargetPlanner
from .sequential import plan_team
from .strategies import DEFAULT_PENALTIES, STRATEGIES, team_paths

__all__ = [
    "plan_team",
    "STRATEGIES",
    "DEFAULT_PENALTIES",
    "team_paths",
    "disjoint_paths",
    "TargetPlanner",
]
