"""Tests of the team expert (baselines.imitation.expert, strategy "sequential-penalty", paper §7)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.imitation.expert import PlannerExpert, expert_table, team_expert_tables
from planners import link_weights, plan_path, plan_team
from uavthreat_env.scenarios import random_areas, tiny
from uavthreat_env.sim import BatchSim

C, PEN = 0.05, 1.0


def _penalties(sc, m: int) -> list[np.ndarray]:
    """Penalty map of each UAV index, built here from plan_team's paths (independently)."""
    paths = plan_team(sc.risk, sc.origin_cell, sc.target_cell, m, PEN, c=C)
    extra, out = np.zeros(sc.grid.n_cells), []
    for p in paths:
        out.append(extra.copy())
        extra[p.cells[1:-1]] += PEN  # origin and target are never penalised
    return out


def _spread(sim: BatchSim, steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        mask = sim.action_mask()
        sim.step((rng.random(mask.shape) * mask).argmax(axis=-1))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_team_expert__labels_are_optimal_on_the_penalised_map(seed):
    sc = random_areas(12, 12, k=4, seed=seed)
    m = 3
    sim = BatchSim(sc, n_envs=12, n_uavs=m, seed=seed)
    _spread(sim, 4, seed)
    expert = PlannerExpert(c=C, penalty=PEN)
    act, opt = expert.labels(sim, return_optimal=True)
    q_all = expert.q_values(sim)
    pens = _penalties(sc, m)
    nb = sc.grid.neighbors
    checked = 0
    for b, i in zip(*np.nonzero(sim.active), strict=True):
        cell = int(sim.position[b, i])
        if cell == sc.target_cell:
            continue
        w = link_weights(sc.risk, C, penalty=pens[i])  # penalised Eq. 7 weights of UAV i
        path = plan_path(sc.risk, cell, sc.target_cell, c=C, penalty=pens[i])
        cost = float(w[path.cells[1:]].sum())  # the plan's cost on the penalised map
        q = q_all[b, i]
        # the label is argmin over neighbours of (penalised w_j + penalised cost-to-go D_j)
        assert q[act[b, i]] == pytest.approx(cost, rel=1e-9, abs=1e-12)
        assert q.min() == pytest.approx(cost, rel=1e-9, abs=1e-12)
        k_first = int(np.flatnonzero(nb[cell] == path.cells[1])[0])
        assert opt[b, i, k_first]
        for k in np.flatnonzero(np.isfinite(q)):
            j = int(nb[cell, k])
            rest = 0.0
            if j != sc.target_cell:
                rest = float(
                    w[plan_path(sc.risk, j, sc.target_cell, c=C, penalty=pens[i]).cells[1:]].sum()
                )
            assert q[k] == pytest.approx(w[j] + rest, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked > 10


def test_team_expert__teammates_tables_differ_where_the_plans_differ():
    sc = random_areas(12, 12, k=4, seed=1)
    paths = plan_team(sc.risk, sc.origin_cell, sc.target_cell, 3, PEN, c=C)
    tabs = team_expert_tables(sc.grid, sc.risk.p_kill, sc.origin_cell, sc.target_cell, 3, C, PEN)
    assert len(tabs) == 3
    for i in range(3):
        # flying UAV i's table from the origin retraces plan_team's path i
        cell, flown = sc.origin_cell, [sc.origin_cell]
        while cell != sc.target_cell:
            cell = int(sc.grid.neighbors[cell, tabs[i].best[cell]])
            flown.append(cell)
        assert flown == paths[i].cells.tolist()
    assert paths[0].cells.tolist() != paths[1].cells.tolist()
    o = sc.origin_cell
    assert tabs[0].best[o] != tabs[1].best[o] or not np.array_equal(tabs[0].best, tabs[1].best)
    assert not np.array_equal(tabs[0].distance, tabs[1].distance)
    # the expert flies a 3-UAV team on three routes, not one
    sim = BatchSim(sc, n_envs=1, n_uavs=3, seed=0)
    expert, flown = PlannerExpert(c=C, penalty=PEN), [[o], [o], [o]]
    for _ in range(sim.max_cycles):
        if not sim.active.any():
            break
        a = expert.labels(sim)
        sim.step(np.where(a < 0, 0, a))
        for i in range(3):
            if flown[i][-1] != sc.target_cell and sim.position[0, i] != flown[i][-1]:
                flown[i].append(int(sim.position[0, i]))
    assert len({tuple(f) for f in flown}) == 3


def test_team_expert__one_uav_and_same_strategy_keep_the_1uav_labels():
    sc = random_areas(12, 12, k=4, seed=2)
    plain = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, C)
    (only,) = team_expert_tables(sc.grid, sc.risk.p_kill, sc.origin_cell, sc.target_cell, 1, C)
    for f in ("q", "best", "optimal", "distance"):
        np.testing.assert_array_equal(getattr(only, f), getattr(plain, f))
    sim = BatchSim(sc, n_envs=8, n_uavs=1, seed=0)
    _spread(sim, 5, 0)
    a1, o1 = PlannerExpert(c=C).labels(sim, return_optimal=True)
    a2, o2 = PlannerExpert(c=C, strategy="same").labels(sim, return_optimal=True)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(
        a1[:, 0][sim.active[:, 0]], plain.best[sim.position[:, 0]][sim.active[:, 0]]
    )
    team = BatchSim(sc, n_envs=4, n_uavs=3, seed=0)
    same = PlannerExpert(c=C, strategy="same").labels(team)
    assert (same == same[:, :1]).all()  # one route for the team


def test_team_expert__cached_once_per_belief_and_team_size():
    sim = BatchSim(tiny(), n_envs=8, n_uavs=3, seed=0)
    expert = PlannerExpert()
    for _ in range(5):
        expert.labels(sim, return_optimal=True)
        sim.step(np.where(expert.labels(sim) < 0, 0, expert.labels(sim)))
    assert expert.bellman_ford_calls == 1
    expert.labels(BatchSim(tiny(), n_envs=2, n_uavs=2, seed=0))
    assert expert.bellman_ford_calls == 2  # another team size: its own tables


def test_team_expert__argument_checks():
    with pytest.raises(ValueError, match="strategy="):
        PlannerExpert(strategy="disjoint")
    with pytest.raises(ValueError, match="penalty="):
        PlannerExpert(penalty=-1.0)
    sc = tiny()
    with pytest.raises(ValueError, match="n_uavs="):
        team_expert_tables(sc.grid, sc.risk.p_kill, sc.origin_cell, sc.target_cell, 0)
