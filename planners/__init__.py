"""planners: minimum-risk path planning on a grid's threat map (paper §5-§7, §9)."""

from .api import METHODS, plan_path, plan_team
from .bellman_ford import IncrementalBellmanFord, Labels, cost_to_go, repair_labels
from .dijkstra import dijkstra_cost_to_go
from .dstar_lite import DStarLite
from .path import NoPathError, Path, path_from_cells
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
    "NoPathError",
    "Path",
    "path_from_cells",
    "link_weights",
]
