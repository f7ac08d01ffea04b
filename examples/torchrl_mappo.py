"""TorchRL: MAPPO (shared actor, centralised critic) on the UAV team, two ways in.

    python examples/torchrl_mappo.py [--env native|pettingzoo] [--smoke]

``--env native`` (default): :class:`uavthreat_env.envs.torchrl_env.UAVThreatTorchRLEnv`, B episodes
batched in one simulator. ``--env pettingzoo``: TorchRL's own ``PettingZooWrapper`` around
``parallel_env(finished_agents="pad")`` (the mask is in the Dict observation,
``action_mask="obs"``; ``"pad"`` keeps the agent set fixed, so the wrapper's default
``done_on_any`` resets only when the whole team is done, and ``("uav", "info", "active")`` says
which UAVs still fly, since ``("uav", "mask")`` is then always True). Both give the group ``"uav"`` with
``action_mask`` and per-agent ``done``; the loss is TorchRL's ``ClipPPOLoss`` with GAE on the
per-agent rewards and dones, as in TorchRL's multi-agent PPO tutorial.
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.modules import MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from uavthreat_env import parallel_env
from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

M = 3  # UAVs


def make_env(kind: str, num_envs: int, seed: int = 0):
    """The env and the key of its per-agent observation."""
    if kind == "native":
        env = UAVThreatTorchRLEnv("tiny", num_envs, n_uavs=M, observation="local", seed=seed)
        return env, ("uav", "observation")
    pz = parallel_env(
        scenario="tiny",
        n_uavs=M,
        observation="local",
        finished_agents="pad",
    )
    env = PettingZooWrapper(pz, use_mask=True, categorical_actions=True, seed=seed)
    return env, ("uav", "observation", "observation")  # the Dict's "observation" entry


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", choices=("native", "pettingzoo"), default="native")
    ap.add_argument("--smoke", action="store_true", help="two tiny iterations (the test suite)")
    args = ap.parse_args()
    torch.manual_seed(0)
    num_envs = 16 if args.env == "native" else 1
    frames, iters = (128, 2) if args.smoke else (4096, 50)
    env, obs_key = make_env(args.env, num_envs)
    obs_dim = env.full_observation_spec[obs_key].shape[-1]
    n_actions = env.full_action_spec["uav", "action"].space.n

    actor = ProbabilisticActor(
        TensorDictModule(
            MultiAgentMLP(
                obs_dim,
                n_actions,
                M,
                centralised=False,
                share_params=True,
                depth=2,
                num_cells=64,
                activation_class=nn.Tanh,
            ),
            in_keys=[obs_key],
            out_keys=[("uav", "logits")],
        ),
        in_keys={"logits": ("uav", "logits"), "mask": ("uav", "action_mask")},
        out_keys=[("uav", "action")],
        distribution_class=MaskedCategorical,
        return_log_prob=True,
        log_prob_key=("uav", "sample_log_prob"),
    )
    critic = TensorDictModule(  # centralised: every UAV's value sees the whole team
        MultiAgentMLP(
            obs_dim,
            1,
            M,
            centralised=True,
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=nn.Tanh,
        ),
        in_keys=[obs_key],
        out_keys=[("uav", "state_value")],
    )
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames,
        total_frames=frames * iters,
        device="cpu",
        auto_register_policy_transforms=False,  # the MLPs keep no recurrent state
    )
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01)
    loss.set_keys(
        reward=("uav", "reward"),
        action=("uav", "action"),
        sample_log_prob=("uav", "sample_log_prob"),
        value=("uav", "state_value"),
        done=("uav", "done"),
        terminated=("uav", "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.9)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(frames), sampler=SamplerWithoutReplacement(), batch_size=64
    )
    for i, data in enumerate(collector):
        with torch.no_grad():
            loss.value_estimator(
                data,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
        buffer.extend(data.reshape(-1))
        for _ in range(frames // 64):
            parts = loss(buffer.sample())
            total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
            optim.zero_grad()
            total.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
            optim.step()
        collector.update_policy_weights_()
        reward = data["next", "uav", "reward"].sum(-2).mean().item()
        print(f"iteration {i}: mean team reward per step {reward:.4f}  loss {total.item():.3f}")
    collector.shutdown()


if __name__ == "__main__":
    main()
