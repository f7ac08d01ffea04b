"""ReferencePolicy's incremental team replans against cold planning, report after report.

The policy keeps one D* Lite per §7 slot and replans every UAV from the cells a report (and the
teammates' new routes) changed: rises, falls, and the penalty each teammate drops on the cell it
stands in as it flies on (a fall of one cell next to the UAV, left to the guided query). Each
replanned route must cost exactly what a cold ``plan_path`` of the same penalised map costs, as
in the replanning benchmark, here on small maps with zero-risk ground (c = 0 ties) and many
steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines import ReferencePolicy
from baselines.reference import remaining_penalty
from planners import NoPathError, path_from_cells, plan_path
from tests.fuzzing import examples
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap

AGENTS = ("uav_0", "uav_1", "uav_2")


def observations(grid, belief: np.ndarray, cells: dict, target: int) -> dict:
    """The ``"grid"`` observations of a team (belief, own cell, teammates, target)."""
    base = np.zeros((4, grid.n_cells), dtype=np.float32)
    base[0] = belief
    base[3, target] = 1.0
    obs = {}
    for a, cell in cells.items():
        img = base.copy()
        img[1, cell] = 1.0
        for b, other in cells.items():
            if b != a:
                img[2, other] = 1.0
        obs[a] = {
            "observation": img.reshape(4, grid.rows, grid.cols),
            "action_mask": np.ones(grid.max_degree, dtype=np.int8),
        }
    return obs


@st.composite
def missions(draw):
    """A 16x16 map, mostly zero risk with threat blobs, c = 0 or 0.1, and a script of steps;
    at some steps a report raises or clears the cells around one UAV."""
    grid = SquareGrid(16, 16)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    p = np.zeros(grid.n_cells)
    for _ in range(int(rng.integers(2, 6))):
        r, c = rng.integers(0, 16, 2)
        rad = int(rng.integers(1, 4))
        cells = [
            grid.index(i, j)
            for i in range(max(0, r - rad), min(16, r + rad + 1))
            for j in range(max(0, c - rad), min(16, c + rad + 1))
        ]
        p[cells] = np.maximum(p[cells], rng.uniform(0.1, 0.9))
    origin, target = (int(x) for x in rng.choice(grid.n_cells, 2, replace=False))
    p[[origin, target]] = 0.0
    c = draw(st.sampled_from([0.0, 0.1]))
    steps = [
        (bool(rng.random() < 0.6), int(rng.integers(0, 3)), str(rng.choice(["rise", "fall"])))
        for _ in range(draw(st.integers(1, 8)))
    ]
    return grid, p.astype(np.float32), origin, target, c, steps


@settings(max_examples=examples(100), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(missions())
def test_team_replans_cost_what_cold_planning_does(case):
    grid, belief, origin, target, c, steps = case
    policy = ReferencePolicy(c=c, grid=grid)
    cells = dict.fromkeys(AGENTS, origin)
    try:
        policy.predict(observations(grid, belief, cells, target))
    except NoPathError:
        return
    replans = 0
    for report, who, kind in steps:
        nxt = {a: int(policy.paths[a][policy._index[a] + 1]) for a in AGENTS}
        if target in nxt.values():
            break  # a UAV arrives: the team changes
        before = belief
        if report:
            r, col = grid.row_col(nxt[AGENTS[who]])
            disc = [
                grid.index(i, j)
                for i in range(max(0, r - 2), min(grid.rows, r + 3))
                for j in range(max(0, col - 2), min(grid.cols, col + 3))
                if grid.index(i, j) != target
            ]
            belief = belief.copy()
            belief[disc] = np.maximum(belief[disc], 0.5) if kind == "rise" else 0.0
        policy.predict(observations(grid, belief, nxt, target))
        if np.array_equal(before, belief):
            continue  # nothing changed (no report, or one on zero-risk cells): no replan
        replans += 1
        risk = RiskMap.from_kill_probability(grid, belief.astype(np.float64))
        for u, a in enumerate(AGENTS):
            route = policy.paths[a]
            assert int(route[0]) == nxt[a] and int(route[-1]) == target
            pen = remaining_penalty(
                grid.n_cells, [policy.paths[b][1:] for b in AGENTS[:u]], 1.0, target
            )
            got = path_from_cells(risk, route, c)  # also checks the route's moves
            cold = plan_path(risk, nxt[a], target, c, penalty=pen if pen.any() else None)
            mine = got.cost + pen[route[1:]].sum()
            want = cold.cost + pen[cold.cells[1:]].sum()
            assert math.isclose(mine, want, rel_tol=1e-9, abs_tol=1e-12), (u, mine, want)


def test_a_teammate_leaving_a_cell_is_bounded_not_repaired():
    """c = 0 on open ground, three UAVs flying on with no report: each step drops the §7
    penalty on the cells the teammates now stand in. The later slots' planners leave those
    falls out of their labels (the guided query bounds them), and every plan stays exact."""
    grid = SquareGrid(20, 20)
    belief = np.zeros(grid.n_cells, dtype=np.float32)
    belief[[grid.index(r, 10) for r in range(3, 17)]] = 0.4  # a band every route crosses
    origin, target = grid.index(19, 19), grid.index(0, 0)
    policy = ReferencePolicy(c=0.0, grid=grid)
    cells = dict.fromkeys(AGENTS, origin)
    policy.predict(observations(grid, belief, cells, target))
    risk = RiskMap.from_kill_probability(grid, belief.astype(np.float64))
    deferred = 0
    for _ in range(6):
        cells = {a: int(policy.paths[a][policy._index[a] + 1]) for a in AGENTS}
        # a report far from every route makes the policy replan the whole team
        belief = belief.copy()
        belief[grid.index(0, 19)] = min(1.0, float(belief[grid.index(0, 19)]) + 0.05)
        policy.predict(observations(grid, belief, cells, target))
        risk = RiskMap.from_kill_probability(grid, belief.astype(np.float64))
        deferred += sum(int(p._falls.size > 0) for p in policy._replanners.values())
        for u, a in enumerate(AGENTS):
            pen = remaining_penalty(
                grid.n_cells, [policy.paths[b][1:] for b in AGENTS[:u]], 1.0, target
            )
            route = policy.paths[a]
            cold = plan_path(risk, cells[a], target, 0.0, penalty=pen if pen.any() else None)
            assert path_from_cells(risk, route, 0.0).cost + pen[route[1:]].sum() == pytest.approx(
                cold.cost + pen[cold.cells[1:]].sum(), rel=1e-9, abs=1e-12
            )
    assert deferred > 0  # some slot answered with falls left out of its labels
