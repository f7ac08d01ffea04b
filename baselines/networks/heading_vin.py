"""The learned planner for turn-limited UAVs: :class:`HeadingPlannerVIN`, value iteration on the
(cell, heading) state graph.

Under turn-limited kinematics (:mod:`uavthreat_env.kinematics`) the actions are relative
(left, straight, right: :data:`~uavthreat_env.kinematics.TURN_ACTIONS`) and the best move
depends on the heading as well as the cell: a UAV flying away from the target must turn around
in a loop of 45° steps. :class:`~baselines.networks.planner_vin.PlannerVIN` plans on cells and
cannot express that. :class:`HeadingPlannerVIN` keeps its learned per-cell cost ``w`` (the same
1x1-convolution network on ``[P(S), -log(1 - P(S))]``) and replaces the value iteration by the
Bellman equation of the state graph (paper §9; :mod:`planners.heading_cost`),

    V(i, h) = min_{k in {h-1, h, h+1}} ( w_j + V(j, k) ),   j = neighbour(i, k),  V(target, .) = 0,

``D = 8`` value maps per map (square-8 image), solved to the fixed point (K = infinity) by the
planners' label-setting search on the reversed state graph
(:func:`planners.heading_cost.heading_distances`, in float64; values capped at ``BIG``). The
read-out at the UAV's cell ``i`` and heading ``h`` (the one-hot heading planes of the ``grid``
observation, channels ``4 .. 4 + D - 1``) is ``Q_a = w_j + V(j, k)`` of each relative action
``a`` (``k = h + 1 - a``), so with the cost network equal to Eq. 7 it is the heading-aware
expert (:mod:`baselines.imitation.heading_expert`). Features: the 3 relative Q values and the
own ``V(i, h)``, as :class:`PlannerVIN` gives them; :class:`PlannerPolicy` heads it.

The gradient of the fixed point (:class:`HeadingValue`) is that of
:mod:`baselines.networks.value_kernels` on the state graph: every reachable state's value is
``w_j + V(s')`` of its best successor ``s'`` (the first minimum in the order left, straight,
right), the values form a tree rooted at the target's states, and one pass over the states in
decreasing value hands each state's gradient to its successor and to the successor cell's cost.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray

from baselines.networks.planner_vin import (
    BIG,
    SQUARE8_OFFSETS,
    PlannerVIN,
    distinct_maps,
    planner_policy_kwargs,
)
from planners.heading_cost import heading_distances

__all__ = ["HeadingPlannerVIN", "HeadingValue", "heading_value_backward", "heading_policy_kwargs"]

N_HEADINGS = len(SQUARE8_OFFSETS)
HEADING0 = 4  # the first heading plane of the grid observation (after GRID_CHANNELS)
#: (D, 3) direction flown by relative action a (left, straight, right) after heading h.
_TURNS = (np.arange(N_HEADINGS)[:, None] + 1 - np.arange(3)[None, :]) % N_HEADINGS
#: Turns of one direction step: allowed[h, k].
_ALLOWED = np.zeros((N_HEADINGS, N_HEADINGS), dtype=np.bool_)
_ALLOWED[np.arange(N_HEADINGS)[:, None], _TURNS] = True
_OFFSETS = np.ascontiguousarray(np.array([SQUARE8_OFFSETS, SQUARE8_OFFSETS], dtype=np.int64))


def heading_values(cost: NDArray[np.float32], target: NDArray[np.float32]) -> NDArray[np.float32]:
    """(U, H * W, D) fixed point ``V(i, h)`` on the image of each map; ``cost`` (U, H, W)
    (``>= BIG``: impassable), ``target`` (U, H, W) 1 on the target; values capped at BIG."""
    U, H, W = cost.shape
    out = np.empty((U, H * W, N_HEADINGS), dtype=np.float32)
    zero = np.zeros((N_HEADINGS, N_HEADINGS))
    for u in range(U):
        w = cost[u].reshape(-1).astype(np.float64)
        w[w >= BIG] = np.inf
        d = heading_distances(w, _OFFSETS, H, W, target[u].reshape(-1) > 0.5, _ALLOWED, zero)
        out[u] = np.minimum(d, BIG)
    return out


@numba.njit(cache=True)
def heading_value_backward(
    cost: NDArray[np.float32],
    v: NDArray[np.float32],
    target: NDArray[np.float32],
    grad_v: NDArray[np.float32],
    rows: int,
    cols: int,
    big: float,
) -> NDArray[np.float32]:
    """(U, n) gradient with respect to ``cost`` (U, n) of the fixed point ``v`` (U, n, D) of
    :func:`heading_values`, given ``grad_v`` (U, n, D), the loss's gradient with respect to
    ``v`` (module doc)."""
    U, n, d = v.shape
    bigf = np.float32(big)
    out = np.zeros((U, n), dtype=np.float32)
    for u in range(U):
        flat = v[u].ravel()
        total = grad_v[u].ravel().astype(np.float64)
        gc = np.zeros(n, dtype=np.float64)
        order = np.argsort(-flat, kind="mergesort")  # successors have strictly lower values
        for s in order:
            i = s // d
            h = s - i * d
            if target[u, i] > 0.5 or flat[s] >= bigf or total[s] == 0.0:
                continue  # a target state, an unreachable one, or nothing to pass on
            r, c = i // cols, i % cols
            best = np.inf
            nxt = -1
            for a in range(3):
                k = (h + 1 - a) % d
                rr, cc = r + _OFFSETS[0, k, 0], c + _OFFSETS[0, k, 1]
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                    continue
                j = rr * cols + cc
                if cost[u, j] >= bigf:
                    continue
                x = np.float64(cost[u, j]) + np.float64(v[u, j, k])
                if x < best:
                    best = x
                    nxt = j * d + k
            if nxt < 0:
                continue
            gc[nxt // d] += total[s]
            total[nxt] += total[s]
        for i in range(n):
            out[u, i] = gc[i]
    return out


class HeadingValue(torch.autograd.Function):
    """``V = HeadingValue.apply(cost, target)``: (U, n, D) fixed point of the state graph as a
    function of ``cost`` (U, H, W) for autograd (:func:`heading_values`,
    :func:`heading_value_backward`)."""

    @staticmethod
    def forward(ctx, cost, target):  # noqa: D102
        c = cost.detach().to(torch.float32).contiguous().numpy()
        t = target.detach().to(torch.float32).contiguous().numpy()
        v = torch.from_numpy(heading_values(c, t))
        ctx.save_for_backward(cost.detach(), target.detach(), v)
        return v

    @staticmethod
    def backward(ctx, grad_v):  # noqa: D102
        cost, target, v = ctx.saved_tensors
        U, H, W = cost.shape
        g = heading_value_backward(
            cost.to(torch.float32).reshape(U, -1).contiguous().numpy(),
            v.contiguous().numpy(),
            target.to(torch.float32).reshape(U, -1).contiguous().numpy(),
            grad_v.detach().to(torch.float32).contiguous().numpy(),
            H,
            W,
            BIG,
        )
        return torch.from_numpy(g).view(U, H, W).to(cost.dtype), None


class HeadingPlannerVIN(PlannerVIN):
    """:class:`PlannerVIN` on the (cell, heading) state graph (module doc): 3 relative actions.

    Parameters
    ----------
    observation_space : Box (C, rows, cols)
        The ``grid`` observation under turn-limited kinematics: :data:`GRID_CHANNELS`, then
        the 8 heading planes (square-8), then the identity.
    hidden, min_cost, q_clip
        As :class:`PlannerVIN` (the value iteration always runs to its fixed point).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        hidden: int = 32,
        min_cost: float = 0.01,
        q_clip: float = 30.0,
    ) -> None:
        shape = getattr(observation_space, "shape", None)
        if shape is None or len(shape) != 3 or shape[0] < HEADING0 + N_HEADINGS:
            raise ValueError(
                f"observation_space={observation_space!r} has no heading planes: "
                "HeadingPlannerVIN reads the 'grid' observation of a square-8 map under "
                "kinematics='turn-limited' (4 + 8 heading channels at least)."
            )
        super().__init__(
            observation_space, hidden=hidden, min_cost=min_cost, q_clip=q_clip, observation="grid"
        )
        self._features_dim = 3 + 1  # 3 relative Q values and the own V
        self.register_buffer("turns", torch.from_numpy(_TURNS.copy()), persistent=False)

    @property
    def n_moves(self) -> int:
        """Actions the Q read-out gives: left, straight, right."""
        return 3

    def slot_values(self, maps: torch.Tensor, n_idx: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(1, U, n + 1) the cost ``w`` flattened with BIG in the off-image slot n, and
        (1, U, n, D) ``V(i, h)``, of the distinct ``maps`` (U, 2, H, W) (belief, target)."""
        w = self.cost(maps[:, :1])
        v = HeadingValue.apply(w, maps[:, 1])
        return self._padded(w)[None], v[None]

    def q_values(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(N, 3) ``Q_a = w_j + V(j, k)`` of each relative action and (N,) own ``V(i, h)``
        (0 for a row without an own cell)."""
        maps, inv, cell, hit = distinct_maps(obs)
        head = obs[:, HEADING0 : HEADING0 + N_HEADINGS, 0, 0].argmax(1)
        if torch.is_grad_enabled() or obs.device.type != "cpu":
            W, V = self.slot_values(maps, 1)
        else:
            W, V = self._cached_values(maps, 1)
        W, V = W[0], V[0]  # (U, n + 1), (U, n, D)
        Vp = torch.cat([V, V.new_full((V.shape[0], 1, V.shape[2]), BIG)], 1)
        k = self.turns[head]  # (N, 3)
        j = self.nb[cell[:, None], k]  # (N, 3): n off the image
        u = inv[:, None]
        hit = hit.to(W.dtype)
        q = (W[u, j] + Vp[u, j, k]) * hit[:, None]
        return q, V[inv, cell, head] * hit


def heading_policy_kwargs(
    hidden: int = 32, temperature: float = 0.05, vf: tuple[int, ...] = (64,), head: str = "q"
) -> dict[str, Any]:
    """``policy_kwargs`` of :class:`~baselines.networks.planner_vin.PlannerPolicy` over
    :class:`HeadingPlannerVIN` (``PPO(PlannerPolicy, env, policy_kwargs=...)``), with the
    action ``head`` of :class:`~baselines.networks.planner_vin.PlannerPolicy`."""
    pk = planner_policy_kwargs(hidden=hidden, temperature=temperature, vf=vf, head=head)
    pk["features_extractor_class"] = HeadingPlannerVIN
    pk["features_extractor_kwargs"] = dict(hidden=hidden)
    return pk
