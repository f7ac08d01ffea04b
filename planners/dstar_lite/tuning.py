"""The tuning constants of :class:`planners.dstar_lite.DStarLite`, in one place.

None of them changes a result: every plan is exact whatever their values (tests patch them to
force each path of the code). They trade work between the planner's ways of answering a
report: D* Lite's repair, the guided query (:mod:`planners.dstar_lite.query`), its flood
(:mod:`planners.dstar_lite.flood`) and a relabelling of the whole map by the bucket queue
(about one cold :func:`planners.plan_path`). The planner reads them from this module at each
use (``tuning.FLOOD_AFTER``), so a test may patch them here.
"""

from __future__ import annotations

from typing import NamedTuple

# Shrink of the heuristic's cost per move w_min: a safety margin against rounding, so that
# h never exceeds a true cost (planners.dstar_lite.labelling).
H_SHRINK = 1.0 - 1e-6

# [cells] A guided query goes on searching this many cells past a clean cell off the previous
# route, for one of the route of the same key (planners.dstar_lite.route): bounded so that a
# route that no least-cost path meets again costs little.
ROUTE_EXTRA = 1024

# [cells] Falls of at most this many cells (in all, since the labels were exact) are left out
# of the labels and bounded in the guided query (frontier.lower_label), as a teammate leaving a
# cell drops its §7 penalty there; more go to D* Lite's repair.
MAX_DEFERRED_FALLS = 8

# The guided query's flood of a plateau of free moves (weight 0: zero-risk cells with c = 0).
# With c = 0, a report that cuts a zero-risk plateau off its cheapest way out lifts the cost of
# all of it, and the A* has to settle every cell of it, one expansion each; a breadth-first
# flood settles them for a small fraction of that. A query floods the plateau of the free cell
# it takes once it has taken, without an answer, free cells of one cost from the UAV (a
# plateau's cells all cost the same):
# * as many as 1/FLOOD_RATIO of the free cells (at least FLOOD_LEAST), the cost of flooding all
#   of them (an expansion costs about FLOOD_RATIO flooded cells), so that it never spends much
#   more than twice what the better of the two would;
# * or FLOOD_AFTER of them with keys FLOOD_AHEAD moves above the first one's: their cost part
#   stays on the plateau, so moves growing past the labelled route's mean ever longer detours,
#   the search filling the plateau (keys that stay at the first one's moves are equal-cost
#   routes along the labelled one, which the A* follows far more cheaply than a flood).
# At FLOOD_CHECK cells, twice, four times... as many, the flood looks for a clean labelled
# route (the answer is then near) and is dropped if it finds one.
FLOOD_RATIO = 16
FLOOD_LEAST = 64  # [cells]
FLOOD_AFTER = 1024  # [cells]
FLOOD_AHEAD = 32  # [moves]
FLOOD_CHECK = 8192  # [cells]


class WorkBounds(NamedTuple):
    """Work bounds of one planner [expanded cells]; see :func:`work_bounds`."""

    repair: int
    query: int
    penalty: int
    fall: int


def work_bounds(n_cells: int) -> WorkBounds:
    """The work bounds of a planner of ``n_cells`` cells, past which it relabels the map.

    * ``repair``: D* Lite's repair of a replan. A D* Lite expansion costs about 40 times a
      bucket-queue cell, so the bound is a fraction of a cold solve.
    * ``query``: a guided query; past it the risen cells are folded into a relabelling, and the
      next queries start from exact labels again. A query expansion costs about 8 times a
      bucket-queue cell, so a query within the bound costs under a relabelling; a large one is
      a rise far ahead on the route with c = 0, where every zero-risk cell within the rise's
      cost of the best route must be searched (tens of thousands of cells on 1000x1000).
    * ``penalty``: the same for a penalised plan, smaller: a §7 penalty on a teammate's whole
      route often forces a long detour, and the cold solve it then falls back to does not
      reuse the work of the query.
    * ``fall``: a query that bounds a few falls left out of the labels; past it they go to D*
      Lite's repair. Small: on open ground with c = 0 the bound of a fall lowers the keys of
      many cells that the repaired labels would not.
    """
    n = int(n_cells)
    return WorkBounds(
        max(2000, n // 200), max(2000, n // 16), max(2000, n // 512), max(1000, n // 1000)
    )
