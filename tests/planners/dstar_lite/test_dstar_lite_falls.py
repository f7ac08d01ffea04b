"""D* Lite: a few falls left out of the labels and bounded in the guided query.

A teammate leaving a cell drops its §7 penalty there: a fall of one cell, next to the UAV,
at every step. Such falls (at most ``tuning.MAX_DEFERRED_FALLS`` cells since the labels were exact)
are not repaired; the guided query's heuristic is lowered where a route through a fallen cell
could be cheaper (``planners.dstar_lite.frontier.lower_label``). These tests check the plans against cold
solves (cost) and against a planner labelled afresh (moves), on every path the driver takes:
the fall bounded by the query, handed to D* Lite's repair when it may lower the UAV's own
label, and when more falls arrive than the query bounds.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planners.dstar_lite.tuning as tuning
from planners import DStarLite, NoPathError, link_weights, plan_path
from planners.dstar_lite.frontier import lower_label
from planners.dstar_lite.pair_kernels import metric_kind
from planners.dstar_lite.state import PairLabels, QueryWeights
from tests.fuzzing import examples
from tests.oracles import oracle_cost_to_go
from uavthreat_env import RiskMap, SquareGrid


def fresh_plan(risk: RiskMap, origin: int, target: int, c: float):
    """The plan of a planner labelled afresh on ``risk`` (exact pair labels)."""
    return DStarLite(risk, target, c).plan(origin)


def check_exact(planner: DStarLite, risk: RiskMap, origin: int, target: int, c: float):
    """The replan costs what a cold plan_path does, with the fewest moves among such paths."""
    got = planner.plan(origin)
    want = plan_path(risk, origin, target, c)
    assert got.cost == pytest.approx(want.cost, rel=1e-12, abs=1e-12)
    assert len(got.cells) == len(fresh_plan(risk, origin, target, c).cells)
    return got


def corridor():
    """30x30, c = 0.1, P(S) = 0.2 everywhere; the UAV in the corner (29, 29), the target (0, 0):
    the least-cost path is the diagonal."""
    grid = SquareGrid(30, 30)
    risk = RiskMap.from_kill_probability(grid, np.full(grid.n_cells, 0.2))
    return grid, risk, grid.index(29, 29), 0, 0.1


def corridor_report(fall_at: tuple[int, int]):
    """The corridor map planned from the UAV, then one report: P(S) 0.9 around (27, 27) on the
    route ahead, and 0 at ``fall_at``. Returns the planner, the map after the report and the
    fallen cell."""
    grid, risk, uav, target, c = corridor()
    planner = DStarLite(risk, target, c)
    planner.plan(uav)
    rise = disc(grid, 27, 27, 1)
    fall = grid.index(*fall_at)
    cells = rise + [fall]
    newp = [0.9] * len(rise) + [0.0]
    planner.update(cells, newp)
    return planner, risk.with_p_kill(cells, newp), fall


def disc(grid, r0, c0, radius):
    return [
        grid.index(r, c)
        for r in range(grid.rows)
        for c in range(grid.cols)
        if max(abs(r - r0), abs(c - c0)) <= radius
    ]


def test_lower_label_bounds_routes_through_a_fallen_cell():
    """The bound is the label, or the least pair a route through a fallen cell can have."""
    grid = SquareGrid(5, 5)
    gc = np.arange(25, dtype=np.float64)
    gh = np.arange(25, dtype=np.float64) + 0.5
    rows, cols = grid.rows, grid.cols
    kind = metric_kind(grid)
    lab = PairLabels(gc, gh, gc, gh)
    w = np.zeros(25)

    def falls(cells, cost, moves):
        return QueryWeights(w, w, w, cells, np.array(cost, dtype=float), np.array(moves, float))

    none = np.zeros(0, dtype=np.int64)
    assert lower_label(12, lab, falls(none, [], []), cols, kind) == (12.0, 12.5)
    fc = np.array([grid.index(0, 4)])
    # (cost 3.0, moves 1.0 + Chebyshev distance from (2, 2) to (0, 4) = 2)
    assert lower_label(12, lab, falls(fc, [3.0], [1.0]), cols, kind) == (3.0, 3.0)
    # a bound above the label changes nothing; an equal cost with more moves neither
    assert lower_label(12, lab, falls(fc, [13.0], [0.0]), cols, kind) == (12.0, 12.5)
    assert lower_label(12, lab, falls(fc, [12.0], [20.0]), cols, kind) == (12.0, 12.5)
    assert rows == 5


def test_a_fall_next_to_the_uav_is_bounded_by_the_query_and_can_carry_the_route():
    """A rise ahead on the route and a fall next to the UAV that the detour can use: the fall
    is left out of the labels, the query finds the route through it, exactly."""
    grid, _, uav, target, c = corridor()
    planner, current, fall = corridor_report((29, 27))
    assert planner._falls.tolist() == [fall]  # left out of the labels
    got = check_exact(planner, current, uav, target, c)
    assert fall in got.cells.tolist()  # the detour takes the cheaper cell
    assert planner._falls.tolist() == [fall]  # answered by the query, no repair
    assert planner._dstar.queued == 0
    # later plans from elsewhere, and settle(), stay exact
    for origin in (grid.index(29, 26), grid.index(15, 20), grid.index(28, 29)):
        check_exact(planner, current, origin, target, c)
    assert planner.cost_to_go(grid.index(29, 28)) == pytest.approx(
        plan_path(current, grid.index(29, 28), target, c).cost, rel=1e-12
    )
    planner.settle()
    np.testing.assert_allclose(
        [planner.cost_to_go(i) for i in range(grid.n_cells)],
        oracle_cost_to_go(grid, link_weights(current, c), target),
        rtol=1e-9,
        atol=1e-12,
    )
    assert planner._falls.size == 0


def test_a_fall_deep_in_a_side_corridor_lowers_the_bound_of_the_cells_before_it():
    """Two corridors from the UAV (square-4, c = 0): the right one is its route; the left one is
    closed by a near-wall ``f``. A rise on the right and the fall of ``f`` make the left one
    best, but the labels of the left corridor's cells still route back through the UAV's
    costly cell: only the bound of routes through ``f`` lets the query take that corridor
    before the right one's answer."""
    grid = SquareGrid(5, 5, connectivity=4)
    p = np.zeros((5, 5))
    p[1:4, 1:4] = 1.0  # walls between the corridors
    p[2, 0] = 0.99  # f, closing the left corridor
    p[1, 0] = 0.5  # the rest of the left corridor costs what the right one does
    p[1, 4] = 0.5
    p[4, 2] = 0.9  # the UAV's cell: going back through it is dear
    risk = RiskMap.from_kill_probability(grid, p.ravel())
    uav, target, c = grid.index(4, 2), 0, 0.0
    planner = DStarLite(risk, target, c)
    assert planner.plan(uav).cells.tolist()[:2] == [uav, grid.index(4, 3)]
    cells = [grid.index(4, 3), grid.index(2, 0)]
    newp = [0.5, 0.0]
    planner.update(cells, newp)
    assert planner._falls.tolist() == [grid.index(2, 0)]
    current = risk.with_p_kill(cells, newp)
    got = check_exact(planner, current, uav, target, c)
    assert got.cells.tolist()[:3] == [uav, grid.index(4, 1), grid.index(4, 0)]
    assert planner._falls.size == 1  # the query bounded the fall


