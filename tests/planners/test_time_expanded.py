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


def _oracle(grid, p, origin, target, horizon, start, stay):
    """The safest walk by networkx on the time-expanded graph up to ``horizon``: (survival,
    moves) of the best arrival, the fewest moves among equals."""
    nx = pytest.importorskip("networkx")
    g = nx.DiGraph()
    n = grid.n_cells
    for t in range(start + 1, horizon + 1):
        row = p[min(t - 1, p.shape[0] - 1)]
        for c in range(n):
            if c == target:
                continue  # an arrival flies no further
            succ = [int(d) for d in grid.neighbors[c] if d >= 0] + ([c] if stay else [])
            for d in succ:
                if row[d] < 1.0:
                    g.add_edge((c, t - 1), (d, t), weight=-np.log1p(-row[d]))
    src = (origin, start)
    if src not in g:
        return 0.0, -1
    dist = nx.single_source_bellman_ford_path_length(g, src)
    best = None
    for t in range(start + 1, horizon + 1):
        d = dist.get((target, t))
        if d is not None and (best is None or d < best[0] - 1e-12):
            best = (d, t - start)
    survival0 = 1.0 - p[0, origin]
    if best is None or survival0 == 0.0:
        return 0.0, -1
    return float(np.exp(-best[0]) * survival0), best[1]


@pytest.mark.parametrize("seed", range(12))
def test_time_expanded__a_huge_time_limit_ends_and_matches_a_long_horizon(seed):
    # The search stops n moves after the map turns static: max_moves=10**9 ran 10**9 steps and
    # kept a parent row per step (22 GB in minutes); the answer is the one of a long horizon.
    rng = np.random.default_rng(seed)
    g = SquareGrid(3, 4)
    T = int(rng.integers(1, 7))
    p = rng.choice([0.0, 0.05, 0.3, 1.0], size=(T, g.n_cells), p=[0.4, 0.3, 0.2, 0.1])
    p[:, 0] = 0.0
    start, stay = int(rng.integers(0, 4)), bool(rng.integers(0, 2))
    got = plan_time_expanded(g, p, 0, 11, 10**9, start=start, stay=stay)
    survival, moves = _oracle(g, p, 0, 11, start + T + 3 * g.n_cells, start, stay)
    assert got.survival == pytest.approx(survival, rel=1e-9, abs=1e-300)
    if survival > 0.0:
        assert got.moves == moves
