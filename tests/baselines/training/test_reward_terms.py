"""The reward terms of the core, identical through every adapter (ParallelEnv, Gymnasium env,
Gymnasium vector env, SB3 UAVVecEnv) for one SimConfig."""

from __future__ import annotations

import numpy as np
import pytest

import uavthreat_env
from baselines.training.vec_env import UAVVecEnv
from uavthreat_env import RiskMap, Scenario, SimConfig, SquareGrid
from uavthreat_env.config import REWARD_TERMS
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv

# a 3 x 6 map with a little risk on the way (P(S) = 1e-4: exposure > 0, a kill is improbable
# and the runs are seeded), flown east from (1, 0) to (1, 5) after one detour north-east
GRID = SquareGrid(3, 6)
P = np.full(GRID.n_cells, 1e-4)
P[GRID.index(1, 0)] = 0.0
SCENARIO = Scenario(GRID, RiskMap.from_kill_probability(GRID, P, "latent"), (1, 0), (1, 5))
ACTIONS = [1, 7, 0, 0, 0]  # NE, SE, then east into the target
CONFIG = SimConfig(
    observation="local",
    local_size=3,
    reward_weights={"arrival": 1.0, "step_cost": 0.05, "progress": 0.5, "exposure": 2.0},
    progress_potential="risk",  # registered by baselines.training.vec_env (imported above)
    gamma=0.9,
    max_cycles=20,
)


def terms_of(info):
    """The reward terms of an env's info: its ``reward_<term>`` entries."""
    return {t: info["reward_" + t] for t in REWARD_TERMS}


def _parallel():
    env = uavthreat_env.parallel_env(scenario=SCENARIO, config=CONFIG)
    env.reset(seed=0)
    out = []
    for a in ACTIONS:
        _, rew, term, trunc, info = env.step({"uav_0": a})
        out.append((rew["uav_0"], terms_of(info["uav_0"])))
        if term["uav_0"] or trunc["uav_0"]:
            break
    return out


def _gym():
    env = UAVThreatEnv(scenario=SCENARIO, config=CONFIG)
    env.reset(seed=0)
    out = []
    for a in ACTIONS:
        _, rew, term, trunc, info = env.step(a)
        out.append((rew, terms_of(info)))
        if term or trunc:
            break
    return out


def _vector():
    env = UAVThreatVectorEnv(1, scenario=SCENARIO, config=CONFIG)
    env.reset(seed=0)
    out = []
    for a in ACTIONS:
        _, rew, term, trunc, info = env.step(np.array([a]))
        out.append((float(rew[0]), {t: float(v[0]) for t, v in terms_of(info).items()}))
        if term[0] or trunc[0]:
            break
    return out


def _sb3():
    env = UAVVecEnv(SCENARIO, n_episodes=1, config=CONFIG, seed=0)
    env.reset()
    out = []
    for a in ACTIONS:
        _, rew, done, info = env.step(np.array([a]))
        out.append((float(rew[0]), info[0]["reward_terms"]))
        if done[0]:
            break
    return out


def test_reward_terms__same_config_same_rewards_in_every_adapter():
    runs = {"parallel": _parallel(), "gym": _gym(), "vector": _vector(), "sb3": _sb3()}
    ref = runs["parallel"]
    assert len(ref) == len(ACTIONS)  # the UAV flew the whole way and arrived
    assert ref[-1][1]["arrival"] == 1.0
    for name, run in runs.items():
        assert len(run) == len(ref), name
        for (r, terms), (r0, terms0) in zip(run, ref, strict=True):
            assert set(terms) == set(REWARD_TERMS), name
            # UAVVecEnv returns float32 rewards (SB3's dtype)
            assert r == pytest.approx(r0, rel=1e-6, abs=1e-7), name
            assert terms == pytest.approx(terms0, rel=1e-12), name
            assert sum(terms.values()) == pytest.approx(r, rel=1e-6, abs=1e-7), name
    # every term contributed
    for t in REWARD_TERMS:
        assert any(terms[t] != 0.0 for _, terms in ref), t


def test_reward_terms__default_configs_keep_the_mission_reward():
    env = uavthreat_env.parallel_env(scenario=SCENARIO)
    env.reset(seed=0)
    _, rew, *_, info = env.step({"uav_0": 0})
    assert terms_of(info["uav_0"]) == {t: 0.0 for t in REWARD_TERMS}
    assert rew["uav_0"] == 0.0
