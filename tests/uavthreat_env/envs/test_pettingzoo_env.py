"""Tests of the PettingZoo environment (uavthreat_env.envs.pettingzoo_env), its observations, rendering and
registrations: PettingZoo's API tests, a multi-step determinism test, action errors."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import types
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test

import uavthreat_env
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.config import REWARD_TERMS
from uavthreat_env.envs.pettingzoo_env import UAVThreatParallelEnv, env, parallel_env
from uavthreat_env.envs.registration import PETTINGZOO_IDS
from uavthreat_env.observations import GRID_CHANNELS, observations
from uavthreat_env.sim import SimError


def small_scenario(n_uavs: int = 3, risky: float = 0.3) -> Scenario:
    """5 x 6 square-8 map; risk in the middle columns, a safe margin round the origin."""
    g = SquareGrid(5, 6)
    p = np.zeros((5, 6))
    p[1:4, 2:4] = risky
    return Scenario(
        g, RiskMap.from_kill_probability(g, p), (4, 0), (0, 5), n_uavs=n_uavs, time_limit=40
    )


def make(**kw) -> UAVThreatParallelEnv:
    kw.setdefault("scenario", small_scenario())
    return parallel_env(**kw)


def random_actions(env_, obs, rng):
    return {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env_.agents}


# ------------------------------------------------------------------------------ PettingZoo tests


@pytest.mark.parametrize("observation", ["grid", "local", "egocentric"])
def test_env__parallel_api_test(observation):
    parallel_api_test(make(observation=observation), num_cycles=100)


def test_env__aec_api_test():
    with warnings.catch_warnings():
        warnings.simplefilter(
            "ignore"
        )  # "Observation is not a NumPy array": it is the action-mask dict
        api_test(env(scenario=small_scenario()), num_cycles=100)


def test_env__render_test():
    render_test(functools.partial(env, scenario=small_scenario()))


def test_env__max_cycles_test():
    sc = small_scenario(risky=0.0)
    mod = types.SimpleNamespace(
        parallel_env=functools.partial(parallel_env, scenario=sc),
        env=functools.partial(env, scenario=sc),
    )
    max_cycles_test(mod)


def test_env__multi_step_determinism_same_seed_same_episode():
    """PettingZoo's parallel_seed_test compares one step only: compare whole episodes."""

    def episode(seed):
        e = make()
        obs, infos = e.reset(seed=seed)
        rng = np.random.default_rng(0)
        trace = [(obs, infos)]
        while e.agents:
            obs, rew, term, trunc, infos = e.step(random_actions(e, obs, rng))
            trace.append((obs, rew, term, trunc, infos))
        return trace

    a, b = episode(5), episode(5)
    assert len(a) == len(b) and len(a) > 3
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            assert dx.keys() == dy.keys()
            for k in dx:
                vx, vy = dx[k], dy[k]
                if isinstance(vx, dict):
                    for kk in vx:
                        np.testing.assert_array_equal(vx[kk], vy[kk])
                else:
                    assert vx == vy
    # different seeds give different episodes (outcomes or exposures differ somewhere)
    outcomes = {
        tuple(
            (i["neutralised"], i["reached"], round(i["exposure"], 9))
            for i in episode(s)[-1][-1].values()
        )
        + (len(episode(s)),)
        for s in range(6)
    }
    assert len(outcomes) > 1


# ------------------------------------------------------------------------------ behaviour


