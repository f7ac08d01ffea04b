"""Tests of baselines.networks.planner_vin: the planner-structured VIN, the standard VIN, the policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.imitation.expert import expert_table
from baselines.networks.planner_vin import (
    BIG,
    PlannerPolicy,
    PlannerVIN,
    StandardVIN,
    count_parameters,
    planner_policy_kwargs,
    vin_policy_kwargs,
)
from planners import cost_to_go, link_weights
from tests.baselines.vin_weights import eq7_cost
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenarios import random_areas, tiny
from uavthreat_env.sim import BatchSim


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small networks on a shared 2-core machine: threads cost more than they give."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _grid_obs(sim: BatchSim) -> torch.Tensor:
    eps = np.repeat(np.arange(sim.n_envs), sim.n_uavs)
    uavs = np.tile(np.arange(sim.n_uavs), sim.n_envs)
    obs, _ = observations(sim, eps, uavs, "grid")
    return torch.as_tensor(obs)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planner_vin__hand_set_weights_reproduce_bellman_ford(seed):
    sc = random_areas(9, 11, k=4, seed=seed)
    sim = BatchSim(sc, n_envs=2, seed=0)
    box = observation_box("grid", sc.grid)
    net = PlannerVIN(box, n_rounds=sc.grid.n_cells)
    c = 0.05
    eq7_cost(net, c)
    obs = _grid_obs(sim)
    with torch.no_grad():
        w = net.cost(obs)
        v = net.value(w, obs[:, 3])[0].double().numpy().reshape(-1)
    expect = cost_to_go(sc.grid, link_weights(sc.risk, c=c), sc.target_cell).distance
    np.testing.assert_allclose(v, expect, rtol=1e-4, atol=1e-4)
    # the read-out at the origin is the expert's Q row (same direction order)
    with torch.no_grad():
        q, v_own = net.q_values(obs)
    tab = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=c)
    qe = tab.q[sc.origin_cell]
    finite = np.isfinite(qe)
    np.testing.assert_allclose(q[0].numpy()[finite], qe[finite], rtol=1e-4, atol=1e-4)
    assert (q[0].numpy()[~finite] >= BIG).all()
    assert v_own[0].item() == pytest.approx(expect[sc.origin_cell], rel=1e-4)


def test_planner_vin__too_few_rounds_do_not_reach_the_origin():
    # K rounds propagate the value K moves: fewer than the path length leaves the origin "BIG"
    sc = tiny()
    sim = BatchSim(sc, n_envs=1, seed=0)
    net = PlannerVIN(observation_box("grid", sc.grid), n_rounds=3)
    eq7_cost(net, 0.05)
    with torch.no_grad():
        _, v_own = net.q_values(_grid_obs(sim))
    assert v_own.item() >= BIG


def test_planner_vin__soft_min_approaches_hard_min_and_impassable_cells():
    sc = random_areas(8, 8, k=3, seed=4, walls=True)
    sim = BatchSim(sc, n_envs=1, seed=0)
    box = observation_box("grid", sc.grid)
    hard = PlannerVIN(box, n_rounds=64)
    soft = PlannerVIN(box, n_rounds=64, soft_tau=1e-3)
    eq7_cost(hard, 0.1)
    eq7_cost(soft, 0.1)
    obs = _grid_obs(sim)
    with torch.no_grad():
        vh = hard.value(hard.cost(obs), obs[:, 3])[0].numpy().reshape(-1)
        vs = soft.value(soft.cost(obs), obs[:, 3])[0].numpy().reshape(-1)
    expect = cost_to_go(sc.grid, link_weights(sc.risk, c=0.1), sc.target_cell).distance
    ok = np.isfinite(expect)
    np.testing.assert_allclose(vh[ok], expect[ok], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(vs[ok], expect[ok], atol=0.05)
    assert (vh[~ok] >= BIG * 0.999).all()  # walls and cells cut off by them


def test_planner_vin__square4_matches_bellman_ford():
    sc = random_areas(7, 9, k=3, seed=2, grid="square4")
    sim = BatchSim(sc, n_envs=1, seed=0)
    net = PlannerVIN(observation_box("grid", sc.grid), n_rounds=63, connectivity=4)
    eq7_cost(net, 0.05)
    obs = _grid_obs(sim)
    with torch.no_grad():
        v = net.value(net.cost(obs), obs[:, 3])[0].numpy().reshape(-1)
    expect = cost_to_go(sc.grid, link_weights(sc.risk, c=0.05), sc.target_cell).distance
    np.testing.assert_allclose(v, expect, rtol=1e-4, atol=1e-4)
    assert net(obs).shape == (1, 5)


@pytest.mark.parametrize("cls", [PlannerVIN, StandardVIN])
def test_networks__shapes_gradients_and_size(cls):
    sc = random_areas(10, 10, k=3, seed=0)
    sim = BatchSim(sc, n_envs=3, n_uavs=2, seed=0)
    net = cls(observation_box("grid", sc.grid), n_rounds=20)
    obs = _grid_obs(sim)
    out = net(obs)
    assert out.shape == (6, net.features_dim)
    assert torch.isfinite(out).all()
    out.sum().backward()
    grads = [p.grad for p in net.parameters()]
    assert all(g is not None for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0
    assert count_parameters(net) < 10_000


def test_planner_policy__untrained_head_flies_the_lowest_q():
    sc = tiny()
    sim = BatchSim(sc, n_envs=1, seed=0)
    box = observation_box("grid", sc.grid)
    kw = planner_policy_kwargs(n_rounds=35)
    policy = PlannerPolicy(box, __import__("gymnasium").spaces.Discrete(8), lambda _: 1e-3, **kw)
    eq7_cost(policy.features_extractor, 0.05)
    obs = _grid_obs(sim)
    with torch.no_grad():
        logits = policy.get_distribution(obs).distribution.logits[0].numpy()
    tab = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=0.05)
    assert tab.optimal[sc.origin_cell, int(logits.argmax())]


def test_vin_policy_kwargs_build_a_policy():
    import gymnasium

    sc = tiny()
    box = observation_box("grid", sc.grid)
    from stable_baselines3.common.policies import ActorCriticPolicy

    pol = ActorCriticPolicy(
        box, gymnasium.spaces.Discrete(8), lambda _: 1e-3, **vin_policy_kwargs(10)
    )
    obs = torch.as_tensor(box.sample()[None])
    actions, values, logp = pol(obs)
    assert actions.shape == (1,) and values.shape == (1, 1)


def test_networks__refuse_non_grid_observations():
    import gymnasium

    with pytest.raises(ValueError, match="grid"):
        PlannerVIN(gymnasium.spaces.Box(0, 1, (51,), np.float32))
    with pytest.raises(ValueError, match="connectivity"):
        PlannerVIN(observation_box("grid", tiny().grid), connectivity=6)


@pytest.mark.parametrize("cls", [PlannerVIN, StandardVIN])
def test_networks__batches_of_several_maps_equal_one_map_at_a_time(cls):
    # value iteration runs once per distinct map: mixing maps and repeats changes nothing
    scs = [random_areas(8, 8, k=3, seed=s) for s in (0, 1)]
    box = observation_box("grid", scs[0].grid)
    torch.manual_seed(0)
    net = cls(box, n_rounds=16)
    parts = []
    for sc in scs:
        sim = BatchSim(sc, n_envs=3, seed=0)
        rng = np.random.default_rng(0)
        for _ in range(3):
            sim.step(rng.integers(0, 8, (3, 1)))
        parts.append(_grid_obs(sim))
    mixed = torch.cat([parts[0][:2], parts[1], parts[0][2:]])
    with torch.no_grad():
        alone = torch.cat([net(parts[0][:2]), net(parts[1]), net(parts[0][2:])])
        together = net(mixed)
    torch.testing.assert_close(together, alone)


# ------------------------------------------------------------------ the egocentric observation
def _ego_obs_at(sim: BatchSim, cells) -> torch.Tensor:
    """Egocentric observations of one UAV put in each of ``cells`` (episode 0)."""
    out = []
    for cell in cells:
        sim.position[0, 0] = cell
        obs, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "egocentric")
        out.append(obs[0])
    return torch.as_tensor(np.stack(out))


@pytest.mark.parametrize("connectivity", [8, 4])
def test_planner_vin__egocentric_reproduces_bellman_ford_at_every_cell(connectivity):
    """On the egocentric image (padding reads P(S) = 1: impassable) the hand-set network's Q
    read-out at the centre is the expert's Q row of the UAV's cell, wherever the UAV is."""
    grid_kind = "square8" if connectivity == 8 else "square4"
    sc = random_areas(6, 7, k=3, seed=3, grid=grid_kind)
    sim = BatchSim(sc, n_envs=1, seed=0)
    sim.reset(0)
    box = observation_box("egocentric", sc.grid)
    net = PlannerVIN(
        box, n_rounds=sc.grid.n_cells, connectivity=connectivity, observation="egocentric"
    )
    eq7_cost(net, 0.05)
    cells = np.arange(sc.grid.n_cells)
    with torch.no_grad():
        q, v_own = net.q_values(_ego_obs_at(sim, cells))
    tab = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=0.05)
    expect = cost_to_go(sc.grid, link_weights(sc.risk, c=0.05), sc.target_cell).distance
    for cell in cells:
        qe = tab.q[cell]
        finite = np.isfinite(qe)
        np.testing.assert_allclose(q[cell].numpy()[finite], qe[finite], rtol=1e-4, atol=1e-4)
        assert (q[cell].numpy()[~finite] >= BIG).all()  # off the map: the padding
        assert v_own[cell].item() == pytest.approx(expect[cell], rel=1e-4, abs=1e-4)


def test_networks__egocentric_default_rounds_follow_the_map_not_the_image():
    sc = random_areas(6, 7, k=3, seed=0)
    ego = observation_box("egocentric", sc.grid)
    assert ego.shape[1:] == (11, 13)
    assert PlannerVIN(ego, observation="egocentric").n_rounds == 2 * (6 + 7)
    assert StandardVIN(ego, observation="egocentric").n_rounds == 2 * (6 + 7)
    assert PlannerVIN(ego).n_rounds == 2 * (11 + 13)  # read as a grid image: the image's size
    with pytest.raises(ValueError, match="observation"):
        PlannerVIN(ego, observation="local")
    with pytest.raises(ValueError, match="observation"):
        planner_policy_kwargs(observation="local")


@pytest.mark.parametrize("cls", [PlannerVIN, StandardVIN])
def test_networks__egocentric_shapes_and_gradients(cls):
    sc = random_areas(6, 6, k=3, seed=0)
    sim = BatchSim(sc, n_envs=1, seed=0)
    sim.reset(0)
    net = cls(observation_box("egocentric", sc.grid), observation="egocentric")
    out = net(_ego_obs_at(sim, [0, 7, 20, 35]))
    assert out.shape == (4, net.features_dim) and torch.isfinite(out).all()
    out.sum().backward()
    assert sum(float(p.grad.abs().sum()) for p in net.parameters()) > 0


@pytest.mark.parametrize("n_actions", [6, 4, 3])  # hex, square-4 under connectivity 8, turns
def test_planner_policy__refuses_an_action_set_it_would_misread(n_actions):
    import gymnasium

    box = observation_box("grid", tiny().grid)
    with pytest.raises(ValueError, match="PlannerPolicy reads 8 moves"):
        PlannerPolicy(
            box,
            gymnasium.spaces.Discrete(n_actions),
            lambda _: 1e-3,
            **planner_policy_kwargs(n_rounds=4),
        )
