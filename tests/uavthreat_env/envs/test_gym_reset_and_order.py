"""The Gymnasium envs' ``reset`` arguments, call order and spec, as Gymnasium's own envs have
them: seeds (ints, numpy ints, Generators, and for the vector env a list of seeds), ``options``,
``step`` before ``reset`` and after the end, ``spec.max_episode_steps``.

Runs with gymnasium 1.2 (RLlib's venv) and 1.4: no newer API is used."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import uavthreat_env  # noqa: F401  (registers the environments)
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv


def risky() -> Scenario:
    g = SquareGrid(4, 5)
    p = np.full((4, 5), 0.2)
    p[3, 0] = 0.0
    return Scenario(g, RiskMap.from_kill_probability(g, p), (3, 0), (0, 4), time_limit=9)


def single() -> UAVThreatEnv:
    return UAVThreatEnv(scenario=risky(), observation="local", action_mask="info")


def vector(n: int = 3, **kw) -> UAVThreatVectorEnv:
    return UAVThreatVectorEnv(n, scenario=risky(), observation="local", action_mask="info", **kw)


def rollout(env, seed, steps: int = 12):
    """Observations of a seeded reset and fixed actions (north-east, then east)."""
    obs, _ = env.reset(seed=seed)
    out = [np.asarray(obs).copy()]
    n = getattr(env, "num_envs", None)
    for k in range(steps):
        a = 7 if k < 3 else 0
        if n is None:
            obs, *_, trunc, _ = env.step(a)
            if env.sim.done[0]:
                obs, _ = env.reset()
        else:
            obs, *_ = env.step(np.full(n, a))
        out.append(np.asarray(obs).copy())
    return out


def same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


# ------------------------------------------------------------------ seeds
@pytest.mark.parametrize("make", [single, vector])
def test_gym_reset__numpy_int_seeds_are_ints(make):
    assert same(rollout(make(), np.int64(7)), rollout(make(), 7))
    assert same(rollout(make(), np.uint8(7)), rollout(make(), 7))


@pytest.mark.parametrize("make", [single, vector])
def test_gym_reset__a_generator_seeds_the_env(make):
    a = rollout(make(), np.random.default_rng(3))
    b = rollout(make(), np.random.default_rng(3))
    assert same(a, b)
    assert not same(a, rollout(make(), np.random.default_rng(4)))


def test_gym_reset__the_vector_env_takes_a_list_of_seeds():
    a = rollout(vector(), [0, 1, 2])
    assert same(a, rollout(vector(), [0, 1, 2]))
    assert same(a, rollout(vector(), np.array([0, 1, 2])))
    assert not same(a, rollout(vector(), [0, 1, 3]))
    assert not same(rollout(vector(), [None, None, None]), a)  # no seed: a fresh stream


@pytest.mark.parametrize("seed", [-1, 1.5, "x", True, [0, 1], [0, 1, "a"], [0, None, 2], {}])
@pytest.mark.parametrize("make", [single, vector])
def test_gym_reset__bad_seeds_are_value_errors_naming_the_seed(make, seed):
    if make is single and isinstance(seed, list) and len(seed) == 3:
        seed = [0, 1]  # a list is refused by the single env whatever its length
    env = make()
    with pytest.raises(ValueError, match="seed") as err:
        env.reset(seed=seed)
    assert not isinstance(err.value, gym.error.Error)


@pytest.mark.parametrize("options", ["reset_mask", 5, ["reset_mask"]])
@pytest.mark.parametrize("make", [single, vector])
def test_gym_reset__options_must_be_a_dict(make, options):
    with pytest.raises(ValueError, match="options="):
        make().reset(options=options)


@pytest.mark.parametrize("options", ["reset_mask", 5, ["reset_mask"], object()])
def test_reset__options_must_be_a_dict_in_the_pettingzoo_envs_too(options):
    from uavthreat_env import env as aec_env
    from uavthreat_env import parallel_env

    for e in (parallel_env(scenario="tiny"), aec_env(scenario="tiny")):
        with pytest.raises(ValueError, match="options=.*is not a dict"):
            e.reset(seed=0, options=options)
        e.reset(seed=0, options={"options": 1})  # keys it does not read: ignored (api_test's)


def test_reset__the_vector_env_refuses_an_option_it_does_not_read():
    """The vector env reads ``reset_mask``, so another key is refused, naming it: a misspelt
    ``reset_msk`` once reset every sub-environment instead of none."""
    v = vector()
    v.reset(seed=0, options={})  # an empty dict is no option
    v.step(np.zeros(3, dtype=np.int64))
    before = v._sim.position.copy()
    with pytest.raises(ValueError, match="'reset_msk'.*not a reset option.*reads 'reset_mask'"):
        v.reset(options={"reset_msk": np.zeros(3, dtype=bool)})
    np.testing.assert_array_equal(v._sim.position, before)  # nothing was reset
    single().reset(seed=0, options={"options": 1})  # the single env ignores keys, as Gymnasium's


# ------------------------------------------------------------------ call order
@pytest.mark.parametrize("make", [single, vector])
def test_gym_step__before_reset_is_refused(make):
    env = make()
    action = 0 if make is single else np.zeros(3, dtype=np.int64)
    with pytest.raises(ValueError, match="before reset"):
        env.step(action)


def test_gym_step__after_the_end_warns_and_changes_nothing():
    """As Gymnasium's own envs (CartPole): a warning, then a step that changes nothing."""
    g = SquareGrid(1, 3)
    sc = Scenario(g, RiskMap.from_kill_probability(g, np.zeros(3)), (0, 0), (0, 2))
    env = UAVThreatEnv(scenario=sc, observation="local")
    env.reset(seed=0)
    env.step(0)
    obs, r, term, trunc, info = env.step(0)
    assert term and r == 1.0
    with pytest.warns(UserWarning, match="reset"):
        again = env.step(0)
    assert again[1:4] == (0.0, True, False) and again[4]["reached"]
    np.testing.assert_array_equal(again[0]["observation"], obs["observation"])
    with pytest.raises(ValueError, match="action 9"):  # actions are still checked
        env.step(9)
    env.reset()
    assert not env.step(0)[2]


