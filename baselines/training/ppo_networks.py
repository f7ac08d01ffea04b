"""The actor-critic networks of :mod:`baselines.training.batched_ppo` (plain torch modules).

One actor flies every UAV (parameter sharing; the observation ends with the UAV's identity
``(i + 1) / m``, :mod:`uavthreat_env.observations`). The critic is either decentralised (IPPO,
PPO: it reads the UAV's own observation) or centralised (MAPPO: it reads the episode's global
``state`` of :func:`~uavthreat_env.observations.batched_state` and a one-hot of the UAV's index).

``policy="mlp"`` (the ``local`` observation) is SB3's ``MlpPolicy`` layer for layer: separate
actor and critic MLPs of ``net_arch`` (default 64, 64) with tanh, orthogonal initialisation
(gain sqrt 2 for hidden layers, 0.01 for the action head, 1 for the value head), so a run of
:mod:`~baselines.training.batched_ppo` and one of SB3 PPO start from the same family of
networks (the parity benchmark, ``benchmarks/bench_ppo_parity.py``).

``policy="cnn"`` (the ``grid`` or ``egocentric`` image) is a small strided CNN shared by actor
and critic (:class:`GridCNN`): a 5 x 5 patch layer on a 30 x 30 map (a strided convolution),
a dense layer of ``features_dim`` over the 6 x 6 patches, then the two heads. What limits it: speed on
two CPU cores asks for few activations (``benchmarks/bench_training.py``), so cells are seen
through 5 x 5 patches and distant cells are related by the dense layer only; a planner-like
network (``baselines.networks``) is the map-wide policy to use for quality.

``policy="planner-vin"`` (the ``grid`` image of a square grid) is that planner-structured
network, trained by PPO from the reward alone:
:class:`~baselines.networks.planner_vin.PlannerVIN` (a learned per-cell cost from P(S), K rounds
of the Bellman-Ford min, the Q read-out at the UAV's cell) with
:class:`~baselines.networks.planner_vin.QHead` as the actor (logits ``-(Q - min Q) / T``, a
learned temperature) and, for the local critic, an MLP of ``net_arch`` over the read-out (the
relative Q values and the UAV's own cost-to-go). Nothing in it is copied from the planner:
the cost network starts from random weights; what it shares with the planner is the structure
of a shortest-path computation (a Value Iteration Network, Tamar et al. 2016).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from baselines.training.ppo_config import VIN_TEMPERATURE

__all__ = [
    "ActorCritic",
    "GridCNN",
    "mlp",
    "grid_cnn",
    "planner_vin",
    "masked_logits",
    "make_network",
    "NEG",
]

#: The logit of a masked action (finite, so that 0 x logit stays 0 in the entropy).
NEG = -1e9


def masked_logits(logits: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """``logits`` with the entries where ``mask`` is False set to :data:`NEG`."""
    return logits if mask is None else logits.masked_fill(~mask, NEG)


class _TanhFunction(torch.autograd.Function):
    """tanh(x) = 2 sigmoid(2x) - 1, with the derivative 1 - tanh^2 from the saved output."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        y = torch.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        (y,) = ctx.saved_tensors
        return grad * (1.0 - y * y)


