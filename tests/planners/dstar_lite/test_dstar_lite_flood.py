"""D* Lite: the guided query's flood of a plateau of free moves (weight 0, c = 0).

With ``c = 0`` the zero-risk cells are free moves. When a report cuts a plateau of them off its
cheapest way out, every cell of the plateau has a heuristic (its old label) below the new
optimum, and the guided A* must settle all of them; it floods the plateau breadth first
instead (``planners.dstar_lite.flood.flood_plateau``). These tests check plans made through floods against cold
solves (cost) and against a planner labelled afresh (fewest moves), on square-8, square-4 and
hex grids, with previous routes and standing penalties, and on the flood's other exits: a flood
dropped at a clean route, one that reaches the target, and one whose moves out do not fit.
"""

from __future__ import annotations

from unittest import mock

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planners.dstar_lite.flood as flood_module
import planners.dstar_lite.query as query_module
import planners.dstar_lite.tuning as tuning
from planners import DStarLite, NoPathError, link_weights, plan_path
from planners.dstar_lite.state import Query, QueryWeights
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, SquareGrid

# Flood at the first cell at cost 0 (the UAV's own), with no clean-route checks.
FORCE = {"FLOOD_AFTER": 1, "FLOOD_AHEAD": 0, "FLOOD_LEAST": 1, "FLOOD_CHECK": 1 << 40}


class FloodSpy:
    """Records the number of cells each guided query flooded."""

    def __init__(self):
        self.flooded: list[int] = []
        self._real = query_module.answer_query

    def __call__(self, *args):
        out = self._real(*args)
        self.flooded.append(int(out[3]))
        return out


def spying():
    spy = FloodSpy()
    return spy, mock.patch.object(query_module, "answer_query", spy)


def fresh_moves(risk: RiskMap, origin: int, target: int, c: float, pen=None) -> int:
    """Moves of the plan of a planner labelled afresh (exact pair labels: fewest moves among
    the least-cost paths)."""
    planner = DStarLite(risk, target, c)
    if pen is not None:
        planner.set_penalty(pen)
    return len(planner.plan(origin).cells) - 1


def penalised_cost(risk: RiskMap, cells, c: float, pen) -> float:
    lw = link_weights(risk, c)
    steps = np.asarray(cells[1:])
    return float((lw[steps] + (0.0 if pen is None else pen[steps])).sum())


def check_exact(planner, risk, origin, target, c, pen=None, prefer=None):
    """The replan costs what a cold plan_path does (with the penalty), with the fewest moves
    among such paths, and is a walk of adjacent cells from the origin to the target. (The
    moves of a planner labelled afresh bound them: equal sums of weights taken in another order
    can differ in their last bit, so a path of a few moves fewer may tie within rounding.)"""
    got = planner.plan(origin, prefer=prefer)
    want = plan_path(risk, origin, target, c, penalty=pen)
    mine = penalised_cost(risk, got.cells, c, pen)
    ref = penalised_cost(risk, want.cells, c, pen)
    assert mine == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert len(got.cells) - 1 <= fresh_moves(risk, origin, target, c, pen)
    grid = risk.grid
    assert got.cells[0] == origin and got.cells[-1] == target
    for a, b in zip(got.cells[:-1], got.cells[1:], strict=True):
        assert int(b) in set(grid.neighbors[int(a)].tolist())
    assert np.unique(got.cells).size == len(got.cells)
    # the free moves are kept with the weights (a flood's marks are other non-zero values)
    np.testing.assert_array_equal(planner._queries.free != 0, planner._map.w_now == 0.0)
    return got


def sealed_plateau(rows: int, cols: int):
    """Zero risk everywhere but a wall of P(S) = 0.3 across the middle row, open at its two
    last columns: the UAV's plateau (below the wall) leaves it through that gap at no cost.
    Returns the grid, the map, the UAV, the target and the gap's cells."""
    grid = SquareGrid(rows, cols)
    p = np.zeros((rows, cols))
    wall = rows // 2
    p[wall, : cols - 2] = 0.3
    risk = RiskMap.from_kill_probability(grid, p)
    gap = [grid.index(wall, cols - 2), grid.index(wall, cols - 1)]
    return grid, risk, grid.index(rows - 2, 2), 0, gap


