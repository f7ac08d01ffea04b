"""SimConfig: validation, JSON, keyword overrides, and the reward terms of the core."""

from __future__ import annotations

import json

import numpy as np
import pytest

import uavthreat_env
from uavthreat_env import RiskMap, Scenario, SimConfig, SquareGrid
from uavthreat_env.config import (
    DEFAULT_REWARD_WEIGHTS,
    REWARD_TERMS,
    UnknownOptionError,
    option_names,
)
from uavthreat_env.rewards import hop_distance, progress_potential
from uavthreat_env.sim import BatchSim, SimError


def corridor(p_kill, n_uavs=1) -> Scenario:
    g = SquareGrid(1, len(p_kill))
    risk = RiskMap.from_kill_probability(g, p_kill, "latent")
    return Scenario(g, risk, (0, 0), (0, len(p_kill) - 1), n_uavs=n_uavs)


SHAPED = {"arrival": 2.0, "step_cost": 0.1, "progress": 0.5, "exposure": 1.0}


# ------------------------------------------------------------------------------ the config


def test_config__defaults_and_partial_weights():
    cfg = SimConfig()
    assert dict(cfg.reward_weights) == dict(DEFAULT_REWARD_WEIGHTS)
    part = SimConfig(reward_weights={"progress": 0.5})
    assert part.reward_weights == {**DEFAULT_REWARD_WEIGHTS, "progress": 0.5}
    assert part.reward_weights["progress"] == 0.5 and part.reward_weights["step_cost"] == 0.0
    assert part.shaped


def test_config__reward_weights_are_read_only_and_bounded():
    cfg = SimConfig(reward_weights={"arrival": 2.0})
    with pytest.raises(TypeError):
        cfg.reward_weights["arrival"] = float("nan")  # type: ignore[index]
    with pytest.raises(TypeError):
        cfg.reward_weights["speed"] = 1.0  # type: ignore[index]
    assert cfg.reward_weights["arrival"] == 2.0 and set(cfg.reward_weights) == set(REWARD_TERMS)
    with pytest.raises(SimError, match=r"reward_weights\['step_cost'\]=1e\+308.*1e\+06"):
        SimConfig(reward_weights={"step_cost": 1e308})
    assert SimConfig(reward_weights={"step_cost": 1e6}).reward_weights["step_cost"] == 1e6
    import pickle

    assert pickle.loads(pickle.dumps(cfg)) == cfg  # sweeps and Ray ship configs to workers


def test_config__json_round_trip():
    cfg = SimConfig(
        n_uavs=3,
        max_cycles=40,
        reward="at_least_k",
        k=2,
        reward_weights=SHAPED,
        progress_potential="risk",
        gamma=0.95,
        observation="local",
        local_size=5,
        kinematics="turn-limited",
        initial_heading=2,
        threat_speed=0.2,
        report_every=3,
        report_p_detect=0.8,
        report_p_false_alarm=0.05,
        draw_all_threats=True,
    )
    text = json.dumps(cfg.to_dict())
    back = SimConfig.from_dict(json.loads(text))
    assert back == cfg
    assert SimConfig.from_dict(SimConfig().to_dict()) == SimConfig()
    assert hash(back) == hash(cfg) and len({cfg, back, SimConfig()}) == 2