def test_env__agents_leave_when_done_and_spaces_are_stable():
    e = make(scenario=small_scenario(risky=0.0), max_cycles=60)
    obs, infos = e.reset(seed=0)
    assert e.agents == ["uav_0", "uav_1", "uav_2"]
    space = e.observation_space("uav_0")
    assert space is e.observation_space("uav_0") and e.action_space("uav_1") is e.action_space(
        "uav_1"
    )
    assert set(infos["uav_0"]) >= {"active", "reached", "neutralised", "detected", "exposure"}
    assert "action_mask" not in infos["uav_0"]  # the mask is in the observation only
    # fly uav_0 straight north-east to the target; the others wait (west off the grid = masked)
    ne = 7  # direction 7 = (-1, +1): up a row, right a column
    for _ in range(4):
        obs, rew, term, trunc, infos = e.step({a: (ne if a == "uav_0" else 4) for a in e.agents})
        assert infos["uav_1"]["invalid_move"] is True
    obs, rew, term, trunc, infos = e.step({a: (0 if a == "uav_0" else 4) for a in e.agents})
    assert term["uav_0"] and infos["uav_0"]["reached"] and rew["uav_0"] == 1.0
    assert "uav_0" not in e.agents and e.agents == ["uav_1", "uav_2"]
    assert space.contains(obs["uav_1"])
    # an action for the finished uav_0 is ignored (as PettingZoo's conversions do)
    before = e.sim.position[0].copy()
    _, rew, *_ = e.step({"uav_0": 0, "uav_1": 6, "uav_2": 6})
    assert set(rew) == {"uav_1", "uav_2"} and e.sim.position[0, 0] == before[0]
    strict = make(scenario=small_scenario(risky=0.0), max_cycles=60, strict_actions=True)
    strict.reset(seed=0)
    for _ in range(4):
        strict.step({a: (ne if a == "uav_0" else 4) for a in strict.agents})
    strict.step({a: (0 if a == "uav_0" else 4) for a in strict.agents})
    with pytest.raises(SimError, match="uav_0 is not active"):
        strict.step({"uav_0": 0, "uav_1": 0, "uav_2": 0})


def test_env__observations_are_fresh_and_show_the_map():
    sc = small_scenario()
    e = make(scenario=sc)
    obs, _ = e.reset(seed=1)
    o = obs["uav_0"]["observation"]
    assert o.shape == (len(GRID_CHANNELS) + 1, 5, 6) and o.dtype == np.float32
    np.testing.assert_allclose(o[0].reshape(-1), sc.risk.p_kill.astype(np.float32))
    assert o[1, 4, 0] == 1.0 and o[1].sum() == 1.0  # own cell
    assert o[2, 4, 0] == 1.0  # teammates share the origin
    assert o[3, 0, 5] == 1.0 and o[3].sum() == 1.0  # target
    o_before = o.copy()
    obs2, *_ = e.step({a: 6 for a in e.agents})  # north
    assert obs2["uav_0"]["observation"] is not o and not np.shares_memory(
        obs2["uav_0"]["observation"], o
    )
    np.testing.assert_array_equal(o, o_before)  # the old observation was not overwritten
    assert e.state().shape == (2 + 3, 5, 6)


@pytest.mark.parametrize("observation", ["grid", "local"])
def test_env__every_step_reports_the_simulator_of_the_live_agents(observation):
    # the step keeps the live agents' ids between steps: check them as agents finish
    e = make(
        observation=observation,
        scenario=small_scenario(risky=0.6),
        reward_weights={"step_cost": 0.01},
    )
    rng = np.random.default_rng(3)
    for episode in range(6):
        obs, infos = e.reset(seed=episode)
        while e.agents:
            live = list(e.agents)
            obs, rew, term, trunc, infos = e.step(random_actions(e, obs, rng))
            assert set(obs) == set(infos) == set(rew) == set(live)
            s = e.sim
            for a in live:
                u = e.agent_name_mapping[a]
                expected, mask = observations(s, [0], [u], observation)
                np.testing.assert_array_equal(obs[a]["observation"], expected[0])
                np.testing.assert_array_equal(obs[a]["action_mask"], mask[0])
                i = infos[a]
                assert (i["active"], i["reached"], i["neutralised"]) == (
                    bool(s.active[0, u]), bool(s.arrived[0, u]), bool(s.neutralised[0, u])
                )  # fmt: skip
                assert i["exposure"] == s.exposure[0, u] and i["heading"] == s.heading[0, u]
                assert sum(i["reward_" + t] for t in REWARD_TERMS) == pytest.approx(rew[a])
                assert (term[a] or trunc[a]) == (a not in e.agents)


def test_env__local_observation_window_and_target_vector():
    sc = small_scenario()
    e = make(scenario=sc, observation="local", local_size=3)
    obs, _ = e.reset(seed=0)
    o = obs["uav_0"]["observation"]
    assert o.shape == (3 * 3 + 2 + 1,)  # + the agent identity
    win = o[:9].reshape(3, 3)
    # origin (4, 0) is the bottom-left corner: the row below and the column left are off the grid
    np.testing.assert_array_equal(win[2], 1.0)
    np.testing.assert_array_equal(win[:, 0], 1.0)
    assert win[1, 1] == pytest.approx(sc.risk.p_kill[sc.origin_cell])
    np.testing.assert_allclose(o[9:11], [(0 - 4) / 4, (5 - 0) / 5])