def test_a_plateau_cut_off_its_way_out_is_flooded_and_the_plan_is_exact():
    """The gap rises above the wall's cost: the whole plateau below the wall must be settled.
    With the default thresholds, on a plateau larger than the flood's trigger, the query
    floods it, and the plan crosses the wall at its least cost with the fewest moves."""
    grid, risk, uav, target, gap = sealed_plateau(300, 300)
    planner = DStarLite(risk, target, 0.0)
    first = planner.plan(uav)
    assert set(gap) & set(first.cells.tolist())  # through the gap, at no cost
    assert first.cost == 0.0
    planner.update(gap, 0.9)
    spy, patch = spying()
    with patch:
        got = check_exact(planner, risk.with_p_kill(gap, [0.9, 0.9]), uav, target, 0.0)
    plateau = 149 * 300  # rows below the wall
    assert max(spy.flooded) >= plateau - 300
    assert got.cost == pytest.approx(-np.log(0.7))


def test_without_the_flood_the_same_replan_gives_way_to_a_relabelling():
    """The flood is what keeps the replan local: with it turned off the query expands the
    plateau one cell at a time, passes its work bound and the planner relabels the map."""
    grid, risk, uav, target, gap = sealed_plateau(300, 300)
    after = risk.with_p_kill(gap, [0.9, 0.9])
    seen = {}
    for name in ("flood", "none"):
        planner = DStarLite(risk, target, 0.0)
        planner.plan(uav)
        planner.update(gap, 0.9)
        relabel = mock.patch.object(planner, "_settle_fresh", wraps=planner._settle_fresh)
        # no flood: both of its triggers out of reach
        after_n = 4096 if name == "flood" else 10**12
        with mock.patch.object(tuning, "FLOOD_AFTER", after_n):
            if name == "none":
                planner._queries.n_free = 10**15
            spy, patch = spying()
            with patch, relabel as relabelled:
                check_exact(planner, after, uav, target, 0.0)
        seen[name] = (max(spy.flooded), relabelled.call_count)
    assert seen["flood"][0] > 40000 and seen["flood"][1] == 0
    assert seen["none"] == (0, 1)


def test_keys_that_stay_on_equal_cost_routes_do_not_flood():
    """A rise on the plateau itself that equal-cost routes walk around: the query's keys stay
    at the labelled route's moves, so it follows them instead of flooding (the flood would
    settle all of the plateau)."""
    grid = SquareGrid(150, 150)
    risk = RiskMap.from_kill_probability(grid, np.zeros(grid.n_cells))
    uav, target = grid.index(149, 75), grid.index(0, 75)
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    block = [grid.index(140, c) for c in range(70, 81)]
    planner.update(block, 0.5)
    spy, patch = spying()
    with patch:
        check_exact(planner, risk.with_p_kill(block, 0.5), uav, target, 0.0)
    assert spy.flooded and max(spy.flooded) == 0


def run_flood(planner: DStarLite, origin: int, check: int = 1 << 40):
    """``planners.dstar_lite.flood.flood_plateau`` from ``origin`` on a planner's arrays (a fresh
    query id and flood mark, ``planner._queries.fep``); returns its result, the query's scratch
    and its heap (left as the flood filled it)."""
    queries = planner._queries
    queries.qid += 1
    queries.fep += 1
    scratch, heap, route, flood = queries.arrays
    none = np.zeros(0, dtype=np.int64)
    # the flood starts from a cell the search took: here the start, at (0, 0)
    scratch.ac[origin], scratch.ah[origin], scratch.pred[origin] = 0.0, 0.0, -1
    scratch.seen[origin] = scratch.closed[origin] = queries.qid
    q = Query(
        origin, planner.target, queries.qid, -1, queries.fep, queries.metric, 0, 0, 0, 0, 0, check
    )
    wts = QueryWeights(
        planner._map.w_now, queries.no_penalty, planner._dstar.w, none, np.zeros(0), np.zeros(0)
    )
    got = flood_module.flood_plateau(
        origin, 0, wts, planner._dstar.labels, queries.grid_args, scratch, heap, route, flood, q
    )
    return int(got), scratch, heap