def test_a_fall_that_may_lower_the_uav_label_goes_to_the_repair():
    """A fall on the route ahead (a cheaper cell the UAV will fly through): a route through it
    can cost less than the UAV's label, so the fall goes to D* Lite's repair."""
    _, _, uav, target, c = corridor()
    planner, current, fall = corridor_report((10, 10))
    assert planner._falls.tolist() == [fall]
    got = check_exact(planner, current, uav, target, c)
    assert fall in got.cells.tolist()
    assert planner._falls.size == 0  # handed to the repair


def test_a_fall_bounded_past_the_query_budget_goes_to_the_repair():
    _, _, uav, target, c = corridor()
    planner, current, _ = corridor_report((29, 27))
    planner._fall_budget = 0  # every bounded query gives way at once
    check_exact(planner, current, uav, target, c)
    assert planner._falls.size == 0


def test_more_falls_than_the_query_bounds_go_to_the_repair_together():
    """Falls pile up over updates (a teammate moving on, step after step, along the bottom row:
    no route through them is cheaper than the UAV's label) until there are more than the query
    bounds: then all of them go to D* Lite's repair."""
    grid, risk, uav, target, c = corridor()
    planner = DStarLite(risk, target, c)
    planner.plan(uav)
    current = risk
    limit = tuning.MAX_DEFERRED_FALLS
    for k in range(limit + 1):
        cell = [grid.index(29, 20 - k)]
        planner.update(cell, 0.05)
        current = current.with_p_kill(cell, 0.05)
        assert planner._falls.size == (k + 1 if k < limit else 0)
        check_exact(planner, current, uav, target, c)
    # a fall that rises again is no longer a fall: it leaves the bounded set
    planner.update([grid.index(5, 5)], 0.0)
    planner.update([grid.index(5, 5)], 0.2)
    assert grid.index(5, 5) not in planner._deferred_falls().tolist()


