"""D* Lite and the warm-started Bellman-Ford against cold planning while the map changes."""

from __future__ import annotations

import doctest
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planners.dstar_lite.pair_kernels as pair_kernels
import planners.dstar_lite.planner as dstar_module
import planners.dstar_lite.tuning as tuning
from planners import (
    DStarLite,
    IncrementalBellmanFord,
    NoPathError,
    link_weights,
    path_from_cells,
    plan_path,
)
from tests.fuzzing import examples
from tests.oracles import geometric_adjacency, oracle_cost, oracle_cost_to_go
from uavthreat_env import HexGrid, RiskMap, SquareGrid

GRID_KINDS = ["square4", "square8", "hex"]


def make_grid(kind: str, rows: int, cols: int):
    if kind == "hex":
        return HexGrid(rows, cols)
    return SquareGrid(rows, cols, connectivity=4 if kind == "square4" else 8)


def cold_cost(risk: RiskMap, origin: int, target: int, c: float) -> float:
    """Cost of a cold plan_path, inf when there is no path."""
    try:
        return plan_path(risk, origin, target, c).cost
    except NoPathError:
        return math.inf


def check_path(risk: RiskMap, path, origin: int, target: int, c: float) -> None:
    """A valid path of distinct adjacent cells whose numbers are those of path_from_cells."""
    cells = path.cells
    assert cells[0] == origin and cells[-1] == target
    assert len(set(cells.tolist())) == len(cells), "a path never repeats a cell"
    ref = path_from_cells(risk, cells, c)  # also checks adjacency
    assert path.cost == pytest.approx(ref.cost, rel=1e-12, abs=1e-12)
    assert path.survival == pytest.approx(ref.survival, rel=1e-12, abs=1e-300)
    assert path.length == pytest.approx(ref.length, rel=1e-12)


def check_penalised_plans(planner, risk, origins, target: int, c: float, pen) -> None:
    """``planner.plan(origin)`` for each origin costs what a cold ``plan_path`` with the standing
    penalty ``pen`` costs (penalty included), or both find no path."""
    for origin in origins:
        try:
            want = plan_path(risk, origin, target, c, penalty=pen if pen.any() else None)
        except NoPathError:
            with pytest.raises(NoPathError):
                planner.plan(origin)
            continue
        got = planner.plan(origin)
        check_path(risk, got, origin, target, c)
        assert got.cost + pen[got.cells[1:]].sum() == pytest.approx(
            want.cost + pen[want.cells[1:]].sum(), rel=1e-9, abs=1e-12
        )


