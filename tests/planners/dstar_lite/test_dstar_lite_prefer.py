"""D* Lite's tie rule for a UAV's previous route (``plan(prefer=)``) and its sparse standing
penalty (``update_penalty``): exact costs, the previous route kept where it is least-cost."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners import DStarLite, NoPathError, path_from_cells, plan_path
from tests.fuzzing import examples
from tests.planners.dstar_lite.test_dstar_lite import (
    check_path,
    check_penalised_plans,
    cold_cost,
    scenarios,
)
from uavthreat_env import RiskMap, SquareGrid


@pytest.fixture
def small_risk():
    return RiskMap.from_kill_probability(SquareGrid(3, 4), 0.1)


def _rest(path_cells, uav: int):
    """The rest of a previous plan from ``uav`` on, or None if the UAV left it."""
    where = np.flatnonzero(path_cells == uav)
    return None if where.size == 0 else path_cells[int(where[0]) :]


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.integers(0, 2**32 - 1), st.sampled_from([0, 5, 10**9]))
def test_dstar_lite__prefer_is_exact_and_keeps_a_least_cost_previous_route(case, seed, budget):
    """After any reports, moves and penalties, plan(uav, prefer=rest of the last plan) costs
    what a cold plan_path does; when the previous route is still least-cost it is returned
    itself (unless a least-cost path with fewer moves exists), and a planner fed the same
    calls returns the same cells (deterministic)."""
    risk, uav, target, c, steps = case
    rng = np.random.default_rng(seed)
    planners = [DStarLite(risk, target, c) for _ in range(2)]
    for p in planners:
        p._repair_budget = p._query_budget = p._penalty_budget = max(budget, 1)
    current = risk
    n = risk.grid.n_cells
    last = None
    for cells, newp, move, jump in steps:
        pen = None
        if rng.random() < 0.3:
            pen = np.where(rng.random(n) < 0.3, rng.choice([0.3, 2.0], n), 0.0)
        if uav != target:
            prefer = None if last is None else _rest(last, uav)
            try:
                want = plan_path(current, uav, target, c, penalty=pen)
            except NoPathError:
                for p in planners:
                    with pytest.raises(NoPathError):
                        p.plan(uav, penalty=pen, prefer=prefer)
                last = None
            else:
                got = [p.plan(uav, penalty=pen, prefer=prefer) for p in planners]
                assert np.array_equal(got[0].cells, got[1].cells)
                got = got[0]
                check_path(current, got, uav, target, c)

                def extra(q, pen=pen):
                    return 0.0 if pen is None else float(pen[q.cells[1:]].sum())

                best = want.cost + extra(want)
                assert got.cost + extra(got) == pytest.approx(best, rel=1e-9, abs=1e-12)
                if prefer is not None and len(prefer) > 1:
                    old = path_from_cells(current, prefer, c)
                    if math.isfinite(old.cost) and old.cost + extra(old) <= best + 1e-13 * (
                        1.0 + best
                    ):
                        assert np.array_equal(got.cells, prefer) or len(got.cells) < len(prefer)
                last = got.cells
                uav = int(got.cells[min(move + 1, len(got.cells) - 1)]) if move < 2 else jump
        else:
            uav = jump
        for p in planners:
            p.update(cells, newp)
        current = current.with_p_kill(cells, newp)


def test_dstar_lite__prefer_rejoins_the_previous_route_after_a_detour():
    """Open ground, c = 0.1, the previous route due north: every path of its 39 moves steps
    one row a move, so many tie, and the planner's own trace is another one. The route itself
    is kept; after a rise on three of its cells the replan detours through the next column
    and is back on the route right after the block."""
    grid = SquareGrid(40, 40)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    target = grid.index(0, 20)
    uav = grid.index(39, 20)
    route = np.array([grid.index(r, 20) for r in range(39, -1, -1)])
    assert not np.array_equal(DStarLite(risk, target, 0.1).plan(uav).cells, route)
    block = route[12:15]
    for falls_too in (False, True):
        planner = DStarLite(risk, target, 0.1)
        assert np.array_equal(planner.plan(uav, prefer=route).cells, route)
        planner.update(block, 0.9)
        if falls_too:  # and a fall elsewhere: D* Lite's repair runs first
            planner.update([grid.index(39, 39), grid.index(5, 0)], 0.0)
        got = planner.plan(uav, prefer=route).cells
        assert got.size == route.size  # same cost and moves around a 3-cell block
        assert not set(block.tolist()) & set(got.tolist())
        assert np.array_equal(got[15:], route[15:])  # back on the route after the block
        assert np.array_equal(got[:12], route[:12])  # and on it up to the detour
    # a previous route that the UAV is not on is only a preference: still a least-cost plan
    assert planner.plan(uav, prefer=route[20:]).cells.size == route.size


def test_dstar_lite__prefer_is_the_route_itself_when_nothing_on_it_changed():
    grid = SquareGrid(30, 30)
    rng = np.random.default_rng(3)
    p = np.where(rng.random(grid.n_cells) < 0.3, rng.uniform(0, 0.5, grid.n_cells), 0.0)
    risk = RiskMap.from_kill_probability(grid, p)
    planner = DStarLite(risk, 0, 0.0)
    route = planner.plan(grid.n_cells - 1).cells
    off = np.setdiff1d(np.arange(grid.n_cells), route)[:50]
    planner.update(off, np.minimum(risk.p_kill[off] + 0.3, 1.0))  # rises off the route
    got = planner.plan(route[3], prefer=route[3:])
    assert np.array_equal(got.cells, route[3:])
    assert got.cost == pytest.approx(cold_cost(planner.risk, int(route[3]), 0, 0.0), rel=1e-9)


def test_dstar_lite__bad_prefer_is_named(small_risk):
    planner = DStarLite(small_risk, (0, 0))
    with pytest.raises(ValueError, match="not adjacent"):
        planner.plan((2, 3), prefer=[11, 5, 0])
    with pytest.raises(ValueError, match="a cell repeats"):
        planner.plan((2, 3), prefer=[11, 10, 11, 10, 9, 8, 4, 0])
    with pytest.raises(ValueError, match="does not end at the target"):
        planner.plan((2, 3), prefer=[11, 10])
    with pytest.raises(ValueError, match="prefer"):
        planner.plan((2, 3), prefer=[11, 99])
    assert planner.plan((2, 3), prefer=[11, 10, 9, 8, 4, 0]).cells[-1] == 0  # still usable


@settings(max_examples=examples(100), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.integers(0, 2**32 - 1), st.sampled_from([0, 4, 10**9]))
def test_dstar_lite__update_penalty_is_set_penalty_of_the_changed_cells(case, seed, budget):
    """update_penalty(cells, values) after set_penalty or other update_penalty calls holds the
    same penalty as set_penalty of the whole map would, and plans as plan_path(penalty=)."""
    risk, uav, target, c, steps = case
    rng = np.random.default_rng(seed)
    planner = DStarLite(risk, target, c)
    planner._repair_budget = planner._query_budget = planner._penalty_budget = budget
    current = risk
    n = risk.grid.n_cells
    pen = np.zeros(n)
    for cells, newp, _, jump in steps:
        k = int(rng.integers(0, n + 1))
        idx = rng.integers(0, n, k)
        vals = rng.choice([0.0, 0.3, 2.0, 50.0], k)
        planner.update_penalty(idx, vals)
        for i, v in zip(idx.tolist(), vals.tolist(), strict=True):
            pen[i] = v  # a repeated cell takes its last value
        held = planner.penalty
        assert (held is None and not pen.any()) or np.array_equal(held, pen)
        check_penalised_plans(planner, current, {uav, jump} - {target}, target, c, pen)
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        uav = jump


def test_dstar_lite__bad_update_penalty_is_named(small_risk):
    planner = DStarLite(small_risk, (0, 0))
    with pytest.raises(ValueError, match="penalty for cell 3 is -1.0"):
        planner.update_penalty([2, 3], [1.0, -1.0])
    with pytest.raises(ValueError, match="penalty has 3 values for 2 cells"):
        planner.update_penalty([2, 3], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="cells"):
        planner.update_penalty([12], 1.0)
    assert planner.penalty is None  # nothing was set
