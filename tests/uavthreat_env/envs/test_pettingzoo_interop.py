"""The PettingZoo adapters' options for RL libraries: ``finished_agents`` ("remove" / "pad"),
``action_mask`` ("obs" / "info"), ``strict_actions``, and the AEC env's action checks."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils.conversions import aec_to_parallel

from uavthreat_env.config import REWARD_TERMS
from uavthreat_env.envs.pettingzoo_env import UAVThreatParallelEnv, env, parallel_env
from uavthreat_env.sim import SimError

from .test_pettingzoo_env import small_scenario

MODES = [(f, m) for f in ("remove", "pad") for m in ("obs", "info")]


def mask_of(e, obs, info, agent):
    return obs[agent]["action_mask"] if e.action_mask == "obs" else info[agent]["action_mask"]


def random_episode(e: UAVThreatParallelEnv, seed: int, policy_seed: int = 0):
    """Every step of one episode with seeded random legal moves (one entry per live agent)."""
    rng = np.random.default_rng(policy_seed)
    obs, infos = e.reset(seed=seed)
    trace = [(obs, infos)]
    while e.agents:
        acts = {a: int(rng.choice(np.flatnonzero(mask_of(e, obs, infos, a)))) for a in e.agents}
        obs, rew, term, trunc, infos = e.step(acts)
        trace.append((obs, rew, term, trunc, infos))
    return trace


def assert_same(x, y):
    if isinstance(x, dict):
        assert x.keys() == y.keys()
        for k in x:
            assert_same(x[k], y[k])
    elif isinstance(x, np.ndarray):
        np.testing.assert_array_equal(x, y)
        assert x.dtype == y.dtype
    else:
        assert x == y


# ------------------------------------------------------------------ PettingZoo's tests, every mode
@pytest.mark.parametrize("finished, mask", MODES)
def test_env_interop__pettingzoo_api_and_seed_tests(finished, mask):
    sc = small_scenario()
    kw = {"scenario": sc, "finished_agents": finished, "action_mask": mask}
    parallel_api_test(parallel_env(**kw), num_cycles=100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Observation is not a NumPy array" (the Dict one)
        api_test(env(**kw), num_cycles=100)
        parallel_seed_test(functools.partial(parallel_env, **kw))
        seed_test(functools.partial(env, **kw))


@pytest.mark.parametrize("finished, mask", MODES)
def test_env_interop__multi_step_determinism(finished, mask):
    kw = {"scenario": small_scenario(), "finished_agents": finished, "action_mask": mask}
    a = random_episode(parallel_env(**kw), seed=3)
    b = random_episode(parallel_env(**kw), seed=3)
    assert len(a) == len(b) > 3
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            assert_same(dx, dy)
    other = random_episode(parallel_env(**kw), seed=4)
    assert len(other) != len(a) or any(
        not np.array_equal(
            o[0][ag] if mask == "info" else o[0][ag]["observation"],
            p[0][ag] if mask == "info" else p[0][ag]["observation"],
        )
        for o, p in zip(other, a, strict=False)
        for ag in o[0]
        if ag in p[0]
    )


def test_env_interop__pad_and_remove_fly_the_same_episode():
    """Padding changes what finished agents report, never the flight of the others."""
    sc = small_scenario()
    rem = random_episode(parallel_env(scenario=sc), seed=7)
    # replay the actions of the "remove" episode (same policy rng) in "pad" mode
    acts_log = []
    e = parallel_env(scenario=sc)
    obs, _ = e.reset(seed=7)
    rng = np.random.default_rng(0)
    while e.agents:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in e.agents}
        acts_log.append(acts)
        obs, *_ = e.step(acts)
    p = parallel_env(scenario=sc, finished_agents="pad")
    p.reset(seed=7)
    for t, acts in enumerate(acts_log):
        full = {a: acts.get(a, 0) for a in p.agents}
        pobs, prew, pterm, ptrunc, pinfo = p.step(full)
        robs, rrew, rterm, rtrunc, rinfo = rem[t + 1]
        for a in robs:
            if pinfo[a]["active"]:  # a UAV that finished now observes zeros when padded
                np.testing.assert_array_equal(pobs[a]["observation"], robs[a]["observation"])
            assert prew[a] == rrew[a] and pinfo[a]["reached"] == rinfo[a]["reached"]
            assert pinfo[a]["exposure"] == rinfo[a]["exposure"]
    assert p.agents == [] and len(rem) > 3


def test_env_interop__pad_holds_the_agent_set_and_raises_all_flags_at_the_end():
    sc = small_scenario(risky=0.0)
    e = parallel_env(scenario=sc, max_cycles=7, finished_agents="pad")
    obs, _ = e.reset(seed=0)
    ne = 7  # up a row, right a column: uav_0 reaches the target (0, 5) in 5 moves
    for _ in range(4):
        obs, rew, term, trunc, info = e.step({a: (ne if a == "uav_0" else 4) for a in e.agents})
        assert e.agents == ["uav_0", "uav_1", "uav_2"] and not any(term.values())
    obs, rew, term, trunc, info = e.step({a: (0 if a == "uav_0" else 4) for a in e.agents})
    # uav_0 arrived: its reward now, flags held back, zeros and one allowed action from now on
    assert rew["uav_0"] == 1.0 and info["uav_0"]["reached"] and not info["uav_0"]["active"]
    assert not any(term.values()) and not any(trunc.values()) and len(e.agents) == 3
    assert not obs["uav_0"]["observation"].any()
    assert obs["uav_0"]["action_mask"].tolist() == [1, 0, 0, 0, 0, 0, 0, 0]
    assert e.observation_space("uav_0").contains(obs["uav_0"])
    assert info["uav_1"]["active"] and obs["uav_1"]["observation"].any()
    before = int(e.sim.position[0, 0])
    obs, rew, term, trunc, info = e.step({a: 5 for a in e.agents})  # uav_0's action is ignored
    assert rew["uav_0"] == 0.0 and int(e.sim.position[0, 0]) == before
    assert not any(term.values()) and not any(trunc.values())
    obs, rew, term, trunc, info = e.step({a: 4 for a in e.agents})  # step 7: the time limit
    assert term == {"uav_0": True, "uav_1": False, "uav_2": False}
    assert trunc == {"uav_0": False, "uav_1": True, "uav_2": True}
    assert e.agents == []


def test_env_interop__pad_mode_through_aec_keeps_every_agent_until_the_end():
    e = env(scenario=small_scenario(risky=0.0), max_cycles=8, finished_agents="pad")
    e.reset(seed=0)
    seen = []
    for agent in e.agent_iter():
        _, _, term, trunc, _ = e.last()
        seen.append((agent, term or trunc))
        e.step(None if term or trunc else 0)  # every UAV flies east along the bottom row
    assert seen[-3:] == [("uav_0", True), ("uav_1", True), ("uav_2", True)]
    assert all(not done for _, done in seen[:-3]) and len(seen) == 8 * 3 + 3


def test_env_interop__pad_loss_at_the_origin_is_padded_from_the_first_step():
    from uavthreat_env import RiskMap, Scenario, SquareGrid

    g = SquareGrid(2, 3)
    p = np.zeros((2, 3))
    p[1, 0] = 1.0  # the origin kills every UAV at reset
    sc = Scenario(g, RiskMap.from_kill_probability(g, p), (1, 0), (0, 2), n_uavs=2)
    e = parallel_env(scenario=sc, finished_agents="pad")
    e.reset(seed=0)
    obs, rew, term, trunc, info = e.step({"uav_0": 0, "uav_1": 0})
    assert term == {"uav_0": True, "uav_1": True} and e.agents == []
    assert info["uav_0"]["neutralised"] and not obs["uav_0"]["observation"].any()


# ------------------------------------------------------------------ actions and errors
def test_env_interop__actions_for_every_possible_agent_are_accepted():
    """TorchRL (done_on_any=False) and AgileRL send an action for every agent every step."""
    e = parallel_env(scenario=small_scenario())
    e.reset(seed=1)
    steps = 0
    while e.agents:
        _, _, _, _, _ = e.step({a: 2 for a in e.possible_agents})
        steps += 1
    assert steps >= 1
    with pytest.raises(SimError, match="unknown agent 'uav_7'"):
        e.step({"uav_7": 0})


def test_env_interop__step_before_reset_raises_a_value_error():
    with pytest.raises(SimError, match="before reset"):
        parallel_env(scenario=small_scenario()).step({"uav_0": 0})
    with pytest.raises(SimError, match="before reset"):
        env(scenario=small_scenario()).step(0)


@pytest.mark.parametrize(
    "action, match",
    [
        (99, "action 99 for uav_0 is outside Discrete"),
        (None, "action None for uav_0, which is still flying"),
        (1.5, "type float"),
        ("1", "type str"),
    ],
)
def test_env_interop__aec_checks_the_action_at_its_own_step(action, match):
    e = env(scenario=small_scenario())
    e.reset(seed=0)
    assert e.agent_selection == "uav_0"
    with pytest.raises(SimError, match=match):
        e.step(action)  # the first agent's step, not the last one's, reports it
    assert e.agent_selection == "uav_0"  # nothing was stored: the same agent acts again
    e.step(0)
    assert e.agent_selection == "uav_1"


def finish_uav_0(e):
    """Fly uav_0 of the AEC env ``e`` into the target; stop at its dead step."""
    e.reset(seed=0)
    plan = iter([7, 7, 7, 7, 0])
    while True:
        agent = e.agent_selection
        _, _, term, trunc, _ = e.last()
        if term or trunc:
            break
        e.step(next(plan) if agent == "uav_0" else 4)
    assert e.agent_selection == "uav_0"


@pytest.mark.parametrize("action", [None, 0, 3, np.int64(0)])
def test_env_interop__aec_finished_agent_takes_none_or_an_ignored_action(action):
    """PettingZoo's AEC envs take None at the dead step; TorchRL's AEC wrapper sends an int:
    both are accepted (an action is ignored, as the ParallelEnv ignores them)."""
    e = env(scenario=small_scenario(risky=0.0), max_cycles=60)
    finish_uav_0(e)
    e.step(action)
    assert e.agent_selection == "uav_1" and "uav_0" not in e.agents


@pytest.mark.parametrize("action", [0, 9, "a"])
def test_env_interop__aec_strict_actions_refuses_an_action_for_a_finished_agent(action):
    e = env(scenario=small_scenario(risky=0.0), max_cycles=60, strict_actions=True)
    finish_uav_0(e)
    with pytest.raises(SimError, match="uav_0, which is finished: give None"):
        e.step(action)
    e.step(None)
    assert e.agent_selection == "uav_1"


def test_env_interop__aec_converts_back_to_the_parallel_env():
    e = env(scenario=small_scenario(), finished_agents="pad")
    assert isinstance(aec_to_parallel(e), UAVThreatParallelEnv)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"finished_agents": "drop"}, "finished_agents='drop'"),
        ({"action_mask": "both"}, "action_mask='both'"),
        ({"strict_actions": 1}, "strict_actions=1"),
    ],
)
def test_env_interop__bad_options_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        parallel_env(scenario=small_scenario(), **kwargs)


@pytest.mark.parametrize("mask", ["obs", "info"])
def test_env_interop__reward_terms_are_flat_numbers_in_info(mask):
    """Every info value is a number or an array (TorchRL's PettingZooWrapper makes a tensor of
    each): the reward terms are ``reward_<term>`` entries, by default, with no option."""
    e = parallel_env(
        scenario=small_scenario(), action_mask=mask, reward_weights={"step_cost": 0.25}
    )
    _, info = e.reset(seed=0)
    assert all(info["uav_0"]["reward_" + t] == 0.0 for t in REWARD_TERMS)
    _, rew, _, _, info = e.step({a: 6 for a in e.agents})
    for i in info.values():
        assert "reward_terms" not in i and i["reward_step_cost"] == -0.25
        assert not any(isinstance(v, dict) for v in i.values())
        assert all(np.asarray(v).dtype != object for v in i.values())
    assert sum(info["uav_0"]["reward_" + t] for t in REWARD_TERMS) == rew["uav_0"]


def test_env_interop__the_removed_nested_option_is_an_unknown_keyword():
    with pytest.raises(TypeError, match="unexpected keyword argument 'reward_terms_info'") as err:
        parallel_env(scenario=small_scenario(), reward_terms_info="dict")
    assert isinstance(err.value, ValueError)


def test_env_interop__registry_passes_the_options():
    import pettingzoo

    par = pettingzoo.make(
        "parallel", "uavthreat/Tiny-v0", finished_agents="pad", action_mask="info"
    )
    obs, info = par.reset(seed=0)
    assert par.finished_agents == "pad" and isinstance(obs["uav_0"], np.ndarray)
    assert "action_mask" in info["uav_0"]
    aec = pettingzoo.make("aec", "uavthreat/Tiny-v0", finished_agents="pad")
    aec.reset(seed=0)
    assert aec.unwrapped.finished_agents == "pad"


def _unseeded_episodes(e: UAVThreatParallelEnv, n: int) -> list:
    """Per episode, the rewards of ``n`` unseeded episodes flown by one seeded random policy."""
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        obs, infos = e.reset()
        rewards = []
        while e.agents:
            acts = {a: int(rng.choice(np.flatnonzero(mask_of(e, obs, infos, a)))) for a in e.agents}
            obs, rew, _, _, infos = e.step(acts)
            rewards.append(sorted(rew.items()))
        out.append(rewards)
    return out


@pytest.mark.parametrize("copy_by", ["pickle", "deepcopy"])
def test_env_interop__copies_made_before_the_first_reset_fly_their_own_episodes(copy_by):
    # the simulator was seeded at construction, so copies of a new env (as SuperSuit's vector
    # envs make them) replayed the same stream; the first unseeded reset now draws fresh
    # entropy, as Gymnasium's np_random does
    import copy
    import pickle

    original = parallel_env(scenario=small_scenario(risky=0.5))
    twins = [
        pickle.loads(pickle.dumps(original)) if copy_by == "pickle" else copy.deepcopy(original)
        for _ in range(2)
    ]
    first, second = (_unseeded_episodes(e, 8) for e in twins)
    assert first != second
    # a seed still fixes the episodes, of every copy
    a, b = random_episode(twins[0], 5), random_episode(twins[1], 5)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            assert_same(dx, dy)
