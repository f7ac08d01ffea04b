"""Tests of the compiled value iteration of the planner-structured networks, their read-out
cache and the lockstep rollouts of imitation (baselines.networks.value_kernels, baselines.networks.planner_vin,
baselines.imitation.dagger)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.imitation.dagger import Dataset, dagger, policy_actions, rollout
from baselines.imitation.expert import PlannerExpert
from baselines.networks.planner_vin import BIG, PlannerPolicy, PlannerVIN, planner_policy_kwargs
from baselines.networks.planner_vin import _min_over_neighbours as min_over_neighbours
from baselines.networks.team_vin import TeamPlannerVIN
from baselines.networks.value_kernels import greedy_walk, value_fixed_point, value_rounds
from uavthreat_env.grid import SquareGrid
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenarios import random_areas
from uavthreat_env.sim import BatchSim


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _unrolled(cost: torch.Tensor, target: torch.Tensor, rounds: int, conn: int) -> torch.Tensor:
    """The value iteration as torch operations (the networks' definition, gradient through
    every round)."""
    keep = 1.0 - target
    v = BIG * keep
    for _ in range(rounds):
        nv = torch.clamp(min_over_neighbours(cost + v, conn, 0.0), max=BIG) * keep
        if torch.equal(nv, v):
            break
        v = nv
    return v


def _maps(seed: int, U: int, H: int, W: int, plateau: bool):
    g = torch.Generator().manual_seed(seed)
    p = torch.rand(U, H, W, generator=g) * 0.9
    if plateau:  # zero-risk plateaus: many equal-cost routes
        p[p < 0.5] = 0.0
    p[:, H // 2, 1 : W - 1] = 1.0  # a wall with gaps at both ends, impassable
    target = torch.zeros(U, H, W)
    rows = torch.randint(0, H, (U,), generator=g)
    cols = torch.randint(0, W, (U,), generator=g)
    target[torch.arange(U), rows, cols] = 1.0
    obs = torch.zeros(U, 5, H, W)
    obs[:, 0], obs[:, 3] = p, target
    return obs, target


@pytest.mark.parametrize("conn", [8, 4])
@pytest.mark.parametrize("plateau", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_values_are_the_unrolled_values_and_gradients(conn, plateau, seed):
    H, W = 11, 13
    obs, target = _maps(seed, 4, H, W, plateau)
    net = PlannerVIN(observation_box_of(H, W), connectivity=conn)
    cost = net.cost(obs[:, :1]).detach().requires_grad_(True)
    upstream = torch.rand(4, H, W, generator=torch.Generator().manual_seed(seed + 7))
    fast = net.value(cost, target)
    (fast * upstream).sum().backward()
    g_fast = cost.grad.clone()
    cost.grad = None
    slow = _unrolled(cost, target, net.n_rounds, conn)
    (slow * upstream).sum().backward()
    assert torch.equal(fast.detach(), slow.detach())  # bit for bit
    assert torch.allclose(g_fast, cost.grad, rtol=1e-5, atol=1e-4)
    assert g_fast.abs().sum() > 0  # the gradient reaches the costs


def observation_box_of(H: int, W: int):
    return observation_box("grid", SquareGrid(H, W))


def test_too_few_rounds_take_the_unrolled_loop_with_its_gradient():
    H, W = 9, 9
    obs, target = _maps(3, 2, H, W, False)
    net = PlannerVIN(observation_box_of(H, W), n_rounds=3)  # far fewer than the paths' moves
    cost = net.cost(obs[:, :1]).detach().requires_grad_(True)
    _, rounds = value_rounds(cost.detach().numpy(), (1 - target).numpy(), 3, True, BIG)
    assert (rounds < 0).any()  # not at a fixed point: the tree gradient would be wrong
    fast = net.value(cost, target)
    fast.sum().backward()
    g_fast = cost.grad.clone()
    cost.grad = None
    slow = _unrolled(cost, target, 3, 8)
    slow.sum().backward()
    assert torch.equal(fast.detach(), slow.detach())
    assert torch.equal(g_fast, cost.grad)


def test_greedy_walk_is_the_torch_walk():
    grid = SquareGrid(8, 10)
    nb = np.asarray(grid.neighbors)
    nb = np.where(nb < 0, grid.n_cells, nb)
    rng = np.random.default_rng(0)
    wv = rng.random((5, grid.n_cells + 1)).astype(np.float32)
    wv[:, -1] = BIG
    wv[1, :] = np.round(wv[1, :] * 3) / 3  # ties: the first direction wins
    target = rng.integers(0, grid.n_cells, 5)
    origin = 0
    wv[:, target] = -1.0  # the target is always the best neighbour once adjacent
    got = greedy_walk(wv, nb, origin, target.astype(np.int64), grid.n_cells)
    for u in range(5):
        want = np.zeros(grid.n_cells, np.float32)
        x = origin
        for _ in range(grid.n_cells):
            if x == target[u]:
                break
            cand = nb[x]
            x = int(cand[int(np.argmin(wv[u, cand]))])  # argmin: the first minimum
            if x != target[u]:
                want[x] = 1.0
        assert np.array_equal(got[u], want)


def _policy(grid):
    import gymnasium

    torch.manual_seed(0)
    box = observation_box("grid", grid)
    return PlannerPolicy(
        box, gymnasium.spaces.Discrete(grid.max_degree), lambda _: 1e-3, **planner_policy_kwargs()
    )


def test_cached_read_out_equals_the_computed_one_and_follows_new_weights():
    sc = random_areas(12, 12, k=4, seed=1)
    sim = BatchSim(sc, n_envs=3, seed=0)
    sim.reset(seed=0)
    eps, uavs = np.nonzero(sim.active)
    obs = torch.as_tensor(observations(sim, eps, uavs, "grid")[0])
    net = _policy(sc.grid).features_extractor
    net.train(False)
    with torch.no_grad():
        q1, v1 = net.q_values(obs)  # computed, then kept
        q2, v2 = net.q_values(obs)  # read from the cache
    q3, v3 = net.q_values(obs)  # with gradients: computed again
    assert len(net._cache) == 1
    assert torch.equal(q1, q2) and torch.equal(v1, v2)
    assert torch.equal(q1, q3.detach()) and torch.equal(v1, v3.detach())
    with torch.no_grad():
        net.cost_net[2].bias += 0.5  # new weights: the kept values must not be reused
        q4, _ = net.q_values(obs)
    assert not torch.equal(q4, q1)
    net.train(True)  # training clears the cache
    assert len(net._cache) == 0


def test_cache_overflow_keeps_the_maps_it_found():
    # a batch that meets a full cache: one map is in it, the other is new (the sensor makes a
    # new belief every step); clearing the cache must not lose the map that was found
    rows = []
    for seed in (1, 2):  # two maps of one grid
        sim = BatchSim(random_areas(12, 12, k=4, seed=seed), n_envs=1, seed=0)
        rows.append(observations(sim, np.array([0]), np.array([0]), "grid")[0])
    obs = torch.as_tensor(np.concatenate(rows))
    net = _policy(sim.grid).features_extractor
    net.train(False)
    net.cache_size = 1
    with torch.no_grad():
        q0, _ = net.q_values(obs[:1])  # fills the cache
        q, _ = net.q_values(obs)  # one found, one missing, no room
    assert torch.equal(q[:1], q0)
    assert torch.equal(q, net.q_values(obs)[0].detach())


def test_team_network_reads_the_same_values_with_and_without_cache():
    sc = random_areas(10, 10, k=3, seed=2)
    sim = BatchSim(sc, n_envs=2, n_uavs=3, seed=0)
    sim.reset(seed=0)
    eps, uavs = np.nonzero(sim.active)
    obs = torch.as_tensor(observations(sim, eps, uavs, "grid")[0])
    net = TeamPlannerVIN(observation_box("grid", sc.grid), origin=sc.origin, n_uavs=3)
    net.train(False)
    with torch.no_grad():
        q_cached, v_cached = net.q_values(obs)
    q, v = net.q_values(obs)
    assert torch.equal(q_cached, q.detach()) and torch.equal(v_cached, v.detach())
    assert not torch.equal(q[0], q[1])  # UAVs 0 and 1 read different penalised values


def _fly(scs, together: bool, act=None, noise: float = 0.0):
    sims = [BatchSim(sc, n_envs=4, seed=i) for i, sc in enumerate(scs)]
    data = Dataset(observation_box("grid", scs[0].grid).shape, scs[0].grid.max_degree)
    rng = np.random.default_rng(9)
    kw = dict(dataset=data, seed=rng, noise=noise, beta=1.0 if act is None else 0.0)
    if together:
        return [rollout(sims, act, PlannerExpert(), **kw)], data
    return [rollout(x, act, PlannerExpert(), **kw) for x in sims], data


def _rows(d):
    """The dataset's (observation, optimal set, weight) rows, sorted."""
    x = d.observations(np.arange(len(d))).reshape(len(d), -1)
    keys = np.concatenate([x, d.optimal, d.weights[:, None]], 1)
    return keys[np.lexsort(keys.T[::-1])]


