"""Tests of uavthreat_env.scenarios.paper: the ``paper-dynamic`` scenario (§8, Figs 6.7/6.8)."""

from __future__ import annotations

import numpy as np
import pytest

from planners import plan_path
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.scenario import ScenarioError
from uavthreat_env.scenarios import (
    REPORT_CELLS,
    load_scenario,
    make_scenario,
    paper_dynamic,
    paper_section8,
    save_scenario,
)


def _new_cells(sc):
    return np.flatnonzero(sc.events[0].risk.p_kill != sc.risk.p_kill)


def test_paper_dynamic__registered_prior_is_the_section8_map():
    sc = make_scenario("paper-dynamic", seed=2)
    assert sc.name == "paper-dynamic" and len(sc.events) == 1
    assert np.array_equal(sc.risk.p_kill, paper_section8(2).risk.p_kill)
    assert (sc.origin, sc.target) == ((29, 29), (2, 4))
    # the change only adds threats, and only in the two gaps (0-based rows 24-29 x cols 0-4,
    # rows 0-6 x cols 26-29)
    new = sc.events[0].risk.p_kill
    assert np.all(new >= sc.risk.p_kill)
    rows, cols = np.divmod(_new_cells(sc), 30)
    in_gaps = ((rows >= 24) & (cols <= 4)) | ((rows <= 6) & (cols >= 26))
    assert in_gaps.all() and rows.size > 40
    assert np.all((new[_new_cells(sc)] >= 0.5) & (new[_new_cells(sc)] < 0.9))


@pytest.mark.parametrize(("stem", "step"), [("fig6_7", 8), ("fig6_8", 13)])
def test_paper_dynamic__step_trigger_is_the_moves_to_the_report_cell(stem, step):
    sc = paper_dynamic(report_cell=REPORT_CELLS[stem])
    ev = sc.events[0]
    assert ev.step == step and ev.cell is None
    # max(|d_row|, |d_col|) from the origin (30, 30), 1-based
    r, c = REPORT_CELLS[stem]
    assert step == max(30 - r, 30 - c)


def test_paper_dynamic__cell_trigger_is_the_paper_cell():
    sc = paper_dynamic(report_cell=(21, 17), trigger="cell")
    ev = sc.events[0]
    assert ev.step is None and ev.uav == 0 and ev.cell == sc.grid.index(20, 16)


def test_paper_dynamic__report_cells_are_not_on_the_c0_plan_so_step_trigger_fires():
    # The documented reason for the step trigger: the c = 0 plan of our map misses both cells.
    sc = paper_dynamic()
    plan = plan_path(sc.risk, sc.origin, sc.target, c=0.0)
    for r, c in REPORT_CELLS.values():
        assert sc.grid.index(r - 1, c - 1) not in plan.cells
    # ... and the change cuts that plan ahead of the report position
    step = sc.events[0].step
    assert np.isin(plan.cells[step + 1 :], _new_cells(sc)).any()
    assert not np.isin(plan.cells[: step + 1], _new_cells(sc)).any()


def test_paper_dynamic__change_closes_every_zero_risk_route():
    sc = paper_dynamic()
    before = plan_path(sc.risk, sc.origin, sc.target, c=0.0)
    after = plan_path(sc.events[0].risk, sc.origin, sc.target, c=0.0)
    assert before.survival == 1.0
    assert after.survival < 1.0  # now every route crosses the band or a new threat
    assert not np.isin(after.cells, _new_cells(sc)).any()  # the band is the cheaper crossing


def test_paper_dynamic__event_fires_in_the_env_at_the_step():
    sc = paper_dynamic(report_cell=(21, 17))
    env = parallel_env(scenario=sc)
    env.reset(seed=0)
    reports = []
    for t in range(1, 16):
        _, _, _, _, infos = env.step({"uav_0": 4})  # west along row 29: zero risk
        reports.append(infos["uav_0"]["report"])
        if t == 13:
            assert np.array_equal(env.sim.belief_p_kill_of(0), sc.events[0].risk.p_kill)
    assert [t + 1 for t, r in enumerate(reports) if r] == [13]


def test_paper_dynamic__save_load_round_trip(tmp_path):
    sc = paper_dynamic(report_cell=(21, 17))
    save_scenario(sc, tmp_path / "d.npz")
    back = load_scenario(tmp_path / "d.npz")
    assert back.events[0].step == 13
    assert back.events[0].risk.equals(sc.events[0].risk)


def test_paper_dynamic__bad_arguments():
    with pytest.raises(ScenarioError, match="report_cell=\\(31, 2\\)"):
        paper_dynamic(report_cell=(31, 2))
    with pytest.raises(ScenarioError, match="report_cell=\\(0, 5\\)"):
        paper_dynamic(report_cell=(0, 5))
    with pytest.raises(ScenarioError, match="report_cell=5"):
        paper_dynamic(report_cell=5)
    with pytest.raises(ScenarioError, match="pair of ints"):
        paper_dynamic(report_cell=(2.5, 3))
    with pytest.raises(ScenarioError, match="is the origin"):
        paper_dynamic(report_cell=(30, 30))
    with pytest.raises(ScenarioError, match="trigger='when'"):
        paper_dynamic(trigger="when")
    with pytest.raises(ScenarioError, match="model="):
        paper_dynamic(model="other")