@st.composite
def scenarios(draw, max_side: int = 8):
    """A small map of any grid kind and shape, zero-risk plateaus, walls, and a change script.

    The script is a list of steps; each step reports new P(S) for a few cells (rises and
    falls, to 1 and back to lower values) and then moves the UAV along its current path
    (or makes it jump to a random cell).
    """
    kind = draw(st.sampled_from(GRID_KINDS))
    rows = draw(st.integers(1, max_side))
    cols = draw(st.integers(2 if rows == 1 else 1, max_side))
    grid = make_grid(kind, rows, cols)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = grid.n_cells
    p = rng.uniform(0.0, 0.9, n)
    p[rng.random(n) < draw(st.sampled_from([0.0, 0.5, 0.8]))] = 0.0  # zero-risk plateaus
    p[rng.random(n) < draw(st.sampled_from([0.0, 0.1, 0.25]))] = 1.0  # walls
    origin, target = (int(x) for x in rng.choice(n, size=2, replace=False))
    p[target] = min(p[target], 0.8)
    c = draw(st.sampled_from([0.0, 0.1, 1.0]))
    values = np.array([0.0, 0.0, 0.05, 0.3, 0.9, 1.0, 1.0])
    steps = []
    for _ in range(draw(st.integers(1, 8))):
        k = int(rng.integers(1, max(2, n // 3)))
        cells = rng.integers(0, n, k)
        newp = rng.choice(values, k)
        newp[cells == target] = np.minimum(newp[cells == target], 0.5)
        steps.append((cells, newp, int(rng.integers(0, 3)), int(rng.integers(n))))
    model = draw(st.sampled_from(["latent", "independent"]))
    return RiskMap.from_kill_probability(grid, p, model), origin, target, c, steps


@settings(max_examples=examples(120), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_dstar_lite__same_cost_as_cold_plan_after_changes_and_moves(case):
    risk, uav, target, c, steps = case
    planner = DStarLite(risk, target, c)
    warm_bf = IncrementalBellmanFord(risk.grid, link_weights(risk, c), target)
    current = risk
    for step, (cells, newp, move, jump) in enumerate(steps):
        if step % 3 == 2:  # sometimes settle every label: then all of them are exact
            planner.settle()
            w = link_weights(current, c)
            labels = [planner.cost_to_go(i) for i in range(current.grid.n_cells)]
            np.testing.assert_allclose(
                labels, oracle_cost_to_go(current.grid, w, target), rtol=1e-9, atol=1e-12
            )
        if uav != target:
            want = cold_cost(current, uav, target, c)
            oracle = oracle_cost(current.grid, link_weights(current, c), uav, target)
            assert want == pytest.approx(oracle, rel=1e-9, abs=1e-12)
            if math.isinf(want):
                with pytest.raises(NoPathError):
                    planner.plan(uav)
                assert math.isinf(warm_bf.distance[uav])
            else:
                got = planner.plan(uav)
                check_path(current, got, uav, target, c)
                assert got.cost == pytest.approx(want, rel=1e-9, abs=1e-12)
                bf_cells = warm_bf.path_from(uav)
                bf_path = path_from_cells(current, bf_cells, c)
                assert bf_path.cost == pytest.approx(want, rel=1e-9, abs=1e-12)
                # move == 0: fly one cell along the plan; 1: two cells; 2: jump anywhere
                if move < 2:
                    uav = int(got.cells[min(move + 1, len(got.cells) - 1)])
                else:
                    uav = jump
            if move == 2 and math.isinf(want):
                uav = jump
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        new_w = link_weights(current, c)
        warm_bf.update(cells, new_w[cells])
        assert np.array_equal(planner.risk.p_kill, current.p_kill)
        assert np.array_equal(planner.weights, new_w)


@pytest.mark.parametrize("kind", GRID_KINDS)
def test_dstar_lite__heuristic_moves_is_the_hop_distance(kind):
    """moves(a, b) equals the least number of moves (networkx BFS on geometric adjacency)."""
    grid = make_grid(kind, 6, 7)
    graph = nx.DiGraph(geometric_adjacency(grid))
    hops = dict(nx.all_pairs_shortest_path_length(graph))
    code = pair_kernels.metric_kind(grid)
    for a in range(grid.n_cells):
        for b in range(grid.n_cells):
            assert pair_kernels.moves(a, b, grid.cols, code) == hops[a][b], (a, b)


@pytest.mark.parametrize("kind", GRID_KINDS)
def test_dstar_lite__zero_cost_cycle_after_a_rise(kind):
    """A zero-risk plateau around the UAV: a rise must not leave the plateau's old labels."""
    grid = make_grid(kind, 5, 6)
    p = np.zeros(grid.n_cells)
    target = grid.index(0, 5)
    uav = grid.index(4, 0)
    planner = DStarLite(RiskMap.from_kill_probability(grid, p), target)
    assert planner.plan(uav).cost == 0.0
    # Wall off the target but for one risky gap: every plateau label must rise.
    wall = [grid.index(r, 4) for r in range(5)] + [grid.index(1, 5), grid.index(1, 3)]
    newp = np.ones(len(wall))
    newp[0] = 0.5  # the gap at (0, 4)
    planner.update(wall, newp)
    current = RiskMap.from_kill_probability(grid, p).with_p_kill(wall, newp)
    got = planner.plan(uav)
    assert got.cost == pytest.approx(cold_cost(current, uav, target, 0.0))
    assert got.cost == pytest.approx(-math.log(0.5))


def test_dstar_lite__local_change_far_behind_the_uav_is_cheap():
    """After the first plan, a change that does not touch the UAV's labels expands few cells."""
    grid = SquareGrid(40, 40)
    rng = np.random.default_rng(3)
    p = np.where(rng.random(grid.n_cells) < 0.3, rng.uniform(0, 0.5, grid.n_cells), 0.0)
    risk = RiskMap.from_kill_probability(grid, p)
    planner = DStarLite(risk, (0, 0), c=0.1)
    first = planner.plan((20, 20))
    first_work = planner.expanded
    planner.update([grid.index(39, 39)], [0.9])  # far behind the UAV, not on any path it needs
    second = planner.plan((20, 20))
    assert second.cost == pytest.approx(first.cost)
    assert planner.expanded < first_work / 10
    # moving along the path needs no new search at all
    planner.plan(int(first.cells[1]))
    assert planner.expanded <= 2


def test_dstar_lite__lowering_the_least_weight_rekeys_the_queue():
    """A fall below the initial least weight lowers the heuristic: the result stays optimal."""
    grid = SquareGrid(12, 12)
    risk = RiskMap.from_kill_probability(grid, 0.3)
    planner = DStarLite(risk, (0, 0), c=0.1)
    planner.plan((11, 11))
    hscale = planner._dstar.hscale
    cells = [grid.index(r, 11 - r) for r in range(12)]  # a free diagonal band
    planner.update(cells, 0.0)
    assert planner._dstar.hscale < hscale
    current = risk.with_p_kill(cells, 0.0)
    for uav in [(11, 11), (5, 5), (11, 0)]:
        got = planner.plan(uav)
        assert got.cost == pytest.approx(cold_cost(current, grid.index(*uav), 0, 0.1))


def test_dstar_lite__path_numbers_match_path_from_cells_and_origin_risk():
    grid = HexGrid(4, 5)
    p = np.linspace(0.0, 0.6, grid.n_cells)
    risk = RiskMap.from_kill_probability(grid, p)
    planner = DStarLite(risk, 0)
    path = planner.plan((3, 4))
    check_path(risk, path, grid.index(3, 4), 0, 0.0)
    assert path.survival < math.exp(-path.cost)  # the origin's own risk counts in Eq. 3


def test_dstar_lite__unreachable_then_reopened():
    grid = SquareGrid(3, 3, connectivity=4)
    planner = DStarLite(RiskMap.from_kill_probability(grid, 0.0), (0, 0))
    wall = [1, 3, 4]
    planner.update(wall, 1.0)
    with pytest.raises(NoPathError, match="no path"):
        planner.plan((2, 2))
    planner.update([1], 0.2)  # reopen (0, 1): 8 -> 5 -> 2 -> 1 -> 0
    assert planner.plan((2, 2)).cost == pytest.approx(-math.log(0.8))


def test_dstar_lite__docstring_example_runs():
    result = doctest.testmod(dstar_module, verbose=False)
    assert result.attempted > 0 and result.failed == 0


@pytest.fixture
def small_risk():
    return RiskMap.from_kill_probability(SquareGrid(3, 4), 0.1)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"risk": "map"}, ValueError, "risk="),
        ({"c": -1.0}, ValueError, "c=-1.0"),
        ({"c": "x"}, ValueError, "c='x'"),
        ({"target": (5, 0)}, ValueError, "target=\\(5, 0\\)"),
        ({"target": 12}, ValueError, "target=12"),
        ({"target": 1.5}, ValueError, "target=1.5"),
    ],
)
def test_dstar_lite__bad_constructor_input_is_named(small_risk, kwargs, error, match):
    args = {"risk": small_risk, "target": (0, 0), "c": 0.0} | kwargs
    with pytest.raises(error, match=match):
        DStarLite(**args)