def test_config__build_keywords_override_the_config():
    base = SimConfig(reward="team", k=2, observation="local", reward_weights={"step_cost": 0.3})
    cfg = SimConfig.build(
        base, observation="grid", reward_weights={"progress": 0.5}, progress_potential="risk"
    )
    assert cfg.observation == "grid" and cfg.reward == "team" and cfg.k == 2
    assert cfg.reward_weights == {**DEFAULT_REWARD_WEIGHTS, "step_cost": 0.3, "progress": 0.5}
    assert cfg.progress_potential == "risk"
    assert SimConfig.build(base) is base
    zero = base.replace(reward_weights={"step_cost": 0.0})
    assert zero.reward_weights["step_cost"] == 0.0 and base.reward_weights["step_cost"] == 0.3
    # one name per setting: the fields, no flat aliases of the weights or the potential
    assert not {"step_cost", "exposure_cost", "progress_reward", "progress"} & option_names()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"reward_weights": {"speed": 1.0}}, "unknown terms"),
        ({"reward_weights": {"progress": -0.5}}, r"reward_weights\['progress'\]=-0.5"),
        ({"reward_weights": {"arrival": float("nan")}}, "arrival"),
        ({"reward_weights": [1.0]}, "reward_weights"),
        ({"gamma": 0.0}, "gamma=0.0"),
        ({"gamma": 1.5}, "gamma=1.5"),
        ({"progress_potential": "bfs"}, "progress_potential='bfs'"),
        ({"observation": "pixels"}, "observation='pixels'"),
        ({"local_size": 4}, "local_size=4"),
        ({"n_uavs": 0}, "n_uavs=0"),
        ({"max_cycles": 2.5}, "max_cycles=2.5"),
        ({"initial_heading": -1}, "initial_heading=-1"),
        ({"draw_all_threats": 1}, "draw_all_threats=1"),
        ({"report_every": 2, "report_p_detect": 0.1, "report_p_false_alarm": 0.2}, "must exceed"),
    ],
)
def test_config__bad_values_raise(kwargs, match):
    with pytest.raises(SimError, match=match):
        SimConfig(**kwargs)


def test_config__bad_option_names_raise():
    # Python's own wording, as a TypeError (TorchRL's GymEnv retries without frameskip on it)
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'speed'"):
        SimConfig.build(speed=3)
    with pytest.raises(UnknownOptionError, match="'progress'"):
        SimConfig.build(progress="hops")
    with pytest.raises(SimError, match="unexpected keyword argument 'step_cost'"):
        SimConfig.build(step_cost=0.1)
    with pytest.raises(SimError, match="not a SimConfig"):
        SimConfig.build({"reward": "team"})  # type: ignore[arg-type]
    with pytest.raises(SimError, match="format"):
        SimConfig.from_dict({"format": "something-else"})
    for version in (True, 2, "1", None):
        with pytest.raises(SimError, match="version"):
            SimConfig.from_dict({**SimConfig().to_dict(), "version": version})
    with pytest.raises(SimError, match="reward_weights=\\[1, 2\\] is not a mapping"):
        SimConfig.from_dict({"reward_weights": [1, 2]})


def test_config__batchsim_with_config_equals_keywords():
    sc = corridor([0.0, 0.3, 0.2, 0.0], n_uavs=2)
    cfg = SimConfig(reward="team", reward_weights={"step_cost": 0.25}, max_cycles=6)
    a = BatchSim(sc, 50, config=cfg, seed=4)
    b = BatchSim(sc, 50, reward="team", reward_weights={"step_cost": 0.25}, max_cycles=6, seed=4)
    assert a.config == b.config and a.max_cycles == 6 and a.n_uavs == 2
    east = np.zeros((50, 2), dtype=np.int64)
    for _ in range(4):
        ra, rb = a.step(east), b.step(east)
        np.testing.assert_array_equal(ra.reward, rb.reward)
        np.testing.assert_array_equal(ra.terminated, rb.terminated)
    # n_uavs (positional) and keywords override the config
    c = BatchSim(sc, 2, 1, config=cfg, max_cycles=9)
    assert c.n_uavs == 1 and c.max_cycles == 9 and c.reward_mode == "team"


def test_config__parallel_env_takes_a_config_and_keyword_overrides():
    sc = corridor([0.0, 0.0, 0.0])
    cfg = SimConfig(observation="local", local_size=3, max_cycles=5)
    env = uavthreat_env.parallel_env(scenario=sc, config=cfg)
    assert env.observation_kind == "local" and env.sim.max_cycles == 5
    env = uavthreat_env.parallel_env(scenario=sc, config=cfg, observation="grid", max_cycles=7)
    assert env.observation_kind == "grid" and env.sim.max_cycles == 7 and env.local_size == 3
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        uavthreat_env.parallel_env(scenario=sc, bogus=1)


