"""planners.time_expanded: the safest walk within T moves on a map that changes with time."""

from __future__ import annotations

import numpy as np
import pytest

from planners import plan_path
from planners.time_expanded import plan_time_expanded
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.scenarios import make_scenario


@pytest.mark.parametrize("seed", range(5))
def test_time_expanded__static_map_matches_plan_path(seed):
    sc = make_scenario("random-areas", rows=12, cols=12, k=4, seed=seed)
    ref = plan_path(sc.risk, sc.origin, sc.target, c=0.0)
    got = plan_time_expanded(sc.grid, sc.risk.p_kill, sc.origin_cell, sc.target_cell, 144)
    assert got.survival == pytest.approx(ref.survival, rel=1e-9)
    assert got.cells[0] == sc.origin_cell and got.cells[-1] == sc.target_cell
    assert np.all(
        sc.grid.adjacent(got.cells[:-1], got.cells[1:]) | (got.cells[:-1] == got.cells[1:])
    )
    assert sc.risk.survival(got.cells) == pytest.approx(got.survival)


def test_time_expanded__the_time_limit_and_a_wall_that_moves():
    tiny = make_scenario("tiny")  # the zero-risk detour takes 10 moves, the direct route 6
    o, t = tiny.origin_cell, tiny.target_cell
    assert plan_time_expanded(tiny.grid, tiny.risk.p_kill, o, t, 10).survival == 1.0
    assert plan_time_expanded(tiny.grid, tiny.risk.p_kill, o, t, 9).survival < 1.0
    # 1 x 3: the middle cell kills in the states 0 and 1 (moves 1, 2); waiting lets it pass
    g = SquareGrid(1, 3)
    p = np.zeros((4, 3))
    p[:2, 1] = 1.0
    assert plan_time_expanded(g, p, 0, 2, 2).survival == 0.0
    w = plan_time_expanded(g, p, 0, 2, 4)
    assert w.survival == 1.0 and w.cells.tolist() == [0, 0, 0, 1, 2]
    assert plan_time_expanded(g, p, 0, 2, 4, stay=False).survival == 0.0
    assert plan_time_expanded(g, p, 0, 2, 4, start=1).cells.tolist() == [0, 0, 1, 2]
    assert plan_time_expanded(g, RiskMap.from_kill_probability(g, 0.0).p_kill, 0, 2, 1).moves == -1