def test_env__action_mask_in_one_place():
    e = make()
    obs, infos = e.reset(seed=0)
    m = obs["uav_0"]["action_mask"]
    assert m.dtype == np.int8 and m.shape == (8,)
    assert "action_mask" not in infos["uav_0"]
    # at the bottom-left corner only east, north-east and north are on the grid
    assert np.flatnonzero(m).tolist() == [0, 6, 7]
    # action_mask="info": the observation is the plain Box, the mask is in the info
    b = make(action_mask="info")
    bobs, binfos = b.reset(seed=0)
    assert isinstance(bobs["uav_0"], np.ndarray) and b.observation_space("uav_0").contains(
        bobs["uav_0"]
    )
    np.testing.assert_array_equal(bobs["uav_0"], obs["uav_0"]["observation"])
    np.testing.assert_array_equal(binfos["uav_0"]["action_mask"], m)
    bobs, _, _, _, binfos = b.step({a: 6 for a in b.agents})  # north
    assert np.flatnonzero(binfos["uav_0"]["action_mask"]).tolist() == [0, 1, 2, 6, 7]


@pytest.mark.parametrize(
    "action, match",
    [
        (1.5, "type float"),
        ("0", "type str"),
        (8, "outside Discrete"),
        (-1, "outside Discrete"),
        (True, "type bool"),
    ],
)
def test_env__bad_actions_raise(action, match):
    e = make()
    e.reset(seed=0)
    acts = {a: 0 for a in e.agents}
    acts["uav_1"] = action
    with pytest.raises(SimError, match=match):
        e.step(acts)


def test_env__missing_unknown_and_non_dict_actions_raise():
    e = make()
    e.reset(seed=0)
    with pytest.raises(SimError, match="no entry"):
        e.step({"uav_0": 0})
    with pytest.raises(SimError, match="unknown agent"):
        e.step({"uav_0": 0, "uav_1": 0, "uav_2": 0, "uav_9": 0})
    with pytest.raises(SimError, match="not a dict"):
        e.step([0, 0, 0])
    assert e.step({a: np.int64(0) for a in e.agents})[0]  # numpy ints are fine


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"observation": "pixels"}, "observation='pixels'"),
        ({"local_size": 4}, "local_size=4"),
        ({"render_mode": "video"}, "render_mode='video'"),
    ],
)
def test_env__bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make(**kwargs)


def test_env__max_cycles_can_be_changed_between_episodes():
    e = make(max_cycles=50)
    e.max_cycles = 2
    obs, _ = e.reset(seed=0)
    e.step({a: 4 for a in e.agents})
    *_, trunc, _ = e.step({a: 4 for a in e.agents})
    assert all(trunc.values()) and e.agents == []
    e.max_cycles = 0
    with pytest.raises(SimError, match="max_cycles=0"):
        e.reset()


def test_env__team_reward_mode():
    sc = small_scenario(n_uavs=2, risky=0.0)
    e = make(scenario=sc, reward="team")
    e.reset(seed=0)
    for _ in range(4):
        e.step({"uav_0": 7, "uav_1": 4})
    _, rew, term, *_ = e.step({"uav_0": 0, "uav_1": 4})
    assert term["uav_0"] and rew == {"uav_0": 1.0, "uav_1": 1.0}


# ------------------------------------------------------------------------------ rendering


def test_env__render_modes():
    sc = small_scenario()
    e = make(scenario=sc, render_mode="rgb_array", show_truth=True)
    e.reset(seed=0)
    e.step({a: 7 for a in e.agents})
    frame = e.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] % 5 == 0 and frame.shape[0] // 5 == frame.shape[1] // 6  # square cells
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # map shades, UAVs, target
    text = make(scenario=sc, render_mode="ansi")
    text.reset(seed=0)
    s = text.render()
    lines = s.splitlines()
    assert len(lines) == 5 and "T" in lines[0] and lines[4].split()[0] in "ABC"
    human = make(scenario=sc, render_mode="human")
    human.reset(seed=0)
    assert human.render() is None
    human.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert make(scenario=sc).render() is None  # no render_mode: a warning, nothing drawn


