"""The ``"egocentric"`` observation is the same data in every API: PettingZoo ParallelEnv and
AEC, Gymnasium single and vector, the SB3 VecEnv and the TorchRL env fly one scripted flight
and return the same images (one implementation: :func:`uavthreat_env.observations.observations`).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import env as aec_env
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.observations import egocentric_centre

from ..uavthreat_env.test_observations_egocentric import OWN, TARGET, scenario, where_in_image


# ------------------------------------------------------------------ the same data in every API
def path_actions(grid, start: int, cells: list[int]) -> list[int]:
    """The direction indices that fly ``start -> cells[0] -> cells[1] ...``."""
    out, at = [], start
    for c in cells:
        out.append(int(np.flatnonzero(grid.neighbors[at] == c)[0]))
        at = c
    return out


def flight(kind: str):
    sc = scenario(kind, n_uavs=1)
    g = sc.grid
    # along the risk-free bottom row, then up the risk-free last column (never the target)
    cells = [g.index(g.rows - 1, c) for c in range(1, g.cols)]
    cells += [g.index(r, g.cols - 1) for r in range(g.rows - 2, 0, -1)]
    return sc, path_actions(g, g.index(g.rows - 1, 0), cells)


def run_parallel(sc, actions):
    e = parallel_env(scenario=sc, observation="egocentric", n_uavs=1)
    obs, _ = e.reset(seed=0)
    out = [obs["uav_0"]["observation"]]
    for a in actions:
        obs, *_ = e.step({"uav_0": a})
        out.append(obs["uav_0"]["observation"])
        assert e.observation_space("uav_0").contains(obs["uav_0"])
    return out


def run_aec(sc, actions):
    e = aec_env(scenario=sc, observation="egocentric", n_uavs=1)
    e.reset(seed=0)
    out = [e.observe("uav_0")["observation"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for a in actions:
            e.step(a)
            out.append(e.observe("uav_0")["observation"])
    return out


def run_gym(sc, actions):
    e = UAVThreatEnv(scenario=sc, observation="egocentric")
    obs, _ = e.reset(seed=0)
    out = [obs["observation"]]
    for a in actions:
        obs, *_ = e.step(a)
        assert e.observation_space.contains(obs)
        out.append(obs["observation"])
    return out


def run_gym_vector(sc, actions):
    e = UAVThreatVectorEnv(2, scenario=sc, observation="egocentric")
    obs, _ = e.reset(seed=0)
    out = [obs["observation"][1]]
    for a in actions:
        obs, *_ = e.step(np.array([a, a]))
        assert e.observation_space.contains(obs)
        out.append(obs["observation"][1])
    return out


def run_sb3(sc, actions):
    from baselines.training.vec_env import UAVVecEnv

    e = UAVVecEnv(sc, n_episodes=1, n_uavs=1, observation="egocentric", seed=0)
    obs = e.reset()
    out = [obs[0]]
    for a in actions:
        obs, *_ = e.step(np.array([a]))
        assert e.observation_space.contains(obs[0])
        out.append(obs[0])
    return out


def run_torchrl(sc, actions):
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

    e = UAVThreatTorchRLEnv(sc, 1, seed=0, observation="egocentric", n_uavs=1)
    td = e.reset()
    out = [td["uav", "observation"][0, 0].numpy().copy()]
    for a in actions:
        td["uav", "action"] = torch.tensor([[a]])
        td = e.step(td)["next"]
        out.append(td["uav", "observation"][0, 0].numpy().copy())
    assert e.observation_spec["uav", "observation"].shape[-3:] == out[0].shape
    return out


@pytest.mark.parametrize("kind", ["square", "hex"])
def test_egocentric__same_data_in_every_api(kind):
    """Every adapter returns the egocentric image of the same flight, and it is the kernel's:
    the UAV's cell at the centre, the target where the geometry puts it."""
    sc, actions = flight(kind)
    ref = run_parallel(sc, actions)
    g = sc.grid
    R0, C0 = egocentric_centre(g)
    at = g.index(g.rows - 1, 0)
    for k, o in enumerate(ref):
        if k:
            at = int(g.neighbors[at, actions[k - 1]])
        assert o[OWN, R0, C0] == 1.0 and o[OWN].sum() == 1.0
        assert o[TARGET][where_in_image(g, g.index(0, g.cols - 1), at)] == 1.0
    for run in (run_aec, run_gym, run_gym_vector, run_sb3, run_torchrl):
        got = run(sc, actions)
        assert len(got) == len(ref), run.__name__
        for k, (x, y) in enumerate(zip(got, ref, strict=True)):
            np.testing.assert_array_equal(x, y, err_msg=f"{run.__name__} step {k}")
