"""A per-move constant c or a penalty so large that a path's cost could overflow to inf is
refused by name (it used to be accepted, and the planners then blamed cells with P(S) = 1 that
the map does not have)."""

from __future__ import annotations

import numpy as np
import pytest

import planners.api
import planners.weights
from planners import DStarLite, NoPathError, link_weights, plan_path, plan_team
from planners.team.strategies import penalty_sweep, team_paths
from planners.weights import MAX_C, MAX_PENALTY, check_c, check_penalty
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.scenarios import make_scenario

PAPER = make_scenario("paper", seed=0)  # max P(S) 0.897: no impassable cell
LINE = RiskMap.from_kill_probability(SquareGrid(1, 5), [0.0, 0.2, 0.3, 0.2, 0.0])


@pytest.mark.parametrize(
    "call",
    [
        lambda c: plan_path(PAPER.risk, PAPER.origin, PAPER.target, c=c),
        lambda c: plan_path(PAPER.risk, PAPER.origin, PAPER.target, c=c, method="dijkstra"),
        lambda c: DStarLite(PAPER.risk, PAPER.target, c).plan(PAPER.origin),
        lambda c: link_weights(PAPER.risk, c),
        lambda c: team_paths(LINE, 0, 4, 2, strategy="same", c=c),
    ],
    ids=["bellman-ford", "dijkstra", "dstar-lite", "link_weights", "team_paths"],
)
@pytest.mark.parametrize("c", [1e307, 1e308, np.float64(1e201)])
def test_planners__refuse_a_c_whose_path_cost_overflows(call, c):
    with pytest.raises(ValueError, match=r"c=.* is above MAX_C = 1e\+200") as info:
        call(c)
    assert "P(S) = 1" not in str(info.value)


def test_check_c__the_ceiling_itself_plans_by_moves():
    assert check_c(MAX_C) == MAX_C
    path = plan_path(PAPER.risk, PAPER.origin, PAPER.target, c=MAX_C)
    assert np.isfinite(path.cost)
    short = plan_path(PAPER.risk, PAPER.origin, PAPER.target, c=1e20)  # c only counts moves
    assert len(path.cells) == len(short.cells)


@pytest.mark.parametrize(
    "call",
    [
        lambda pen: plan_team(LINE, 0, 4, 2, penalty=pen),
        lambda pen: plan_team(LINE, 0, 4, 2, penalty=pen, method="dijkstra"),
        lambda pen: team_paths(LINE, 0, 4, 2, strategy="sequential-penalty", penalty=pen),
        lambda pen: plan_path(LINE, 0, 4, penalty=np.full(5, pen)),
        lambda pen: DStarLite(PAPER.risk, PAPER.target).set_penalty(
            np.full(PAPER.grid.n_cells, pen)
        ),
        lambda pen: DStarLite(PAPER.risk, PAPER.target).plan(
            PAPER.origin, np.full(PAPER.grid.n_cells, pen)
        ),
    ],
    ids=["plan_team", "plan_team-dijkstra", "team_paths", "plan_path", "set_penalty", "plan"],
)
def test_planners__refuse_a_penalty_whose_path_cost_overflows(call):
    with pytest.raises(ValueError, match=r"penalty.*1e\+308.*\[0, 1e\+200\]") as info:
        call(1e308)
    assert "P(S) = 1" not in str(info.value)


def test_penalty_sweep__refuses_a_penalty_above_the_ceiling():
    with pytest.raises(ValueError, match=r"penalties=.*MAX_PENALTY"):
        penalty_sweep(LINE, 0, 4, 2, 1, penalties=[0.0, 1e300])


def test_check_penalty__names_the_cell_and_accepts_the_ceiling():
    assert check_penalty(MAX_PENALTY, 3).tolist() == [MAX_PENALTY] * 3
    with pytest.raises(ValueError, match=r"penalty\[1\] is 1e\+201: penalty must be finite"):
        check_penalty([0.0, 1e201, 0.0], 3)


def test_plan_path__an_overflowed_cost_does_not_blame_impassable_cells(monkeypatch):
    # The second line of defence: should a sum overflow anyway, say so, not "P(S) = 1".
    monkeypatch.setattr(planners.api, "check_c", float)
    monkeypatch.setattr(planners.weights, "check_c", float)
    with pytest.raises(NoPathError, match="overflow") as info:
        plan_path(PAPER.risk, PAPER.origin, PAPER.target, c=1e308)
    assert "cut them apart" not in str(info.value)
