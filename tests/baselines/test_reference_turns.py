"""The reference policy under turn-limited kinematics: it plans with the
heading-aware planner from each UAV's heading and flies relative actions."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.reference import ReferencePolicy
from planners.heading import heading_sequence, turn_steps_table
from uavthreat_env import HexGrid, RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import UAVThreatEnv
from uavthreat_env.envs.pettingzoo_env import parallel_env


def scenario(grid, n_uavs=2) -> Scenario:
    p = np.zeros(grid.n_cells)
    r, c = np.divmod(np.arange(grid.n_cells), grid.cols)
    p[(r >= 2) & (r <= 4) & (c >= 2) & (c <= 4)] = 0.4  # a risky block in the middle
    return Scenario(
        grid, RiskMap.from_kill_probability(grid, p), (0, 0), (6, 6), n_uavs=n_uavs, time_limit=60
    )


@pytest.mark.parametrize("grid", [SquareGrid(7, 7), HexGrid(7, 7), SquareGrid(7, 7, 4)])
def test_reference_turns__flies_heading_plans_with_relative_actions(grid):
    env = parallel_env(scenario=scenario(grid), kinematics="turn-limited")
    policy = ReferencePolicy(penalty=1.0, c=0.1)
    obs, infos = env.reset(seed=3)
    h0 = infos["uav_0"]["heading"]
    done = {}
    while env.agents:
        actions, _ = policy.predict(obs)
        assert all(a in (0, 1, 2) for a in actions.values())
        obs, _, term, trunc, infos = env.step(actions)
        for a, info in infos.items():
            assert not info["invalid_move"] and not info["crashed"]
            if term[a] or trunc[a]:
                done[a] = info
    assert set(done) == {"uav_0", "uav_1"}
    for path in policy.initial_paths.values():
        # every turn of the plan, the first one from the initial heading included, is <= 1 step
        h = np.concatenate([[h0], heading_sequence(grid, path)])
        assert (turn_steps_table(grid)[h[:-1], h[1:]] <= 1).all()
        assert path[-1] == grid.index(6, 6)
    # sequential penalty: the second UAV avoids the first one's cells where it can
    p0, p1 = policy.initial_paths["uav_0"], policy.initial_paths["uav_1"]
    assert not np.array_equal(p0, p1)


def test_reference_turns__gymnasium_single_uav_arrives_on_a_safe_map():
    g = SquareGrid(6, 6)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), (3, 4), (3, 0), time_limit=40)
    # flying east, away from the target, one cell from the east edge
    env = UAVThreatEnv(scenario=sc, kinematics="turn-limited", initial_heading=0)
    policy = ReferencePolicy(c=0.1)
    obs, info = env.reset(seed=0)
    term = trunc = False
    while not (term or trunc):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
    assert info["reached"] and not info["crashed"]
    # it had to turn around within the limit: more than the 4 moves of the direct route
    assert len(policy.flown["uav_0"]) > 5
