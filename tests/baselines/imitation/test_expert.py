"""Tests of baselines.imitation.expert: batched planner labels against independent plan_path solves."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.imitation.expert import INACTIVE, PlannerExpert, expert_table
from planners import plan_path
from uavthreat_env.scenarios import random_areas, tiny
from uavthreat_env.sim import BatchSim

C = 0.05


def _spread(sim: BatchSim, steps: int, seed: int = 0) -> None:
    """Random legal moves, so the UAVs sit in many different cells."""
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        mask = sim.action_mask()
        u = rng.random(mask.shape) * mask
        sim.step(u.argmax(axis=-1))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expert__labels_are_optimal_against_plan_path(seed):
    sc = random_areas(12, 12, k=4, seed=seed)
    sim = BatchSim(sc, n_envs=16, n_uavs=2, seed=seed)
    _spread(sim, 6, seed)
    expert = PlannerExpert(c=C, strategy="same")  # every UAV on the 1-UAV table
    act, opt = expert.labels(sim, return_optimal=True)
    nb = sc.grid.neighbors
    checked = 0
    for b, i in zip(*np.nonzero(sim.active), strict=True):
        cell = int(sim.position[b, i])
        path = plan_path(sc.risk, cell, sc.target_cell, c=C)
        first = int(path.cells[1])
        k_first = int(np.flatnonzero(nb[cell] == first)[0])
        # plan_path's first move is among the optimal set, and the label is as good as it
        assert opt[b, i, k_first]
        q = expert.q_values(sim)[b, i]
        assert q[act[b, i]] == pytest.approx(path.cost, rel=1e-9, abs=1e-12)
        assert q.min() == pytest.approx(path.cost, rel=1e-9, abs=1e-12)
        # every move of the set is optimal: its own plan costs the same
        for k in np.flatnonzero(opt[b, i]):
            j = int(nb[cell, k])
            w_j = -np.log1p(-sc.risk.p_kill[j]) + C
            rest = 0.0 if j == sc.target_cell else plan_path(sc.risk, j, sc.target_cell, c=C).cost
            assert w_j + rest == pytest.approx(path.cost, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked > 10


def test_expert__never_chooses_masked_moves():
    sc = random_areas(15, 15, k=6, seed=3, walls=True)
    sim = BatchSim(sc, n_envs=64, seed=0)
    _spread(sim, 8)
    act, opt = PlannerExpert().labels(sim, return_optimal=True)
    mask = sim.action_mask()
    live = sim.active
    a = np.where(live, act, 0)
    assert np.take_along_axis(mask, a[..., None], axis=-1)[..., 0][live].all()
    has_legal = mask.any(axis=-1) & live
    assert not (opt & ~mask)[has_legal].any()
    assert (opt.sum(-1)[live] >= 1).all()


def test_expert__inactive_uavs_get_no_label_and_episodes_finish():
    sim = BatchSim(tiny(), n_envs=8, n_uavs=2, seed=0)
    expert = PlannerExpert(strategy="same")
    for _ in range(sim.max_cycles):
        if sim.done.all():
            break
        act, opt = expert.labels(sim, return_optimal=True)
        assert (act[~sim.active] == INACTIVE).all()
        assert not opt[~sim.active].any()
        sim.step(act)
    # tiny has a zero-risk detour: the expert flies it and always arrives
    assert sim.arrived.all()
    assert expert.bellman_ford_calls == 1  # one Bellman-Ford per map, cached


def test_expert__per_episode_beliefs_use_their_own_tables():
    sc = random_areas(10, 10, k=3, seed=5)
    sim = BatchSim(sc, n_envs=6, seed=1, threat_speed=0.3, report_every=2)
    _spread(sim, 5)
    expert = PlannerExpert()
    act, opt = expert.labels(sim, return_optimal=True)
    ps = sim.belief_p_kill()
    for b in range(sim.n_envs):
        if not sim.active[b, 0]:
            continue
        tab = expert_table(sc.grid, ps[b], sc.target_cell, c=expert.c)
        cell = sim.position[b, 0]
        assert act[b, 0] == tab.best[cell]
        assert (opt[b, 0] == tab.optimal[cell]).all()


def test_expert_table__ties_on_a_zero_risk_plateau():
    sc = random_areas(6, 6, k=0, seed=0)  # no threats: hop distance times c
    tab = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=0.1)
    o = sc.grid.index(5, 3)  # target (0, 0): north-west, north and north-east all leave 4 moves
    assert tab.distance[o] == pytest.approx(0.5)
    assert tab.optimal[o].tolist() == [False] * 5 + [True] * 3


def test_expert__argument_checks():
    with pytest.raises(ValueError, match="c="):
        PlannerExpert(c=-1.0)
    with pytest.raises(ValueError, match="turn-limited"):
        PlannerExpert().labels(BatchSim(tiny(), 2, kinematics="turn-limited"))
    sc = tiny()
    with pytest.raises(ValueError, match="p_kill has"):
        expert_table(sc.grid, np.zeros(3), sc.target_cell)
