"""The batched Gymnasium vector env in each autoreset mode (NEXT_STEP, SAME_STEP, DISABLED) and
with ``action_mask="info"``: checked against Gymnasium's own ``SyncVectorEnv`` over the
single-UAV env, for determinism, and with Gymnasium's and SB3's env checkers.

Runs with gymnasium 1.2 (RLlib's venv) and 1.4: no newer API is used."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import uavthreat_env  # noqa: F401  (registers the environments)
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import AUTORESET_MODES, UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.observations import N_IDENTITY  # the agent-identity value

N = 5
INFO_KEYS = ("reached", "neutralised", "detected", "exposure", "invalid_move", "crashed")


def safe_box(time_limit: int = 6) -> Scenario:
    """A 3 x 3 map without risk: the episodes are deterministic given the actions."""
    g = SquareGrid(3, 3)
    sc = RiskMap.from_kill_probability(g, np.zeros((3, 3)))
    return Scenario(g, sc, (2, 0), (0, 2), time_limit=time_limit)


def risky() -> Scenario:
    g = SquareGrid(4, 5)
    p = np.zeros((4, 5))
    p[1:3, 2:4] = 0.35  # two moves away from the origin at least
    return Scenario(g, RiskMap.from_kill_probability(g, p), (3, 0), (0, 4), time_limit=15)


def observation_of(obs, b=None):
    if isinstance(obs, dict):
        return obs["observation"] if b is None else obs["observation"][b]
    return obs if b is None else obs[b]


def frames_equal(ours, ref) -> None:
    for b, (f1, f2) in enumerate(zip(ours.render(), ref.render(), strict=True)):
        np.testing.assert_array_equal(f1, f2, err_msg=f"frame of sub-environment {b}")


def run_pair(mode: AutoresetMode, action_mask: str, steps: int = 40, render_mode=None):
    """Step our vector env and Gymnasium's SyncVectorEnv with the same actions; compare (and
    their ``rgb_array`` frames after every step, with ``render_mode``)."""
    sc = safe_box()
    kw = dict(scenario=sc, observation="local", action_mask=action_mask, render_mode=render_mode)
    ours = UAVThreatVectorEnv(N, autoreset_mode=mode, **kw)
    ref = SyncVectorEnv([lambda: UAVThreatEnv(**kw) for _ in range(N)], autoreset_mode=mode)
    assert ours.metadata["autoreset_mode"] is mode
    o1, i1 = ours.reset(seed=0)
    o2, i2 = ref.reset(seed=0)
    np.testing.assert_array_equal(observation_of(o1), observation_of(o2))
    if render_mode:
        frames_equal(ours, ref)
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(steps):
        a = rng.integers(0, 8, size=N)
        o1, r1, t1, u1, i1 = ours.step(a)
        o2, r2, t2, u2, i2 = ref.step(a)
        assert ours.observation_space.contains(o1)
        np.testing.assert_array_equal(observation_of(o1), observation_of(o2))
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(u1, u2)
        for k in INFO_KEYS:
            np.testing.assert_array_equal(i1[k], i2[k], err_msg=k)
        if render_mode:
            frames_equal(ours, ref)
        if action_mask == "info":
            np.testing.assert_array_equal(i1["action_mask"], i2["action_mask"])
        else:
            np.testing.assert_array_equal(o1["action_mask"], o2["action_mask"])
        done = t1 | u1
        ends += int(done.sum())
        if mode == AutoresetMode.SAME_STEP and done.any():
            np.testing.assert_array_equal(i1["_final_obs"], i2["_final_obs"])
            for b in np.flatnonzero(done):
                np.testing.assert_array_equal(
                    observation_of(i1["final_obs"][b]), observation_of(i2["final_obs"][b])
                )
            for k in INFO_KEYS:
                np.testing.assert_array_equal(i1["final_info"][k][done], i2["final_info"][k][done])
                np.testing.assert_array_equal(i1["final_info"]["_" + k], i2["final_info"]["_" + k])
        if mode == AutoresetMode.DISABLED and done.any():
            o1, i1 = ours.reset(options={"reset_mask": done})
            o2, i2 = ref.reset(options={"reset_mask": done.copy()})
            np.testing.assert_array_equal(observation_of(o1), observation_of(o2))
            np.testing.assert_array_equal(i1["_reached"], done)
            if render_mode:
                frames_equal(ours, ref)
    assert ends >= N  # episodes ended (arrivals and time limits) and were reset
    return ends


@pytest.mark.parametrize("mode", AUTORESET_MODES)
@pytest.mark.parametrize("action_mask", ["obs", "info"])
def test_gym_vector__matches_gymnasium_sync_vector_env(mode, action_mask):
    run_pair(mode, action_mask)


@pytest.mark.parametrize("mode", AUTORESET_MODES)
def test_gym_vector__frames_match_gymnasium_sync_vector_env(mode):
    """Each sub-environment's rgb_array frame is the single env's, its trail included: started
    at reset, extended by each move, started again at every autoreset and masked reset."""
    run_pair(mode, "obs", render_mode="rgb_array")


def trajectory(mode: AutoresetMode, seed: int, steps: int = 60):
    v = UAVThreatVectorEnv(6, scenario=risky(), observation="local", autoreset_mode=mode)
    obs, _ = v.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [(observation_of(obs).copy(),)]
    for _ in range(steps):
        legal = obs["action_mask"].astype(bool)
        a = np.array([rng.choice(np.flatnonzero(m)) for m in legal])
        obs, r, term, trunc, info = v.step(a)
        out.append((observation_of(obs).copy(), r, term, trunc, info["exposure"]))
        if mode == AutoresetMode.DISABLED and (term | trunc).any():
            obs, _ = v.reset(options={"reset_mask": term | trunc})
    return out


@pytest.mark.parametrize("mode", AUTORESET_MODES)
def test_gym_vector__same_seed_same_trajectory_in_each_mode(mode):
    a, b = trajectory(mode, 3), trajectory(mode, 3)
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            np.testing.assert_array_equal(dx, dy)
    c = trajectory(mode, 4)
    assert any(
        not np.array_equal(x[0], y[0]) for x, y in zip(a[1:], c[1:], strict=True)
    )  # another seed, another trajectory


def test_gym_vector__modes_agree_until_the_first_episode_ends():
    runs = {m: trajectory(m, 5) for m in AUTORESET_MODES}
    base = runs[AutoresetMode.NEXT_STEP]
    first_end = next(t for t, x in enumerate(base[1:], 1) if (x[2] | x[3]).any())
    assert first_end >= 2
    for m in (AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
        for t in range(1, first_end):
            np.testing.assert_array_equal(runs[m][t][0], base[t][0])
            np.testing.assert_array_equal(runs[m][t][1], base[t][1])


def test_gym_vector__disabled_mode_holds_finished_episodes_until_reset_mask():
    v = UAVThreatVectorEnv(
        2, scenario=safe_box(), observation="local", autoreset_mode=AutoresetMode.DISABLED
    )
    v.reset(seed=0)
    ne = np.array([7, 4])  # sub-env 0 flies north-east to the target, 1 bumps into the edge
    v.step(ne)
    _, r, term, trunc, _ = v.step(ne)
    assert term.tolist() == [True, False] and r[0] == 1.0
    obs, r, term, trunc, info = v.step(ne)  # no autoreset: sub-env 0 holds still
    assert r[0] == 0.0 and not term[0] and int(v.sim.t[0]) == 2 and int(v.sim.t[1]) == 3
    obs, info = v.reset(options={"reset_mask": np.array([True, False])})
    assert int(v.sim.t[0]) == 0 and int(v.sim.t[1]) == 3
    assert info["_reached"].tolist() == [True, False] and not info["reached"][0]
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([1, 0])})
    with pytest.raises(ValueError, match="seed=3 with options"):
        v.reset(seed=3, options={"reset_mask": np.array([True, False])})


def test_gym_vector__plain_box_with_the_mask_in_info():
    v = UAVThreatVectorEnv(3, scenario=risky(), observation="local", action_mask="info")
    obs, info = v.reset(seed=0)
    assert isinstance(v.single_observation_space, gym.spaces.Box)
    assert obs.shape == (3, 7 * 7 + 2 + N_IDENTITY) and v.observation_space.contains(obs)
    assert info["action_mask"].shape == (3, 8) and info["_action_mask"].all()
    np.testing.assert_array_equal(v.action_masks(), info["action_mask"].astype(bool))
    # FlattenObservation of the Dict would put the mask first; the Box is already flat
    flat = gym.wrappers.vector.FlattenObservation(v)
    fobs, _ = flat.reset(seed=0)
    np.testing.assert_array_equal(fobs, obs)


@pytest.mark.parametrize("mode", AUTORESET_MODES)
def test_gym_vector__make_vec_passes_the_autoreset_mode(mode):
    v = gym.make_vec(
        "uavthreat/UAVThreat-Tiny-v0", num_envs=2, observation="local", autoreset_mode=mode
    )
    assert isinstance(v, UAVThreatVectorEnv) and v.metadata["autoreset_mode"] is mode
    w = gym.wrappers.vector.RecordEpisodeStatistics(v)
    w.reset(seed=0)
    w.step(np.zeros(2, dtype=np.int64))


@pytest.mark.parametrize("observation", ["grid", "local"])
def test_gym_vector__single_env_checks_with_the_mask_in_info(observation):
    e = UAVThreatEnv(scenario=risky(), observation=observation, action_mask="info")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(e)
        sb3_check_env(e)
    obs, info = e.reset(seed=0)
    assert isinstance(obs, np.ndarray) and info["action_mask"].dtype == np.int8
    np.testing.assert_array_equal(e.action_masks(), info["action_mask"].astype(bool))


@pytest.mark.parametrize("mode", AUTORESET_MODES)
def test_gym_vector__infos_have_the_structure_of_sync_vector_envs(mode):
    """The reward terms are flat ``reward_<term>`` arrays with their ``_`` masks, as Gymnasium's
    SyncVectorEnv gives the single env's infos: the same keys, the same values."""
    kw = {"scenario": safe_box(), "observation": "local", "reward_weights": {"step_cost": 0.5}}
    ours = UAVThreatVectorEnv(2, autoreset_mode=mode, **kw)
    ref = SyncVectorEnv([lambda: UAVThreatEnv(**kw) for _ in range(2)], autoreset_mode=mode)
    i1, i2 = ours.reset(seed=0)[1], ref.reset(seed=0)[1]
    assert set(i1) == set(i2)
    for _ in range(4):
        a = np.array([7, 4])  # sub-env 0 flies to the target (2 moves), 1 bumps into the edge
        _, _, t1, u1, i1 = ours.step(a)
        *_, i2 = ref.step(a)
        if mode == AutoresetMode.DISABLED and (t1 | u1).any():
            done = t1 | u1
            r1, r2 = (
                ours.reset(options={"reset_mask": done})[1],
                ref.reset(options={"reset_mask": done.copy()})[1],
            )
            assert set(r1) == set(r2)
        assert set(i1) == set(i2)
        if "final_info" in i2:
            assert set(i1["final_info"]) == set(i2["final_info"])
        for key in i2:
            if key not in ("final_obs", "final_info"):
                assert not isinstance(i1[key], dict), key
                np.testing.assert_array_equal(i1[key], i2[key], err_msg=key)
    assert i1["reward_step_cost"][1] == -0.5 and i1["_reward_step_cost"][1]
