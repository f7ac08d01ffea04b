"""Tests of planners.heading: exactness against brute force, the plain planner, and errors."""

from __future__ import annotations

import doctest
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import planners.heading as heading
from planners import NoPathError, link_weights
from planners.heading import (
    allowed_turn_table,
    count_heading_changes,
    heading_sequence,
    plan_heading,
    turn_angles,
    turn_cost,
    turn_steps_table,
)
from planners.refine import allowed_turns, refine_path
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, SquareGrid

GRIDS = {
    "square4": lambda r, c: SquareGrid(r, c, connectivity=4),
    "square8": lambda r, c: SquareGrid(r, c, connectivity=8),
    "hex": lambda r, c: HexGrid(r, c),
}
SMALL = [("square4", 4, 4), ("square8", 3, 4), ("square8", 4, 4), ("hex", 3, 4), ("hex", 4, 4)]


# --------------------------------------------------------------------------- oracles
def _steps(d: int, a: int, b: int) -> int:
    dk = abs(a - b) % d
    return min(dk, d - dk)


def turn_tables(grid, tp, max_turn=None):
    """Oracle's own (D, D) turn costs (tp * theta / 45°) and allowed turns (<= max_turn steps)."""
    d = grid.max_degree
    steps = np.array([[_steps(d, a, b) for b in range(d)] for a in range(d)])
    allowed = steps <= (d // 2 if max_turn is None else max_turn)
    return tp * steps * (360.0 / d) / 45.0, allowed


def brute_force_simple(grid, w, o, t, turn_costs, allowed, h0):
    """Least risk + turn cost over every heading-feasible SIMPLE path (depth-first enumeration).

    Branches whose partial cost already reaches the best complete cost are cut: weights and
    turn costs are >= 0, so they cannot lead to a smaller total.
    """
    d = grid.max_degree
    nb = grid.neighbors
    best = [math.inf]
    visited = {o}

    def dfs(cell: int, h: int, cost: float) -> None:
        if cost >= best[0]:
            return
        if cell == t:
            best[0] = cost
            return
        for k in range(d):
            j = int(nb[cell, k])
            if j < 0 or j in visited or not np.isfinite(w[j]):
                continue
            if h >= 0 and not allowed[h, k]:
                continue
            visited.add(j)
            dfs(j, k, cost + w[j] + (0.0 if h < 0 else turn_costs[h, k]))
            visited.remove(j)

    dfs(o, h0, 0.0)
    return best[0]


def walk_optima(grid, w, o, turn_costs, allowed, h0):
    """Least risk + turn cost from ``o`` to every cell over heading-feasible WALKS.

    networkx Dijkstra on the explicit (cell, heading) state graph: an implementation
    independent of the kernel. ``inf`` where no walk arrives (and at ``o`` itself).
    """
    d = grid.max_degree
    nb = grid.neighbors
    g = nx.DiGraph()
    if h0 >= 0:
        g.add_edge("S", (o, h0), weight=0.0)
    else:
        for k in range(d):
            j = int(nb[o, k])
            if j >= 0 and np.isfinite(w[j]):
                g.add_edge("S", (j, k), weight=float(w[j]))
    for i in range(grid.n_cells):
        for k in range(d):
            for k2 in range(d):
                j = int(nb[i, k2])
                if j >= 0 and np.isfinite(w[j]) and allowed[k, k2]:
                    g.add_edge((i, k), (j, k2), weight=float(w[j] + turn_costs[k, k2]))
    dist = nx.single_source_dijkstra_path_length(g, "S")
    best = np.full(grid.n_cells, math.inf)
    for node, value in dist.items():
        if node != "S" and node[0] != o:
            best[node[0]] = min(best[node[0]], value)
    return best


def walk_optimum(grid, w, o, t, turn_costs, allowed, h0):
    """Least risk + turn cost from ``o`` to ``t`` over heading-feasible walks."""
    return float(walk_optima(grid, w, o, turn_costs, allowed, h0)[t])


def random_risk(grid, rng: np.random.Generator, p_zero=0.4, p_wall=0.1, safe=None) -> RiskMap:
    """P(S) with zero plateaus, impassable cells and uniform values elsewhere (0 at ``safe``)."""
    u = rng.random(grid.n_cells)
    p = np.where(
        u < p_zero, 0.0, np.where(u < p_zero + p_wall, 1.0, rng.uniform(0.0, 0.9, grid.n_cells))
    )
    if safe is not None:
        p[safe] = 0.0  # an impassable origin has survival 0; keep Eq. 3 finite in log form
    return RiskMap.from_kill_probability(grid, p)


@st.composite
def problems(draw, limited: bool, tight: bool = False):
    """A random small problem; ``tight``: open maps, a heading at the start, sharp limits,
    where optimal walks often need loops to turn around."""
    kind, rows, cols = draw(st.sampled_from(SMALL))
    grid = GRIDS[kind](rows, cols)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    o, t = (int(x) for x in rng.choice(grid.n_cells, size=2, replace=False))
    p_zero = draw(st.sampled_from([0.0, 0.4, 0.8]))
    p_wall = 0.0 if tight else draw(st.sampled_from([0.0, 0.1]))
    risk = random_risk(grid, rng, p_zero=p_zero, p_wall=p_wall, safe=o)
    c = draw(st.sampled_from([0.0, 0.1, 1.0]))
    tp = draw(st.sampled_from([0.0, 0.05, 0.3, 1.0, 4.0]) | st.floats(0.0, 3.0))
    if tight:
        h0 = draw(st.integers(0, grid.max_degree - 1))
        max_turn = 1  # one direction step: 45° (square-8), 90° (square-4), 60° (hex)
    else:
        h0 = draw(st.none() | st.integers(0, grid.max_degree - 1))
        max_turn = draw(st.integers(0, grid.max_degree // 2)) if limited else None
    # A turn radius [m] instead of max_turn: the refinement's per-pair table of turns.
    r_min = draw(st.none() | st.floats(0.05, 1.5)) if limited and not tight else None
    if r_min is not None:
        max_turn = None
    return risk, o, t, c, tp, max_turn, h0, r_min


def _oracle_args(risk, o, t, c, tp, max_turn, h0, r_min=None):
    grid = risk.grid
    w = link_weights(risk, c)
    costs, allowed = turn_tables(grid, tp, max_turn)
    if r_min is not None:
        allowed = allowed_turns(grid, r_min)
    return (grid, w, o, t, costs, allowed, -1 if h0 is None else h0)


def _plan_or_none(risk, o, t, c, tp, max_turn, h0, r_min=None):
    try:
        return plan_heading(
            risk, o, t, c, turn_penalty=tp, max_turn=max_turn, initial_heading=h0, r_min=r_min
        )
    except NoPathError:
        return None


def _check_plan_consistent(plan, risk, o, t, c, tp, max_turn, h0, r_min=None):
    grid = risk.grid
    cells = plan.path.cells
    assert cells[0] == o and cells[-1] == t
    w = link_weights(risk, c)
    assert math.isclose(plan.path.cost, float(np.sum(w[cells[1:]])), rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(
        plan.turn_cost, turn_cost(grid, cells, tp, h0), rel_tol=1e-12, abs_tol=1e-12
    )
    assert plan.n_turns == count_heading_changes(grid, cells, h0)
    if max_turn is not None:
        assert np.all(turn_angles(grid, cells, h0) <= max_turn * 360.0 / grid.max_degree + 1e-9)
    if r_min is not None:
        h = heading_sequence(grid, cells)
        assert np.all(allowed_turns(grid, r_min)[h[:-1], h[1:]])
        if plan.is_simple:
            refine_path(grid, cells, r_min=r_min)  # raises RefinementError if not flyable


# ------------------------------------------------------------------------ exactness
@settings(max_examples=examples(120), deadline=None)
@given(problems(limited=False))
def test_heading__unlimited_equals_brute_force_over_simple_paths(problem):
    risk, o, t, c, tp, max_turn, h0, r_min = problem
    best = brute_force_simple(*_oracle_args(*problem))
    plan = _plan_or_none(*problem)
    if not np.isfinite(best):
        assert plan is None
        return
    assert plan is not None
    _check_plan_consistent(plan, *problem)
    assert plan.is_simple  # without a limit every loop can be cut at no cost
    assert math.isclose(plan.total_cost, best, rel_tol=1e-9, abs_tol=1e-9)


@settings(max_examples=examples(120), deadline=None)
@given(problems(limited=True) | problems(limited=True, tight=True))
def test_heading__turn_limited_is_the_optimal_walk_and_simple_when_it_can_be(problem):
    risk, o, t, c, tp, max_turn, h0, r_min = problem
    args = _oracle_args(*problem)
    best_simple = brute_force_simple(*args)
    best_walk = walk_optimum(*args)
    plan = _plan_or_none(*problem)
    if not np.isfinite(best_walk):
        assert plan is None and not np.isfinite(best_simple)
        return
    assert plan is not None
    _check_plan_consistent(plan, *problem)
    assert math.isclose(plan.total_cost, best_walk, rel_tol=1e-9, abs_tol=1e-9)
    assert plan.total_cost <= best_simple + 1e-9
    if plan.is_simple:
        assert math.isclose(plan.total_cost, best_simple, rel_tol=1e-9, abs_tol=1e-9)


def test_heading__turn_limited_exhaustive_with_loops():
    # Every (origin, target, initial heading) of a 4x5 square-8 map with zero plateaus and a
    # 45° limit: some optimal walks need loops there (about 2% of the cases on open maps).
    grid = SquareGrid(4, 5)
    risk = random_risk(grid, np.random.default_rng(11), p_zero=0.7, p_wall=0.0)
    c, tp = 0.1, 0.3
    w = link_weights(risk, c)
    costs, allowed = turn_tables(grid, tp, max_turn=1)
    n_loops = 0
    for o in range(grid.n_cells):
        for h0 in range(grid.max_degree):
            walks = walk_optima(grid, w, o, costs, allowed, h0)
            for t in range(grid.n_cells):
                if t == o:
                    continue
                plan = _plan_or_none(risk, o, t, c, tp, 1, h0)
                if not np.isfinite(walks[t]):
                    assert plan is None
                    continue
                assert plan is not None
                assert math.isclose(plan.total_cost, walks[t], rel_tol=1e-9, abs_tol=1e-9)
                if not plan.is_simple:
                    n_loops += 1
                    assert (
                        plan.total_cost
                        < brute_force_simple(grid, w, o, t, costs, allowed, h0) - 1e-12
                    )
    assert n_loops > 0, n_loops


def test_heading__loop_to_turn_around_when_no_simple_path_exists():
    # On 4x4 square-8, a UAV at (0, 1) flying north (direction 2, +row) that may turn only 45°
    # per cell reaches its western neighbour (0, 0) only by an octagon back through its origin.
    grid = SquareGrid(4, 4)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    plan = plan_heading(risk, (0, 1), (0, 0), c=1.0, initial_heading=2, max_turn=1)
    assert plan.path.cells.tolist() == [1, 4, 8, 13, 14, 11, 7, 2, 1, 0]
    assert not plan.is_simple and plan.total_cost == 9.0
    assert np.all(turn_angles(grid, plan.path.cells, 2) <= 45)
    args = (grid, link_weights(risk, 1.0), 1, 0, *turn_tables(grid, 0.0, max_turn=1), 2)
    assert walk_optimum(*args) == 9.0
    assert brute_force_simple(*args) == math.inf


@pytest.mark.parametrize(
    ("kind", "rows", "cols"), [("square4", 4, 5), ("square8", 4, 5), ("hex", 5, 4)]
)
def test_heading__turn_bound_is_a_consistent_lower_bound(kind, rows, cols):
    # The A* turn bound against the exact least number of direction steps to the target,
    # by networkx on the reversed state graph of the open grid.
    grid = GRIDS[kind](rows, cols)
    d = grid.max_degree
    nb = grid.neighbors
    steps = turn_steps_table(grid)
    hexl = kind == "hex"
    n_positive = n_tight = 0
    for t in range(grid.n_cells):
        tr, tc = divmod(t, cols)
        g = nx.DiGraph()
        for i in range(grid.n_cells):
            for k in range(d):
                if i == t:
                    g.add_edge("T", (i, k), weight=0)
                    continue
                for k2 in range(d):
                    j = int(nb[i, k2])
                    if j >= 0:
                        g.add_edge((j, k2), (i, k), weight=int(steps[k, k2]))
        exact = nx.single_source_dijkstra_path_length(g, "T")
        for i in range(grid.n_cells):
            r, c = divmod(i, cols)
            for k in range(d):
                b = heading._turn_bound_steps(r, c, k, tr, tc, d, hexl)
                assert b <= exact[(i, k)], (t, i, k)  # admissible
                n_positive += b > 0
                n_tight += b == exact[(i, k)] and b > 0
                for k2 in range(d):  # consistent along every move
                    j = int(nb[i, k2])
                    if j >= 0:
                        b2 = heading._turn_bound_steps(j // cols, j % cols, k2, tr, tc, d, hexl)
                        assert b <= steps[k, k2] + b2, (t, i, k, k2)
    assert n_positive > 0 and n_tight > 0


def test_heading__cut_loops_removes_loops_unless_they_turn_the_uav_around():
    grid = SquareGrid(4, 4)
    free, one_step = allowed_turn_table(grid), allowed_turn_table(grid, 1)
    cut = heading._cut_loops
    # No limit: any loop is cut (tie-breaking on zero plateaus may produce such walks).
    assert cut(np.array([0, 1, 5, 4, 1, 2]), grid, -1, free).tolist() == [0, 1, 2]
    assert cut(np.array([1, 5, 4, 1, 0]), grid, -1, free).tolist() == [1, 0]
    # 45° limit, flying north at 1: the octagon back through 1 is how the UAV turns west.
    octagon = [1, 4, 8, 13, 14, 11, 7, 2, 1, 0]
    assert cut(np.array(octagon), grid, 2, one_step).tolist() == octagon
    # The same loop with the heading free at the start is cut.
    assert cut(np.array(octagon), grid, -1, one_step).tolist() == [1, 0]
    # A loop whose shortcut turns 45° is cut under a 45° limit: 0 -> 1 -> (loop) -> 1 -> 6.
    assert cut(np.array([0, 1, 5, 4, 1, 6]), grid, -1, one_step).tolist() == [0, 1, 6]


@settings(max_examples=examples(40), deadline=None)
@given(
    st.sampled_from(sorted(GRIDS)),
    st.integers(2, 12),
    st.integers(2, 12),
    st.integers(0, 2**32 - 1),
    st.sampled_from([0.0, 0.1, 1.0]),
)
def test_heading__zero_penalty_equals_plain_planner(kind, rows, cols, seed, c):
    grid = GRIDS[kind](rows, cols)
    rng = np.random.default_rng(seed)
    o, t = (int(x) for x in rng.choice(grid.n_cells, size=2, replace=False))
    risk = random_risk(grid, rng, safe=o)
    try:
        plain = planners.plan_path(risk, o, t, c)
    except NoPathError:
        with pytest.raises(NoPathError):
            plan_heading(risk, o, t, c)
        return
    plan = plan_heading(risk, o, t, c)
    assert plan.turn_cost == 0.0 and plan.is_simple
    assert math.isclose(plan.path.cost, plain.cost, rel_tol=1e-9, abs_tol=1e-12)
    dj = planners.plan_path(risk, o, t, c, method="dijkstra")
    assert math.isclose(plan.path.cost, dj.cost, rel_tol=1e-9, abs_tol=1e-12)


def test_heading__plan_path_routes_heading_options_here():
    grid = SquareGrid(6, 7)
    risk = random_risk(grid, np.random.default_rng(3), p_wall=0.0)
    via_api = planners.plan_path(risk, (0, 0), (5, 6), 0.1, turn_penalty=0.5, max_turn=2)
    direct = plan_heading(risk, (0, 0), (5, 6), 0.1, turn_penalty=0.5, max_turn=2).path
    assert via_api.cells.tolist() == direct.cells.tolist()
    assert via_api.cost == direct.cost


# ---------------------------------------------------------------- small known cases
def test_heading__penalty_straightens_the_path():
    # 4-connected 5x5, zero risk, c = 1: every monotone staircase costs 8; with a turn
    # penalty the planner keeps the single 90° turn.
    grid = SquareGrid(5, 5, connectivity=4)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    plan = plan_heading(risk, (0, 0), (4, 4), c=1.0, turn_penalty=0.25)
    assert plan.path.cost == 8.0
    assert plan.n_turns == 1
    assert plan.turn_cost == pytest.approx(0.5)  # 90° = 2 x 45°


def test_heading__initial_heading_pays_for_the_first_turn():
    grid = SquareGrid(3, 3)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    free = plan_heading(risk, (1, 1), (1, 0), c=1.0, turn_penalty=1.0)
    assert free.turn_cost == 0.0 and free.path.cells.tolist() == [4, 3]
    facing_east = plan_heading(risk, (1, 1), (1, 0), c=1.0, turn_penalty=1.0, initial_heading=0)
    # Reversing costs 1 + 4 (180° = 4 x 45°); every detour turns at least as much and moves more.
    assert facing_east.path.cells.tolist() == [4, 3]
    assert facing_east.turn_cost == 4.0 and facing_east.n_turns == 1
    costs, allowed = turn_tables(grid, 1.0)
    w = link_weights(risk, 1.0)
    assert facing_east.total_cost == walk_optimum(grid, w, 4, 3, costs, allowed, 0)


def test_heading__hex_turns_are_multiples_of_60_degrees():
    grid = HexGrid(5, 5)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    plan = plan_heading(risk, (0, 0), (4, 4), c=1.0, turn_penalty=0.3)
    angles = turn_angles(grid, plan.path.cells)
    assert np.all(np.isin(angles, [0.0, 60.0, 120.0, 180.0]))
    assert plan.turn_cost == pytest.approx(0.3 * angles.sum() / 45.0)
    # max_turn below 60° on hex allows only straight flight.
    straight = plan_heading(risk, (2, 0), (2, 4), c=1.0, max_turn=0)
    assert count_heading_changes(grid, straight.path.cells) == 0
    with pytest.raises(NoPathError, match="raise max_turn"):
        plan_heading(risk, (0, 0), (4, 4), c=1.0, max_turn=0)


def test_heading__heading_sequence_and_counts_per_grid_kind():
    sq8 = SquareGrid(3, 3)
    assert heading_sequence(sq8, [0, 1, 5, 8]).tolist() == [0, 1, 2]
    assert count_heading_changes(sq8, [0, 1, 5, 8]) == 2
    assert turn_angles(sq8, [0, 1, 5, 8]).tolist() == [45.0, 45.0]
    assert count_heading_changes(sq8, [0, 1, 2]) == 0
    assert count_heading_changes(sq8, [0, 1, 2], initial_heading=2) == 1
    assert turn_angles(sq8, [0, 1, 2], initial_heading=4).tolist() == [180.0, 0.0]
    sq4 = SquareGrid(3, 3, connectivity=4)
    assert heading_sequence(sq4, [0, 3, 4, 1]).tolist() == [1, 0, 3]
    assert turn_angles(sq4, [0, 3, 4, 1]).tolist() == [90.0, 90.0]
    hexg = HexGrid(3, 3)
    # From (1, 1) (odd row): east to (1, 2), then north-east... by the grid's offsets table.
    cells = [hexg.index(1, 0), hexg.index(1, 1), hexg.index(2, 2)]
    assert heading_sequence(hexg, cells).tolist() == [0, 1]
    assert turn_angles(hexg, cells).tolist() == [60.0]
    assert heading_sequence(sq8, [4]).tolist() == []


def test_heading__allowed_turn_table_from_max_turn():
    sq8, sq4, hexg = SquareGrid(3, 3), SquareGrid(3, 3, connectivity=4), HexGrid(3, 3)
    # Row 0: turns from east; steps of 45°, 90° and 60°.
    assert allowed_turn_table(sq8, 0)[0].tolist() == [True] + [False] * 7
    assert allowed_turn_table(sq8, 3)[0].astype(int).tolist() == [1, 1, 1, 1, 0, 1, 1, 1]
    assert allowed_turn_table(sq4, 1)[0].astype(int).tolist() == [1, 1, 0, 1]
    assert allowed_turn_table(hexg, 2)[0].astype(int).tolist() == [1, 1, 1, 0, 1, 1]
    assert allowed_turn_table(hexg, 3).all() and allowed_turn_table(hexg, None).all()
    assert turn_steps_table(hexg)[1].tolist() == [1, 0, 1, 2, 3, 2]


def test_heading__r_min_uses_the_refinement_turns():
    grid = SquareGrid(6, 6)
    for r_min in (0.1, 0.3, 0.6, 1.0, 2.0):
        assert np.array_equal(allowed_turn_table(grid, r_min=r_min), allowed_turns(grid, r_min))
    risk = RiskMap.from_kill_probability(grid, 0.0)
    # r_min = 1 m on 1 m cells: only 45° turns are smoothable inside their cells.
    plan = plan_heading(risk, (0, 0), (5, 2), c=1.0, r_min=1.0)
    assert np.all(turn_angles(grid, plan.path.cells) <= 45.0)
    refine_path(grid, plan.path.cells, r_min=1.0)  # raises RefinementError if not flyable
    assert np.array_equal(plan.allowed_turns, allowed_turns(grid, 1.0))
    # Too large a radius for any turn: straight flight only.
    with pytest.raises(NoPathError, match="lower r_min"):
        plan_heading(risk, (0, 0), (5, 2), c=1.0, r_min=5.0)


def test_heading__docstring_examples_run():
    result = doctest.testmod(heading, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


# -------------------------------------------------------------------------- errors
@pytest.fixture
def risk3():
    return RiskMap.from_kill_probability(SquareGrid(3, 3), 0.0)


@pytest.mark.parametrize("tp", [-0.1, math.nan, math.inf, "a", True])
def test_heading__bad_turn_penalty(risk3, tp):
    with pytest.raises(ValueError, match="turn_penalty"):
        plan_heading(risk3, 0, 8, turn_penalty=tp)


@pytest.mark.parametrize("mt", [-1, 5, 45, 1.0, math.nan, "left", True])
def test_heading__bad_max_turn(risk3, mt):
    with pytest.raises(ValueError, match="max_turn"):
        plan_heading(risk3, 0, 8, max_turn=mt)


@pytest.mark.parametrize("h0", [-1, 8, 1.0, True, "east"])
def test_heading__bad_initial_heading(risk3, h0):
    with pytest.raises(ValueError, match="initial_heading"):
        plan_heading(risk3, 0, 8, initial_heading=h0)


@pytest.mark.parametrize("r_min", [0.0, -2.0, math.nan, "big", True])
def test_heading__bad_r_min(risk3, r_min):
    with pytest.raises(ValueError, match="r_min"):
        plan_heading(risk3, 0, 8, r_min=r_min)


def test_heading__max_turn_and_r_min_together(risk3):
    with pytest.raises(ValueError, match="max_turn=2 and r_min=1.0"):
        plan_heading(risk3, 0, 8, max_turn=2, r_min=1.0)


def test_heading__bad_endpoints_and_risk(risk3):
    with pytest.raises(ValueError, match="same cell"):
        plan_heading(risk3, (1, 1), 4)
    with pytest.raises(ValueError, match="origin"):
        plan_heading(risk3, (3, 0), 4)
    with pytest.raises(ValueError, match="target"):
        plan_heading(risk3, 0, 9)
    with pytest.raises(ValueError, match="risk"):
        plan_heading(np.zeros(9), 0, 8)
    with pytest.raises(ValueError, match="c="):
        plan_heading(risk3, 0, 8, c=-1.0)


def test_heading__not_adjacent_cells():
    with pytest.raises(ValueError, match="not adjacent"):
        heading_sequence(SquareGrid(3, 3), [0, 2])
    with pytest.raises(ValueError, match="outside"):
        count_heading_changes(SquareGrid(3, 3), [0, 9])


def test_heading__no_path_messages():
    grid = SquareGrid(3, 5)
    p = np.zeros((3, 5))
    p[:, 2] = 1.0  # an impassable wall across the map
    with pytest.raises(NoPathError, match="impassable"):
        plan_heading(RiskMap.from_kill_probability(grid, p), (1, 0), (1, 4), turn_penalty=1.0)
    open_map = RiskMap.from_kill_probability(grid, 0.0)
    # Straight flight only, from a corner, to a cell off every line through it.
    with pytest.raises(NoPathError, match="raise max_turn, lower r_min"):
        plan_heading(open_map, (0, 0), (1, 4), max_turn=0)


@pytest.mark.parametrize("model", ["latent", "independent"])
def test_plan_heading__a_turn_around_walk_has_its_exact_survival(model):
    """Turning back under max_turn=1 re-enters the origin: survival counts it as the math does."""
    from uavthreat_env.exact import exact_outcome

    p = np.full(16, 0.1)
    p[2] = 0.5
    risk = RiskMap.from_kill_probability(SquareGrid(4, 4), p, model)
    path = plan_heading(risk, 2, 3, max_turn=1, initial_heading=2).path
    assert path.cells.tolist().count(2) == 2  # it loops back through its origin
    assert path.survival == pytest.approx(exact_outcome(risk, [path])[1], rel=1e-12)
    assert path.survival == pytest.approx(risk.survival(path.cells), rel=1e-15)
    # the latent origin is one presence; the independent one is two draws
    assert path.survival == pytest.approx(math.exp(-path.cost) * (model == "latent" or 0.5))