def test_dstar_lite__impassable_target_is_refused(small_risk):
    risk = small_risk.with_p_kill([0], 1.0)
    with pytest.raises(NoPathError, match="P\\(S\\) = 1"):
        DStarLite(risk, (0, 0))


@pytest.mark.parametrize(
    ("origin", "match"),
    [
        ((0, 0), "is the target"),
        ((3, 0), "origin=\\(3, 0\\)"),
        (-1, "origin=-1"),
        ("a", "origin='a'"),
    ],
)
def test_dstar_lite__bad_origin_is_named(small_risk, origin, match):
    planner = DStarLite(small_risk, (0, 0))
    with pytest.raises(ValueError, match=match):
        planner.plan(origin)


@pytest.mark.parametrize(
    ("cells", "p_kill", "match"),
    [
        ([12], 0.5, "cells has cell id 12 outside"),
        ([-1], 0.5, "cells has cell id -1 outside"),
        ([0.5], 0.5, "cells has entries of type float64"),
        ([1, 2], [0.5, 0.5, 0.5], "3 values for 2 cells"),
        ([1], 1.5, "1.5"),
        ([1], -0.1, "-0.1"),
        ([1], float("nan"), "nan"),
        ([1], "high", "p_kill='high'"),
    ],
)
def test_dstar_lite__bad_update_is_named_and_changes_nothing(small_risk, cells, p_kill, match):
    planner = DStarLite(small_risk, (0, 0))
    before = planner.plan((2, 3)).cost
    with pytest.raises(ValueError, match=match):
        planner.update(cells, p_kill)
    assert np.array_equal(planner.risk.p_kill, small_risk.p_kill)
    assert planner.plan((2, 3)).cost == before


