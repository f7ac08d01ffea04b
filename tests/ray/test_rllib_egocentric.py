"""The ``"egocentric"`` observation reaches RLlib through the same ParallelEnv: the RLlib env's
flat observation is the ParallelEnv's egocentric image (flattened) followed by its mask."""

from __future__ import annotations

import numpy as np

import uavthreat_env
from baselines.training.rllib_engine import make_rllib_env
from uavthreat_env.observations import egocentric_shape


def test_rllib__egocentric_observation_is_the_parallel_envs():
    kwargs = {
        "scenario": "random-areas",
        "scenario_kwargs": {"rows": 5, "cols": 6, "k": 1, "p_max": 0.3, "seed": 0},
        "n_uavs": 2,
        "observation": "egocentric",
    }
    env = make_rllib_env(kwargs)
    par = uavthreat_env.parallel_env(**kwargs)
    grid = par.scenario.grid
    H, W = egocentric_shape(grid)
    space = env.observation_space["uav_0"]
    assert space.shape == (6 * H * W + grid.max_degree,)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=4)
    pobs, _ = par.reset(seed=4)
    for _ in range(6):
        for a in env.par_env.agents:
            want = np.concatenate(
                [pobs[a]["observation"].ravel(), pobs[a]["action_mask"].astype(np.float32)]
            )
            np.testing.assert_array_equal(obs[a], want)
            assert space.contains(obs[a])
        if not env.par_env.agents:
            break
        acts = {
            a: int(rng.choice(np.flatnonzero(pobs[a]["action_mask"]))) for a in env.par_env.agents
        }
        obs, *_ = env.step(acts)
        pobs, *_ = par.step(acts)