def test_env__hex_grid_renders_in_offset_layout():
    from uavthreat_env import HexGrid

    g = HexGrid(4, 5)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.1), (0, 0), (3, 4), n_uavs=2)
    e = make(scenario=sc, render_mode="rgb_array")
    obs, _ = e.reset(seed=0)
    assert obs["uav_0"]["action_mask"].shape == (6,)
    frame = e.render()
    assert frame.shape[1] > frame.shape[0] * 5 // 4  # odd rows shifted: wider than 5 cells
    parallel_api_test(make(scenario=sc), num_cycles=30)


# ------------------------------------------------------------------------------ registration


@pytest.mark.parametrize("env_id", PETTINGZOO_IDS)
def test_env__registered_in_pettingzoo(env_id):
    par = pettingzoo.make("parallel", env_id, n_uavs=2)
    obs, _ = par.reset(seed=0)
    assert isinstance(par, UAVThreatParallelEnv) and set(obs) == {"uav_0", "uav_1"}
    aec = pettingzoo.make("aec", env_id, max_cycles=3)
    aec.reset(seed=0)
    assert aec.unwrapped.max_cycles == 3


def _fresh_python(code: str) -> str:
    """stdout of ``code`` in a new interpreter that imports this checkout."""
    root = Path(uavthreat_env.__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    return out.stdout.strip()


def test_env__the_gymnasium_envs_do_not_import_pettingzoo():
    code = (
        "import sys, gymnasium, uavthreat_env.envs.gym_env\n"
        "e = gymnasium.make('uavthreat/UAVThreat-Tiny-v0'); e.reset(seed=0)\n"
        "print('pettingzoo' in sys.modules)"
    )
    assert _fresh_python(code) == "False"


def test_env__pettingzoo_imported_after_the_package_has_the_ids():
    code = (
        "import uavthreat_env, pettingzoo\n"
        "e = pettingzoo.make('parallel', 'uavthreat/Tiny-v0', n_uavs=2)\n"
        "a = pettingzoo.make('aec', 'uavthreat/Paper-v0')\n"
        "print(sorted(e.reset(seed=0)[0]), type(a.unwrapped).__name__)"
    )
    assert _fresh_python(code) == "['uav_0', 'uav_1'] UAVThreatParallelEnv"


def test_env__a_probe_for_pettingzoo_before_its_import_keeps_the_ids():
    # a library that checks for an optional PettingZoo with find_spec once took the post-import
    # hook away, and pettingzoo.make then found no 'uavthreat' ids
    code = (
        "import importlib.util, sys, uavthreat_env\n"
        "assert importlib.util.find_spec('pettingzoo') is not None\n"
        "assert importlib.util.find_spec('pettingzoo') is not None\n"
        "assert 'pettingzoo' not in sys.modules\n"
        "import pettingzoo\n"
        "e = pettingzoo.make('parallel', 'uavthreat/Tiny-v0', n_uavs=2)\n"
        "hooks = [f for f in sys.meta_path if type(f).__module__.startswith('uavthreat_env')]\n"
        "print(sorted(e.reset(seed=0)[0]), len(hooks))"
    )
    assert _fresh_python(code) == "['uav_0', 'uav_1'] 0"


def test_env__package_level_factories():
    e = uavthreat_env.parallel_env(scenario=small_scenario())
    assert isinstance(e, UAVThreatParallelEnv)
    assert uavthreat_env.env(scenario=small_scenario()).unwrapped.__class__ is UAVThreatParallelEnv


@pytest.mark.parametrize("kind", ["grid", "local", "egocentric"])
def test_env__agent_identity_differs_between_teammates(kind):
    """The last channel (grid) / the last value (local) say which UAV observes: teammates in
    the same state (the shared origin) get different observations."""
    e = make(scenario=small_scenario(), observation=kind, local_size=3)
    obs, _ = e.reset(seed=0)
    o = {a: obs[a]["observation"] for a in e.agents}
    m = len(e.agents)
    assert m == 3
    for i, a in enumerate(e.agents):
        assert e.observation_space(a)["observation"].contains(o[a])
        if kind != "local":  # an image: the identity is its last channel
            np.testing.assert_array_equal(o[a][-1], np.float32((i + 1) / m))
            np.testing.assert_array_equal(o[a][:-1], o[e.agents[0]][:-1])  # the rest is shared
        else:
            assert o[a][-1] == np.float32((i + 1) / m)
            np.testing.assert_array_equal(o[a][:-1], o[e.agents[0]][:-1])
    assert not np.array_equal(o["uav_0"], o["uav_1"])
    assert not np.array_equal(o["uav_1"], o["uav_2"])