def test_dstar_lite__repeated_cell_takes_the_last_value(small_risk):
    planner = DStarLite(small_risk, (0, 0))
    planner.update([5, 5], [1.0, 0.0])
    assert planner.risk.p_kill[5] == 0.0
    assert planner.weights[5] == 0.0


def test_dstar_lite__a_rise_right_after_the_first_plan_is_cheap():
    """The first plan labels every cell, so a rise that lifts the UAV's cost is repaired locally."""
    grid = SquareGrid(60, 60)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    uav = grid.index(55, 55)
    ring = [
        grid.index(55 + dr, 55 + dc)
        for dr in range(-3, 4)
        for dc in range(-3, 4)
        if (dr, dc) != (0, 0)
    ]
    planner = DStarLite(risk, (0, 0), c=0.1)
    planner.plan(uav)
    assert planner.cost_to_go((59, 0)) == pytest.approx(5.9)  # exact far from the UAV's route
    planner.update(ring, 0.5)
    got = planner.plan(uav)
    assert got.cost == pytest.approx(cold_cost(risk.with_p_kill(ring, 0.5), uav, 0, 0.1))
    # plain D* Lite would extend its search over most of the map (thousands of cells)
    assert 0 < planner.expanded < 300
    assert planner.settle() >= 0  # settle() after updates still runs and keeps the labels exact
    assert planner.cost_to_go((59, 0)) == pytest.approx(5.9)


def test_dstar_lite__updates_before_the_first_plan_set_the_weights():
    grid = HexGrid(9, 12)
    rng = np.random.default_rng(8)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.6, grid.n_cells))
    planner = DStarLite(risk, 3, c=0.05)
    cells = rng.choice(grid.n_cells, 30, replace=False)
    planner.update(cells, 0.97)
    planner.update(cells[:10], 0.0)
    changed = risk.with_p_kill(cells, 0.97).with_p_kill(cells[:10], 0.0)
    np.testing.assert_array_equal(planner.weights, link_weights(changed, 0.05))
    for origin in (100, 50, 7):
        assert planner.plan(origin).cost == pytest.approx(cold_cost(changed, origin, 3, 0.05))