@st.composite
def fall_scripts(draw):
    """A 16x16 map with zero-risk ground (ties), near-walls whose fall opens a gap, c = 0 or
    0.1, and steps (the UAV flying on along its plan) of a few rises on the plan ahead and one
    or two falls within 4 cells of the UAV, as a teammate leaving a penalised cell next to it."""
    grid = SquareGrid(16, 16)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = grid.n_cells
    p = rng.uniform(0.0, 0.8, n)
    p[rng.random(n) < draw(st.sampled_from([0.0, 0.5]))] = 0.0
    p[rng.random(n) < 0.1] = 1.0
    p[rng.random(n) < 0.15] = 0.99
    target = int(rng.integers(n))
    p[target] = 0.3
    c = draw(st.sampled_from([0.0, 0.1]))
    seeds = rng.integers(0, 2**32 - 1, draw(st.integers(1, 10)))
    return RiskMap.from_kill_probability(grid, p), target, c, seeds, int(rng.integers(n))


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fall_scripts())
def test_replans_after_small_falls_are_exact(case):
    risk, target, c, seeds, uav = case
    grid = risk.grid
    planner = DStarLite(risk, target, c)
    current = risk
    for seed in seeds:
        rng = np.random.default_rng(seed)
        if uav == target:
            break
        try:
            want = plan_path(current, uav, target, c)
        except NoPathError:
            with pytest.raises(NoPathError):
                planner.plan(uav)
            break
        got = planner.plan(uav)
        assert got.cost == pytest.approx(want.cost, rel=1e-9, abs=1e-12)
        ahead = got.cells[2:6]
        r, col = grid.row_col(int(got.cells[1]))
        near = [
            grid.index(r + dr, col + dc)
            for dr in range(-4, 5)
            for dc in range(-4, 5)
            if 0 <= r + dr < grid.rows and 0 <= col + dc < grid.cols
        ]
        falls = rng.choice(near, size=int(rng.integers(1, 3)))
        rises = ahead[rng.random(ahead.size) < 0.7]
        cells = np.concatenate([rises, falls]).astype(np.int64)
        newp = np.concatenate(
            [np.maximum(current.p_kill[rises], rng.uniform(0.5, 1.0, rises.size)),
             current.p_kill[falls] * rng.choice([0.0, 0.1, 0.5], falls.size)]
        )  # fmt: skip
        newp[cells == target] = np.minimum(newp[cells == target], 0.5)
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        uav = int(got.cells[1])
    planner.settle()
    np.testing.assert_allclose(
        [planner.cost_to_go(i) for i in range(current.grid.n_cells)],
        oracle_cost_to_go(current.grid, link_weights(current, c), target),
        rtol=1e-9,
        atol=1e-12,
    )