def test_lockstep_rollout_equals_the_maps_flown_one_by_one():
    # the expert flies without random draws after the resets: lockstep changes nothing
    scs = [random_areas(10, 10, k=3, seed=s) for s in (3, 4, 5)]
    one, d_one = _fly(scs, False)
    many, d_many = _fly(scs, True)
    for f in ("transitions", "uavs", "arrived", "agree", "decisions", "cycles"):
        assert getattr(many[0], f) == sum(getattr(s, f) for s in one), f
    assert len(d_one) == len(d_many) == many[0].transitions
    assert np.array_equal(_rows(d_one), _rows(d_many))  # the same states, in another order


def test_lockstep_rollout_asks_the_policy_once_per_step_for_every_map():
    scs = [random_areas(10, 10, k=3, seed=s) for s in (3, 4, 5)]
    policy = _policy(scs[0].grid)
    calls = []

    def act(obs, mask):
        calls.append(len(obs))
        return policy_actions(policy, obs)

    (stats,), data = _fly(scs, True, act)
    assert sum(calls) == stats.transitions == stats.decisions == len(data)
    assert calls[0] == 3 * 4  # the first step: every UAV of the three maps in one call
    assert len(calls) <= max(BatchSim(sc, 1).max_cycles for sc in scs) + 1
    assert 0 < stats.agree <= stats.decisions