def test_dstar_lite__own_search_when_the_bucket_queue_gives_up(monkeypatch):
    import planners.buckets as buckets

    grid = SquareGrid(10, 13)
    rng = np.random.default_rng(9)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.8, grid.n_cells))
    monkeypatch.setattr(buckets, "MAX_TAKES_PER_CELL", 0)
    planner = DStarLite(risk, 0, c=0.0)
    assert planner.plan(129).cost == pytest.approx(cold_cost(risk, 129, 0, 0.0))
    assert planner.expanded > 0
    planner.update(np.arange(40, 60), 0.9)
    assert planner.plan(129).cost == pytest.approx(
        cold_cost(risk.with_p_kill(np.arange(40, 60), 0.9), 129, 0, 0.0)
    )


@pytest.mark.parametrize("repair_budget", [0, 3, 40])
def test_dstar_lite__work_bound_falls_back_to_a_relabelling_exactly(repair_budget):
    """Past the repair bound the whole map is labelled afresh; every answer stays exact."""
    grid = SquareGrid(30, 30)
    rng = np.random.default_rng(11)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.5, grid.n_cells))
    planner = DStarLite(risk, (0, 0), c=0.0)
    planner.plan(899)
    planner._repair_budget = repair_budget
    current = risk
    for step in range(4):
        cells = rng.choice(grid.n_cells, 25, replace=False)
        p = rng.uniform(0, 0.95, 25) if step % 2 else np.full(25, 0.0)
        planner.update(cells, p)
        current = current.with_p_kill(cells, p)
        uav = int(rng.integers(1, grid.n_cells))
        assert planner.plan(uav).cost == pytest.approx(cold_cost(current, uav, 0, 0.0), abs=1e-12)
        if repair_budget == 0:  # every repair falls back: every label is exact afterwards
            for cell in (5, 450, 899):
                assert planner.cost_to_go(cell) == pytest.approx(cold_cost(current, cell, 0, 0.0))


