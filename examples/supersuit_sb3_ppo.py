"""SuperSuit + Stable-Baselines3: PPO with parameter sharing over the PettingZoo env.

    python examples/supersuit_sb3_ppo.py [--smoke]

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` makes each UAV one slot of a vector env and needs a
fixed agent set and Box observations: ``finished_agents="pad"`` keeps every UAV in the episode
(a finished one observes zeros and its action is ignored) and ``action_mask="info"`` gives the
plain Box (SB3's ``MlpPolicy``). ``concat_vec_envs_v1(..., base_class="stable_baselines3")``
stacks copies into one SB3 ``VecEnv``. (SuperSuit's ``ConcatVecEnv`` has no ``seed``, so PPO is
not given one; the envs are seeded by ``reset(seed=...)`` instead.)
"""

from __future__ import annotations

import argparse

import numpy as np
import supersuit as ss
from stable_baselines3 import PPO

from uavthreat_env import parallel_env


def make_vec(copies: int):
    env = parallel_env(
        scenario="tiny",
        n_uavs=3,
        observation="local",
        finished_agents="pad",
        action_mask="info",
    )
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(vec, copies, num_cpus=0, base_class="stable_baselines3")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="a tiny budget (the test suite)")
    args = ap.parse_args()
    timesteps, n_steps = (256, 32) if args.smoke else (100_000, 256)
    venv = make_vec(copies=2)
    venv.reset()
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=64, verbose=0)
    model.learn(total_timesteps=timesteps)
    # fly the learned policy: mean reward per UAV-step over a short rollout
    obs = venv.reset()
    rewards = []
    for _ in range(50):
        actions, _ = model.predict(obs, deterministic=True)
        obs, rew, dones, infos = venv.step(actions)
        rewards.append(rew)
    print(f"slots {venv.num_envs}  mean reward per slot-step {np.mean(rewards):.4f}")
    venv.close()


if __name__ == "__main__":
    main()
