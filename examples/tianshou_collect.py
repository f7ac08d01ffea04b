"""Tianshou: the AEC env in ``tianshou.env.PettingZooEnv``, one policy per UAV, a Collector.

    python examples/tianshou_collect.py [--smoke]

Tianshou's ``PettingZooEnv`` steps the AEC env one agent at a time and ends the episode when the
next agent in turn is done; ``finished_agents="pad"`` keeps every UAV in turn until the episode
ends, so a team whose UAVs finish at different times is not cut short. The mask is read from the
Dict observation (``action_mask="obs"``, the default) into ``obs.mask``; the policies here are
uniformly random over the legal moves (a trained Tianshou policy takes their place).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from tianshou.algorithm.algorithm_base import Policy
from tianshou.algorithm.multiagent.marl import MultiAgentPolicy
from tianshou.data import Batch, Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv, PettingZooEnv

from uavthreat_env import env as aec_env


class MaskedRandomPolicy(Policy):
    """A uniformly random legal move, read from ``obs.mask`` (Tianshou's PettingZoo layout)."""

    def __init__(self, action_space, seed: int = 0) -> None:
        super().__init__(action_space=action_space)
        self.rng = np.random.default_rng(seed)

    def forward(self, batch: Batch, state: Any = None, **kwargs: Any) -> Batch:
        mask = np.asarray(batch.obs.mask, dtype=bool)
        act = np.array([self.rng.choice(np.flatnonzero(m)) for m in mask])
        return Batch(act=act, state=state)


def make_env() -> PettingZooEnv:
    return PettingZooEnv(
        aec_env(scenario="tiny", n_uavs=3, observation="local", finished_agents="pad")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="a few episodes (the test suite)")
    args = ap.parse_args()
    n_envs, episodes = (2, 4) if args.smoke else (8, 200)
    probe = make_env()
    policy = MultiAgentPolicy(
        {a: MaskedRandomPolicy(probe.action_space, seed=i) for i, a in enumerate(probe.agents)}
    )
    envs = DummyVectorEnv([make_env for _ in range(n_envs)])
    envs.seed(0)
    collector = Collector(policy, envs, VectorReplayBuffer(20_000, n_envs))
    stats = collector.collect(n_episode=episodes, reset_before_collect=True)
    lens = np.asarray(stats.lens)
    print(
        f"episodes {stats.n_collected_episodes}  agent-turns {stats.n_collected_steps}  "
        f"mean length {lens.mean():.1f} turns"
    )
    # every UAV takes its turn until the episode ends: lengths are multiples of the team size
    assert stats.n_collected_episodes >= episodes and (lens % 3 == 0).all()


if __name__ == "__main__":
    main()
