"""Tests of turn-limited kinematics: relative actions in the one step kernel,
the heading state and observation, masks, the loss of a UAV that cannot keep flying, the
environments' spaces, and calibration of a heading-feasible plan flown in the simulator."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test

from planners import plan_heading
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.observations import GRID_CHANNELS, observations
from uavthreat_env.sim import (
    BatchSim,
    SimError,
    heading_toward,
    paths_to_actions,
    relative_actions,
)

GRIDS = {
    "square-8": lambda r, c: SquareGrid(r, c),
    "square-4": lambda r, c: SquareGrid(r, c, connectivity=4),
    "hex": lambda r, c: HexGrid(r, c),
}


def open_scenario(grid, origin, target, p=0.0, **kw) -> Scenario:
    return Scenario(grid, RiskMap.from_kill_probability(grid, p), origin, target, **kw)


def tl_sim(sc, n_envs=1, **kw) -> BatchSim:
    kw.setdefault("seed", 0)
    return BatchSim(sc, n_envs, kinematics="turn-limited", **kw)


# ------------------------------------------------------------------------ dynamics
@pytest.mark.parametrize("kind", list(GRIDS))
def test_kinematics__actions_turn_by_one_direction_step(kind):
    grid = GRIDS[kind](7, 7)
    d = grid.max_degree
    sc = open_scenario(grid, (3, 3), (0, 0))
    for h in range(d):
        sim = tl_sim(sc, 3, initial_heading=h)
        assert sim.n_actions == 3 and (sim.heading == h).all()
        res = sim.step(np.array([[0], [1], [2]]))  # left, straight, right
        expected = np.array([(h + 1) % d, h, (h - 1) % d])
        np.testing.assert_array_equal(sim.heading[:, 0], expected)
        np.testing.assert_array_equal(sim.position[:, 0], grid.neighbors[sc.origin_cell, expected])
        assert not res.invalid_move.any() and not res.crashed.any()


def test_kinematics__initial_heading_toward_target():
    g = SquareGrid(5, 5)
    assert heading_toward(g, g.index(0, 0), g.index(4, 4)) == 1  # north-east
    assert heading_toward(g, g.index(2, 2), g.index(2, 0)) == 4  # west
    assert heading_toward(g, g.index(0, 0), g.index(4, 1)) == 2  # nearer north than north-east
    h = HexGrid(5, 5)
    assert heading_toward(h, h.index(0, 0), h.index(0, 4)) == 0
    sim = tl_sim(open_scenario(g, (4, 4), (0, 0)))
    assert int(sim.heading[0, 0]) == 5  # south-west, toward the target
    sim.step(np.array([[0]]))
    sim.reset()
    assert int(sim.heading[0, 0]) == 5  # reset restores it


def test_kinematics__no_hovering_every_step_moves_to_the_heading_neighbour():
    g = SquareGrid(6, 6)
    sim = tl_sim(open_scenario(g, (0, 0), (5, 5)), 1, max_cycles=200)
    rng = np.random.default_rng(3)
    for _ in range(60):
        if not sim.active[0, 0]:
            break
        legal = np.flatnonzero(sim.action_mask()[0, 0])
        assert legal.size > 0  # an active UAV always has a legal action on a static map
        before, h = int(sim.position[0, 0]), int(sim.heading[0, 0])
        a = int(rng.choice(legal))
        sim.step(np.array([[a]]))
        k = (h + 1 - a) % 8
        assert int(sim.heading[0, 0]) == k
        if not sim.crashed[0, 0]:
            assert int(sim.position[0, 0]) == g.neighbors[before, k] != before


def test_kinematics__masked_move_taken_loses_the_uav():
    g = SquareGrid(3, 5)
    p = np.zeros(g.n_cells)
    p[g.index(1, 2)] = 1.0  # impassable straight ahead
    sc = open_scenario(g, (1, 1), (1, 4), p)
    sim = tl_sim(sc, initial_heading=0)
    np.testing.assert_array_equal(sim.action_mask()[0, 0], [True, False, True])
    exposure = float(sim.exposure[0, 0])
    res = sim.step(np.array([[1]]))  # straight into the P(S) = 1 cell anyway
    assert res.crashed[0, 0] and res.terminated[0, 0] and res.invalid_move[0, 0]
    assert not res.neutralised[0, 0] and not res.arrived[0, 0]
    assert sim.crashed[0, 0] and not sim.active[0, 0] and sim.done[0]
    assert int(sim.position[0, 0]) == sc.origin_cell and float(sim.exposure[0, 0]) == exposure
    # the free model lets the same masked move stay in the cell instead
    free = BatchSim(sc, 1, seed=0)
    r = free.step(np.array([[0]]))
    assert r.invalid_move[0, 0] and free.active[0, 0] and not r.crashed.any()


def test_kinematics__entering_a_dead_end_loses_the_uav_on_that_step():
    g = SquareGrid(5, 5)
    sim = tl_sim(open_scenario(g, (2, 2), (0, 0)), initial_heading=0)  # flying east
    r1 = sim.step(np.array([[1]]))  # to (2, 3): east edge still one cell away
    assert sim.active[0, 0] and not r1.crashed.any()
    r2 = sim.step(np.array([[1]]))  # to (2, 4), heading east: NE, E, SE all leave the grid
    assert r2.crashed[0, 0] and r2.terminated[0, 0] and not sim.active[0, 0]
    assert int(sim.position[0, 0]) == g.index(2, 4)


def test_kinematics__dead_end_origin_is_lost_at_reset_and_reported_by_step_one():
    g = SquareGrid(4, 4)
    sim = tl_sim(open_scenario(g, (1, 3), (0, 0)), initial_heading=0)  # east, at the east edge
    assert not sim.active[0, 0] and sim.crashed[0, 0]
    res = sim.step(np.array([[1]]))
    assert res.terminated[0, 0] and res.crashed[0, 0] and not res.neutralised[0, 0]
    assert sim.done[0]


def test_kinematics__free_mode_keeps_its_action_space_and_tracks_the_last_move():
    g = SquareGrid(3, 5)
    sim = BatchSim(open_scenario(g, (1, 0), (1, 4)), 1, seed=0)
    assert sim.kinematics == "free" and sim.n_actions == 8
    assert sim.action_mask().shape == (1, 1, 8)
    sim.step(np.array([[1]]))  # north-east
    assert int(sim.heading[0, 0]) == 1


# ------------------------------------------------------------------------ plans flown
@pytest.mark.parametrize("kind", list(GRIDS))
def test_kinematics__relative_actions_fly_the_walk(kind):
    grid = GRIDS[kind](6, 7)
    rng = np.random.default_rng(1)
    p = np.where(rng.random(grid.n_cells) < 0.3, 0.4, 0.0)
    sc = open_scenario(grid, (5, 0), (0, 6), p)
    sim = tl_sim(sc)
    h0 = int(sim.heading[0, 0])
    plan = plan_heading(sc.risk, sc.origin, sc.target, c=0.1, max_turn=1, initial_heading=h0)
    acts = relative_actions(grid, plan.path.cells, h0)
    assert set(acts.tolist()) <= {0, 1, 2}
    np.testing.assert_array_equal(
        paths_to_actions(grid, [plan.path.cells], kinematics="turn-limited")[:, 0], acts
    )
    visited = [int(sim.position[0, 0])]
    for a in acts:
        if not sim.active[0, 0]:
            break
        sim.step(np.array([[a]]))
        visited.append(int(sim.position[0, 0]))
    if sim.arrived[0, 0]:
        np.testing.assert_array_equal(visited, plan.path.cells)
    assert not sim.crashed.any()


@pytest.mark.parametrize("model", ["independent", "latent"])
def test_kinematics__heading_plan_arrives_at_its_eq3_survival(model):
    g = SquareGrid(6, 6)
    p = np.zeros(g.n_cells)
    p[[g.index(2, 2), g.index(3, 3), g.index(2, 3), g.index(4, 1)]] = [0.3, 0.2, 0.25, 0.1]
    risk = RiskMap.from_kill_probability(g, p, model)
    sc = Scenario(g, risk, (5, 0), (0, 5))
    N = 20000
    sim = tl_sim(sc, N, seed=5)
    h0 = int(sim.heading[0, 0])
    # c = 0.5 makes the direct route through the risky cells preferable to a detour
    plan = plan_heading(risk, sc.origin, sc.target, c=0.5, max_turn=1, initial_heading=h0)
    assert plan.path.survival < 0.99  # the test must exercise risk
    sim.run(paths_to_actions(g, [plan.path.cells], kinematics="turn-limited"))
    q = plan.path.survival
    sigma = np.sqrt(q * (1 - q) / N)
    assert abs(sim.arrived.mean() - q) < 4 * sigma
    assert not sim.crashed.any()


# ------------------------------------------------------------------------ observations
@pytest.mark.parametrize("kind", ["grid", "local"])
def test_kinematics__observation_one_hot_encodes_the_heading(kind):
    g = HexGrid(5, 6)
    sc = open_scenario(g, (2, 2), (4, 5))
    sim = tl_sim(sc, 2)
    sim.step(np.array([[0], [2]]))
    obs, mask = observations(sim, np.array([0, 1]), np.array([0, 0]), kind, 3)
    np.testing.assert_array_equal(mask.astype(bool), sim.action_mask()[:, 0])
    for b in range(2):
        h = int(sim.heading[b, 0])
        if kind == "grid":
            assert obs.shape == (2, len(GRID_CHANNELS) + 6 + 1, 5, 6)  # + agent identity
            planes = obs[b, len(GRID_CHANNELS) : -1]
            assert (planes[h] == 1).all() and planes.sum() == g.n_cells
        else:
            assert obs.shape == (2, 9 + 2 + 6 + 1)  # + agent identity
            np.testing.assert_array_equal(obs[b, 11:17], np.eye(6)[h])
    free_obs, _ = observations(BatchSim(sc, 1, seed=0), np.array([0]), np.array([0]), kind, 3)
    assert free_obs.shape[1:] == ((len(GRID_CHANNELS) + 1, 5, 6) if kind == "grid" else (12,))


def small_tl_scenario(n_uavs: int = 2) -> Scenario:
    g = SquareGrid(6, 6)
    p = np.zeros((6, 6))
    p[2:4, 2:4] = 0.3
    return Scenario(
        g, RiskMap.from_kill_probability(g, p), (5, 0), (0, 5), n_uavs=n_uavs, time_limit=30
    )


def test_kinematics__parallel_env_api_and_spaces():
    env = parallel_env(scenario=small_tl_scenario(), kinematics="turn-limited")
    assert env.action_space("uav_0").n == 3
    assert env.observation_space("uav_0")["observation"].shape == (4 + 8 + 1, 6, 6)  # + identity
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(env, num_cycles=60)
    obs, infos = env.reset(seed=1)
    assert infos["uav_0"]["heading"] == 7 and infos["uav_0"]["crashed"] is False
    assert obs["uav_0"]["action_mask"].shape == (3,)
    with pytest.raises(SimError, match=r"Discrete\(3\)"):
        env.step({"uav_0": 3, "uav_1": 1})


def test_kinematics__gymnasium_envs():
    env = UAVThreatEnv(scenario=small_tl_scenario(1), kinematics="turn-limited")
    assert env.action_space.n == 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    vec = UAVThreatVectorEnv(4, scenario=small_tl_scenario(1), kinematics="turn-limited")
    obs, info = vec.reset(seed=0)
    assert vec.single_action_space.n == 3 and obs["action_mask"].shape == (4, 3)
    obs, *_, info = vec.step(np.ones(4, dtype=np.int64))
    np.testing.assert_array_equal(info["heading"], vec.sim.heading[:, 0])
    with pytest.raises(SimError, match=r"Discrete\(3\)"):
        vec.step(np.full(4, 5))


# ------------------------------------------------------------------------ property
@settings(max_examples=examples(25), deadline=None)
@given(
    kind=st.sampled_from(list(GRIDS)),
    rows=st.integers(3, 6),
    cols=st.integers(3, 6),
    seed=st.integers(0, 2**16),
)
def test_kinematics__random_flights_keep_the_turn_limit(kind, rows, cols, seed):
    grid = GRIDS[kind](rows, cols)
    rng = np.random.default_rng(seed)
    p = np.where(rng.random(grid.n_cells) < 0.25, 1.0, rng.random(grid.n_cells) * 0.2)
    p[0] = p[-1] = 0.0
    sc = open_scenario(grid, 0, grid.n_cells - 1, p, n_uavs=2)
    sim = tl_sim(sc, 3, seed=seed, max_cycles=40)
    d = grid.max_degree
    while not sim.done.all():
        mask = sim.action_mask()
        h, pos, act = sim.heading.copy(), sim.position.copy(), sim.active.copy()
        assert mask[act].any(axis=-1).all()  # static map: every flying UAV can keep flying
        a = rng.integers(0, 3, size=(3, 2))
        res = sim.step(a)
        turned = (sim.heading - h) % d
        legal = np.take_along_axis(mask, a[..., None], axis=-1)[..., 0]
        # legal moves turn by a, reach the heading neighbour and never hover
        ok = act & legal
        assert (turned[ok] == (1 - a[ok]) % d).all()
        assert (sim.position[ok] == grid.neighbors[pos[ok], sim.heading[ok]]).all()
        # masked moves lose the UAV; nothing else is flagged invalid
        np.testing.assert_array_equal(res.invalid_move, act & ~legal)
        assert res.crashed[act & ~legal].all()


# ------------------------------------------------------------------------ errors
def test_kinematics__errors():
    g = SquareGrid(4, 4)
    sc = open_scenario(g, (0, 0), (3, 3))
    with pytest.raises(SimError, match="kinematics='bogus'"):
        BatchSim(sc, 1, kinematics="bogus")
    with pytest.raises(SimError, match="initial_heading=8"):
        BatchSim(sc, 1, kinematics="turn-limited", initial_heading=8)
    with pytest.raises(ValueError, match="kinematics="):
        parallel_env(scenario=sc, kinematics="wheeled")
    sim = tl_sim(sc)
    with pytest.raises(SimError, match=r"relative action.*\[0, 3\)"):
        sim.step(np.array([[3]]))
    with pytest.raises(SimError, match=r"relative actions"):
        sim.run(np.full((2, 1), 4))
    east = tl_sim(open_scenario(g, (1, 1), (3, 3)), initial_heading=0)
    with pytest.raises(SimError, match="more than one direction step"):
        east.step_to(np.array([[g.index(2, 0)]]))  # north-west: a 135° turn
    with pytest.raises(SimError, match="more than one direction step"):
        relative_actions(g, [0, 1, 5], initial_heading=2)  # north, then east: 90°
    with pytest.raises(SimError, match="not adjacent"):
        relative_actions(g, [0, 2], initial_heading=0)
    with pytest.raises(SimError, match="initial_heading=None"):
        relative_actions(g, [0, 1], initial_heading=None)
    # step_to follows the heading: the cell ahead works
    sim.step_to(np.array([[g.index(1, 1)]]))
    assert int(sim.position[0, 0]) == g.index(1, 1)
