"""Planners against an independent oracle (networkx on a geometric digraph), warm starts, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners import (
    IncrementalBellmanFord,
    Labels,
    NoPathError,
    cost_to_go,
    dijkstra_cost_to_go,
    link_weights,
    plan_path,
    plan_team,
)
from tests.fuzzing import examples
from tests.oracles import oracle_cost, oracle_cost_to_go
from uavthreat_env import HexGrid, RiskMap, SquareGrid

GRID_KINDS = ["square4", "square8", "hex"]


def make_grid(kind: str, rows: int, cols: int):
    if kind == "hex":
        return HexGrid(rows, cols)
    return SquareGrid(rows, cols, connectivity=4 if kind == "square4" else 8)


@st.composite
def risk_maps(draw, max_side: int = 9, walls: bool = True):
    """Random maps with zero-risk plateaus, a few high-risk cells and optional walls (P = 1)."""
    kind = draw(st.sampled_from(GRID_KINDS))
    rows = draw(st.integers(2, max_side))
    cols = draw(st.integers(2, max_side))
    grid = make_grid(kind, rows, cols)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 0.95, grid.n_cells)
    p[rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.3, 0.7]))] = 0.0  # plateaus
    if walls:
        p[rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.15, 0.3]))] = 1.0
    origin, target = rng.choice(grid.n_cells, size=2, replace=False)
    p[target] = min(p[target], 0.9)
    model = draw(st.sampled_from(["latent", "independent"]))
    c = draw(st.sampled_from([0.0, 0.1, 1.0]))
    return RiskMap.from_kill_probability(grid, p, model), int(origin), int(target), c


def check_path(risk, path, origin, target, c):
    grid = risk.grid
    cells = path.cells
    assert cells[0] == origin and cells[-1] == target
    assert len(set(cells.tolist())) == len(cells), "a path never repeats a cell"
    assert grid.adjacent(cells[:-1], cells[1:]).all()
    w = link_weights(risk, c)
    assert path.cost == pytest.approx(float(w[cells[1:]].sum()), rel=1e-12, abs=1e-12)
    assert path.survival == pytest.approx(risk.survival(cells), rel=1e-12, abs=1e-300)
    ctr = grid.centers[cells]
    assert path.length == pytest.approx(float(np.hypot(*np.diff(ctr, axis=0).T).sum()))


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(risk_maps(), st.sampled_from(["bellman-ford", "dijkstra"]))
def test_plan_path__optimal_against_networkx(case, method):
    risk, origin, target, c = case
    expected = oracle_cost(risk.grid, link_weights(risk, c), origin, target)
    if math.isinf(expected):
        with pytest.raises(NoPathError, match="no path from origin"):
            plan_path(risk, origin, target, c=c, method=method)
        return
    path = plan_path(risk, origin, target, c=c, method=method)
    check_path(risk, path, origin, target, c)
    assert path.cost == pytest.approx(expected, rel=1e-9, abs=1e-12)


@settings(max_examples=examples(80), deadline=None)
@given(risk_maps())
def test_cost_to_go__every_label_matches_oracle_and_dijkstra(case):
    risk, _, target, c = case
    w = link_weights(risk, c)
    expected = oracle_cost_to_go(risk.grid, w, target)
    bf = cost_to_go(risk.grid, w, target)
    dj = dijkstra_cost_to_go(risk.grid, w, target)
    for lab in (bf, dj):
        assert np.array_equal(np.isinf(lab.distance), np.isinf(expected))
        fin = np.isfinite(expected)
        np.testing.assert_allclose(lab.distance[fin], expected[fin], rtol=1e-9, atol=1e-12)
        # successor tree: every finite label is the cost of its successor chain
        for i in np.flatnonzero(fin):
            cells = lab.path_from(int(i))
            assert cells[-1] == target
            assert w[cells[1:]].sum() == pytest.approx(expected[i], rel=1e-9, abs=1e-12)


@settings(max_examples=examples(60), deadline=None)
@given(risk_maps(walls=True), st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_warm_start__after_random_rises_and_falls_equals_cold(case, seed, rounds):
    risk, origin, target, c = case
    grid = risk.grid
    rng = np.random.default_rng(seed)
    w = link_weights(risk, c)
    inc = IncrementalBellmanFord(grid, w, target)
    labels = cost_to_go(grid, w, target)
    for _ in range(rounds):
        k = int(rng.integers(1, max(2, grid.n_cells // 3)))
        cells = rng.choice(grid.n_cells, size=k, replace=False)
        neww = w[cells] * rng.uniform(0.0, 3.0, k) + rng.uniform(0.0, 1.0, k)  # rises and falls
        neww[rng.random(k) < 0.2] = np.inf
        neww[rng.random(k) < 0.2] = 0.0
        w = w.copy()
        w[cells] = neww
        cold = cost_to_go(grid, w, target)
        inc.update(cells, neww)
        warm = cost_to_go(grid, w, target, init=labels)  # Labels: local repair
        bare = cost_to_go(grid, w, target, init=labels.distance)  # bare labels: validated
        expected = oracle_cost_to_go(grid, w, target)
        for got in (cold.distance, inc.distance, warm.distance, bare.distance):
            assert np.array_equal(np.isinf(got), np.isinf(expected))
            fin = np.isfinite(expected)
            np.testing.assert_allclose(got[fin], expected[fin], rtol=1e-9, atol=1e-12)
        labels = warm


def test_warm_start__plain_min_update_would_be_wrong_after_a_rise():
    """The case the notes warn about: a rise on the only cheap route must raise the labels."""
    grid = SquareGrid(1, 6, connectivity=4)
    w = np.full(6, 0.1)
    lab = cost_to_go(grid, w, target=5)
    w2 = w.copy()
    w2[3] = 5.0
    warm = cost_to_go(grid, w2, target=5, init=lab)
    np.testing.assert_allclose(warm.distance, [5.4, 5.3, 5.2, 0.2, 0.1, 0.0])
    np.testing.assert_allclose(
        cost_to_go(grid, w2, 5, init=lab.distance).distance, [5.4, 5.3, 5.2, 0.2, 0.1, 0.0]
    )


def test_warm_start__arbitrary_bare_labels_are_repaired():
    grid = HexGrid(6, 7)
    rng = np.random.default_rng(3)
    w = rng.uniform(0, 1, grid.n_cells)
    w[rng.random(grid.n_cells) < 0.3] = 0.0  # zero-length cycles
    expected = oracle_cost_to_go(grid, w, 10)
    for init in (np.zeros(grid.n_cells), rng.normal(0, 5, grid.n_cells), expected - 0.5):
        got = cost_to_go(grid, w, 10, init=init).distance
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_plan_path__warm_start_through_path_labels():
    grid = SquareGrid(12, 17)
    rng = np.random.default_rng(0)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.5, grid.n_cells))
    first = plan_path(risk, (11, 16), (0, 0), c=0.05)
    assert isinstance(first.labels, Labels)
    changed = risk.with_p_kill(first.cells[3:8], 0.99)
    again = plan_path(changed, (11, 16), (0, 0), c=0.05, labels=first.labels)
    cold = plan_path(changed, (11, 16), (0, 0), c=0.05)
    assert again.cost == pytest.approx(cold.cost, rel=1e-12)
    with pytest.raises(ValueError, match="same grid and target"):
        plan_path(changed, (11, 16), (1, 1), labels=first.labels)


@pytest.mark.parametrize("kind", GRID_KINDS)
def test_plan_path__survival_is_origin_times_exp_minus_cost_when_c_is_zero(kind):
    grid = make_grid(kind, 7, 11)
    rng = np.random.default_rng(1)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.6, grid.n_cells))
    path = plan_path(risk, (6, 10), (0, 0))
    assert path.survival == pytest.approx(
        (1 - risk.p_kill[path.origin]) * math.exp(-path.cost), rel=1e-12
    )


def test_plan_path__detours_around_a_threat_and_c_shortens():
    # A wall of risk 0.5 with a gap far away: c = 0 goes through the gap, a large c cuts across.
    grid = SquareGrid(9, 9)
    p = np.zeros((9, 9))
    p[4, :8] = 0.5
    risk = RiskMap.from_kill_probability(grid, p)
    safe = plan_path(risk, (8, 0), (0, 0))
    assert safe.survival == 1.0
    assert safe.length > 8.0
    direct = plan_path(risk, (8, 0), (0, 0), c=1.0)
    assert direct.length == pytest.approx(8.0)
    assert direct.survival == pytest.approx(0.5)


@pytest.mark.parametrize("method", ["bellman-ford", "dijkstra"])
def test_plan_path__non_square_grids_in_both_orientations(method):
    for rows, cols in [(3, 20), (20, 3)]:
        for kind in GRID_KINDS:
            grid = make_grid(kind, rows, cols)
            risk = RiskMap.from_kill_probability(grid, np.linspace(0, 0.5, grid.n_cells))
            path = plan_path(risk, (0, 0), (rows - 1, cols - 1), c=0.01, method=method)
            expected = oracle_cost(grid, link_weights(risk, 0.01), 0, grid.n_cells - 1)
            assert path.cost == pytest.approx(expected, rel=1e-9)


def test_plan_team__zero_penalty_gives_the_same_path_and_penalty_spreads():
    grid = SquareGrid(7, 9)
    risk = RiskMap.from_kill_probability(grid, 0.05)
    same = plan_team(risk, (3, 0), (3, 8), 3, penalty=0.0)
    assert all(np.array_equal(p.cells, same[0].cells) for p in same)
    spread = plan_team(risk, (3, 0), (3, 8), 3, penalty=10.0)
    inner = [set(p.cells[1:-1].tolist()) for p in spread]
    assert not (inner[0] & inner[1]) and not (inner[0] & inner[2]) and not (inner[1] & inner[2])
    w = link_weights(risk)
    for p in spread:  # cost is on the plain map, not the penalised one
        assert p.cost == pytest.approx(float(w[p.cells[1:]].sum()))


def test_plan_team__matches_manual_sequential_penalties():
    grid = HexGrid(7, 9)
    rng = np.random.default_rng(5)
    risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.4, grid.n_cells))
    team = plan_team(risk, (0, 0), (6, 8), 3, penalty=0.7, c=0.1, method="dijkstra")
    extra = np.zeros(grid.n_cells)
    for p in team:
        expected = oracle_cost(grid, link_weights(risk, 0.1, extra), 0, grid.n_cells - 1)
        assert float(link_weights(risk, 0.1, extra)[p.cells[1:]].sum()) == pytest.approx(
            expected, rel=1e-9
        )
        extra[p.cells[1:-1]] += 0.7


# ------------------------------------------------------------------ bad input
@pytest.fixture
def small_risk():
    return RiskMap.from_kill_probability(SquareGrid(4, 5), 0.1)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"origin": (4, 0)}, ValueError, r"origin=\(4, 0\) is outside the 4x5 grid"),
        ({"target": (0, -1)}, ValueError, r"target=\(0, -1\) is outside"),
        ({"origin": (1, 1), "target": (1, 1)}, ValueError, "same cell"),
        ({"origin": "a"}, ValueError, "origin='a' is not a \\(row, col\\) pair"),
        ({"c": -0.1}, ValueError, "c=-0.1 must be finite and >= 0"),
        ({"c": float("nan")}, ValueError, "c=nan"),
        ({"method": "astar"}, ValueError, "method='astar' is unknown"),
    ],
)
def test_plan_path__bad_input_is_named(small_risk, kwargs, error, match):
    args = {"origin": (0, 0), "target": (3, 4)} | kwargs
    with pytest.raises(error, match=match):
        plan_path(small_risk, **args)


def test_plan_path__unreachable_and_impassable_target():
    grid = SquareGrid(5, 5)
    p = np.zeros((5, 5))
    p[:, 2] = 1.0  # a wall of certain death
    risk = RiskMap.from_kill_probability(grid, p)
    with pytest.raises(NoPathError, match="no path from origin \\(0, 0\\) to target \\(4, 4\\)"):
        plan_path(risk, (0, 0), (4, 4))
    with pytest.raises(NoPathError, match="target \\(0, 2\\) has P\\(S\\) = 1"):
        plan_path(risk, (0, 0), (0, 2))
    assert issubclass(NoPathError, ValueError)


def test_plan_path__not_a_riskmap():
    with pytest.raises(ValueError, match="is not a RiskMap"):
        plan_path(np.zeros(4), (0, 0), (1, 1))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_uavs": 0}, "n_uavs=0"),
        ({"penalty": -1}, "penalty=-1"),
        ({"penalty": "x"}, "penalty='x'"),
    ],
)
def test_plan_team__bad_input(small_risk, kwargs, match):
    args = {"n_uavs": 2, "penalty": 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        plan_team(small_risk, (0, 0), (3, 4), **args)


def test_cost_to_go__bad_weights_and_labels():
    grid = SquareGrid(3, 3)
    with pytest.raises(ValueError, match="weights has shape"):
        cost_to_go(grid, np.ones(8), 0)
    with pytest.raises(ValueError, match=r"weights\[2\] is -1.0"):
        cost_to_go(grid, np.array([1, 1, -1, 1, 1, 1, 1, 1, 1.0]), 0)
    with pytest.raises(ValueError, match="labels has 4 entries"):
        cost_to_go(grid, np.ones(9), 0, init=np.zeros(4))
    with pytest.raises(ValueError, match="target=9 is outside"):
        cost_to_go(grid, np.ones(9), 9)
    inc = IncrementalBellmanFord(grid, np.ones(9), 0)
    with pytest.raises(ValueError, match="outside"):
        inc.update([9], [1.0])
    with pytest.raises(ValueError, match=">= 0"):
        inc.update([1], [float("nan")])


def test_cost_to_go__refuses_labels_toward_another_target():
    """Labels are a warm start for their own target only: another target (or grid) is refused."""
    grid = SquareGrid(4, 5)
    w = np.full(grid.n_cells, 0.5)
    old = cost_to_go(grid, w, target=0)
    with pytest.raises(ValueError, match=r"computed for target \(0, 0\).*not for target \(3, 4\)"):
        cost_to_go(grid, w, target=19, init=old)
    with pytest.raises(ValueError, match="same grid and target"):
        cost_to_go(SquareGrid(5, 4), w, target=0, init=old)
    # the matching target still warm-starts exactly
    again = cost_to_go(grid, w * 2, target=0, init=old)
    np.testing.assert_allclose(again.distance, cost_to_go(grid, w * 2, 0).distance)


@pytest.mark.parametrize("cells", [[3.7], [1.0], np.array([2.0]), [True]])
def test_incremental_update__refuses_non_integer_cell_ids(cells):
    grid = SquareGrid(3, 3)
    inc = IncrementalBellmanFord(grid, np.ones(9), 0)
    before = inc.distance.copy()
    with pytest.raises(ValueError, match="cells has entries of type"):
        inc.update(cells, [5.0])
    np.testing.assert_array_equal(inc.distance, before)
    np.testing.assert_array_equal(inc.weights, np.ones(9))


def test_incremental_update__a_rise_at_the_target_relabels_the_map_exactly():
    """A rise next to the target invalidates most labels; the fresh labelling is exact."""
    grid = HexGrid(15, 17)
    rng = np.random.default_rng(12)
    w = rng.uniform(0.05, 1.0, grid.n_cells)
    inc = IncrementalBellmanFord(grid, w, 0)
    ring = [j for j in grid.neighbors[0] if j >= 0]
    inc.update(ring, 5.0)
    assert inc.invalidated > grid.n_cells // 32
    w[ring] = 5.0
    np.testing.assert_allclose(inc.distance, oracle_cost_to_go(grid, w, 0), rtol=1e-12)
    for i in (grid.n_cells - 1, 100):
        path = inc.path_from(i)
        assert path[-1] == 0 and float(w[path[1:]].sum()) == pytest.approx(inc.distance[i])


def test_labels__not_computed_by_a_planner_are_checked_before_a_warm_start():
    """A warm start repairs labels it knows exact; others are checked against Eq. 8 first."""
    from planners import IncrementalBellmanFord, Labels, dijkstra_cost_to_go, link_weights

    g = SquareGrid(20, 20)
    risk = RiskMap.from_kill_probability(g, np.random.default_rng(0).uniform(0, 0.3, g.n_cells))
    w = link_weights(risk, 0.0)
    exact = cost_to_go(g, w, 399).distance
    partial = dijkstra_cost_to_go(g, w, 399, stop_at=398)  # upper bounds beyond cell 398
    made = Labels(np.zeros(400), np.full(400, -1, np.int32), np.zeros(400), 399, g)
    for labels in (partial, made):
        np.testing.assert_allclose(cost_to_go(g, w, 399, init=labels).distance, exact)
        inc = IncrementalBellmanFord(g, w, 399, labels=labels)
        np.testing.assert_allclose(inc.distance, exact)
        got = plan_path(risk, 0, 399, labels=labels)
        assert got.survival == pytest.approx(plan_path(risk, 0, 399).survival, rel=1e-12)


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"distance": np.zeros(3)}, r"Labels distance is ndarray of shape \(3,\)"),
        ({"successor": np.zeros(4)}, r"Labels successor .* give a \(4,\) int array"),
        ({"weights": [0.0] * 4}, r"Labels weights is list"),
        ({"target": 9}, r"target=9 is outside the 2x2 grid"),
        ({"grid": 2}, r"Labels grid=2 is not a SquareGrid or HexGrid"),
    ],
)
def test_labels__the_constructor_checks_shapes_and_target(fields, match):
    from planners import Labels

    args = {
        "distance": np.zeros(4),
        "successor": np.full(4, -1, np.int32),
        "weights": np.zeros(4),
        "target": 3,
        "grid": SquareGrid(2, 2),
        **fields,
    }
    with pytest.raises(ValueError, match=match):
        Labels(**args)
