"""Tests of the single-UAV Gymnasium environment and its batched vector environment."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import uavthreat_env  # noqa: F401  (registers the environments)
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.registration import GYMNASIUM_IDS
from uavthreat_env.sim import SimError


def corridor(p_mid: float = 0.0, length: int = 5) -> Scenario:
    g = SquareGrid(1, length)
    p = np.zeros(length)
    p[length // 2] = p_mid
    return Scenario(g, RiskMap.from_kill_probability(g, p), (0, 0), (0, length - 1), time_limit=20)


def small() -> Scenario:
    g = SquareGrid(4, 5)
    p = np.zeros((4, 5))
    p[1:3, 2] = 0.4
    return Scenario(g, RiskMap.from_kill_probability(g, p), (3, 0), (0, 4), time_limit=30)


@pytest.mark.parametrize("observation", ["grid", "local", "egocentric"])
def test_gym_env__gymnasium_check_env(observation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no spec: cannot test alternative render modes"
        check_env(UAVThreatEnv(scenario=small(), observation=observation))


@pytest.mark.parametrize("observation", ["grid", "local", "egocentric"])
def test_gym_env__sb3_check_env(observation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the grid image is float32, which SB3 only warns about
        sb3_check_env(UAVThreatEnv(scenario=small(), observation=observation))


def test_gym_env__episode_rules_and_info():
    e = UAVThreatEnv(scenario=corridor())
    obs, info = e.reset(seed=0)
    assert set(info) >= {"reached", "neutralised", "detected", "exposure"}
    assert "action_mask" not in info  # the mask is in the observation only
    assert e.action_masks().tolist() == [True, False, False, False, False, False, False, False]
    obs, r, term, trunc, info = e.step(4)  # west: masked, stays
    assert info["invalid_move"] and not term and r == 0.0
    for _ in range(3):
        obs, r, term, trunc, info = e.step(0)
    obs, r, term, trunc, info = e.step(0)
    assert term and info["reached"] and r == 1.0
    with pytest.warns(UserWarning, match="reset"):  # as Gymnasium's envs: warn, change nothing
        assert e.step(0)[1:4] == (0.0, True, False)


@pytest.mark.parametrize(
    "action, match", [(9, "outside Discrete"), (0.5, "type float"), ("a", "type str")]
)
def test_gym_env__bad_actions_raise(action, match):
    e = UAVThreatEnv(scenario=corridor())
    e.reset(seed=0)
    with pytest.raises(SimError, match=match):
        e.step(action)


def test_gym_env__same_seed_same_episode():
    def run(seed):
        e = UAVThreatEnv(scenario=small(), observation="local")
        obs, _ = e.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = []
        done = False
        while not done:
            a = int(rng.choice(np.flatnonzero(obs["action_mask"])))
            obs, r, term, trunc, info = e.step(a)
            out.append((obs["observation"].copy(), r, term, trunc, info["exposure"]))
            done = term or trunc
        return out

    a, b = run(3), run(3)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]


def test_gym_env__calibration_through_the_vector_env():
    """The vector env (one BatchSim) flown east along a corridor arrives with the Eq. 3 survival."""
    sc = corridor(0.3)
    N = 20_000
    v = UAVThreatVectorEnv(
        N, scenario=sc, observation="local", autoreset_mode=AutoresetMode.SAME_STEP
    )
    v.reset(seed=0)
    arrived = np.zeros(N, dtype=bool)
    for _ in range(4):
        _, r, term, trunc, info = v.step(np.zeros(N, dtype=np.int64))
        arrived |= r > 0
    p = 0.7
    assert abs(arrived.mean() - p) < 4 * np.sqrt(p * (1 - p) / N)


def test_gym_env__vector_next_step_autoreset():
    v = UAVThreatVectorEnv(3, scenario=corridor(length=3), observation="local")
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = v.reset(seed=0)
    east = np.zeros(3, dtype=np.int64)
    v.step(east)
    _, r, term, trunc, info = v.step(east)
    assert term.all() and (r == 1.0).all() and info["reached"].all() and info["_reached"].all()
    obs, r, term, trunc, info = v.step(east)  # the reset step: actions ignored, nothing happens
    assert not term.any() and (r == 0.0).all() and (v.sim.t == 0).all()
    assert v.observation_space.contains(obs)


def test_gym_env__vector_same_step_autoreset_gives_final_obs():
    v = UAVThreatVectorEnv(2, scenario=corridor(length=3), autoreset_mode="SameStep")
    v.reset(seed=0)
    east = np.zeros(2, dtype=np.int64)
    v.step(east)
    obs, r, term, trunc, info = v.step(east)
    assert term.all() and info["_final_obs"].all() and info["final_info"]["reached"].all()
    final = info["final_obs"][0]["observation"]
    assert final[1].reshape(-1)[2] == 1.0  # the last observation shows the UAV in the target
    assert obs["observation"][0, 1].reshape(-1)[0] == 1.0  # the new episode starts at the origin
    assert (v.sim.t == 0).all()


def test_gym_env__vector_errors():
    with pytest.raises(ValueError, match="autoreset_mode='Sometimes'"):
        UAVThreatVectorEnv(2, scenario=corridor(), autoreset_mode="Sometimes")
    with pytest.raises(ValueError, match="num_envs=0"):
        UAVThreatVectorEnv(0, scenario=corridor())
    with pytest.raises(ValueError, match="render_mode"):
        UAVThreatVectorEnv(2, scenario=corridor(), render_mode="human")
    v = UAVThreatVectorEnv(2, scenario=corridor())
    v.reset(seed=0)
    with pytest.raises(SimError, match="shape"):
        v.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(SimError, match=r"actions\[1\]=8"):
        v.step(np.array([0, 8]))


@pytest.mark.parametrize("env_id", GYMNASIUM_IDS)
def test_gym_env__registered_make_and_make_vec(env_id):
    e = gym.make(env_id, observation="local")
    obs, _ = e.reset(seed=0)
    assert e.observation_space.contains(obs)
    v = gym.make_vec(env_id, num_envs=3, observation="local")
    assert isinstance(v, UAVThreatVectorEnv)
    obs, _ = v.reset(seed=0)
    assert obs["observation"].shape == (3, 7 * 7 + 2 + 1)  # + agent identity


def test_gym_env__render():
    e = UAVThreatEnv(scenario=small(), render_mode="rgb_array", show_truth=True)
    e.reset(seed=0)
    e.step(0)
    frame = e.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3
    a = UAVThreatEnv(scenario=small(), render_mode="ansi")
    a.reset(seed=0)
    assert a.render().count("\n") == 4
    v = UAVThreatVectorEnv(2, scenario=small(), render_mode="rgb_array")
    v.reset(seed=0)
    frames = v.render()
    assert len(frames) == 2 and frames[0].shape == frame.shape


def test_gym_env__human_windows_of_two_envs_are_apart():
    """Two ``render_mode="human"`` envs in one process draw in windows of their own, titled
    "uavthreat" (one shared figure name was refused by matplotlib at the second env's first
    frame), and closing one leaves the other drawing."""
    import matplotlib.pyplot as plt

    before = set(plt.get_fignums())
    envs = [UAVThreatEnv(scenario=small(), render_mode="human") for _ in range(2)]
    for e in envs:
        e.reset(seed=0)
        e.step(0)
    opened = set(plt.get_fignums()) - before
    assert len(opened) == 2
    assert {plt.figure(n).canvas.manager.get_window_title() for n in opened} == {"uavthreat"}
    envs[0].close()
    assert len(set(plt.get_fignums()) - before) == 1
    envs[1].step(0)
    envs[1].close()
    assert set(plt.get_fignums()) == before
    sync = gym.make_vec(
        "uavthreat/UAVThreat-Tiny-v0", num_envs=2, vectorization_mode="sync", render_mode="human"
    )
    sync.reset(seed=0)
    assert len(set(plt.get_fignums()) - before) == 2
    sync.close()
    assert set(plt.get_fignums()) == before


@pytest.mark.parametrize("kind", ["grid", "local"])
def test_gym_env__single_uav_agent_identity_is_constant(kind):
    e = gym.make("uavthreat/UAVThreat-Tiny-v0", observation=kind)
    obs, _ = e.reset(seed=0)
    first = np.asarray(obs["observation"])
    for _ in range(3):
        obs, *_ = e.step(int(np.flatnonzero(obs["action_mask"])[0]))
        o = np.asarray(obs["observation"])
        if kind == "grid":
            np.testing.assert_array_equal(o[-1], 1.0)  # one UAV: a plane of ones
        else:
            assert o[-1] == 1.0 and o.shape == first.shape  # (0 + 1) / 1