# ------------------------------------------------------------------ spec
def test_gym_spec__max_episode_steps_is_the_time_limit():
    e = gym.make("uavthreat/UAVThreat-Tiny-v0")
    assert e.spec.max_episode_steps == e.unwrapped.sim.max_cycles == 35
    assert gym.make("uavthreat/UAVThreat-Tiny-v0", max_cycles=12).spec.max_episode_steps == 12
    v = gym.make_vec("uavthreat/UAVThreat-Tiny-v0", num_envs=2, max_cycles=12)
    assert v.spec.max_episode_steps == 12
    again = gym.make_vec(v.spec)  # made again from its spec: the same time limit
    assert isinstance(again, UAVThreatVectorEnv) and again.sim.max_cycles == 12
    # the env truncates itself: no TimeLimit wrapper on top
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(e))


def test_gym_spec__vector_env_takes_gymnasiums_max_episode_steps():
    v = UAVThreatVectorEnv(2, scenario="tiny", max_episode_steps=5)
    assert v.sim.max_cycles == 5
    v.reset(seed=0)
    for _ in range(4):
        *_, trunc, _ = v.step(np.full(2, 4))  # west: off the grid, masked, stays
    assert not trunc.any()
    assert v.step(np.full(2, 4))[3].all()
    assert UAVThreatVectorEnv(2, scenario="tiny", max_cycles=5, max_episode_steps=5)
    with pytest.raises(ValueError, match="max_episode_steps=6"):
        UAVThreatVectorEnv(2, scenario="tiny", max_cycles=5, max_episode_steps=6)


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_gym_vector__autoreset_modes_still_reset_after_a_list_seed():
    v = vector(2, autoreset_mode=AutoresetMode.SAME_STEP)
    v.reset(seed=[5, 6])
    for _ in range(12):
        v.step(np.zeros(2, dtype=np.int64))
    assert (v.sim.t <= 9).all()


def test_gym_vector__ragged_reset_masks_and_actions_are_refused_naming_them():
    v = vector(2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": [[True, False], [True]]})
    with pytest.raises(ValueError, match="actions has a ragged sequence"):
        v.step([[0, 1], [2]])
