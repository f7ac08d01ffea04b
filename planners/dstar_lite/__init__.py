"""D* Lite: replanning toward one target after map changes and §7 penalties (paper §5.2).

- :mod:`~planners.dstar_lite.planner`: :class:`DStarLite`, the labels of the whole map kept
  exact through reports (``update``) and answered locally by ``plan(origin)``.
- :mod:`~planners.dstar_lite.guided`: the guided query, the A* from the UAV that answers a
  rise (and the few falls it bounds) on the old labels, with the flood of zero-risk plateaus.
- :mod:`~planners.dstar_lite.pair_kernels`: the (cost, moves) pair arithmetic and the keyed
  heap the planner and the guided query share.
"""

from .planner import DStarLite

__all__ = ["DStarLite"]