def free_distances(grid, free, origin):
    """Fewest moves from ``origin`` to each cell it reaches through free cells (networkx)."""
    g = nx.Graph()
    for u in range(grid.n_cells):
        for v in grid.neighbors[u]:
            if v >= 0 and (free[u] or u == origin) and (free[v] or v == origin):
                g.add_edge(u, int(v))
    g.add_node(origin)
    return nx.single_source_shortest_path_length(g, origin)


def test_a_complete_flood_settles_the_plateau_breadth_first_and_offers_its_way_out():
    """Levels are the fewest moves through free cells (networkx), every plateau cell is
    flooded once, the cells next to it are queued at (their weight, level + 1) with a
    flooded predecessor, and the marks are undone by unflood."""
    grid, risk, uav, target, gap = sealed_plateau(24, 24)
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    planner.update(gap, 0.9)
    free = planner._queries.free.copy()
    want = free_distances(grid, free, uav)
    got, scratch, heap = run_flood(planner, uav)
    flood = planner._queries.arrays[3]
    assert got == len(want)
    cells = flood.cells[:got]
    assert sorted(cells.tolist()) == sorted(want)
    assert all(flood.level[c] == want[int(c)] for c in cells)
    assert (np.diff(flood.level[cells]) >= 0).all()  # breadth-first order
    assert (planner._queries.free[cells] == planner._queries.fep).all()
    ac, ah, pred, qc, qmeta = scratch.ac, scratch.ah, scratch.pred, heap.cells, heap.size
    queued = qc[: qmeta[0]]
    wall = grid.rows // 2
    assert set(queued.tolist()) == {grid.index(wall, c) for c in range(grid.cols)}
    for v in queued:
        level = min(want[int(u)] for u in grid.neighbors[v] if u >= 0 and int(u) in want)
        assert (ac[v], ah[v]) == (planner._map.w_now[v], level + 1)
        assert int(pred[v]) in want and flood.level[pred[v]] == level
    flood_module.unflood(flood, planner._queries.fep, got)
    np.testing.assert_array_equal(planner._queries.free, free)
    heap.slot[queued] = -1
    qmeta[0] = 0


def test_a_flood_that_reaches_the_target_is_dropped():
    """The target on the flooded plateau: the flood is dropped (-cells) with its marks undone,
    and nothing is queued; the A* then finds the target itself."""
    grid, risk, uav, target, gap = sealed_plateau(20, 20)
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    free = planner._queries.free.copy()
    got, scratch, heap = run_flood(planner, grid.index(3, 17))
    assert got < 0
    np.testing.assert_array_equal(planner._queries.free, free)
    assert heap.size[0] == 0
    planner.update([grid.index(1, 15)], 0.5)
    with mock.patch.multiple(tuning, **FORCE):
        check_exact(
            planner, risk.with_p_kill([grid.index(1, 15)], 0.5), grid.index(3, 17), target, 0.0
        )


