"""A team policy network for the ``grid`` observation: the §7 sequential planner, learned.

:class:`TeamPlannerVIN` is :class:`baselines.networks.planner_vin.PlannerVIN` (a learned per-cell cost
``w``, K rounds of Bellman-Ford, the Q read-out at the UAV's cell) flown by the team expert's
structure (:func:`baselines.imitation.expert.team_expert_tables`, paper §7): UAV 0 reads out the
cost-to-go ``V_0`` of the learned cost; the network then follows UAV 0's greedy path from the
team's origin on ``w + V_0``, adds the §7 penalty ``pi > 0`` (the expert's 1.0; fixed unless
``learn_penalty``) to its cells (origin and target excepted), runs Bellman-Ford again for UAV 1,
and so on: UAV i reads out ``Q_i = w_i + V_i`` with ``w_i = w + pi * (cells of paths 0..i-1)``. With the
cost network equal to Eq. 7 it labels every UAV as the team expert does, so one set of
shared weights can fly teammates different ways, which one cost map cannot.

The UAV's index comes from the observation's identity channel (the last one,
``(i + 1) / m``: :mod:`uavthreat_env.observations`), the team size ``n_uavs`` and the origin
from the mission (:func:`team_policy_kwargs`): the scenario fixes the origin (the random
maps of ``random-areas`` all start in the last cell). The features are those of PlannerVIN
(``D`` relative Q values and the own V), so :class:`baselines.networks.planner_vin.PlannerPolicy` heads
it unchanged; with one UAV it is PlannerVIN.

Cost: one value iteration per distinct map and UAV index of a batch (PlannerVIN: one per map),
plus the greedy walks (a few dozen gathers). Without gradients (rollouts, evaluation) the
penalised values of each map are kept (:attr:`TeamPlannerVIN.cache_size` maps, keyed by the
map and the parameters' versions, dropped when training starts), so a UAV's step costs a
read-out, not m value iterations: the flights of DAgger and of the evaluations call the policy
on the same few maps every step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from baselines.networks.planner_vin import PlannerVIN, planner_policy_kwargs
from baselines.networks.value_kernels import greedy_walk
from uavthreat_env.grid import SquareGrid
from uavthreat_env.validation import check_int, check_real

__all__ = ["TeamPlannerVIN", "team_policy_kwargs"]


class TeamPlannerVIN(PlannerVIN):
    """:class:`PlannerVIN` with the §7 sequential penalties of the UAVs before this one.

    Parameters
    ----------
    observation_space : Box (C, rows, cols)
        The grid observation; its last channel is the agent identity ``(i + 1) / m``.
    origin : (row, col)
        The team's origin (every UAV starts there).
    n_uavs : int
        Team size m (decodes the identity value into the index i).
    penalty : float
        The §7 penalty [cost units] on earlier UAVs' cells.
    learn_penalty : bool
        Train the penalty too (kept > 0). Off by default: the network's greedy walk and the
        expert's plan break the ties of zero-risk plateaus differently, and cloning then shrinks
        a learned penalty (1.0 -> 0.14 on random-areas) and the team spreads out less
        (docs/benchmarks.md, Learning).
    n_rounds : int, optional
        Bellman-Ford rounds K, as :class:`PlannerVIN` (named here for ``resize_policy``).
    **options
        :class:`PlannerVIN`'s other keywords (``hidden``, ``connectivity``, ``min_cost``,
        ``soft_tau``, ``q_clip``); ``observation`` may only be ``"grid"``: the penalties sit
        on the map's own cells.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        origin: tuple[int, int] = (0, 0),
        n_uavs: int = 1,
        penalty: float = 1.0,
        learn_penalty: bool = False,
        n_rounds: int | None = None,
        **options: Any,
    ) -> None:
        observation = options.get("observation", "grid")
        if observation != "grid":  # the §7 penalties sit on the map's own cells
            raise ValueError(
                f"observation={observation!r}: TeamPlannerVIN reads the 'grid' observation "
                "only; use PlannerVIN for 'egocentric'."
            )
        super().__init__(observation_space, n_rounds, **options)
        _, rows, cols = observation_space.shape
        self.n_uavs = check_int("n_uavs", n_uavs, 1, hint="give the team size, an int >= 1")
        grid = SquareGrid(int(rows), int(cols), connectivity=self.connectivity)
        self.origin = int(grid.cell_of("origin", tuple(int(x) for x in origin)))
        penalty = check_real("penalty", penalty, 1e-6, hint="give the initial §7 penalty > 0")
        self.log_penalty = nn.Parameter(
            torch.tensor(float(penalty)).log(), requires_grad=bool(learn_penalty)
        )
        self.n_slots = self.n_uavs
        self.max_moves = grid.n_cells  # a greedy walk on a converged V reaches the target

    @property
    def penalty(self) -> torch.Tensor:
        """The learned §7 penalty (> 0)."""
        return self.log_penalty.exp()

    def uav_index(self, obs: torch.Tensor) -> torch.Tensor:
        """(N,) index i of each row's UAV from the identity channel ``(i + 1) / m``."""
        if obs.shape[1] <= 4:  # no identity channel: every UAV is the first
            return torch.zeros(len(obs), dtype=torch.long, device=obs.device)
        ident = obs[:, -1].flatten(1)[:, 0]
        return (ident * self.n_uavs).round().long().clamp(1, self.n_uavs).sub(1)

    @torch.no_grad()
    def greedy_cells(self, wv: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(U, n) 0/1 cells of the greedy walk from the origin on ``wv = w + V`` (U, n + 1),
        origin and target excluded; ``target`` (U,) flat ids."""
        cells = greedy_walk(
            wv.detach().to(torch.float32).contiguous().numpy(),
            self.nb.numpy(),
            self.origin,
            target.numpy().astype(np.int64),
            self.max_moves,
        )
        return torch.from_numpy(cells).to(wv.dtype)

    def slot_values(self, maps: torch.Tensor, n_idx: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(n_idx, U, n + 1) ``w_i + V_i`` (padded) and (n_idx, U, n) ``V_i`` of UAV indices
        0..n_idx-1 on the distinct ``maps`` (U, 2, H, W) (belief, target)."""
        w = self.cost(maps[:, :1])
        tgt = maps[:, 1]
        target = tgt.flatten(1).argmax(1)
        wv_all, v_all = [], []
        extra = torch.zeros_like(w.flatten(1))
        for u in range(n_idx):
            wu = w + self.penalty * extra.view_as(w) if u else w
            vu = self.value(wu, tgt)
            wv = self._padded(wu + vu)
            wv_all.append(wv)
            v_all.append(vu.flatten(1))
            if u < n_idx - 1:
                extra = extra + self.greedy_cells(wv.detach(), target)
        return torch.stack(wv_all), torch.stack(v_all)


def team_policy_kwargs(
    origin: tuple[int, int], n_uavs: int, penalty: float = 1.0, **kwargs: Any
) -> dict[str, Any]:
    """``policy_kwargs`` of :class:`baselines.networks.planner_vin.PlannerPolicy` over
    :class:`TeamPlannerVIN` (``kwargs`` as :func:`baselines.networks.planner_vin.planner_policy_kwargs`)."""
    pk = planner_policy_kwargs(**kwargs)
    pk["features_extractor_class"] = TeamPlannerVIN
    pk["features_extractor_kwargs"] = dict(
        pk["features_extractor_kwargs"],
        origin=(int(origin[0]), int(origin[1])),
        n_uavs=int(n_uavs),
        penalty=float(penalty),
    )
    return pk