def test_rollout_refuses_what_is_not_a_sim():
    with pytest.raises(ValueError, match="sim="):
        rollout([], None, PlannerExpert())


def test_dataset_observations_refuse_rows_outside_it():
    sc = random_areas(6, 6, k=2, seed=0)
    data = Dataset(observation_box("grid", sc.grid).shape, sc.grid.max_degree)
    rollout(BatchSim(sc, 2, seed=0), None, PlannerExpert(), dataset=data, beta=1.0)
    with pytest.raises(IndexError, match="rows"):
        data.observations(np.array([len(data)]))


def test_dagger_lockstep_stays_near_its_budget():
    scs = [random_areas(10, 10, k=3, seed=s) for s in range(20)]
    policy = _policy(scs[0].grid)
    budget = 300
    res = dagger(
        policy,
        lambda i: BatchSim(scs[i % len(scs)], 4, seed=i),
        PlannerExpert(),
        rounds=2,
        sims_per_round=10,
        epochs=1,
        budget=budget,
    )
    # the group shrinks near the budget: at most about one map's flights past it
    per_map = max(4 * 2 * 10 * 10, 1)  # 4 episodes, generously 2 n moves each
    assert budget <= res.transitions < budget + per_map


@pytest.mark.parametrize("conn", [8, 4])
@pytest.mark.parametrize("seed", range(6))
def test_the_search_gives_the_rounds_values_and_round_counts(conn, seed):
    rng = np.random.default_rng(seed)
    U, H, W = 3, 9, 12
    cost = (rng.random((U, H, W)) * 2 + 0.01).astype(np.float32)
    if seed % 2:  # plateaus of equal costs: float ties everywhere
        cost = np.where(rng.random((U, H, W)) < 0.6, np.float32(0.05), cost).astype(np.float32)
    cost[0, 4, :10] = BIG  # a wall: long detours
    keep = np.ones((U, H, W), np.float32)
    keep[np.arange(U), rng.integers(0, H, U), rng.integers(0, W, U)] = 0.0
    keep[2, 0, 0] = 0.0  # two targets on one map
    for rounds in (4, 12, 40, 200):  # too few, about enough, plenty
        want_v, want_r = value_rounds(cost, keep, rounds, conn == 8, BIG)
        got_v, got_r = value_fixed_point(cost, keep, rounds, conn == 8, BIG)
        assert np.array_equal(got_v, want_v), rounds
        assert np.array_equal(got_r, want_r), rounds