def test_a_flood_whose_moves_out_do_not_fit_its_list_offers_them_in_a_second_pass():
    """A checkerboard of free cells (joined by diagonal moves) has more moves out of the flood
    than the top of its cell list holds: the flood finds them by a second pass over its cells,
    queues each cell next to it at its least pair, and the plan stays exact."""
    grid = SquareGrid(16, 16)
    r, c = np.indices((16, 16))
    p = np.where((r + c) % 2 == 0, 0.0, 0.2)
    risk = RiskMap.from_kill_probability(grid, p.ravel())
    uav, target = grid.index(14, 14), 0
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    cells = [grid.index(1, 1), grid.index(2, 2)]
    planner.update(cells, 0.9)
    free = planner._queries.free.copy()
    want = free_distances(grid, free, uav)
    got, scratch, heap = run_flood(planner, uav)
    flood = planner._queries.arrays[3]
    assert got == len(want) == (free == 1).sum() - 1  # all but the target, cut off by (1, 1)
    ac, ah, qc, qmeta = scratch.ac, scratch.ah, heap.cells, heap.size
    queued = qc[: qmeta[0]]
    assert set(queued.tolist()) == set(np.flatnonzero(free == 0).tolist())
    for v in queued:
        level = min(want[int(u)] for u in grid.neighbors[v] if u >= 0 and int(u) in want)
        assert (ac[v], ah[v]) == (planner._map.w_now[v], level + 1)
    flood_module.unflood(flood, planner._queries.fep, got)
    heap.slot[queued] = -1
    qmeta[0] = 0
    with mock.patch.multiple(tuning, **FORCE):
        check_exact(planner, risk.with_p_kill(cells, 0.9), uav, target, 0.0)


@pytest.mark.parametrize("after", [1, 8])
def test_a_plateau_entered_at_a_cost_and_from_every_side_is_flooded_exactly(after):
    """The UAV in a ring of risky cells on the sealed plateau: the plateau costs the ring's
    weight from the UAV, and is entered from every side of the ring: before the flood (free
    cells the search took, ``after`` of them) and after it (ways in found later lower it).
    Without either, the plan takes more moves than the fewest."""
    grid, risk, _, target, gap = sealed_plateau(24, 24)
    p = risk.p_kill.reshape(24, 24).copy()
    p[17:20, 11:14] = 0.2
    uav = grid.index(18, 12)
    risk = RiskMap.from_kill_probability(grid, p.ravel())
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    planner.update(gap, 0.9)
    with mock.patch.multiple(tuning, **{**FORCE, "FLOOD_AFTER": after}):
        spy, patch = spying()
        with patch:
            got = check_exact(planner, risk.with_p_kill(gap, [0.9, 0.9]), uav, target, 0.0)
    assert spy.flooded[0] > 200
    assert got.cost == pytest.approx(-np.log(0.8) - np.log(0.7))


def test_a_flood_that_finds_a_clean_route_is_dropped():
    """A second way out of the plateau, far from the risen gap: the flood's first check meets a
    cell whose labelled route is clean, drops the flood, and the A* plans exactly."""
    grid, risk, uav, target, gap = sealed_plateau(30, 30)
    p = risk.p_kill.copy()
    p[grid.index(15, 0)] = 0.0  # a second gap, at the far end of the wall
    risk = RiskMap.from_kill_probability(grid, p)
    planner = DStarLite(risk, target, 0.0)
    planner.plan(uav)
    planner.update(gap, 0.9)
    free = planner._queries.free.copy()
    got, scratch, heap = run_flood(planner, uav, check=2)
    assert 0 < -got <= 1 + grid.max_degree  # dropped at its first check
    np.testing.assert_array_equal(planner._queries.free, free)
    assert heap.size[0] == 0
    with mock.patch.multiple(tuning, FLOOD_AFTER=1, FLOOD_AHEAD=0, FLOOD_LEAST=1, FLOOD_CHECK=2):
        check_exact(planner, risk.with_p_kill(gap, [0.9, 0.9]), uav, target, 0.0)