class Tanh(nn.Module):
    """``nn.Tanh`` computed as 2 sigmoid(2x) - 1 (equal to 2e-7): torch's CPU tanh ran 4.5x
    slower than its sigmoid here (1.5 ms against 0.33 ms on 4096 x 64, one thread), the largest
    single cost of an MLP update."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _TanhFunction.apply(x)


def _init(layer: nn.Module, gain: float) -> nn.Module:
    if isinstance(layer, (nn.Linear, nn.Conv2d)):
        nn.init.orthogonal_(layer.weight, gain=gain)
        nn.init.zeros_(layer.bias)
    return layer


def mlp(n_in: int, net_arch: Sequence[int], activation: type[nn.Module] = Tanh) -> nn.Sequential:
    """Linear layers of ``net_arch`` widths with ``activation``, orthogonally initialised."""
    layers: list[nn.Module] = []
    for width in net_arch:
        layers += [_init(nn.Linear(n_in, width), math.sqrt(2)), activation()]
        n_in = width
    return nn.Sequential(*layers)


class GridCNN(nn.Module):
    """The strided CNN of ``policy="cnn"`` for (C, rows, cols) images -> ``features_dim``.

    A patch layer (a convolution with kernel = stride = p, 16 channels; p = rows // 6, so a
    30 x 30 map becomes a 6 x 6 grid of 5 x 5 patches, and maps under 12 rows keep every cell),
    then a dense layer over all patches (what makes it map-wide); ReLU after each; channels-last
    memory. Measured on one thread, fwd + bwd of 4096 30 x 30 images: the 3 x 3 stride-2 pair
    of the SB3 engine's GridCNN at 16/32 channels 3.1k images/s (4.9k channels-last), this
    network's patch layer with a 3 x 3 convolution over the patches 34k, without it about 55k:
    full-resolution convolutions move tens of MB per minibatch on a machine whose memory
    bandwidth other jobs share.
    """

    def __init__(self, shape: Sequence[int], features_dim: int) -> None:
        super().__init__()
        c, rows, cols = (int(x) for x in shape)
        p = max(1, min(rows, cols) // 6)
        self.pad = (0, (-cols) % p, 0, (-rows) % p)  # zero cells to a multiple of the patch
        self.conv = nn.Sequential(_init(nn.Conv2d(c, 16, p, stride=p), math.sqrt(2)), nn.ReLU())
        self.to(memory_format=torch.channels_last)
        n = 16 * ((rows + p - 1) // p) * ((cols + p - 1) // p)
        self.dense = nn.Sequential(_init(nn.Linear(n, features_dim), math.sqrt(2)), nn.ReLU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if any(self.pad):
            x = nn.functional.pad(x, self.pad)
        x = x.contiguous(memory_format=torch.channels_last)
        return self.dense(self.conv(x).flatten(1))


def planner_vin(
    shape: Sequence[int], n_actions: int, temperature: float
) -> tuple[nn.Module, nn.Module]:
    """The body and actor head of ``policy="planner-vin"`` on (C, rows, cols) grid images whose
    actions are the 8 (or 4) moves of a square grid:
    :class:`~baselines.networks.planner_vin.PlannerVIN` and a
    :class:`~baselines.networks.planner_vin.QHead` starting at ``temperature``."""
    from gymnasium import spaces

    from baselines.networks.planner_vin import PlannerVIN, QHead

    if n_actions not in (4, 8):
        raise ValueError(
            f"policy='planner-vin' reads the moves of a square grid (8 or 4) but the task has "
            f"{n_actions} actions: use policy='cnn' (hexagonal grids, heading kinematics)."
        )
    box = spaces.Box(0.0, 1.0, tuple(int(x) for x in shape), dtype=np.float32)
    return PlannerVIN(box, connectivity=n_actions), QHead(n_actions, temperature)


def grid_cnn(shape: Sequence[int], features_dim: int) -> GridCNN:
    """The :class:`GridCNN` of ``policy="cnn"``."""
    return GridCNN(shape, features_dim)


class ActorCritic(nn.Module):
    """Shared actor and a decentralised or centralised critic (module doc).

    Parameters
    ----------
    obs_shape : tuple
        Shape of one UAV's observation: (D,) for ``mlp``, (C, rows, cols) for ``cnn`` and
        ``planner-vin``.
    n_actions : int
    policy : {"mlp", "cnn", "planner-vin"}
    critic : {"local", "state"}
        ``"local"``: V(own observation) (PPO, IPPO); ``"state"``: V(global state, UAV index)
        (MAPPO).
    state_shape : tuple, optional
        (2 + m, rows, cols), needed by ``critic="state"``.
    n_uavs : int
        m, the length of the one-hot index of the centralised critic.
    net_arch : widths of the MLPs; ``features_dim``: width of the CNN's dense layer.
    temperature : the ``planner-vin`` actor's starting softmax temperature (learned after).
    """

    def __init__(
        self,
        obs_shape: Sequence[int],
        n_actions: int,
        *,
        policy: str = "mlp",
        critic: str = "local",
        state_shape: Sequence[int] | None = None,
        n_uavs: int = 1,
        net_arch: Sequence[int] = (64, 64),
        features_dim: int = 128,
        temperature: float = VIN_TEMPERATURE,
    ) -> None:
        super().__init__()
        self.policy_kind, self.critic_kind, self.n_uavs = policy, critic, int(n_uavs)
        net_arch = [int(w) for w in net_arch]
        if policy == "mlp":
            n_in = int(math.prod(obs_shape))
            self.pi_body: nn.Module = nn.Sequential(nn.Flatten(), mlp(n_in, net_arch))
            self.vf_body: nn.Module | None = nn.Sequential(nn.Flatten(), mlp(n_in, net_arch))
            width = net_arch[-1] if net_arch else n_in
        elif policy == "cnn":
            self.pi_body = grid_cnn(obs_shape, features_dim)  # shared by both heads
            self.vf_body = None
            width = features_dim
        elif policy == "planner-vin":
            self.pi_body, self.pi_head = planner_vin(obs_shape, n_actions, temperature)
            self.vf_body = None
            width = n_actions + 1  # the read-out: D relative Q values and the own V
            if critic == "local":  # the read-out is a few numbers: an MLP over it
                self.vf_body = mlp(width, net_arch)
                width = net_arch[-1] if net_arch else width
        else:
            raise ValueError(f"policy={policy!r} is unknown: give 'mlp', 'cnn' or 'planner-vin'.")
        if policy != "planner-vin":
            self.pi_head: nn.Module = _init(nn.Linear(width, n_actions), 0.01)
        if critic == "local":
            self.vf_head = _init(nn.Linear(width, 1), 1.0)
        elif critic == "state":
            if state_shape is None:
                raise ValueError("critic='state' needs state_shape=(2 + m, rows, cols).")
            if policy == "cnn":
                self.state_body: nn.Module = grid_cnn(state_shape, features_dim)
                sw = features_dim
            else:
                self.state_body = nn.Flatten()
                sw = int(math.prod(state_shape))
            self.state_mlp = mlp(sw + self.n_uavs, net_arch)
            self.vf_head = _init(nn.Linear(net_arch[-1] if net_arch else sw + n_uavs, 1), 1.0)
        else:
            raise ValueError(f"critic={critic!r} is unknown: give 'local' or 'state'.")

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, A) unnormalised action logits."""
        return self.pi_head(self.pi_body(obs))

    def forward(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None = None,
        uav: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits (N, A), value (N,)); ``state`` (N, *state) and ``uav`` (N,) for MAPPO."""
        h = self.pi_body(obs)
        logits = self.pi_head(h)
        if self.critic_kind == "local":
            return logits, self.vf_head(self._critic_features(obs, h)).squeeze(-1)
        return logits, self.state_value(state, uav)

    def value(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None = None,
        uav: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """(N,) state values."""
        if self.critic_kind == "state":
            return self.state_value(state, uav)
        return self.vf_head(self._critic_features(obs, None)).squeeze(-1)

    def _critic_features(self, obs: torch.Tensor, h: torch.Tensor | None) -> torch.Tensor:
        """The local critic's features: the shared body's ``h`` (cnn), the critic's own MLP
        over the observation (mlp) or over the shared read-out (planner-vin)."""
        if self.vf_body is None:
            return self.pi_body(obs) if h is None else h
        if self.policy_kind == "planner-vin":
            return self.vf_body(self.pi_body(obs) if h is None else h)
        return self.vf_body(obs)

    def state_value(self, state: torch.Tensor | None, uav: torch.Tensor | None) -> torch.Tensor:
        """(N,) centralised values from the global ``state`` and the UAV index ``uav``."""
        if state is None or uav is None:
            raise ValueError("the centralised critic needs state and uav")
        onehot = nn.functional.one_hot(uav, self.n_uavs).to(state.dtype)
        z = torch.cat([self.state_body(state), onehot], dim=-1)
        return self.vf_head(self.state_mlp(z)).squeeze(-1)


def make_network(config, obs_shape, n_actions: int, state_shape, n_uavs: int) -> ActorCritic:
    """The :class:`ActorCritic` of a :class:`~baselines.training.ppo_config.PPOConfig` (the
    same for training and for loading a run)."""
    return ActorCritic(
        obs_shape,
        n_actions,
        policy=config.policy,
        critic="state" if config.centralised else "local",
        state_shape=state_shape,
        n_uavs=n_uavs,
        net_arch=config.net_arch,
        features_dim=config.features_dim,
        temperature=config.temperature,
    )
