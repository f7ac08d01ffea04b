"""The batched PPO update with TorchRL's pieces (``PPOConfig(loss_impl="torchrl")``).

The same update as :mod:`baselines.training.batched_ppo` (its module doc), computed by TorchRL:
``ClipPPOLoss`` (clipped surrogate, entropy bonus, critic loss ``"l2"`` weighted by
``vf_coef``, advantages normalised per minibatch) over a ``ProbabilisticActor`` with a
``MaskedCategorical`` (or ``Categorical`` without masking) on our network's logits, and
``vec_generalized_advantage_estimate`` (GAE with ``done`` cutting the trace and ``terminated``
zeroing the bootstrap). Only the layout differs: TensorDicts, keys, time on dim -2.
``benchmarks/bench_training.py`` measures both implementations side by side.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MaskedCategorical, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value.functional import vec_generalized_advantage_estimate

__all__ = ["TorchRLPPOLoss"]


class _Logits(nn.Module):
    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net.logits(obs)


class _Value(nn.Module):
    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs, state, uav):
        return self.net.value(obs, state, uav)[..., None]


class TorchRLPPOLoss:
    """``advantages(buffers)`` and ``loss(minibatch)`` of :class:`BatchedPPO` by TorchRL."""

    def __init__(self, net: nn.Module, config: Any) -> None:
        self.config = config
        logits = TensorDictModule(_Logits(net), in_keys=["observation"], out_keys=["logits"])
        masked = bool(config.mask_actions)
        actor = ProbabilisticActor(
            logits,
            in_keys={"logits": "logits", "mask": "action_mask"} if masked else ["logits"],
            distribution_class=MaskedCategorical if masked else torch.distributions.Categorical,
            return_log_prob=True,
        )
        keys = ["observation", "state", "uav"] if config.centralised else ["observation"]
        value = _Value(net)
        if not config.centralised:
            value = _LocalValue(net)
        critic = TensorDictModule(value, in_keys=keys, out_keys=["state_value"])
        self.module = ClipPPOLoss(
            actor,
            critic,
            clip_epsilon=config.clip_range,
            entropy_coeff=config.ent_coef,
            critic_coeff=config.vf_coef,
            loss_critic_type="l2",
            normalize_advantage=config.normalize_advantage,
        )
        self.module.set_keys(sample_log_prob="old_logp")

    def advantages(self, b: dict[str, torch.Tensor], gamma: float, lam: float):
        """(advantages, returns) (T, N) of the buffered rollout."""

        def tn1(x: torch.Tensor) -> torch.Tensor:  # (T, N) -> (N, T, 1): time on dim -2
            return x.transpose(0, 1)[..., None]

        adv, target = vec_generalized_advantage_estimate(
            gamma,
            lam,
            tn1(b["value"]),
            tn1(b["next_value"]),
            tn1(b["reward"]),
            tn1(b["done"]),
            tn1(b["terminated"]),
            time_dim=-2,
        )
        return adv[..., 0].transpose(0, 1), target[..., 0].transpose(0, 1)

    def loss(self, mb: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
        n = len(mb["action"])
        data = {
            "observation": mb["obs"],
            "action_mask": mb["mask"],
            "action": mb["action"],
            "old_logp": mb["logp"],
            "advantage": mb["advantage"][:, None],
            "value_target": mb["return"][:, None],
            "uav": mb["uav"],
        }
        if "state" in mb:
            data["state"] = mb["state"]
        out = self.module(TensorDict(data, batch_size=[n]))
        loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        info = {
            "policy_loss": out["loss_objective"],
            "value_loss": out["loss_critic"] / max(self.config.vf_coef, 1e-12),
            "entropy": out["entropy"],
            "approx_kl": out["kl_approx"],
            "clip_fraction": out["clip_fraction"],
        }
        return loss, info


class _LocalValue(nn.Module):
    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs):
        return self.net.value(obs)[..., None]