def test_the_search_leaves_zero_costs_and_soft_targets_to_the_rounds():
    rng = np.random.default_rng(0)
    cost = (rng.random((2, 6, 6)) + 0.1).astype(np.float32)
    cost[0, 2, 2] = 0.0
    keep = np.ones((2, 6, 6), np.float32)
    keep[:, 0, 0] = 0.0
    keep[1, 5, 5] = 0.5
    want = value_rounds(cost, keep, 50, True, BIG)
    got = value_fixed_point(cost, keep, 50, True, BIG)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_distinct_maps_are_exact_and_find_the_own_cell():
    from baselines.networks.planner_vin import distinct_maps

    rng = np.random.default_rng(0)
    base = rng.random((4, 5, 6, 7)).astype(np.float32)  # 4 maps
    which = rng.integers(0, 4, 40)
    obs = base[which].copy()
    obs[:, 1] = 0.0
    cells = rng.integers(0, 42, 40)
    obs[np.arange(40), 1, cells // 7, cells % 7] = 1.0
    obs[5, 1] = 0.0  # a row without an own cell
    obs[7, 0, 2, 3] += 1e-7  # a fifth map, one float step away from another
    maps, inv, cell, hit = distinct_maps(torch.as_tensor(obs))
    frames = obs[:, [0, 3]].reshape(40, -1)
    assert len(maps) == len(np.unique(frames, axis=0)) == 5
    assert np.array_equal(maps.numpy()[inv.numpy()].reshape(40, -1), frames)
    want = cells.copy()
    want[5] = 0
    assert np.array_equal(cell.numpy(), want)
    assert hit.numpy()[5] == 0.0 and np.all(np.delete(hit.numpy(), 5) == 1.0)


def test_dagger_refuses_a_lockstep_below_one():
    sc = random_areas(6, 6, k=2, seed=0)
    with pytest.raises(ValueError, match="lockstep"):
        dagger(_policy(sc.grid), lambda i: BatchSim(sc, 2, seed=i), PlannerExpert(), lockstep=0)


def test_dataset_add_refuses_base_ids_it_does_not_hold():
    sc = random_areas(6, 6, k=2, seed=0)
    data = Dataset(observation_box("grid", sc.grid).shape, sc.grid.max_degree)
    sim = BatchSim(sc, 2, seed=0)
    sim.reset(seed=0)
    obs, mask = observations(sim, np.array([0, 1]), np.array([0, 0]), "grid")
    ids = data.add_bases(obs)
    opt = np.zeros((2, sc.grid.max_degree), bool)
    with pytest.raises(IndexError, match="base_ids"):
        data.add(obs, ids + 5, opt, mask.astype(bool))
    data.add(obs, ids, opt, mask.astype(bool))
    assert np.array_equal(data.observations(np.arange(2)), obs)  # stored exactly
