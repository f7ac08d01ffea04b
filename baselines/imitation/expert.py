"""Batched expert labels: the planner's move for every active UAV of a :class:`BatchSim`.

The expert is the Bellman-Ford reference made explicit as a per-cell table. For a belief map
P(S) (Eq. 2) it computes, once, the Eq. 7 link weights ``w_j = -log(1 - P(S_j)) + c`` and the
cost-to-go ``D_j`` to the target (Eq. 8, :func:`planners.cost_to_go`); the value of moving from
cell i in direction k to neighbour ``j = nb[i, k]`` is

    Q(i, k) = w_j + D_j           (inf off the grid or into a cell of P(S) = 1)

and the expert's move is ``argmin_k Q(i, k)``. A small ``c > 0`` (default 0.05) makes the
expert prefer the shorter of two equally safe routes: with ``c = 0`` every zero-risk cell ties
and the labels are ambiguous to imitate. Moves within ``rtol`` of the minimum form the set of
optimal moves (ties, about 2-3 per cell on square-8 plateaus), which set-valued behaviour
cloning (:mod:`baselines.imitation.dagger`) uses.

Teams (paper §7): with ``strategy="sequential-penalty"`` (the default) UAV i of a team of m
is labelled by its own table: the §7 sequential plan of the belief from the team's origin
(:func:`planners.plan_team`, penalty ``penalty`` on the cells of earlier UAVs' paths) gives
the paths of UAVs 0..i-1, and UAV i's table is the cost-to-go on the link weights penalised
by them (:func:`planners.link_weights` with ``penalty``), ``Q_i(x, k) = w'_j + D'_j``. A team
imitating these labels spreads out as :class:`baselines.reference.ReferencePolicy` does; with
``strategy="same"`` every UAV gets the 1-UAV table (one route for the whole team). For m = 1
both are the 1-UAV table.

Tables are cached per belief map and team size (keyed by the map's bytes), so labelling a batch
of B x m UAVs is one fancy-indexing lookup: millions of labels per second
(``benchmarks/bench_expert.py``).

Examples
--------
>>> import numpy as np
>>> from uavthreat_env.sim import BatchSim
>>> sim = BatchSim("tiny", n_envs=2, seed=0)
>>> expert = PlannerExpert()
>>> actions, optimal = expert.labels(sim, return_optimal=True)
>>> actions.shape, optimal.shape
((2, 1), (2, 1, 8))
>>> bool(optimal[0, 0, actions[0, 0]])
True
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.reference import remaining_penalty
from planners import NoPathError, cost_to_go, link_weights, plan_team
from uavthreat_env import Grid, RiskMap
from uavthreat_env.sim import BatchSim
from uavthreat_env.validation import check_choice, check_int, check_real

__all__ = [
    "ExpertTable",
    "check_table_args",
    "expert_table",
    "team_expert_tables",
    "PlannerExpert",
    "INACTIVE",
    "EXPERT_STRATEGIES",
    "TEAM_PENALTY",
]

INACTIVE = -1  # label of a UAV that is no longer flying (the simulator ignores its entry)
#: Team labelling: ``sequential-penalty`` (§7, one table per UAV index) or ``same`` (one table).
EXPERT_STRATEGIES = ("sequential-penalty", "same")
#: The §7 penalty [link-weight units] of the team expert: ReferencePolicy's default.
TEAM_PENALTY = 1.0


@dataclass(frozen=True)
class ExpertTable:
    """The expert's decisions for every cell of one map.

    Attributes
    ----------
    q : (n_cells, D) float64
        ``Q(i, k) = w_j + D_j`` of the move from cell i in direction k (inf where illegal or
        where the target cannot be reached from the neighbour).
    best : (n_cells,) int64
        The expert's direction per cell: the first optimal move (the reference planner's
        successor when it is optimal), or the first legal move where no move reaches the target.
    optimal : (n_cells, D) bool
        All moves within ``rtol`` of the minimum (never empty: where no move reaches the target
        every legal move is "optimal", and where none is legal every direction is).
    distance : (n_cells,) float64
        Cost-to-go ``D_i`` of Eq. 8 with the Eq. 7 weights.
    """

    q: NDArray[np.float64]
    best: NDArray[np.int64]
    optimal: NDArray[np.bool_]
    distance: NDArray[np.float64]


def expert_table(
    grid: Grid,
    p_kill: ArrayLike,
    target: int,
    c: float = 0.05,
    rtol: float = 1e-9,
    penalty: ArrayLike | None = None,
) -> ExpertTable:
    """The :class:`ExpertTable` of a belief map ``p_kill`` (P(S) per cell, Eq. 2) and ``target``.

    One Bellman-Ford (Eq. 8) on the Eq. 7 weights with per-move constant ``c``, plus the
    per-cell ``penalty`` if given (the §7 team penalty: ``q`` and ``distance`` are then on the
    penalised weights, :func:`planners.link_weights`).
    """
    risk, target, c, rtol = check_table_args(grid, p_kill, target, c, rtol)
    return _table_of(risk, target, c, rtol, penalty)


def check_table_args(
    grid: Grid, p_kill: ArrayLike, target: int, c: float, rtol: float
) -> tuple[RiskMap, int, float, float]:
    """The arguments that every expert table takes, checked: ``(risk, target, c, rtol)``."""
    c = check_real("c", c, 0.0, hint="give the Eq. 7 per-move cost, a float >= 0 (e.g. 0.05)")
    rtol = check_real("rtol", rtol, 0.0, hint="give the relative tie tolerance, e.g. 1e-9")
    p = np.asarray(p_kill, dtype=np.float64).reshape(-1)
    if p.shape != (grid.n_cells,):
        raise ValueError(f"p_kill has {p.size} entries: give one P(S) per cell ({grid.n_cells}).")
    target = grid.check_cell("target", target)
    return RiskMap.from_kill_probability(grid, p), target, c, rtol


def _table_of(
    risk: RiskMap, target: int, c: float, rtol: float, penalty: ArrayLike | None
) -> ExpertTable:
    """:func:`expert_table` of a checked RiskMap and target (one RiskMap for a team's tables)."""
    grid = risk.grid
    w = link_weights(risk, c=c, penalty=penalty)
    labels = cost_to_go(grid, w, target)
    dist = np.asarray(labels.distance, dtype=np.float64)
    nb = np.asarray(grid.neighbors, dtype=np.int64)
    ok = nb >= 0
    safe = np.where(ok, nb, 0)
    q = np.where(ok, w[safe] + dist[safe], np.inf)
    qmin = q.min(axis=1, keepdims=True)
    finite = np.isfinite(qmin[:, 0])
    optimal = np.isfinite(q) & (q <= qmin + rtol * np.maximum(1.0, np.abs(qmin)))
    legal = ok & np.isfinite(w[safe])
    # hopeless cells: keep the set non-empty (every legal move, else every direction)
    optimal[~finite] = legal[~finite]
    optimal[~optimal.any(axis=1)] = True
    best = optimal.argmax(axis=1).astype(np.int64)
    # prefer the planner's own successor when it is among the optimal moves
    succ = np.asarray(labels.successor, dtype=np.int64)
    hit = (nb == succ[:, None]) & (succ[:, None] >= 0) & optimal
    has = hit.any(axis=1)
    best[has] = hit[has].argmax(axis=1)
    for a in (q, best, optimal, dist):
        a.setflags(write=False)
    return ExpertTable(q, best, optimal, dist)


def team_expert_tables(
    grid: Grid,
    p_kill: ArrayLike,
    origin: int,
    target: int,
    n_uavs: int,
    c: float = 0.05,
    penalty: float = TEAM_PENALTY,
    rtol: float = 1e-9,
) -> tuple[ExpertTable, ...]:
    """One :class:`ExpertTable` per UAV index of a team (§7 sequential penalties).

    The paths of :func:`planners.plan_team` (from ``origin``, per-move constant ``c``,
    ``penalty``) fix the penalty of each UAV: UAV i's table is :func:`expert_table` with the
    penalty map of paths 0..i-1 (``penalty`` on each of their cells but the origin and the
    target, accumulated as plan_team does; :func:`baselines.reference.remaining_penalty`).
    UAV 0's table is the 1-UAV table. Where no path joins origin and target (walls) every UAV
    gets the 1-UAV table.
    """
    m = check_int("n_uavs", n_uavs, 1, hint="give the team size, an int >= 1")
    penalty = check_real("penalty", penalty, 0.0, hint="give a §7 penalty >= 0 (e.g. 1.0)")
    risk, target, c, rtol = check_table_args(grid, p_kill, target, c, rtol)
    first = _table_of(risk, target, c, rtol, None)
    if m == 1 or penalty == 0.0:
        return (first,) * m
    origin = grid.check_cell("origin", origin)
    try:
        paths = plan_team(risk, origin, target, m, penalty, c=c)
    except NoPathError:
        return (first,) * m
    tabs = [first]
    for i in range(1, m):
        # the cells UAVs 0..i-1 fly after leaving the origin (the target is never penalised)
        extra = remaining_penalty(grid.n_cells, [q.cells[1:] for q in paths[:i]], penalty, target)
        tabs.append(_table_of(risk, target, c, rtol, extra))
    return tuple(tabs)


class PlannerExpert:
    """The planner's action for each active UAV of a :class:`BatchSim` (any B, m).

    Parameters
    ----------
    c : float
        Per-move constant of Eq. 7 (> 0 breaks the ties of zero-risk plateaus; default 0.05).
    rtol : float
        Relative tolerance of the optimal set.
    cache_size : int
        Belief maps whose tables are kept (least recently used are dropped).
    strategy : {"sequential-penalty", "same"}
        Teams: UAV i's labels from the §7 sequential plan (:func:`team_expert_tables`), or the
        1-UAV labels for every UAV. Identical for one UAV.
    penalty : float
        The §7 penalty of ``sequential-penalty`` [link-weight units].

    Only free kinematics (actions are directions); turn-limited UAVs are labelled by
    :class:`baselines.imitation.heading_expert.HeadingPlannerExpert`.
    """

    def __init__(
        self,
        c: float = 0.05,
        rtol: float = 1e-9,
        cache_size: int = 4096,
        strategy: str = "sequential-penalty",
        penalty: float = TEAM_PENALTY,
    ) -> None:
        self.c = check_real("c", c, 0.0, hint="give the Eq. 7 per-move cost (e.g. 0.05)")
        self.rtol = check_real("rtol", rtol, 0.0, hint="give the relative tie tolerance")
        self.cache_size = check_int("cache_size", cache_size, 1, hint="give the maps to cache")
        self.strategy = check_choice("strategy", strategy, EXPERT_STRATEGIES)
        self.penalty = check_real("penalty", penalty, 0.0, hint="give a §7 penalty >= 0")
        self._tables: OrderedDict[bytes, tuple[ExpertTable, ...]] = OrderedDict()
        self.bellman_ford_calls = 0  # maps whose tables were computed (cache misses)

    # ------------------------------------------------------------------ tables
    def table(self, grid: Grid, p_kill: NDArray[np.float64], target: int) -> ExpertTable:
        """The cached 1-UAV :class:`ExpertTable` of one belief map."""
        return self.team_tables(grid, p_kill, -1, target, 1)[0]

    def team_tables(
        self, grid: Grid, p_kill: NDArray[np.float64], origin: int, target: int, n_uavs: int
    ) -> tuple[ExpertTable, ...]:
        """The cached tables of one belief map, one per UAV index (:func:`team_expert_tables`;
        ``strategy="same"`` or one UAV: the 1-UAV table for every index; ``origin`` unused)."""
        team = self.strategy == "sequential-penalty" and n_uavs > 1 and self.penalty > 0.0
        p = np.ascontiguousarray(p_kill, dtype=np.float64)
        h = hashlib.blake2b(p.tobytes(), digest_size=16)
        key_ints = [grid.rows, grid.cols, grid.max_degree, target, origin if team else -1]
        h.update(np.array(key_ints + [n_uavs if team else 1], np.int64).tobytes())
        h.update(grid.kind.encode())
        key = h.digest()
        tabs = self._tables.get(key)
        if tabs is None:
            tabs = self._compute_tables(grid, p, origin, target, n_uavs, team)
            self.bellman_ford_calls += 1
            self._tables[key] = tabs
            if len(self._tables) > self.cache_size:
                self._tables.popitem(last=False)
        else:
            self._tables.move_to_end(key)
        if len(tabs) != n_uavs:
            tabs = tabs[:1] * n_uavs
        return tabs

    def _compute_tables(
        self,
        grid: Grid,
        p_kill: NDArray[np.float64],
        origin: int,
        target: int,
        n_uavs: int,
        team: bool,
    ) -> tuple[ExpertTable, ...]:
        """The tables of one belief map (a cache miss of :meth:`team_tables`)."""
        if team:
            return team_expert_tables(
                grid, p_kill, origin, target, n_uavs, self.c, self.penalty, self.rtol
            )
        return (self._one_table(grid, p_kill, target),)

    def _one_table(self, grid: Grid, p_kill: NDArray[np.float64], target: int) -> ExpertTable:
        """The 1-UAV table of one belief map (the heading-aware expert has its own)."""
        return expert_table(grid, p_kill, target, self.c, self.rtol)

    def _episode_tables(
        self, sim: BatchSim
    ) -> tuple[list[tuple[ExpertTable, ...]], NDArray[np.int64]]:
        """One team of tables per distinct belief of the batch and the index of every episode."""
        B, m = sim.n_envs, sim.n_uavs
        row = getattr(sim, "belief_row", None)
        shared = bool(getattr(sim, "shared_belief", False)) and not sim.scenario.patrols

        def tables(p):
            return self.team_tables(sim.grid, p, sim.origin, sim.target, m)

        if shared and row is not None:
            # beliefs shared per map: one representative episode per belief row
            rows, first, inv = np.unique(np.asarray(row), return_index=True, return_inverse=True)
            ps = sim.belief_p_kill(first)
            tabs = [tables(ps[u]) for u in range(len(rows))]
            return tabs, inv.reshape(-1).astype(np.int64)
        ps = sim.belief_p_kill(np.arange(B))
        tabs, index, seen = [], np.empty(B, np.int64), {}
        for b in range(B):
            t = tables(ps[b])
            j = seen.setdefault(id(t[0]), len(tabs))
            if j == len(tabs):
                tabs.append(t)
            index[b] = j
        return tabs, index

    @staticmethod
    def _stack(tabs: list[tuple[ExpertTable, ...]], name: str) -> NDArray:
        """(U, m, n, ...) of one field of every team of tables."""
        return np.stack([np.stack([getattr(t, name) for t in team]) for team in tabs])

    # ------------------------------------------------------------------ labels
    def _check_kinematics(self, sim: BatchSim) -> None:
        """``ValueError`` unless the sim's UAVs move as this expert's actions assume."""
        if getattr(sim, "turn_limited", False):
            raise ValueError(
                "sim has turn-limited kinematics: PlannerExpert labels free-kinematics "
                "directions only; label them with baselines.imitation.heading_expert."
                "HeadingPlannerExpert (or use BatchSim(kinematics='free'))."
            )

    def _states(self, sim: BatchSim) -> tuple[NDArray[np.int64], ...]:
        """The (B, m) indices of every UAV's state into a table's leading axes: its cell."""
        return (np.asarray(sim.position),)

    def labels(
        self, sim: BatchSim, return_optimal: bool = False
    ) -> NDArray[np.int64] | tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """The expert's (B, m) actions (:data:`INACTIVE` for UAVs no longer flying): here the
        directions, for :class:`~baselines.imitation.heading_expert.HeadingPlannerExpert` the
        relative actions.

        With ``return_optimal`` also the (B, m, A) bool set of optimal actions (all False for
        inactive UAVs; A: the D directions, or the 3 relative actions). Masked actions (off the
        grid, into P(S) = 1) are never chosen where a legal one reaches the target.
        """
        self._check_kinematics(sim)
        tabs, index = self._episode_tables(sim)
        states = self._states(sim)
        active = np.asarray(sim.active)
        uav = np.arange(sim.n_uavs)[None, :]
        opt = None
        if len(tabs) == 1:
            act = np.stack([t.best for t in tabs[0]])[(uav, *states)]
            if return_optimal:
                opt = np.stack([t.optimal for t in tabs[0]])[(uav, *states)]
        else:
            act = self._stack(tabs, "best")[(index[:, None], uav, *states)]
            if return_optimal:
                opt = self._stack(tabs, "optimal")[(index[:, None], uav, *states)]
        act = np.where(active, act, INACTIVE).astype(np.int64)
        if not return_optimal:
            return act
        return act, opt & active[..., None]

    def q_values(self, sim: BatchSim) -> NDArray[np.float64]:
        """(B, m, A) ``Q`` of every action of every UAV (module doc; inf where illegal; on UAV
        i's penalised weights under ``sequential-penalty``)."""
        tabs, index = self._episode_tables(sim)
        q = self._stack(tabs, "q")
        return q[(index[:, None], np.arange(sim.n_uavs)[None, :], *self._states(sim))]

    def __call__(self, sim: BatchSim) -> NDArray[np.int64]:
        return self.labels(sim)  # type: ignore[return-value]
