"""Many minimum-risk plans toward one target on one map: the inner loop of the team planners.

The §7 sequential planner, its penalty sweep and the §9 local search (:mod:`planners.team.strategies`)
plan dozens of paths on the same map, differing only by a per-cell penalty. A
:class:`TargetPlanner` computes the map's plain link weights (Eq. 6/7) once and answers each
query with one cold bucket-queue solve (:mod:`planners.buckets`) on ``weights + penalty``:
exactly the path of ``plan_path(risk, origin, target, c, penalty=penalty)``, without
re-validating the map or rebuilding its weights.

The strategies' loops over many penalties and candidates (:meth:`TargetPlanner.sweep_cells`,
:meth:`TargetPlanner.avoiding_cells`, :meth:`TargetPlanner.cells_on`) run compiled
(:mod:`planners.team.search`) on the same search, and return cells, not ``Path`` objects.

A cold solve per query, not a warm start from the previous labels: a §7 penalty raises the
weight of a whole path, which invalidates the labels of every cell whose route crossed it,
and repairing those costs more than the bucket queue takes to label the map afresh.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_real

from ..bellman_ford import Labels, cost_to_go, exact_labels
from ..buckets import NO_PATH, BucketSolver, plan_cells, pool_chunks
from ..checks import check_n_uavs, check_passable_target, check_risk
from ..path import NoPathError, Path, make_path
from ..weights import MAX_PENALTY, PENALTY_HINT, check_c, check_penalty, link_weights
from .search import OK, avoiding_paths, join_paths, split_paths, sweep_teams

__all__ = ["MEMO_CELLS", "TargetPlanner", "avoiding_by_plans"]

#: Labelled cells a :class:`TargetPlanner` remembers (about 30 bytes each): a few hundred
#: penalised maps of 30x30, a few of 1000x1000.
MEMO_CELLS = 1 << 22


class TargetPlanner:
    """Least-cost paths toward one target of one map, under per-query penalties (§5, §7).

    Parameters
    ----------
    risk : RiskMap
    target : (row, col) or int
        The target cell (0-based, or a flat id); P(S) < 1.
    c : float
        Per-move constant of Eq. 7.

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> planner = TargetPlanner(RiskMap.from_kill_probability(SquareGrid(3, 4), 0.1), (1, 3))
    >>> first = planner.plan((1, 0))
    >>> penalty = np.zeros(12)
    >>> penalty[first.cells[1:-1]] = 1.0
    >>> first.cells.tolist(), planner.plan((1, 0), penalty).cells.tolist()
    ([4, 5, 6, 7], [4, 9, 10, 7])
    """

    def __init__(self, risk: RiskMap, target: object, c: float = 0.0) -> None:
        self.risk = check_risk(risk)
        self.c = check_c(c)
        self.grid = risk.grid
        self.target = check_passable_target(risk, self.grid.cell_of("target", target))
        self.weights = link_weights(risk, self.c)  # plain Eq. 6/7 weights; Path.cost uses them
        self.weights.setflags(write=False)
        self._p_kill = risk.p_kill
        self._solver = BucketSolver(self.grid)
        self._memo: dict[bytes | None, Labels] = {}
        # centres for the paths' lengths, once (small grids: a (n, 2) table is cheap)
        self._centers = self.grid.centers if self.grid.n_cells <= 1 << 18 else None
        self._memo_size = MEMO_CELLS // self.grid.n_cells
        self._kernel_args: tuple | None = None

    def kernel_args(self) -> tuple:
        """The grid and bucket-queue arguments of the compiled team loops
        (:mod:`planners.team.search`): a :class:`planners.buckets.BucketArgs` as a plain tuple,
        the form in which it crosses into numba (:mod:`planners.kernels`)."""
        if self._kernel_args is None:
            args = self._solver.kernel_args(pool_chunks(self.grid.n_cells))
            self._kernel_args = tuple(args)
        return self._kernel_args

    def _penalised(self, penalty: ArrayLike | None) -> NDArray[np.float64]:
        if penalty is None:
            return self.weights
        return self.weights + check_penalty(
            penalty, self.weights.size
        )  # the same sum as link_weights(risk, c, penalty)

    def _memo_labels(self, w: NDArray[np.float64]) -> Labels:
        key = None if w is self.weights else w.tobytes()  # the weights, bit for bit
        lab = self._memo.get(key)
        if lab is None:
            lab = self._labels_of(w)
            if len(self._memo) < self._memo_size:
                self._memo[key] = lab
        return lab

    def labels(self, penalty: ArrayLike | None = None) -> Labels:
        """Cost-to-go labels toward the target on ``weights + penalty`` (Eq. 8)."""
        return self._labels_of(self._penalised(penalty))

    def _labels_of(self, w: NDArray[np.float64]) -> Labels:
        # w is valid by construction (checked weights + checked penalty): no re-check here
        out = self._solver.solve(w, self.target)
        if out is None:  # the bucket queue gave up: the sweeps are exact for any weights
            return cost_to_go(self.grid, w, self.target)
        dist, _, succ, updates = out
        return exact_labels(dist, succ, w, self.target, self.grid, 0, updates)

    def plan(self, origin: object, penalty: ArrayLike | None = None) -> Path:
        """The path of ``plan_path(risk, origin, target, c, penalty=penalty)``.

        ``Path.cost`` and ``survival`` are on the plain map; ``labels`` are those of the
        penalised weights. Raises :class:`NoPathError` when the target is unreachable.
        Labels are remembered per penalty (the team strategies ask for the same penalised
        map many times: the same earlier paths, the same penalty values), up to
        ``MEMO_CELLS`` labelled cells in all.
        """
        grid = self.grid
        o = grid.cell_of("origin", origin)
        if o == self.target:
            raise ValueError(
                f"origin and target are the same cell {grid.row_col(o)}: give two different cells (§4)."
            )
        return self._path(o, self._memo_labels(self._penalised(penalty)))

    def _path(self, o: int, lab: Labels) -> Path:
        if not np.isfinite(lab.distance[o]):
            grid = self.grid
            raise NoPathError(
                f"no path from origin {grid.row_col(o)} to target {grid.row_col(self.target)}: cells "
                "with P(S) = 1 cut them apart. Lower those kill probabilities or move the origin or "
                "target."
            )
        cells = lab.path_from(o)
        return make_path(
            self.grid, cells, self.weights[cells[1:]], self._p_kill[cells], lab, self._centers
        )

    def plan_team(
        self, origin: object, n_uavs: int, penalty: float, first: Path | None = None
    ) -> list[Path]:
        """The §7 sequential plans of :func:`planners.plan_team` (``n_uavs``, ``penalty`` checked).

        ``first`` may give vehicle 1's path (``self.plan(origin)``), shared by every penalty of
        a sweep.
        """
        n_uavs = check_n_uavs(n_uavs)
        penalty = check_real("penalty", penalty, lo=0.0, hi=MAX_PENALTY, hint=PENALTY_HINT)
        if first is not None and not isinstance(first, Path):
            raise ValueError(f"first={first!r} is not a Path: give self.plan(origin) or None.")
        o = self.grid.cell_of("origin", origin)
        if o == self.target:
            self.plan(o)  # raises plan()'s error
        extra = np.zeros(self.grid.n_cells)
        paths: list[Path] = []
        for u in range(n_uavs):
            if u == 0 and first is not None:
                p = first
            else:  # weights + extra: the sum plan(o, extra) would form, without re-checks
                w = self.weights + extra if extra.any() else self.weights
                p = self._path(o, self._memo_labels(w))
            paths.append(p)
            extra[p.cells[1:-1]] += penalty
        return paths

    # typed array parameters: alike in shape to dstar_lite.query's run only
    def sweep_cells(
        self,
        origin: int,
        n_uavs: int,
        penalties: NDArray[np.float64],
        first: NDArray[np.int64],
        tables: tuple,
        max_states: int,
        k: int,
    ) -> tuple[list[list[NDArray[np.int64]]], NDArray[np.float64]] | None:
        """The cells of :meth:`plan_team` for each penalty and each team's exact P(>= ``k``).

        ``origin`` a flat id, ``penalties`` checked, ``first`` the cells of ``plan(origin)``,
        ``tables`` :func:`uavthreat_env.exact.entry_survival` of the map. Compiled in one loop
        (:func:`planners.team.search.sweep_teams`); None when a step needs the public calls
        (see :mod:`planners.team.search`), which the caller then makes.
        """
        st, flat, bounds, scores = sweep_teams(
            self.weights, self.kernel_args(), self.target, origin, n_uavs, penalties,
            np.array(first, dtype=np.int64), tables, max_states, k,
        )  # fmt: skip
        if st != OK:
            return None
        paths = split_paths(flat, bounds)
        teams = [paths[i * n_uavs : (i + 1) * n_uavs] for i in range(penalties.size)]
        return teams, scores

    def avoiding_cells(
        self,
        origin: int,
        avoid: NDArray[np.float64],
        penalties: NDArray[np.float64],
        known: dict[int, NDArray[np.int64]] | None = None,
    ) -> list[NDArray[np.int64]]:
        """The cells of ``plan(origin, pen * avoid)`` for each ``pen > 0`` of ``penalties``
        (checked), skipping those that leave the target unreachable; ``avoid`` (n,) >= 0.
        ``known`` gives some of them already (by the penalty's index), not planned again."""
        known = known or {}
        mask = np.array([i in known for i in range(penalties.size)], dtype=np.bool_)
        given = [known.get(i, np.zeros(0, np.int64)) for i in range(penalties.size)]
        known_flat, known_bounds = (
            join_paths(given) if given else (np.zeros(0, np.int64), np.zeros(1, np.int64))
        )
        st, flat, bounds = avoiding_paths(
            self.weights, self.kernel_args(), self.target, origin, avoid, penalties, mask,
            known_flat, known_bounds,
        )  # fmt: skip
        if st == OK:
            return split_paths(flat, bounds)
        # a search the kernel hands back: the public calls
        return avoiding_by_plans(lambda pen: self.plan(origin, pen), avoid, penalties, known)

    def cells_on(self, origin: int, weights: NDArray[np.float64]) -> NDArray[np.int64] | None:
        """The cells of ``plan_path``'s Bellman-Ford path from ``origin`` on other checked
        ``weights`` of this grid and target (a conditioned map), or None if unreachable."""
        n = self.grid.n_cells
        out = np.empty(n, dtype=np.int64)
        st, length = plan_cells(
            weights, self.kernel_args(), self.target, origin, np.empty(n),
            np.empty(n, dtype=np.int32), out,
        )  # fmt: skip
        if st == OK:
            return out[:length].copy()
        if st == NO_PATH:
            return None
        lab = self._labels_of(weights)  # the search hands back: the solver and its fallback
        return lab.path_from(origin) if np.isfinite(lab.distance[origin]) else None


def avoiding_by_plans(
    plan, avoid: NDArray[np.float64], penalties, known: dict[int, NDArray[np.int64]]
) -> list[NDArray[np.int64]]:
    """The avoiding candidates by public calls: the cells of ``plan(pen * avoid)`` (``plan``
    takes the penalty map) for each ``pen > 0`` of ``penalties``, ``known[i]`` where given,
    skipping the penalties that leave the target unreachable."""
    out = []
    for i, pen in enumerate(penalties):
        if pen <= 0:
            continue
        if i in known:
            out.append(known[i])
            continue
        try:
            out.append(plan(pen * avoid).cells)
        except NoPathError:
            continue
    return out
