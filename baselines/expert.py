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
cloning (:mod:`baselines.imitation`) uses.

Tables are cached per belief map (keyed by the map's bytes), so labelling a batch of B x m UAVs
is one fancy-indexing lookup: millions of labels per second (``benchmarks/bench_expert.py``).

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

from planners import cost_to_go, link_weights
from uavthreat_env import Grid, RiskMap
from uavthreat_env.sim import BatchSim
from uavthreat_env.validation import check_int, check_real

__all__ = ["ExpertTable", "expert_table", "PlannerExpert", "INACTIVE"]

INACTIVE = -1  # label of a UAV that is no longer flying (the simulator ignores its entry)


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
    grid: Grid, p_kill: ArrayLike, target: int, c: float = 0.05, rtol: float = 1e-9
) -> ExpertTable:
    """The :class:`ExpertTable` of a belief map ``p_kill`` (P(S) per cell, Eq. 2) and ``target``.

    One Bellman-Ford (Eq. 8) on the Eq. 7 weights with per-move constant ``c``.
    """
    c = check_real("c", c, 0.0, hint="give the Eq. 7 per-move cost, a float >= 0 (e.g. 0.05)")
    rtol = check_real("rtol", rtol, 0.0, hint="give the relative tie tolerance, e.g. 1e-9")
    p = np.asarray(p_kill, dtype=np.float64).reshape(-1)
    if p.shape != (grid.n_cells,):
        raise ValueError(f"p_kill has {p.size} entries: give one P(S) per cell ({grid.n_cells}).")
    target = grid.check_cell("target", target)
    risk = RiskMap.from_kill_probability(grid, p)
    w = link_weights(risk, c=c)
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

    Only free kinematics (actions are directions); turn-limited UAVs need the heading-aware
    planner and are refused.
    """

    def __init__(self, c: float = 0.05, rtol: float = 1e-9, cache_size: int = 4096) -> None:
        self.c = check_real("c", c, 0.0, hint="give the Eq. 7 per-move cost (e.g. 0.05)")
        self.rtol = check_real("rtol", rtol, 0.0, hint="give the relative tie tolerance")
        self.cache_size = check_int("cache_size", cache_size, 1, hint="give the maps to cache")
        self._tables: OrderedDict[bytes, ExpertTable] = OrderedDict()
        self.bellman_ford_calls = 0  # tables computed (cache misses), for tests and benchmarks

    # ------------------------------------------------------------------ tables
    def table(self, grid: Grid, p_kill: NDArray[np.float64], target: int) -> ExpertTable:
        """The cached :class:`ExpertTable` of one belief map."""
        p = np.ascontiguousarray(p_kill, dtype=np.float64)
        h = hashlib.blake2b(p.tobytes(), digest_size=16)
        h.update(np.array([grid.rows, grid.cols, grid.max_degree, target], np.int64).tobytes())
        h.update(grid.kind.encode())
        key = h.digest()
        tab = self._tables.get(key)
        if tab is None:
            tab = expert_table(grid, p, target, self.c, self.rtol)
            self.bellman_ford_calls += 1
            self._tables[key] = tab
            if len(self._tables) > self.cache_size:
                self._tables.popitem(last=False)
        else:
            self._tables.move_to_end(key)
        return tab

    def _episode_tables(self, sim: BatchSim) -> tuple[list[ExpertTable], NDArray[np.int64]]:
        """One table per distinct belief of the batch and the table index of every episode."""
        B = sim.n_envs
        row = getattr(sim, "belief_row", None)
        shared = bool(getattr(sim, "shared_belief", False)) and not sim.scenario.patrols
        if shared and row is not None:
            # beliefs shared per map: one representative episode per belief row
            rows, first, inv = np.unique(np.asarray(row), return_index=True, return_inverse=True)
            ps = sim.belief_p_kill(first)
            tabs = [self.table(sim.grid, ps[u], sim.target) for u in range(len(rows))]
            return tabs, inv.reshape(-1).astype(np.int64)
        ps = sim.belief_p_kill(np.arange(B))
        tabs, index, seen = [], np.empty(B, np.int64), {}
        for b in range(B):
            t = self.table(sim.grid, ps[b], sim.target)
            j = seen.setdefault(id(t), len(tabs))
            if j == len(tabs):
                tabs.append(t)
            index[b] = j
        return tabs, index

    # ------------------------------------------------------------------ labels
    def labels(
        self, sim: BatchSim, return_optimal: bool = False
    ) -> NDArray[np.int64] | tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """The expert's (B, m) directions (:data:`INACTIVE` for UAVs no longer flying).

        With ``return_optimal`` also the (B, m, D) bool set of optimal moves (all False for
        inactive UAVs). Masked moves (off the grid, into P(S) = 1) are never chosen.
        """
        if getattr(sim, "turn_limited", False):
            raise ValueError(
                "sim has turn-limited kinematics: PlannerExpert labels free-kinematics "
                "directions only; use BatchSim(kinematics='free')."
            )
        tabs, index = self._episode_tables(sim)
        pos = np.asarray(sim.position)
        active = np.asarray(sim.active)
        if len(tabs) == 1:
            act = tabs[0].best[pos]
            opt = tabs[0].optimal[pos] if return_optimal else None
        else:
            best = np.stack([t.best for t in tabs])  # (U, n)
            act = best[index[:, None], pos]
            opt = None
            if return_optimal:
                optimal = np.stack([t.optimal for t in tabs])  # (U, n, D)
                opt = optimal[index[:, None], pos]
        act = np.where(active, act, INACTIVE).astype(np.int64)
        if not return_optimal:
            return act
        opt = opt & active[..., None]
        return act, opt

    def q_values(self, sim: BatchSim) -> NDArray[np.float64]:
        """(B, m, D) ``Q = w_j + D_j`` of every move of every UAV (inf where illegal)."""
        tabs, index = self._episode_tables(sim)
        q = np.stack([t.q for t in tabs])
        return q[index[:, None], np.asarray(sim.position)]

    def __call__(self, sim: BatchSim) -> NDArray[np.int64]:
        return self.labels(sim)  # type: ignore[return-value]
