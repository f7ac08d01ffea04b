"""A trained planner-vin flown on another grid kind: :class:`GridPlannerVIN` (hex, square-4).

:class:`~baselines.networks.planner_vin.PlannerVIN` learns one thing that depends on the map:
the per-cell cost ``w_j`` (1x1 convolutions of ``[P(S_j), -log(1 - P(S_j))]``), the same for a
cell of any grid. Its value iteration and read-out are the square grid's (the 3x3 window, 8
directions). :class:`GridPlannerVIN` keeps the learned cost and plans on the grid's own digraph:
the value is the planners' exact cost-to-go on the learned costs
(:func:`planners.cost_to_go`, Eq. 8 on the grid's neighbours: 6 on hex, in the offset layout of
the ``grid`` observation) and the read-out ``Q_k = w_j + V_j`` has one entry per direction of
that grid. With :class:`~baselines.networks.planner_vin.PlannerPolicy`'s Q-only head
(``head="q"``: logits ``-(Q - min Q) / T``, one learned temperature) the whole actor carries
over, so a policy trained on square-8 maps flies hex maps with no further training
(:func:`regrid_policy`). The linear head of earlier runs (8 x 9 weights, one bias per square
direction) has no counterpart on 6 directions: refused.

Flown only: the value has no gradient here (training runs on square grids, where PlannerVIN's
compiled kernels give one).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from baselines.networks.planner_vin import BIG, PlannerVIN, QHead
from planners import cost_to_go
from uavthreat_env.grid import HexGrid, SquareGrid

__all__ = ["GRID_KINDS", "GridPlannerVIN", "regrid_policy"]

#: The grid kinds :class:`GridPlannerVIN` plans on.
GRID_KINDS = ("hex", "square4", "square8")


def _grid(kind: str, rows: int, cols: int):
    if kind == "hex":
        return HexGrid(rows, cols)
    return SquareGrid(rows, cols, connectivity=4 if kind == "square4" else 8)


class GridPlannerVIN(PlannerVIN):
    """:class:`PlannerVIN`'s learned cost with the exact cost-to-go of a grid of kind ``grid``.

    Parameters
    ----------
    observation_space : Box (C, rows, cols)
        The ``grid`` observation of a map of that grid kind.
    grid : {"hex", "square4", "square8"}
    hidden, min_cost, q_clip
        As :class:`PlannerVIN` (``hidden`` must match the trained cost network).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        grid: str = "hex",
        hidden: int = 32,
        min_cost: float = 0.01,
        q_clip: float = 30.0,
    ) -> None:
        if grid not in GRID_KINDS:
            raise ValueError(f"grid={grid!r} is unknown: use one of {GRID_KINDS}.")
        super().__init__(
            observation_space, hidden=hidden, min_cost=min_cost, q_clip=q_clip, observation="grid"
        )
        _, rows, cols = (int(x) for x in observation_space.shape)
        self.grid = _grid(grid, rows, cols)
        self._grid_kind = grid
        nb = np.asarray(self.grid.neighbors, dtype=np.int64)
        nb = np.where(nb >= 0, nb, self.grid.n_cells)  # slot n: off the grid (BIG)
        self.register_buffer("nb", torch.from_numpy(nb), persistent=False)
        self._features_dim = self.grid.max_degree + 1

    @property
    def n_moves(self) -> int:
        """Actions the Q read-out gives: the grid's directions, in its order."""
        return self.grid.max_degree

    @property
    def grid_kind(self) -> str:
        return self._grid_kind

    def value(self, cost: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(N, H, W) exact cost-to-go on the grid's digraph of the learned costs (capped at BIG)."""
        if torch.is_grad_enabled() and cost.requires_grad:
            raise ValueError(
                "GridPlannerVIN is flown, not trained: train planner-vin on square-8 maps and "
                "regrid the policy (baselines.networks.grid_vin.regrid_policy)."
            )
        c = cost.detach().to(torch.float64).flatten(1).numpy()
        t = target.detach().flatten(1).argmax(1).numpy()
        out = np.empty(c.shape, dtype=np.float32)
        for u in range(len(c)):
            w = np.where(c[u] >= BIG, np.inf, c[u])
            out[u] = np.minimum(cost_to_go(self.grid, w, int(t[u])).distance, BIG)
        return torch.from_numpy(out).view_as(cost)


def regrid_policy(
    model: Any, observation_space: spaces.Box, action_space: spaces.Discrete, grid: str
) -> Any:
    """``model`` (a planner-vin PPO of :mod:`baselines.training`) flying maps of grid kind
    ``grid``: its policy rebuilt over :class:`GridPlannerVIN`, the cost network and the Q-only
    head's temperature kept (module doc). The critic reads ``D + 1`` features and cannot carry
    over; it is left untrained (the policy's actions do not use it). ``ValueError`` for another
    network or the linear head."""
    policy = model.policy
    fx = policy.features_extractor
    if type(fx) is not PlannerVIN and not isinstance(fx, GridPlannerVIN):
        raise ValueError(
            f"the policy's network is {type(fx).__name__}: only planner-vin (PlannerVIN) carries "
            f"its learned cost to {grid} grids."
        )
    if not isinstance(policy.action_net, QHead):
        raise ValueError(
            f"the policy has the linear action head (one weight per square direction): it cannot "
            f"fly the {action_space.n} moves of a {grid} grid; train with --hp planner_head=q."
        )
    kwargs = dict(model.policy_kwargs)
    old_fx = dict(kwargs.get("features_extractor_kwargs", {}) or {})
    kwargs["features_extractor_class"] = GridPlannerVIN
    kwargs["features_extractor_kwargs"] = {"grid": grid, "hidden": old_fx.get("hidden", 32)}
    new = type(policy)(observation_space, action_space, lambda _: 0.0, **kwargs)
    state = {
        k: v
        for k, v in policy.state_dict().items()
        if "value_net" not in k  # the critic: D + 1 inputs on the old grid
    }
    missing, unexpected = new.load_state_dict(state, strict=False)
    if unexpected or any("value_net" not in k for k in missing):
        raise ValueError(
            f"cannot carry the weights over: missing {missing}, unexpected {unexpected}"
        )
    new.set_training_mode(False)
    model.policy = new
    model.observation_space = observation_space
    model.action_space = action_space
    return model
