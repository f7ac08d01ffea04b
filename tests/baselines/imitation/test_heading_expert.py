"""Tests of the heading-aware expert (baselines.imitation.heading_expert) and of the
cost-to-go of every (cell, heading) state it is built on (planners.heading_cost)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.imitation.expert import PlannerExpert
from baselines.imitation.heading_expert import (
    HeadingPlannerExpert,
    heading_expert_table,
    turn_directions,
)
from planners import NoPathError, link_weights, plan_heading
from planners.heading_cost import heading_cost_to_go
from uavthreat_env.config import SimConfig
from uavthreat_env.scenarios import random_areas, tiny
from uavthreat_env.sim import BatchSim

C = 0.05
TURN_LIMITED = SimConfig(kinematics="turn-limited")


def _oracle(grid, w, target):
    """D(i, h) by plain value iteration over the (cell, heading) states until nothing changes."""
    nb = np.asarray(grid.neighbors)
    d = grid.max_degree
    k = turn_directions(d)
    dist = np.full((grid.n_cells, d), np.inf)
    dist[target] = 0.0
    while True:
        j = nb[:, k]  # (n, D, 3)
        ok = j >= 0
        safe = np.where(ok, j, 0)
        q = np.where(ok, w[safe] + dist[safe, k[None]], np.inf)
        new = q.min(axis=2)
        new[target] = 0.0
        if np.array_equal(new, dist):
            return dist
        dist = new


@pytest.mark.parametrize("kind", ["square8", "square4", "hex"])
@pytest.mark.parametrize("walls", [False, True])
def test_heading_cost_to_go__equals_value_iteration_over_the_states(kind, walls):
    sc = random_areas(9, 11, k=4, seed=2, grid=kind, walls=walls)
    w = link_weights(sc.risk, C)
    lab = heading_cost_to_go(sc.grid, w, sc.target_cell, max_turn=1)
    want = _oracle(sc.grid, w, sc.target_cell)
    assert lab.distance.shape == (sc.grid.n_cells, sc.grid.max_degree)
    np.testing.assert_array_equal(np.isinf(lab.distance), np.isinf(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(lab.distance[fin], want[fin], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", ["square8", "hex"])
def test_heading_cost_to_go__is_plan_heading_from_every_heading(kind):
    for seed in range(3):
        sc = random_areas(10, 12, k=4, seed=seed, grid=kind)
        w = link_weights(sc.risk, C)
        lab = heading_cost_to_go(sc.grid, w, sc.target_cell, max_turn=1)
        for h in range(sc.grid.max_degree):
            try:
                cost = plan_heading(
                    sc.risk, sc.origin_cell, sc.target_cell, C, max_turn=1, initial_heading=h
                ).path.cost
            except NoPathError:
                cost = np.inf
            assert lab.distance[sc.origin_cell, h] == pytest.approx(cost, rel=1e-12)


def test_heading_cost_to_go__refuses_bad_arguments():
    sc = tiny()
    w = link_weights(sc.risk, C)
    with pytest.raises(ValueError, match="weights"):
        heading_cost_to_go(sc.grid, w[:-1], sc.target_cell)
    with pytest.raises(ValueError, match="turn_penalty"):
        heading_cost_to_go(sc.grid, w, sc.target_cell, turn_penalty=-1.0)
    with pytest.raises(ValueError, match="max_turn"):
        heading_cost_to_go(sc.grid, w, sc.target_cell, max_turn=9)


def _spread(sim: BatchSim, steps: int, seed: int = 0) -> None:
    """Random legal turns, so the UAVs sit in many (cell, heading) states."""
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        mask = sim.action_mask()
        u = rng.random(mask.shape) * mask
        sim.step(u.argmax(axis=-1))


@pytest.mark.parametrize("seed", [0, 1])
def test_heading_expert__label_is_the_argmin_of_weight_plus_cost_to_go(seed):
    sc = random_areas(12, 12, k=4, seed=seed)
    sim = BatchSim(sc, n_envs=32, seed=seed, config=TURN_LIMITED)
    _spread(sim, 5, seed)
    expert = HeadingPlannerExpert(c=C)
    act, opt = expert.labels(sim, return_optimal=True)
    q = expert.q_values(sim)
    w = link_weights(sc.risk, C)
    dist = heading_cost_to_go(sc.grid, w, sc.target_cell, max_turn=1).distance
    nb = sc.grid.neighbors
    checked = 0
    for b in np.flatnonzero(sim.active[:, 0]):
        cell, h = int(sim.position[b, 0]), int(sim.heading[b, 0])
        want = np.full(3, np.inf)
        for a in range(3):  # left (+1 step), straight, right (-1 step)
            k = (h + 1 - a) % sc.grid.max_degree
            j = int(nb[cell, k])
            if j >= 0:
                want[a] = w[j] + dist[j, k]
        np.testing.assert_allclose(q[b, 0], want, rtol=1e-12)
        if np.isfinite(want).any():
            assert want[act[b, 0]] == pytest.approx(want.min(), rel=1e-12)
            assert opt[b, 0, act[b, 0]]
            assert opt[b, 0].sum() == np.isclose(want, want.min(), rtol=1e-9).sum()
            assert dist[cell, h] == pytest.approx(want.min(), rel=1e-12)
        checked += 1
    assert checked > 10


def test_heading_expert__never_chooses_masked_actions_and_breaks_ties_straight():
    sc = random_areas(15, 15, k=6, seed=3, walls=True)
    sim = BatchSim(sc, n_envs=64, seed=0, config=TURN_LIMITED)
    _spread(sim, 6)
    act, opt = HeadingPlannerExpert().labels(sim, return_optimal=True)
    mask = sim.action_mask()
    q = HeadingPlannerExpert().q_values(sim)
    live = sim.active & np.isfinite(q).any(axis=-1)
    assert mask[live, act[live]].all()
    assert not (opt & ~mask)[live].any()
    tab = heading_expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=C)
    assert (tab.best[tab.optimal[..., 1]] == 1).all()  # straight wins every tie it is part of
    left_right = tab.optimal[..., 0] & tab.optimal[..., 2] & ~tab.optimal[..., 1]
    assert (tab.best[left_right] == 0).all()  # then left


def test_heading_expert__flies_to_the_target_as_often_as_the_heading_planner():
    # the expert's own flights on held-out maps: it arrives (no loitering, no dead ends)
    arrived = 0
    for seed in range(4):
        sc = random_areas(15, 15, k=4, seed=100 + seed)
        sim = BatchSim(sc, n_envs=16, seed=seed, config=TURN_LIMITED)
        expert = HeadingPlannerExpert()
        sim.reset(np.random.default_rng(seed))
        while not sim.done.all():
            a = expert.labels(sim)
            sim.step(np.where(a < 0, 0, a))
            assert not np.asarray(sim.crashed).any()  # never into a wall or off the map
        arrived += int(sim.arrived.sum())
    assert arrived > 0.6 * 64


def test_experts__refuse_the_other_kinematics():
    sim_free = BatchSim("tiny", n_envs=2, seed=0)
    sim_turn = BatchSim("tiny", n_envs=2, seed=0, config=TURN_LIMITED)
    with pytest.raises(ValueError, match="HeadingPlannerExpert"):
        PlannerExpert().labels(sim_turn)
    with pytest.raises(ValueError, match="free kinematics"):
        HeadingPlannerExpert().labels(sim_free)
