"""SB3Policy and policy_logits act as SB3's own predict and get_distribution do."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from baselines.agents import SB3Policy, policy_logits
from baselines.networks.planner_vin import PlannerPolicy, planner_policy_kwargs
from uavthreat_env import parallel_env
from uavthreat_env.scenarios import random_areas


def _model(policy: str):
    from baselines.training.vec_env import UAVVecEnv

    sc = random_areas(10, 10, k=3, seed=0)
    env = UAVVecEnv(sc, n_episodes=2, observation="grid", seed=0)
    if policy == "planner":
        return PPO(
            PlannerPolicy, env, policy_kwargs=planner_policy_kwargs(), seed=0, device="cpu"
        ), sc
    return PPO("MlpPolicy", env, seed=0, device="cpu"), sc


@pytest.mark.parametrize("policy", ["mlp", "planner"])
def test_sb3policy_acts_as_sb3_predict(policy):
    torch.set_num_threads(1)
    model, sc = _model(policy)
    with torch.no_grad():
        for p in model.policy.parameters():  # a policy with clear preferences
            p.add_(torch.randn_like(p) * 0.3)
    env = parallel_env(scenario=sc, n_uavs=3, observation="grid")
    obs, _ = env.reset(seed=1)
    batch = np.stack([obs[a]["observation"] for a in env.agents])
    want, _ = model.predict(batch, deterministic=True)
    got = SB3Policy(model).predict(obs)[0]
    assert [got[a] for a in env.agents] == [int(x) for x in want]
    t = torch.as_tensor(batch)
    with torch.no_grad():
        ref = model.policy.get_distribution(t).distribution
        assert torch.equal(policy_logits(model.policy, t), ref.logits)
        assert torch.equal(torch.softmax(policy_logits(model.policy, t), -1), ref.probs)
