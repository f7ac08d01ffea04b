"""planners: minimum-risk path planning on a grid's threat map (paper §5-§7, §9).

- :func:`plan_path` / :func:`plan_team`: Bellman-Ford (Eq. 8) or Dijkstra on the Eq. 6/7 digraph,
  sequential §7 penalties for teams, heading-aware planning (§9) through ``turn_penalty`` etc.
- :mod:`planners.refine`: §6 polygonal path and arc smoothing with the minimum turn radius;
  :mod:`planners.turns`: which turns a given turn radius allows (Eq. 9-10 per grid kind).
- :class:`IncrementalBellmanFord`, :class:`DStarLite`: replanning after map changes (D* Lite
  answers rises and §7 penalties with the guided query of :mod:`planners.dstar_lite.query`).
- :mod:`planners.buckets`: the bucket queue behind cold starts; :class:`planners.team.queries.TargetPlanner`:
  many plans toward one target of one map (the team strategies' inner loop).
- :mod:`planners.heading_cost`: the cost-to-go of every (cell, heading) state to one target;
  :mod:`planners.time_expanded`: the safest walk of at most T moves on a map that changes with
  time (the clairvoyant ceiling's planner).
- :mod:`planners.distributed` and :mod:`planners.message_passing`: the asynchronous distributed
  Bellman-Ford (§5.2); :mod:`planners.kernels`: the numba heap and neighbour kernels the planners
  share; :mod:`planners.checks`: the shared argument checks.
"""

from .api import METHODS, plan_path
from .bellman_ford import IncrementalBellmanFord, Labels, cost_to_go, repair_labels
from .curve import RefinedPath, RefinementError
from .dijkstra import dijkstra_cost_to_go
from .dstar_lite import DStarLite
from .heading import HeadingPlan, count_heading_changes, heading_sequence, plan_heading
from .path import NoPathError, Path, path_from_cells
from .refine import max_r_min, polygonal_path, refine_path
from .team import STRATEGIES, plan_team, team_paths
from .weights import link_weights

__all__ = [
    "METHODS",
    "plan_path",
    "plan_team",
    "IncrementalBellmanFord",
    "Labels",
    "cost_to_go",
    "repair_labels",
    "dijkstra_cost_to_go",
    "DStarLite",
    "HeadingPlan",
    "count_heading_changes",
    "heading_sequence",
    "plan_heading",
    "NoPathError",
    "Path",
    "path_from_cells",
    "RefinedPath",
    "RefinementError",
    "max_r_min",
    "polygonal_path",
    "refine_path",
    "link_weights",
    "STRATEGIES",
    "team_paths",
]
