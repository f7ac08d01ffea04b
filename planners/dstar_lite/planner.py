"""D* Lite: incremental replanning when the threat map changes (paper §6, §8 Figures 6.7/6.8).

:class:`DStarLite` keeps D* Lite's labels of the whole map toward one target
(:mod:`planners.dstar_lite.labelling`: the search, its heuristic and its ``(cost, moves)``
pairs) and answers each plan from the UAV's cell by the cheapest of its ways: the labels
themselves, D* Lite's repair after a report, or the guided query
(:mod:`planners.dstar_lite.query`). This module decides which.

Rises and penalties: the guided query
-------------------------------------
With ``c = 0`` a report that raises P(S) on the route near the target lifts the fewest-moves
part of the labels of every cell routed past it (and a rise on a bottleneck lifts the cost of
most of the map), so repairing the target-rooted labels costs about a cold solve whatever the
stop criterion. When an update only raises weights and the labels are exact (D* Lite's queue
is empty), the labels are left as they are, exact for the lower weights, and the next plans are
answered by the guided query: an A* from the UAV whose heuristic is those labels, which stops
at the first cell whose labelled route avoids every changed cell. Its work is the cells around
the UAV and the report, not the labels the report lifts. The §7 planning penalty
(``plan(origin, penalty=...)``) is answered the same way. An update that lowers some weights
and raises others is split: the falls go to D* Lite's edge-cost update (their repair stops at
the UAV, as usual), the rises wait for the guided query. The query then needs exact labels only
where it can meet them: a cell whose true ``(cost from the UAV) + (cost to go)`` is at most the
query's answer ``C`` has a D* Lite key of cost part at most ``C + k_m``, so the repair is run on
until no queued key is that low, and the query rerun if the repair changed the labels
(``DStarLite._guided``). A guided query or a repair past its work bound
(:func:`planners.dstar_lite.tuning.work_bounds`) relabels the map (about one cold plan_path).

The guided query's stop on the moves part: with ``c = 0`` the heuristic is 0 (``w_min = 0``)
and the repair run for a query goes on to the query's answer as a pair ``(cost, moves)``, not
only its cost (a plateau of zero-risk cells shares one cost; only the cells within the
answer's moves of the UAV and the target need exact labels).

A few falls (at most eight cells since the labels were exact, e.g. a teammate leaving a cell
drops its §7 penalty there) are left out of the labels too, when no route through them can
cost less than the UAV's label: the guided query then lowers its heuristic where a route
through a fallen cell could be cheaper (:func:`planners.dstar_lite.frontier.lower_label`, a
consistent lower bound) and ends only at a cell whose bound is its label. With ``c = 0`` the
repair of such a fall often changes the moves part of most of the map's labels (a
relabelling); the query only searches near the UAV. More falls, a fall that may lower the UAV's
own label (with ``c = 0`` the bound would then lower a whole zero-risk plateau), or a bounded
query past its small work bound go to D* Lite's repair as above. When that repair, run for a
query's answer, changes no label the query read, the answer stands without a second query.

With ``c = 0`` a report can also cut a zero-risk plateau off its cheapest way out (a rise where
a UAV crossed a teammate's penalised route, or on a corridor), which lifts the cost of every
cell of the plateau: the guided query then floods the plateau breadth first instead of
expanding it cell by cell (:mod:`planners.dstar_lite.flood`). The planner keeps the free cells
of its weights for it, updated with them.

A standing penalty (:meth:`DStarLite.set_penalty`: one UAV of a team keeping its §7 penalty on
its own planner) is part of the weights the labels are for; changing it is an update of the
cells whose penalty changed, like a report (:meth:`DStarLite.update_penalty` takes just those
cells, so a team's replan makes no pass over the map). ``plan(origin, prefer=route)`` keeps to
the UAV's previous route among equal-cost ones (:mod:`planners.dstar_lite.route`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.risk import RiskMap

from ..bellman_ford import cost_to_go
from ..checks import check_passable_target, check_risk
from ..path import NoPathError, Path
from ..weights import check_c, check_penalty
from . import tuning
from .current_map import CurrentMap, penalty_status
from .labelling import Labelling
from .query import GuidedQueries
from .route import ROUTE_TOL

__all__ = ["DStarLite"]

_NO_FALLS = np.zeros(0, dtype=np.int64)
_NO_STOP = (-math.inf, -math.inf, -math.inf)


class DStarLite:
    """D* Lite replanner for one target on a changing threat map (Koenig & Likhachev 2002).

    Parameters
    ----------
    risk : RiskMap
        The initial map; its link weights (Eq. 6/7) come from :func:`planners.link_weights`.
    target : (row, col) or int
        The mission target (0-based, or a flat id). The search grows from it.
    c : float
        Per-move constant of Eq. 7 (``0``: the pure minimum-risk weights of Eq. 6).

    Attributes
    ----------
    grid : Grid
    target : int
        Flat id of the target.
    c : float
    expanded : int
        Cells expanded by the last :meth:`plan` (a measure of the replanning work).

    Notes
    -----
    :meth:`plan` returns the same cost as a cold :func:`planners.plan_path` on the current
    map; :meth:`update` is cheap and the repair happens in the next :meth:`plan`. The UAV may
    jump between calls: the key modifier ``k_m`` accumulates ``h(s_last, s_start)`` on every
    move. See :mod:`planners.dstar_lite.labelling` for the heuristic and zero-cost moves.

    The first :meth:`plan` labels every cell exactly at once (the bucket queue of
    :mod:`planners.buckets`, about the cost of one cold :func:`planners.plan_path`) instead of
    searching only as far as the UAV's cost, as plain D* Lite does. Plain D* Lite would have to
    extend its search whenever a report raises the UAV's cost, which with a weak heuristic
    (``c`` small, UAV far from the target) costs as much as a cold search; with every label
    exact, a replan only repairs what the report affects (``benchmarks/bench_replanning.py``
    measures it). Updates before the first plan only change the weights. Reports that only
    raise P(S) are answered by the guided query (module docstring), with no repair of the
    labels. A report that changes the labels of much of the map is not repaired cell by cell:
    past a bound on the work the planner relabels the whole map (``_replan``), about one cold
    plan_path.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 3), [[0, 0, 0], [0, 0.9, 0], [0, 0, 0]])
    >>> planner = DStarLite(risk, target=(2, 2))
    >>> planner.plan((0, 0)).cost
    0.0
    >>> planner.update([1, 5], 0.5)       # the cells (0, 1) and (1, 2) get P(S) = 0.5
    >>> planner.plan((0, 0)).cells.tolist()
    [0, 3, 7, 8]
    """

    def __init__(self, risk: RiskMap, target: object, c: float = 0.0) -> None:
        risk = check_risk(risk)
        self.c = check_c(c)
        grid = risk.grid
        self.grid = grid
        self.target = check_passable_target(risk, grid.cell_of("target", target))
        n = grid.n_cells
        # The current map and its weights (w_now), and D* Lite's labels of the weights they
        # are for (_dstar.w): they differ only by changes left to the guided query (rises, and
        # a few falls; see the module docstring).
        self._map = CurrentMap(risk, self.c)
        self._repair_budget, self._query_budget, self._penalty_budget, self._fall_budget = (
            tuning.work_bounds(n)
        )
        self._dstar = Labelling(grid, self.target, self._map.w_now.copy(), self._repair_budget)
        self._trace_path = np.empty(n, dtype=np.int64)
        # Free moves of the current weights (not 0 where w_now is 0: zero-risk cells with
        # c = 0), kept with w_now for the guided query's flood, which marks the cells it floods
        # with the query's own value.
        free = (self._map.w_now == 0.0).astype(np.uint8)
        self._queries = GuidedQueries(grid, self.target, free, self._trace_path)
        self._pending: list[NDArray[np.int64]] = []  # cells that rose since the labels
        self._falls = _NO_FALLS  # cells whose fall is left to the guided query
        self.expanded = 0
        # No search has run yet: updates only change the weights, and the first plan() (or
        # settle()) labels every cell at once with the bucket queue (see the class notes).
        self._fresh = True

    # ----------------------------------------------------------------- the map
    @property
    def risk(self) -> RiskMap:
        """The current map (the initial one with every :meth:`update` applied)."""
        return self._map.risk

    @property
    def weights(self) -> NDArray[np.float64]:
        """Current link weights (weight of entering each cell, Eq. 6/7; without a standing
        :meth:`set_penalty`); read-only view."""
        return self._map.weights

    @property
    def penalty(self) -> NDArray[np.float64] | None:
        """The standing penalty (:meth:`set_penalty`, :meth:`update_penalty`) per cell, None if
        none was ever set; read-only view."""
        return self._map.penalty

    def update(self, cells: ArrayLike, p_kill: ArrayLike) -> None:
        """Report new kill probabilities P(S) (Eq. 2) of some cells.

        Parameters
        ----------
        cells : array_like of int
            Flat cell ids; a repeated cell takes its last value.
        p_kill : float or array_like
            New P(S) per cell (broadcast to ``cells``), in [0, 1]; 1 makes a cell impassable.

        The link weights of the moves into these cells change (Eq. 6/7); the affected labels
        are queued now and repaired by the next :meth:`plan`.
        """
        self._change_weights(*self._map.report(cells, p_kill))

    def update_penalty(self, cells: ArrayLike, penalty: ArrayLike) -> None:
        """Change the standing penalty (:meth:`set_penalty`) on some cells only.

        Parameters
        ----------
        cells : array_like of int
            As in :meth:`update`.
        penalty : float or array_like
            Their new penalty (broadcast to ``cells``), finite and >= 0.

        The same as :meth:`set_penalty` of the whole map with these cells changed, in time
        proportional to the cells given (no pass over the map): a team's replan knows which
        cells its teammates' routes left or took up.
        """
        self._change_weights(*self._map.update_penalty(cells, penalty))

    def set_penalty(self, penalty: ArrayLike | None) -> None:
        """Keep a planning penalty on the map: every later :meth:`plan` is on weights + penalty.

        Parameters
        ----------
        penalty : array of shape ``(n_cells,)``, or None
            Extra weight >= 0 of entering each cell (the §7 team penalty of one UAV, kept by
            that UAV's own planner); None removes it. ``Path.cost`` stays the plain Eq. 6/7
            cost; :meth:`cost_to_go` and the labels are those of the penalised map.

        Only the cells whose penalty changes are updated, like the cells of a report (a
        penalty that rises only is answered by the guided query, one that falls by D* Lite's
        repair), so a team replanned after a report keeps one exact labelling per UAV and
        repairs only what the report and the teammates' new routes changed.
        """
        self._change_weights(*self._map.set_penalty(penalty))

    def _change_weights(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> None:
        """New planning weights of distinct cells ``idx`` (already in ``_map.w_now``): queued
        for repair, or left to the guided query when they only rise (see the class notes)."""
        if idx.size == 0:
            return
        self._queries.set_free(idx, new_w)
        if self._fresh:
            # Nothing searched yet: the first plan() labels the map with these weights.
            self._dstar.set_weights(idx, new_w)
            return
        falls = new_w < self._dstar.w[idx]
        if not falls.all():
            # Rises (against the weights the labels are for) are left to the guided query: the
            # labels stay exact for a map of lower weights (class notes); falls go to D* Lite's
            # repair, which the query then runs as far as its answer needs (``_guided``).
            self._pending.append(idx[~falls])
            if not falls.any():
                return
            idx, new_w = idx[falls], new_w[falls]
        if self._dstar.queued == 0:
            # A few falls while the labels are exact are left out of them too: the guided query
            # bounds what they can lower (``frontier.lower_label``), where their repair (with
            # c = 0 often the moves of most of the map) would cost a relabelling.
            merged = np.union1d(self._deferred_falls(), idx)
            if merged.size <= tuning.MAX_DEFERRED_FALLS:
                self._falls = merged
                self._pending.append(idx)
                return
        # Too many: every fall, the deferred ones too, goes to D* Lite's repair.
        f = self._deferred_falls()
        self._falls = _NO_FALLS
        if f.size:
            f = np.setdiff1d(f, idx, assume_unique=True)
            idx = np.concatenate([idx, f])
            new_w = np.concatenate([new_w, self._map.w_now[f]])
        self._dstar.repair_weights(idx, new_w)

    def _deferred_falls(self, pen: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
        """The deferred falls still below the labels' weights (``+ pen``)."""
        f = self._falls
        if f.size == 0:
            return f
        w_now = self._map.w_now
        w = w_now[f] if pen is None else w_now[f] + pen[f]
        return f[w < self._dstar.w[f]]

    def _flush_falls(self) -> None:
        """Hand the deferred falls to D* Lite's repair."""
        f = self._deferred_falls()
        self._falls = _NO_FALLS
        if f.size:
            self._dstar.repair_weights(f, self._map.w_now[f])

    def _fold(self) -> None:
        """Hand the changes left to the guided query (rises, and a few falls) to D* Lite."""
        self._falls = _NO_FALLS
        if not self._pending:
            return
        cells = np.unique(np.concatenate(self._pending))
        self._pending = []
        w_now = self._map.w_now
        cells = cells[w_now[cells] != self._dstar.w[cells]]
        if cells.size:
            self._dstar.repair_weights(cells, w_now[cells])

    # ----------------------------------------------------------------- labelling
    def _run(
        self, start: int, settle_all: bool, budget: int = 2**62, stop: tuple = _NO_STOP
    ) -> bool:
        """D* Lite's search from ``start`` (on past keys up to ``stop = (cost_lo, cost_hi,
        moves)`` too, see ``labelling.compute_shortest_path``); False (work so far in
        ``expanded``) past ``budget``."""
        done = self._dstar.run(start, settle_all, budget, stop)
        self.expanded = done if done >= 0 else budget
        return done >= 0

    def _settle_fresh(self) -> None:
        """Label every cell exactly (D* Lite's ``(cost, moves)`` pairs) before any search.

        The bucket queue labels the whole map (``Labelling.label_all``); afterwards every
        later :meth:`plan` only repairs what an :meth:`update` changed. If the bucket queue
        gives up, D* Lite's own full search does the same job. The guided query's arrays are
        made now too (a cold cost), so a replan does not pay for them.
        """
        self._fresh = False
        self._queries.make_arrays()
        labelled = self._dstar.label_all()
        if labelled is None:
            self._run(self._dstar.s_last, True)
        else:
            self.expanded = labelled

    def _replan(self, o: int) -> None:
        """Repair toward the UAV at ``o``, within a bound on the work (``_repair_budget``).

        A report can change the labels of most of the map (a rise next to the target lifts
        the cost of every cell behind it; with ``c = 0`` a rise changes the fewest-moves part
        of the labels of every cell routed past it), and repairing them cell by cell costs far
        more than labelling afresh: past the bound the bucket queue labels the whole map
        again, about the cost of a cold :func:`planners.plan_path`. Exact in either case.
        """
        if self._run(o, False, self._repair_budget):
            return
        work = self.expanded
        self._settle_fresh()
        self.expanded += work

    def _relabel(self) -> None:
        """Exact labels of the current map for every cell (the rises folded in first, so the
        D* Lite state stays valid if the bucket queue gives up)."""
        work = self.expanded
        self._fold()
        self._settle_fresh()
        self.expanded += work

    def settle(self) -> int:
        """Make every label exact now; returns the cells expanded (labelled, before any plan).

        Before the first :meth:`plan` this is the labelling that plan would do anyway (no
        need to call it). Later, replans repair only the labels that the UAV's cost depends
        on; :meth:`settle` repairs the rest too (D* Lite's search run until its queue is
        empty), e.g. before reading :meth:`cost_to_go` of cells far from the UAV.
        """
        if self._fresh:
            self._settle_fresh()
        elif self._pending:
            self._relabel()
        else:
            self._run(self._dstar.s_last, True)
        return self.expanded

    def cost_to_go(self, cell: object) -> float:
        """``g`` of a cell: its cost to the target where exact (every cell after the first
        :meth:`plan` or a :meth:`settle`; after rises alone, every cell, by a guided query;
        after other updates, the cells the repairs reached), else an upper bound or inf."""
        i = self.grid.cell_of("cell", cell)
        if self._pending and self._dstar.queued > 0:
            # falls mid-repair: every label exact before the query of a far cell
            work = self.expanded
            if not self._run(self._dstar.s_last, True, self._repair_budget):
                self._relabel()
            self.expanded += work
        if self._pending and i != self.target:
            try:
                found = self._query(i)
            except NoPathError:
                return math.inf
            if found is not None:
                return found[1]
            self._relabel()
        return float(self._dstar.labels.gc[i])

    # ----------------------------------------------------------------- plans
    def plan(
        self, origin: object, penalty: ArrayLike | None = None, *, prefer: ArrayLike | None = None
    ) -> Path:
        """Least-cost path from the UAV's current cell to the target on the current map.

        Parameters
        ----------
        origin : (row, col) or int
            The UAV's current cell (0-based, or a flat id).
        penalty : array, optional
            Extra per-cell weight >= 0 for this plan only (the §7 team penalty, as
            :func:`planners.plan_path`'s ``penalty``); ``Path.cost`` stays the plain Eq. 6/7
            cost. The labels of the unpenalised map guide the search (a penalty only raises
            weights); a penalty kept over many plans is :meth:`set_penalty`'s.
        prefer : array of int, optional
            The UAV's previous route (flat cells ending at the target, e.g. the rest of its last
            plan). The cost is the same least cost; among the least-cost paths (equal within a
            relative 1e-12, the rounding of sums) the plan keeps to this route: it returns the
            route itself when it is still least-cost, and otherwise rejoins it at a cell from
            which following it is least-cost, where the search meets such a cell (rules in
            :mod:`planners.dstar_lite.route`). Deterministic. A team replanned after a report
            then moves its §7 penalties only where the routes really change.

        Returns
        -------
        Path
            ``cells`` origin first, ``cost`` (Eq. 6/7 weights of its moves), ``survival``
            (Eq. 3, origin included) and ``length`` [m], as :func:`planners.path_from_cells`.

        Raises
        ------
        NoPathError
            Impassable cells (P(S) = 1) cut the origin off the target.
        ValueError
            The origin is outside the grid or is the target.
        """
        grid = self.grid
        o = grid.cell_of("origin", origin)
        if o == self.target:
            raise ValueError(
                f"origin {grid.row_col(o)} is the target: the UAV has arrived, there is nothing to plan."
            )
        self._dstar.move_to(o)
        if penalty is not None:
            pen = np.asarray(penalty)
            if pen.dtype != np.float64 or pen.shape != (grid.n_cells,):
                pen = check_penalty(penalty, grid.n_cells)
            pen = np.ascontiguousarray(pen)
            status = penalty_status(pen)
            if status == 2:
                check_penalty(pen, grid.n_cells)  # raises, naming the problem
            if status == 0:
                return self._plan_penalised(o, pen, prefer)
        rid = self._queries.set_route(prefer, self._map.w_now, None)
        if self._fresh:
            self._settle_fresh()
        elif self._pending:
            found = self._guided(o, rid)
            if found is not None:
                return self._map.path(found[0])
            self._relabel()  # past the work bound: exact labels again, then the trace below
        else:
            self._replan(o)
        route = self._queries.arrays[2]
        return self._map.path(self._dstar.walk(o, route, rid, self._trace_path))

    def _query(
        self,
        o: int,
        pen: NDArray[np.float64] | None = None,
        budget: int | None = None,
        rid: int = -1,
    ) -> tuple[NDArray[np.int64], float] | None:
        """The guided query from ``o`` on the current weights (``+ pen``) while the labels are
        exact for lower ones (but at the deferred falls): ``(cells, cost)``, or None past the
        work bound (``_query_budget`` by default). Raises NoPathError when the target is
        unreachable. ``rid``: the previous route to keep to among equal-cost routes, -1 for
        none."""
        dstar, queries = self._dstar, self._queries
        found = queries.run(
            o, dstar.labels, self._map.w_now, dstar.w, pen, self._deferred_falls(pen),
            budget=self._query_budget if budget is None else budget, rid=rid,
        )  # fmt: skip
        self.expanded = queries.expanded
        return found

    def _guided(self, o: int, rid: int = -1) -> tuple[NDArray[np.int64], float] | None:
        """The guided query from ``o`` while falls may be mid-repair in D* Lite's queue.

        The query is exact when every label it can meet is exact for the labels' weights: a
        cell whose true ``(cost from o) + (cost to go)`` is at most the query's answer
        ``(C, M)`` (a pair) has a D* Lite key whose first pair is ``<= (C, M) + k_m``, so once
        no queued key is that low (D* Lite run on to that key) the labels of every such cell
        are exact, the others are upper bounds that the query never settles before ``C``. (The
        moves part matters with ``c = 0``: a plateau of zero-risk cells shares one cost, and
        only the cells near the line from the UAV to the target are within ``M`` moves.) An
        answer found before that point is checked, and the query rerun on the repaired labels
        (at most a few times); None past the work bounds. ``rid``: the previous route.
        """
        dstar = self._dstar
        work = 0
        fell = self._deferred_falls()
        if fell.size:
            # A few falls left out of the labels. If none of them can make a route cheaper
            # than the UAV's label (the least a route through a fallen cell costs, ``w + g``
            # there, is at least it: e.g. a teammate leaving a cell next to the UAV), a small
            # query bounds them (with c = 0 their repair would often reach the moves of most of
            # the map); past its bound, or when a fall may lower the UAV's own label (with
            # c = 0 on open ground the bound would then lower a whole plateau), they go to the
            # repair and the loop below runs as for any fall.
            least = float((self._map.w_now[fell] + dstar.labels.gc[fell]).min())
            label = float(dstar.labels.gc[o])
            if least >= label - 1e-12 * (1.0 + abs(label)):
                found = self._query(o, budget=self._fall_budget, rid=rid)
                work += self.expanded
                if found is not None:
                    return found
            self._flush_falls()
        for _ in range(8):
            try:
                found = self._query(o, rid=rid)
            except NoPathError:
                if dstar.queued == 0:
                    raise
                found = None  # a cell cut off before a fall may be open now: repair first
                work += self.expanded
                if not self._run(o, True, self._repair_budget):
                    break
                work += self.expanded
                continue
            work += self.expanded
            if found is None:
                break
            if dstar.queued == 0:
                self.expanded = work
                return found
            if not math.isfinite(found[1]):
                # met a cell whose label is still unknown mid-repair (cut off before a fall):
                # finish the repair first, as for a cut-off UAV
                if not self._run(o, True, self._repair_budget):
                    break
                work += self.expanded
                continue
            cost = found[1] + dstar.km[0]
            moves = len(found[0]) - 1 + dstar.km[1]
            lo = cost - 1e-12 * (1.0 + abs(cost))  # rounding margins
            hi = cost + 1e-9 * abs(cost) + 1e-12
            top = dstar.heap.keys[0]
            if top[0] > hi or (top[0] >= lo and top[1] > moves):
                self.expanded = work
                return found
            ok = self._run(o, False, self._repair_budget, (lo, hi, moves))
            work += self.expanded
            if not ok:
                break
            log = dstar.log
            if log.meta[1] == 0 and not self._queries.read(log.cells[: log.meta[0]]):
                # The repair changed no label the query read (its cells, their neighbours and
                # the walks of its clean-route checks), so rerun on the repaired labels it
                # would do the same steps to the same answer; and no queued key is now below
                # that answer (the repair's stop), so it is exact.
                self.expanded = work
                return found
        self.expanded = work
        return None

    def _plan_penalised(self, o: int, pen: NDArray[np.float64], prefer: ArrayLike | None) -> Path:
        """``plan(o, penalty)``: the guided query on ``weights + pen`` from exact labels."""
        if self._fresh:
            self._settle_fresh()
        elif self._dstar.queued > 0:  # D* Lite stopped at the UAV: finish its repair (bounded)
            work = self.expanded
            if not self._run(self._dstar.s_last, True, self._repair_budget):
                self._settle_fresh()
            self.expanded += work
        w_now = self._map.w_now
        rid = self._queries.set_route(prefer, w_now, pen)
        found = self._query(o, pen, self._penalty_budget, rid)
        if found is not None:
            return self._map.path(found[0])
        # past the work bound: a cold solve of the penalised map
        lab = cost_to_go(self.grid, w_now + pen, self.target)
        best = float(lab.distance[o])
        if not math.isfinite(best):
            raise NoPathError(
                f"no path from origin {self.grid.row_col(o)} to target "
                f"{self.grid.row_col(self.target)}: cells with P(S) = 1 cut them apart."
            )
        cells = lab.path_from(o)
        if rid >= 0:
            route = self._queries.route_from(o, rid)
            if route is not None and route.size <= cells.size:
                cost = float((w_now[route[1:]] + pen[route[1:]]).sum())
                if cost <= best + ROUTE_TOL * (1.0 + abs(best)):
                    cells = route  # the previous route is still least-cost: keep it
        return self._map.path(cells)
