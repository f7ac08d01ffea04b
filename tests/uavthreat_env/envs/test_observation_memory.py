"""Observation sizes out of reach are refused before anything is allocated, as the simulator's
state is (``MAX_STATE_BYTES``): every adapter checks the observations of one step and their
spaces against ``observations.MAX_OBSERVATION_BYTES`` and names the size and what to do."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from uavthreat_env import RiskMap, Scenario, SquareGrid, observations
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import env as aec_env
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.observations import observation_box
from uavthreat_env.sim import SimError


@pytest.fixture(scope="module")
def big():
    g = SquareGrid(1000, 1000)
    return Scenario(g, RiskMap.from_kill_probability(g, 0.0), 0, g.n_cells - 1)


def refused_quickly(fn, *names):
    """``fn()`` raises a SimError naming ``names`` and MAX_OBSERVATION_BYTES, allocating little."""
    tracemalloc.start()
    try:
        with pytest.raises(SimError, match="MAX_OBSERVATION_BYTES") as err:
            fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    for name in names:
        assert name in str(err.value), str(err.value)
    assert peak < 300 * 2**20, peak  # the simulator's state, no observation buffers
    return str(err.value)


@pytest.mark.parametrize("make", [parallel_env, aec_env, UAVThreatEnv])
def test_observation_memory__a_huge_local_window_is_refused(make):
    msg = refused_quickly(
        lambda: make(scenario="tiny", observation="local", local_size=20001),
        "local_size=20001",
        "GiB",
    )
    assert "smaller local_size" in msg


def test_observation_memory__egocentric_on_a_big_map_for_a_big_team(big):
    msg = refused_quickly(
        lambda: parallel_env(scenario=big, observation="egocentric", n_uavs=40),
        "observation='egocentric'",
        "1000 x 1000",
        "40 UAVs",
    )
    assert "observation='local'" in msg


def test_observation_memory__egocentric_vector_env(big):
    refused_quickly(
        lambda: UAVThreatVectorEnv(64, scenario=big, observation="egocentric"),
        "64 episodes",
        "num_envs",
    )


def test_observation_memory__torchrl_env_before_its_specs(big):
    pytest.importorskip("torchrl")
    from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

    refused_quickly(lambda: UAVThreatTorchRLEnv(big, 32, observation="egocentric"), "32 episodes")
    # the global state counts too: (2 + m) planes per episode
    refused_quickly(lambda: UAVThreatTorchRLEnv(big, 40, observation="local", n_uavs=3), "state")
    UAVThreatTorchRLEnv(big, 40, observation="local", n_uavs=3, with_state=False)


def test_observation_memory__the_limit_is_the_bytes_of_one_step_and_the_spaces(monkeypatch):
    sc = "tiny"
    e = parallel_env(scenario=sc, observation="local", n_uavs=2)
    one = int(np.prod(e.observation_space("uav_0")["observation"].shape)) * 4
    state = int(np.prod(e.state_space.shape)) * 4
    need = 3 * (2 * one + state)  # the step's observations, their spaces' low and high
    monkeypatch.setattr(observations, "MAX_OBSERVATION_BYTES", need)
    parallel_env(scenario=sc, observation="local", n_uavs=2)
    monkeypatch.setattr(observations, "MAX_OBSERVATION_BYTES", need - 1)
    with pytest.raises(SimError, match="MAX_OBSERVATION_BYTES"):
        parallel_env(scenario=sc, observation="local", n_uavs=2)


def test_observation_memory__observation_box_alone(big):
    refused_quickly(lambda: observation_box("local", big.grid, 40001), "local_size=40001")