# ------------------------------------------------------------------------------ reward terms


def test_rewards__terms_sum_to_the_reward_in_the_core():
    sc = corridor([0.0, 0.2, 0.1, 0.3, 0.0], n_uavs=2)
    sim = BatchSim(sc, 200, reward="team", reward_weights=SHAPED, seed=1, auto_reset=True)
    assert sim.reward_terms  # forced on by the shaping terms
    rng = np.random.default_rng(0)
    seen = np.zeros(len(REWARD_TERMS), dtype=bool)
    for _ in range(30):
        res = sim.step(rng.integers(0, sim.n_actions, size=(200, 2)))
        assert res.reward_terms.shape == (len(REWARD_TERMS), 200, 2)
        np.testing.assert_allclose(res.reward_terms.sum(axis=0), res.reward, atol=1e-12)
        seen |= (res.reward_terms != 0.0).any(axis=(1, 2))
    assert seen.all()  # every term was exercised


def test_rewards__term_values_follow_their_definitions():
    """One UAV flies east along a corridor: step cost, Eq. 6 exposure, hop progress, arrival."""
    p = [0.0, 0.1, 0.0]
    sc = corridor(p)
    sim = BatchSim(sc, 1, reward_weights=SHAPED, gamma=0.9, seed=0)
    # the hop potential: 0 in the origin, 0.5 in the target
    np.testing.assert_allclose(sim.potential, [0.0, 0.25, 0.5])
    np.testing.assert_array_equal(hop_distance(sc.grid.neighbors, 2), [2, 1, 0])
    east = np.zeros((1, 1), dtype=np.int64)
    res = sim.step(east)
    assert not res.neutralised[0, 0]  # seeded: this episode survives the risky cell
    terms = dict(zip(REWARD_TERMS, res.reward_terms[:, 0, 0], strict=True))
    assert terms["arrival"] == 0.0 and terms["step_cost"] == -0.1
    assert terms["exposure"] == pytest.approx(-1.0 * -np.log1p(-0.1))
    assert terms["progress"] == pytest.approx(0.9 * 0.25 - 0.0)
    res = sim.step(east)
    terms = dict(zip(REWARD_TERMS, res.reward_terms[:, 0, 0], strict=True))
    assert res.arrived[0, 0] and terms["arrival"] == 2.0
    assert terms["progress"] == pytest.approx(0.0 - 0.25)  # Phi = 0 once terminated
    assert terms["exposure"] == 0.0


def test_rewards__zero_weights_leave_the_mission_reward_and_run_refuses_shaping():
    sc = corridor([0.0, 0.4, 0.0], n_uavs=2)
    plain = BatchSim(sc, 100, seed=3, reward_weights={"step_cost": 0.5}, reward_terms=True)
    res = plain.step(np.zeros((100, 2), dtype=np.int64))
    assert not res.reward_terms[2:].any() and plain.potential is None
    np.testing.assert_array_equal(res.reward_terms[1], np.full((100, 2), -0.5))
    np.testing.assert_array_equal(res.reward_terms.sum(axis=0), res.reward)
    # without the terms, the same stream gives the same rewards
    bare = BatchSim(sc, 100, seed=3, reward_weights={"step_cost": 0.5})
    again = bare.step(np.zeros((100, 2), dtype=np.int64))
    assert again.reward_terms is None
    np.testing.assert_array_equal(again.reward, res.reward)
    with pytest.raises(SimError, match="run\\(\\)"):
        BatchSim(sc, 2, reward_weights={"exposure": 1.0}).run(np.zeros((2, 2), dtype=np.int64))


def test_rewards__unknown_progress_distance_raises():
    sc = corridor([0.0, 0.0])
    with pytest.raises(SimError, match="progress_potential"):
        progress_potential(sc, "nope", 1.0)
