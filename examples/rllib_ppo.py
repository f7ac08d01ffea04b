"""RLlib: PPO with one shared policy over ``ParallelPettingZooEnv`` (runs in .venv-ray).

    .venv-ray/bin/python examples/rllib_ppo.py [--smoke]

RLlib's own PettingZoo wrapper, ``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv``,
takes the ParallelEnv as it is: finished UAVs leave the episode (``finished_agents="remove"``,
the default, is what RLlib's multi-agent episodes expect). ``action_mask="info"`` gives the plain
Box observation that RLlib's default MLP module encodes (a masked move taken anyway just leaves
the UAV in its cell under the default free kinematics).
"""

from __future__ import annotations

import argparse

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

from uavthreat_env import parallel_env

ENV = "uavthreat_tiny_team"


def make_env(config: dict) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(
        parallel_env(scenario="tiny", n_uavs=3, observation="local", action_mask="info")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="one small iteration (the test suite)")
    args = ap.parse_args()
    batch, iters = (200, 1) if args.smoke else (4000, 30)
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    register_env(ENV, make_env)
    config = (
        PPOConfig()
        .environment(ENV)
        .multi_agent(policies={"uav"}, policy_mapping_fn=lambda agent_id, *a, **k: "uav")
        .env_runners(num_env_runners=0, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=batch, minibatch_size=100, num_epochs=2)
        .debugging(seed=0, log_level="ERROR")
    )
    algo = config.build_algo()
    try:
        for i in range(iters):
            result = algo.train()
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            steps = result["env_runners"].get("num_agent_steps_sampled_lifetime")
            print(f"iteration {i}: episode return mean {ret:.3f}  agent steps {steps}")
    finally:
        algo.stop()
        ray.shutdown()


if __name__ == "__main__":
    main()