@st.composite
def rising_scenarios(draw, max_side: int = 9):
    """A small map with zero-risk plateaus and walls, and a script of reports that only raise
    P(S) (to walls too), each followed by a move of the UAV or a jump."""
    kind = draw(st.sampled_from(GRID_KINDS))
    rows = draw(st.integers(2, max_side))
    cols = draw(st.integers(2, max_side))
    grid = make_grid(kind, rows, cols)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = grid.n_cells
    p = rng.uniform(0.0, 0.6, n)
    p[rng.random(n) < draw(st.sampled_from([0.0, 0.5, 0.9]))] = 0.0
    p[rng.random(n) < draw(st.sampled_from([0.0, 0.15]))] = 1.0
    origin, target = (int(x) for x in rng.choice(n, size=2, replace=False))
    p[target] = min(p[target], 0.5)
    c = draw(st.sampled_from([0.0, 0.1]))
    steps = []
    for _ in range(draw(st.integers(1, 6))):
        cells = rng.integers(0, n, int(rng.integers(1, max(2, n // 4))))
        steps.append((cells, rng.choice([0.3, 0.6, 0.9, 1.0], cells.size), int(rng.integers(n))))
    return RiskMap.from_kill_probability(grid, p), origin, target, c, steps


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rising_scenarios(), st.sampled_from([0, 5, 10**9]))
def test_dstar_lite__rises_alone_are_exact_by_the_guided_query(case, budget):
    """Reports that only raise P(S) are answered by the query guided by the old labels (or,
    past its work bound, by a relabelling): every plan and every cost_to_go is exact."""
    risk, uav, target, c, steps = case
    planner = DStarLite(risk, target, c)
    planner._query_budget = budget
    current = risk
    if uav != target and math.isfinite(cold_cost(risk, uav, target, c)):
        planner.plan(uav)
    else:
        planner.settle()
    for cells, newp, jump in steps:
        newp = np.maximum(newp, current.p_kill[cells])  # a rise (or no change) everywhere
        newp[cells == target] = np.minimum(newp[cells == target], 0.5)
        newp = np.maximum(newp, current.p_kill[cells])
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        w = link_weights(current, c)
        for origin in {uav, jump} - {target}:
            want = oracle_cost(current.grid, w, origin, target)
            if math.isinf(want):
                with pytest.raises(NoPathError):
                    planner.plan(origin)
                continue
            got = planner.plan(origin)
            check_path(current, got, origin, target, c)
            assert got.cost == pytest.approx(want, rel=1e-9, abs=1e-12)
        cell = int(jump)
        want = oracle_cost_to_go(current.grid, w, target)[cell]
        assert planner.cost_to_go(cell) == pytest.approx(want, rel=1e-9, abs=1e-12)
        uav = jump
    planner.settle()  # folds the rises: every label exact
    np.testing.assert_allclose(
        [planner.cost_to_go(i) for i in range(current.grid.n_cells)],
        oracle_cost_to_go(current.grid, link_weights(current, c), target),
        rtol=1e-9,
        atol=1e-12,
    )


def test_dstar_lite__a_rise_on_the_route_near_the_target_is_a_small_query():
    """c = 0 and a rise around the UAV near the target: the labels of most of the map change
    (every route passes there), but the replan only searches around the UAV."""
    grid = SquareGrid(80, 80)
    rng = np.random.default_rng(5)
    p = np.where(rng.random(grid.n_cells) < 0.5, rng.uniform(0, 0.6, grid.n_cells), 0.0)
    risk = RiskMap.from_kill_probability(grid, p)
    planner = DStarLite(risk, (0, 0), c=0.0)
    uav = grid.index(4, 4)
    planner.plan(uav)
    ring = [grid.index(r, c) for r in range(0, 9) for c in range(0, 9) if (r, c) != (0, 0)]
    newp = np.maximum(risk.p_kill[ring], 0.5)
    planner.update(ring, newp)
    current = risk.with_p_kill(ring, newp)
    got = planner.plan(uav)
    assert got.cost == pytest.approx(cold_cost(current, uav, 0, 0.0), rel=1e-9)
    assert 0 < planner.expanded < 200
    # a fall after the rises hands them to D* Lite's own repair: still exact
    planner.update([grid.index(2, 2)], 0.0)
    current = current.with_p_kill([grid.index(2, 2)], 0.0)
    assert planner.plan(uav).cost == pytest.approx(cold_cost(current, uav, 0, 0.0), rel=1e-9)


@pytest.mark.parametrize(
    ("fall_cols", "queries"),
    [
        (range(0, 9), 1),  # lowers the labels left of the wall only: the query read none
        (range(24, 33), 2),  # lowers the UAV's own label: the query is run again on the repair
    ],
)
def test_dstar_lite__a_query_is_rerun_only_if_the_repair_changed_labels_it_read(
    monkeypatch, fall_cols, queries
):
    """A rise on the UAV's route and a fall elsewhere in one report (c = 0): the guided query
    answers, the fall's repair runs as far as that answer needs (its keys are below it), and
    the query is run again only when the repair changed labels the query read. Exact either
    way, and the labels stay valid for later plans. (Nine fallen cells: more than the query
    bounds itself, so they go to D* Lite's repair.)"""
    grid = SquareGrid(40, 40)
    p = np.zeros((40, 40))
    p[2, :] = 0.3  # every route crosses this band
    p[3:, 18:23] = 1.0  # a wall parts the map below the band
    risk = RiskMap.from_kill_probability(grid, p.ravel())
    planner = DStarLite(risk, (0, 0), 0.0)
    uav = grid.index(39, 39)
    route = planner.plan(uav).cells
    calls = []
    query = planner._query
    monkeypatch.setattr(planner, "_query", lambda *a, **k: calls.append(1) or query(*a, **k))
    fall = [grid.index(2, col) for col in fall_cols]
    assert len(fall) > tuning.MAX_DEFERRED_FALLS
    cells = [int(x) for x in route[2:5]] + fall
    newp = [0.9, 0.9, 0.9] + [0.2] * len(fall)
    planner.update(cells, newp)
    current = risk.with_p_kill(cells, newp)
    got = planner.plan(uav)
    check_path(current, got, uav, 0, 0.0)
    assert got.cost == pytest.approx(cold_cost(current, uav, 0, 0.0), rel=1e-12)
    assert len(calls) == queries
    for origin in (uav, grid.index(30, 5), grid.index(10, 30)):
        assert planner.plan(origin).cost == pytest.approx(
            cold_cost(current, origin, 0, 0.0), rel=1e-12
        )


@settings(max_examples=examples(120), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.integers(0, 2**32 - 1), st.sampled_from([0, 4, 10**9]))
def test_dstar_lite__penalised_plans_match_plan_path_with_the_penalty(case, seed, budget):
    """plan(origin, penalty) after any reports costs what plan_path(..., penalty=) does on the
    current map (Path.cost on the plain map), within the work bound or past it."""
    risk, uav, target, c, steps = case
    rng = np.random.default_rng(seed)
    planner = DStarLite(risk, target, c)
    planner._query_budget = planner._penalty_budget = budget
    current = risk
    n = risk.grid.n_cells
    for cells, newp, _, jump in steps:
        pen = np.where(rng.random(n) < 0.4, rng.choice([0.0, 0.3, 2.0, 50.0], n), 0.0)
        for origin in {uav, jump} - {target}:
            try:
                want = plan_path(current, origin, target, c, penalty=pen)
            except NoPathError:
                with pytest.raises(NoPathError):
                    planner.plan(origin, penalty=pen)
                continue
            got = planner.plan(origin, penalty=pen)
            check_path(current, got, origin, target, c)
            penalised = got.cost + pen[got.cells[1:]].sum()
            assert penalised == pytest.approx(
                want.cost + pen[want.cells[1:]].sum(), rel=1e-9, abs=1e-12
            )
            plain = planner.plan(origin)  # and the plain plan after it is still exact
            assert plain.cost == pytest.approx(cold_cost(current, origin, target, c), rel=1e-9)
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        uav = jump


def test_dstar_lite__bad_penalty_is_named(small_risk):
    planner = DStarLite(small_risk, (0, 0))
    with pytest.raises(ValueError, match="penalty has 3 entries"):
        planner.plan((2, 3), penalty=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="penalty must be finite and >= 0"):
        planner.plan((2, 3), penalty=np.full(12, -1.0))


@settings(max_examples=examples(120), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.integers(0, 2**32 - 1), st.sampled_from([0, 4, 10**9]))
def test_dstar_lite__standing_penalty_matches_plan_path_with_the_penalty(case, seed, budget):
    """set_penalty(pen) then reports and new penalties (rises and falls of both, as a team's
    replans make them): every plan costs what plan_path(..., penalty=pen) does on the current
    map, Path.cost and weights stay plain, within the work bounds or past them."""
    risk, uav, target, c, steps = case
    rng = np.random.default_rng(seed)
    planner = DStarLite(risk, target, c)
    planner._repair_budget = planner._query_budget = planner._penalty_budget = budget
    current = risk
    n = risk.grid.n_cells
    pen = np.zeros(n)
    for cells, newp, _, jump in steps:
        # a new penalty: some cells keep theirs, some lose it, some gain one
        keep = rng.random(n) < 0.5
        pen = np.where(
            keep, pen, np.where(rng.random(n) < 0.4, rng.choice([0.3, 2.0, 50.0], n), 0.0)
        )
        planner.set_penalty(pen if pen.any() or rng.random() < 0.5 else None)
        assert np.array_equal(planner.weights, link_weights(current, c))
        check_penalised_plans(planner, current, {uav, jump} - {target}, target, c, pen)
        planner.update(cells, newp)
        current = current.with_p_kill(cells, newp)
        uav = jump


def test_dstar_lite__bad_standing_penalty_is_named(small_risk):
    planner = DStarLite(small_risk, (0, 0))
    with pytest.raises(ValueError, match="penalty has 3 entries"):
        planner.set_penalty([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="penalty must be finite and >= 0"):
        planner.set_penalty(np.full(12, -1.0))
