"""The reference replans on the shared belief when the UAVs' own sensor changes it
(``SimConfig.sensor_radius``), and so crosses a threat band where its readings found a gap."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import ReferencePolicy
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.scenario import Scenario

SENSOR = {"sensor_radius": 2, "sensor_p_detect": 0.99, "sensor_p_false_alarm": 0.01}


def band() -> Scenario:
    """9x7: a full-width band (row 4) of P(E) = 0.5 between the origin (8, 3) and the target
    (0, 3); under the latent model a UAV crossing a threat cell is lost."""
    g = SquareGrid(9, 7)
    pe = np.zeros((9, 7))
    pe[4] = 0.5
    return Scenario(g, RiskMap.from_kill_probability(g, pe), (8, 3), (0, 3))


def fly(env, policy, seed: int) -> tuple[bool, list[int]]:
    """(arrived, steps at which the env flagged a belief change) of one episode."""
    obs, infos = env.reset(seed=seed)
    last, flagged, t = dict(infos), [], 0
    while env.agents:
        actions, _ = policy.predict(obs)
        obs, _, _, _, infos = env.step(actions)
        last.update(infos)
        t += 1
        if any(i["report"] for i in infos.values()):
            flagged.append(t)
    return bool(last["uav_0"]["reached"]), flagged


@pytest.mark.parametrize("bound", [False, True])
def test_reference__replans_on_sensing_and_finds_the_gap(bound):
    results = {}
    for name, options in (("blind", {}), ("sensing", SENSOR)):
        env = parallel_env(scenario=band(), max_cycles=40, **options)
        policy = ReferencePolicy(env=env) if bound else ReferencePolicy()
        arrived, replans = [], 0
        for seed in range(150):
            ok, flagged = fly(env, policy, seed)
            arrived.append(ok)
            replans += len(policy.replans)
            if name == "sensing":  # a replan only after a step whose readings changed the map
                assert {r["step"] for r in policy.replans} <= set(flagged)
        results[name] = (float(np.mean(arrived)), replans)
        env.close()
    blind, sensing = results["blind"], results["sensing"]
    assert blind[1] == 0 and sensing[1] > 150  # the static map: no replans without the sensor
    assert abs(blind[0] - 0.5) < 4 * np.sqrt(0.25 / 150)  # it crosses one cell of P(E) = 1/2
    assert sensing[0] > 0.95  # all 7 band cells hold a threat in 1/128 of the episodes


@pytest.mark.parametrize("bound", [False, True])
def test_reference__a_certain_sensor_arrives_exactly_where_a_gap_exists(bound):
    # a band of 3 cells of P(E) = 1/2 across a 7x3 map: a certain sensor (reach 2) reads the
    # band before the UAV reaches it; with a gap the UAV flies through it, without one (1/8 of
    # the episodes) every route is cut (P(S) = 1) and the reference holds instead of failing
    g = SquareGrid(7, 3)
    pe = np.zeros((7, 3))
    pe[3] = 0.5
    sc = Scenario(g, RiskMap.from_kill_probability(g, pe), (6, 1), (0, 1))
    certain = {"sensor_radius": 2, "sensor_p_detect": 1.0, "sensor_p_false_alarm": 0.0}
    env = parallel_env(scenario=sc, max_cycles=20, **certain)
    policy = ReferencePolicy(env=env) if bound else ReferencePolicy()
    blocked = 0
    for seed in range(48):
        obs, infos = env.reset(seed=seed)
        gap = bool((env.sim.truth[0, g.index(3, 0) : g.index(3, 2) + 1] == 0).any())
        last = dict(infos)
        while env.agents:
            actions, _ = policy.predict(obs)
            obs, _, _, _, infos = env.step(actions)
            last.update(infos)
        assert last["uav_0"]["reached"] == gap, seed
        assert not last["uav_0"]["neutralised"]
        blocked += not gap
    assert blocked > 0
    env.close()
