"""TargetPlanner (many plans on one map) gives exactly plan_path's and plan_team's answers."""

from __future__ import annotations

import numpy as np
import pytest

from planners import NoPathError, plan_path, plan_team
from planners.team.queries import TargetPlanner
from planners.team.scores import p_at_least
from planners.team.strategies import penalty_sweep
from uavthreat_env import HexGrid, RiskMap, SquareGrid


def same_path(a, b):
    assert a.cells.tolist() == b.cells.tolist()
    assert a.cost == b.cost and a.survival == b.survival and a.length == pytest.approx(b.length)


@pytest.mark.parametrize(
    "grid", [SquareGrid(9, 12), SquareGrid(8, 8, connectivity=4), HexGrid(9, 10)]
)
@pytest.mark.parametrize("c", [0.0, 0.1])
def test_target_planner__plans_are_plan_paths(grid, c):
    rng = np.random.default_rng(grid.n_cells)
    p = rng.uniform(0, 0.7, grid.n_cells) * (rng.random(grid.n_cells) < 0.6)
    risk = RiskMap.from_kill_probability(grid, p)
    planner = TargetPlanner(risk, 0, c)
    origin = grid.n_cells - 1
    for trial in range(6):
        pen = (
            None
            if trial == 0
            else rng.uniform(0, 0.5, grid.n_cells) * (rng.random(grid.n_cells) < 0.3)
        )
        for _ in range(2):  # the second time from the memo
            same_path(planner.plan(origin, pen), plan_path(risk, origin, 0, c, penalty=pen))
    same_path(planner.plan(origin, 0.25), plan_path(risk, origin, 0, c, penalty=0.25))


def test_target_planner__plan_team_and_sweep_are_the_public_loop():
    grid = SquareGrid(12, 12)
    rng = np.random.default_rng(2)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.4, grid.n_cells), "latent")
    o, t = 143, 0
    pens = [0.0, 0.05, 0.3, 1.0]
    sweep = penalty_sweep(risk, o, t, 3, 2, c=0.05, penalties=pens)
    for i, pen in enumerate(pens):
        # the §7 loop written out with plan_path: vehicle after vehicle, penalties accumulating
        extra, team = np.zeros(grid.n_cells), []
        for _ in range(3):
            team.append(plan_path(risk, o, t, 0.05, penalty=extra if extra.any() else None))
            extra[team[-1].cells[1:-1]] += pen
        for a, b in zip(plan_team(risk, o, t, 3, pen, c=0.05), team, strict=True):
            same_path(a, b)
        assert sweep.scores[i] == p_at_least(risk, team, 2)
    best = int(np.argmax(sweep.scores > sweep.scores.max() - 1e-12))
    assert sweep.best_penalty == pens[best]


def test_target_planner__errors():
    grid = SquareGrid(3, 5)
    p = np.zeros((3, 5))
    p[:, 2] = 1.0
    risk = RiskMap.from_kill_probability(grid, p)
    planner = TargetPlanner(risk, (1, 4))
    with pytest.raises(NoPathError, match="no path from origin"):
        planner.plan((1, 0))
    with pytest.raises(ValueError, match="same cell"):
        planner.plan((1, 4))
    with pytest.raises(ValueError, match="penalty has 3 entries"):
        planner.plan((1, 3), np.ones(3))
    with pytest.raises(ValueError, match="penalty must be finite"):
        planner.plan((1, 3), -np.ones(15))
    with pytest.raises(NoPathError, match="P\\(S\\) = 1"):
        TargetPlanner(risk, (0, 2))
