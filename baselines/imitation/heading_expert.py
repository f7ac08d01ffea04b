"""Heading-aware expert labels: the planner's turn for every turn-limited UAV of a :class:`BatchSim`.

Under turn-limited kinematics (:mod:`uavthreat_env.kinematics`) a UAV in cell ``i`` flying
heading ``h`` chooses one of the relative actions :data:`~uavthreat_env.kinematics.TURN_ACTIONS`
(0 left, 1 straight, 2 right); action ``a`` flies direction ``k = h + 1 - a (mod D)`` into
``j = nb[i, k]``. The expert is the heading-aware planner (paper §9, the (cell, heading) state
graph of :mod:`planners.heading`) made explicit as a table: for a belief map P(S) it computes
once the Eq. 7 link weights ``w = link_weights(risk, c)`` and the heading-aware cost-to-go
``D(j, k)`` of every state (:func:`planners.heading_cost.heading_cost_to_go`, turns of at most
one direction step), and the value of action ``a`` in state ``(i, h)`` is

    Q(i, h, a) = w_j + D(j, k)        (inf off the grid or into a cell of P(S) = 1),

the link weight of the next cell plus the heading-aware cost-to-go of (next cell, new heading).
The label is ``argmin_a Q`` (ties: straight first, then left, then right); the actions within
``rtol`` of the minimum form the optimal set that set-valued behaviour cloning uses. A state
with no finite Q (the target cannot be reached without more than a 45° turn, e.g. flying into
a corner) gets every legal action as "optimal".

Teams: every UAV gets the 1-UAV table (strategy ``"same"``); the §7 sequential-penalty expert
of :class:`~baselines.imitation.expert.PlannerExpert` plans free moves and has no heading-aware
counterpart here.

Examples
--------
>>> from uavthreat_env.sim import BatchSim
>>> sim = BatchSim("tiny", n_envs=2, seed=0, kinematics="turn-limited")
>>> actions, optimal = HeadingPlannerExpert().labels(sim, return_optimal=True)
>>> actions.shape, optimal.shape
((2, 1), (2, 1, 3))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.imitation.expert import PlannerExpert, check_table_args
from planners import link_weights
from planners.heading_cost import heading_cost_to_go
from uavthreat_env import Grid
from uavthreat_env.kinematics import TURN_ACTIONS
from uavthreat_env.sim import BatchSim

__all__ = ["HeadingExpertTable", "heading_expert_table", "HeadingPlannerExpert", "turn_directions"]

#: Preference among equally good relative actions: straight, then left, then right.
_TIE_ORDER = np.array([1, 0, 2], dtype=np.int64)


def turn_directions(n_directions: int) -> NDArray[np.int64]:
    """``(D, 3)`` direction ``h + 1 - a (mod D)`` flown by relative action ``a`` after heading
    ``h`` (:data:`~uavthreat_env.kinematics.TURN_ACTIONS`)."""
    h = np.arange(n_directions)[:, None]
    return (h + 1 - np.arange(len(TURN_ACTIONS))[None, :]) % n_directions


@dataclass(frozen=True)
class HeadingExpertTable:
    """The heading-aware expert's decisions for every (cell, heading) state of one map.

    Attributes
    ----------
    q : (n_cells, D, 3) float64
        ``Q(i, h, a) = w_j + D(j, k)`` of relative action ``a`` (inf where illegal or where the
        target cannot be reached from the next state).
    best : (n_cells, D) int64
        The expert's relative action per state (the first optimal one in the order straight,
        left, right; the first legal one where none reaches the target).
    optimal : (n_cells, D, 3) bool
        The actions within ``rtol`` of the minimum (never empty).
    distance : (n_cells, D) float64
        The heading-aware cost-to-go ``D(i, h)``.
    """

    q: NDArray[np.float64]
    best: NDArray[np.int64]
    optimal: NDArray[np.bool_]
    distance: NDArray[np.float64]


def heading_expert_table(
    grid: Grid, p_kill: ArrayLike, target: int, c: float = 0.05, rtol: float = 1e-9
) -> HeadingExpertTable:
    """The :class:`HeadingExpertTable` of a belief map ``p_kill`` (P(S) per cell, Eq. 2).

    One heading-aware cost-to-go (turns of one direction step) on the Eq. 7 weights with
    per-move constant ``c`` (module doc).
    """
    risk, target, c, rtol = check_table_args(grid, p_kill, target, c, rtol)
    w = link_weights(risk, c=c)
    dist = np.asarray(heading_cost_to_go(grid, w, target, max_turn=1).distance)
    k = turn_directions(grid.max_degree)  # (D, 3)
    nb = np.asarray(grid.neighbors, dtype=np.int64)[:, k]  # (n, D, 3) next cell
    ok = nb >= 0
    safe = np.where(ok, nb, 0)
    q = np.where(ok, w[safe] + dist[safe, k[None]], np.inf)
    qmin = q.min(axis=2, keepdims=True)
    finite = np.isfinite(qmin[..., 0])
    optimal = np.isfinite(q) & (q <= qmin + rtol * np.maximum(1.0, np.abs(qmin)))
    legal = ok & np.isfinite(w[safe])
    optimal[~finite] = legal[~finite]  # hopeless states: every legal action, else every one
    optimal[~optimal.any(axis=2)] = True
    best = _TIE_ORDER[optimal[..., _TIE_ORDER].argmax(axis=2)]
    for a in (q, best, optimal, dist):
        a.setflags(write=False)
    return HeadingExpertTable(q, best, optimal, dist)


class HeadingPlannerExpert(PlannerExpert):
    """The heading-aware planner's relative action for each active UAV of a turn-limited
    :class:`BatchSim` (any B, m; every UAV labelled by the 1-UAV table, module doc).

    Parameters
    ----------
    c : float
        Per-move constant of Eq. 7 (> 0 breaks the ties of zero-risk plateaus).
    rtol : float
        Relative tolerance of the optimal set.
    cache_size : int
        Belief maps whose tables are kept (a table holds ``n_cells * D * 3`` Q values: 170 kB
        on 30x30, so the default keeps about 90 MB at most).
    """

    def __init__(self, c: float = 0.05, rtol: float = 1e-9, cache_size: int = 512) -> None:
        super().__init__(c=c, rtol=rtol, cache_size=cache_size, strategy="same")

    def _one_table(  # type: ignore[override]
        self, grid: Grid, p_kill: NDArray[np.float64], target: int
    ) -> HeadingExpertTable:
        return heading_expert_table(grid, p_kill, target, self.c, self.rtol)

    def _check_kinematics(self, sim: BatchSim) -> None:
        if not getattr(sim, "turn_limited", False):
            raise ValueError(
                "sim has free kinematics: HeadingPlannerExpert labels the relative actions of "
                "turn-limited UAVs; use PlannerExpert, or BatchSim(kinematics='turn-limited')."
            )

    def _states(self, sim: BatchSim) -> tuple[NDArray[np.int64], ...]:
        """The (B, m) cell and heading of every UAV: its (cell, heading) state."""
        return np.asarray(sim.position), np.asarray(sim.heading)
