"""D* Lite: replanning toward one target after map changes and §7 penalties (paper §5.2).

- :mod:`~planners.dstar_lite.planner`: :class:`DStarLite`, the labels of the whole map kept
  exact through reports (``update``) and answered locally by ``plan(origin)``; which of its
  ways answers a plan.
- :mod:`~planners.dstar_lite.current_map`: the map it plans on (reports, a standing penalty).
- :mod:`~planners.dstar_lite.labelling`: D* Lite's search, its heuristic and pairs, and the
  repair after reports.
- :mod:`~planners.dstar_lite.query`: the guided query, the A* from the UAV that answers a
  rise (and the few falls it bounds) on the old labels; :mod:`~planners.dstar_lite.frontier`
  its steps, :mod:`~planners.dstar_lite.flood` its flood of zero-risk plateaus,
  :mod:`~planners.dstar_lite.route` the walks along the labels and the previous route.
- :mod:`~planners.dstar_lite.pair_kernels`: the (cost, moves) pair arithmetic and the keyed
  heap; :mod:`~planners.dstar_lite.state`: the typed state of the kernels;
  :mod:`~planners.dstar_lite.tuning`: the tuning constants and work bounds.

numba's on-disk cache is checked against each kernel's own file only: after changing a kernel
that others call or inline (``pair_kernels``, ``route``, ``frontier``, ``flood``), delete
``planners/dstar_lite/__pycache__/*.nb*`` so its callers are compiled again with it.
"""

from .planner import DStarLite

__all__ = ["DStarLite"]