@st.composite
def plateau_scripts(draw):
    kind = draw(st.sampled_from(["square8", "square4", "hex"]))
    rows = draw(st.integers(5, 11))
    cols = draw(st.integers(5, 11))
    grid = (
        HexGrid(rows, cols)
        if kind == "hex"
        else SquareGrid(rows, cols, 8 if kind == "square8" else 4)
    )
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    p = np.where(rng.random(grid.n_cells) < 0.65, 0.0, rng.choice([0.1, 0.3, 0.6], grid.n_cells))
    target = draw(st.integers(0, grid.n_cells - 1))
    uav = draw(st.integers(0, grid.n_cells - 1))
    if draw(st.booleans()):
        # risky rings around the UAV and the target: the UAV's plateau is then entered at a
        # cost > 0, from every side of its ring (ways into a flood found after it), and the
        # target is off it
        for cell, ring in ((uav, 0.2), (target, 0.3)):
            p[cell] = ring
            p[grid.neighbors[cell][grid.neighbors[cell] >= 0]] = ring
        p[target] = 0.0
    risk = RiskMap.from_kill_probability(grid, p)
    steps = draw(st.integers(1, 4))
    check = draw(st.sampled_from([2, 4, 1 << 40]))
    after = draw(st.sampled_from([1, 2, 8]))  # free cells taken before the flood: its ways in
    return risk, target, uav, seed, steps, check, after


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plateau_scripts())
def test_replans_through_floods_are_exact(case):
    """Random plateaus (c = 0), reports that raise cells on the route and around it, standing
    penalties that rise and fall, previous routes kept: every replan, made through a flood
    wherever one applies, is exact."""
    risk, target, uav, seed, steps, check, after = case
    grid = risk.grid
    rng = np.random.default_rng(seed + 1)
    planner = DStarLite(risk, target, 0.0)
    current = risk
    pen = None
    prefer = None
    with mock.patch.multiple(
        tuning, FLOOD_AFTER=after, FLOOD_AHEAD=0, FLOOD_LEAST=1, FLOOD_CHECK=check
    ):
        for _ in range(steps):
            if uav == target:
                break
            try:
                plan_path(current, uav, target, 0.0, penalty=pen)
            except NoPathError:
                with pytest.raises(NoPathError):
                    planner.plan(uav)
                break
            got = check_exact(planner, current, uav, target, 0.0, pen, prefer)
            route = got.cells
            # a report: rises on the route ahead and on random cells
            ahead = route[1:][rng.random(route.size - 1) < 0.4]
            extra = rng.integers(0, grid.n_cells, size=int(rng.integers(0, 4)))
            cells = np.unique(np.concatenate([ahead, extra]).astype(np.int64))
            cells = cells[cells != target]
            if cells.size:
                newp = np.maximum(current.p_kill[cells], rng.choice([0.2, 0.5, 1.0], cells.size))
                planner.update(cells, newp)
                current = current.with_p_kill(cells, newp)
            if rng.random() < 0.4:  # a standing penalty on a few cells (a teammate's route)
                pen = np.zeros(grid.n_cells) if pen is None else pen.copy()
                on = rng.integers(0, grid.n_cells, size=int(rng.integers(1, 6)))
                pen[on] = rng.choice([0.0, 0.5, 1.0], on.size)
                pen[target] = 0.0
                planner.set_penalty(pen)
            uav = int(route[1]) if route.size > 1 else uav
            prefer = route[1:] if rng.random() < 0.5 else None


def test_flood_marks_stay_exact_across_their_wrap():
    """Each query marks its flood with its own value (2..255), so no pass undoes a flood; when
    the values run out, every free cell is reset to 1 and they start again: replans on either
    side of the wrap are exact."""
    grid, risk, _, target, gap = sealed_plateau(24, 24)
    p = risk.p_kill.reshape(24, 24).copy()
    p[17:20, 11:14] = 0.2
    risk = RiskMap.from_kill_probability(grid, p.ravel())
    planner = DStarLite(risk, target, 0.0)
    uav = grid.index(18, 12)
    planner.plan(uav)
    planner._queries.fep = 252
    current = risk
    rng = np.random.default_rng(5)
    with mock.patch.multiple(tuning, **FORCE):
        for step in range(6):
            cells = gap if step == 0 else rng.integers(0, grid.n_cells, 3)
            cells = [int(x) for x in cells if x != target]
            planner.update(cells, 0.9)
            current = current.with_p_kill(cells, [0.9] * len(cells))
            spy, patch = spying()
            with patch:
                check_exact(planner, current, uav, target, 0.0)
            assert max(spy.flooded) > 0
    assert 2 <= planner._queries.fep < 10  # wrapped
