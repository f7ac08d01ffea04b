"""Tests of planners.team.strategies: same, sequential-penalty, disjoint (vs networkx), optimize."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import NoPathError, plan_path, plan_team
from planners.team.scores import p_at_least
from planners.team.strategies import (
    STRATEGIES,
    disjoint_paths,
    optimize_paths,
    penalty_sweep,
    team_paths,
)
from planners.weights import link_weights
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, SquareGrid
from uavthreat_env.evaluation import exact_outcome
from uavthreat_env.scenarios import barrier

GRIDS = {
    "square8": lambda: SquareGrid(5, 6),
    "square4": lambda: SquareGrid(5, 6, connectivity=4),
    "hex": lambda: HexGrid(5, 5),
}


def nx_min_cost(risk: RiskMap, o: int, t: int, m: int, scale: float = 1e9) -> float | None:
    """Oracle: networkx min-cost flow of value m on the node-split digraph (None if infeasible)."""
    grid = risk.grid
    w = link_weights(risk)
    g = nx.DiGraph()
    for v in range(grid.n_cells):
        if v not in (o, t) and np.isfinite(w[v]):
            g.add_edge(("in", v), ("out", v), capacity=1, weight=round(w[v] * scale))
    for u in range(grid.n_cells):
        for v in grid.neighbors[u]:
            if v < 0 or v == o or u == t or not np.isfinite(w[v]):
                continue
            a = "S" if u == o else ("out", u)
            b = "T" if v == t else ("in", int(v))
            g.add_edge(a, b, capacity=1, weight=0)
    g.add_node("S", demand=-m)
    g.add_node("T", demand=m)
    try:
        return nx.min_cost_flow_cost(g) / scale + m * w[t]
    except nx.NetworkXUnfeasible:
        return None


def random_map(grid, rng, walls=0.2) -> RiskMap:
    p = rng.uniform(0.0, 0.5, grid.n_cells)
    p[rng.random(grid.n_cells) < walls] = 1.0
    p[[0, grid.n_cells - 1]] = 0.0
    return RiskMap.from_kill_probability(grid, p)


def check_valid(risk, paths, o, t):
    for p in paths:
        cells = p.cells
        assert cells[0] == o and cells[-1] == t
        nb = risk.grid.neighbors
        assert all(cells[i + 1] in nb[cells[i]] for i in range(len(cells) - 1))
        assert len(set(cells.tolist())) == len(cells)  # simple paths


# --------------------------------------------------------------------------- disjoint
@pytest.mark.parametrize("kind", sorted(GRIDS))
@settings(max_examples=examples(15), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 3))
def test_disjoint__optimal_against_networkx_min_cost_flow(kind, seed, m):
    rng = np.random.default_rng(seed)
    grid = GRIDS[kind]()
    risk = random_map(grid, rng)
    o, t = 0, grid.n_cells - 1
    want = nx_min_cost(risk, o, t, m)
    if want is None:
        with pytest.raises(NoPathError, match="node-disjoint"):
            disjoint_paths(risk, o, t, m)
        return
    paths = disjoint_paths(risk, o, t, m)
    assert len(paths) == m
    check_valid(risk, paths, o, t)
    inner = np.concatenate([p.cells[1:-1] for p in paths])
    assert np.unique(inner).size == inner.size  # node-disjoint, origin and target excepted
    assert sum(p.cost for p in paths) == pytest.approx(want, abs=1e-6)
    assert [p.cost for p in paths] == sorted(p.cost for p in paths)


def test_disjoint__one_path_is_the_minimum_risk_path():
    rng = np.random.default_rng(1)
    risk = random_map(SquareGrid(6, 6), rng, walls=0.0)
    (p,) = disjoint_paths(risk, 0, 35, 1)
    assert p.cost == pytest.approx(plan_path(risk, 0, 35).cost, abs=1e-12)


def test_disjoint__too_few_disjoint_paths_raise_with_count():
    # A corridor one cell wide: only one disjoint path exists.
    grid = SquareGrid(3, 5)
    p = np.ones((3, 5))
    p[1, :] = 0.0
    risk = RiskMap.from_kill_probability(grid, p)
    with pytest.raises(NoPathError, match="only 1 node-disjoint paths"):
        disjoint_paths(risk, (1, 0), (1, 4), 2)


def test_disjoint__impassable_target_raises():
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), [0, 0, 0, 0, 0, 0, 0, 0, 1.0])
    with pytest.raises(NoPathError, match="target"):
        disjoint_paths(risk, 0, 8, 1)


# --------------------------------------------------------------------------- same / sweep
def test_team_paths__same_is_m_copies_of_the_safest_path():
    sc = barrier(rows=12, cols=12, band_rows=2, seed=3)
    paths = team_paths(sc.risk, sc.origin, sc.target, 3, "same")
    best = plan_path(sc.risk, sc.origin, sc.target)
    assert len(paths) == 3 and all(p.cells.tolist() == best.cells.tolist() for p in paths)


def test_team_paths__sequential_penalty_given_is_plan_team():
    sc = barrier(rows=12, cols=12, band_rows=2, seed=3)
    got = team_paths(sc.risk, sc.origin, sc.target, 3, "sequential-penalty", penalty=1.0)
    want = plan_team(sc.risk, sc.origin, sc.target, 3, 1.0)
    assert [p.cells.tolist() for p in got] == [p.cells.tolist() for p in want]


def test_penalty_sweep__keeps_the_best_penalty_by_exact_score():
    sc = barrier(rows=12, cols=12, band_rows=2, seed=3)
    sweep = penalty_sweep(sc.risk, sc.origin, sc.target, 3, k=1, penalties=[0.0, 0.1, 1.0, 10.0])
    assert sweep.scores.max() == pytest.approx(p_at_least(sc.risk, sweep.paths, 1))
    assert sweep.best_penalty == [0.0, 0.1, 1.0, 10.0][int(np.argmax(sweep.scores))]
    # under latent with k = 1 spreading out helps: the chosen penalty is > 0
    assert sweep.best_penalty > 0.0 and sweep.scores.max() > sweep.scores[0]


# --------------------------------------------------------------------------- optimize
@settings(max_examples=examples(12), deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(2, 3),
    k=st.integers(1, 3),
    model=st.sampled_from(["latent", "independent"]),
)
def test_optimize__never_worse_than_any_heuristic(seed, m, k, model):
    k = min(k, m)
    rng = np.random.default_rng(seed)
    grid = SquareGrid(6, 6)
    p = rng.uniform(0, 0.4, grid.n_cells) * (rng.random(grid.n_cells) < 0.6)
    p[[0, 35]] = 0.0
    risk = RiskMap.from_kill_probability(grid, p, model)
    res = optimize_paths(risk, 0, 35, m, k, penalties=[0.1, 1.0], max_rounds=3)
    assert res.score == pytest.approx(p_at_least(risk, res.paths, k), abs=1e-12)
    check_valid(risk, res.paths, 0, 35)
    for strategy in ("same", "sequential-penalty", "disjoint"):
        try:
            heur = team_paths(risk, 0, 35, m, strategy, k=k, penalties=[0.1, 1.0])
        except NoPathError:
            continue
        assert res.score >= p_at_least(risk, heur, k) - 1e-12


def test_optimize__beats_the_heuristics_on_a_mixed_map():
    # 4 UAVs, need 2, two band rows of P(S) ~ 0.5: the local search finds a better mix of
    # shared and separate crossings than the sweep of the §7 heuristic (0.434 vs 0.259).
    sc = barrier(rows=10, cols=12, band_rows=2, p_low=0.5, p_high=0.51, seed=0, model="latent")
    res = optimize_paths(sc.risk, sc.origin, sc.target, 4, 2, penalties=[0.5, 2.0], max_rounds=4)
    best_seed = max(res.seed_scores.values())
    assert res.score > best_seed + 1e-3
    assert res.score == pytest.approx(p_at_least(sc.risk, res.paths, 2))


def test_optimize__single_uav_is_the_safest_path():
    sc = barrier(rows=8, cols=8, band_rows=2, seed=2)
    res = optimize_paths(sc.risk, sc.origin, sc.target, 1, 1)
    assert res.score == pytest.approx(plan_path(sc.risk, sc.origin, sc.target).survival)


def test_optimize__callback_is_called_between_steps_and_can_stop_the_search():
    sc = barrier(rows=10, cols=12, band_rows=2, p_low=0.5, p_high=0.51, seed=0, model="latent")
    args = (sc.risk, sc.origin, sc.target, 4, 2)
    calls = []
    res = optimize_paths(
        *args, penalties=[0.5, 2.0], max_rounds=4, callback=lambda: calls.append(1)
    )
    # the seeds (sweep, disjoint: disjoint may be kept per map), then every UAV of every round
    assert len(calls) >= 1 + 4 * res.rounds
    plain = optimize_paths(*args, penalties=[0.5, 2.0], max_rounds=4)  # the same search
    assert [p.cells.tolist() for p in res.paths] == [p.cells.tolist() for p in plain.paths]

    class Stop(Exception):
        pass

    def stop_at_third():
        calls.append(1)
        if len(calls) == 3:
            raise Stop

    calls.clear()
    with pytest.raises(Stop):
        team_paths(
            *args[:4], "optimize", k=2, penalties=[0.5, 2.0], max_rounds=4, callback=stop_at_third
        )
    assert len(calls) == 3


# --------------------------------------------------------------------------- §7 claim
def test_strategies__section7_claim_on_barrier():
    latent = barrier(rows=14, cols=14, band_rows=2, seed=4, model="latent")
    indep = barrier(rows=14, cols=14, band_rows=2, seed=4, model="independent")
    args = (latent.origin, latent.target, 3)
    same = exact_outcome(latent.risk, team_paths(latent.risk, *args, "same"))
    diverse = exact_outcome(latent.risk, team_paths(latent.risk, *args, "disjoint"))
    assert diverse[0] < same[0]  # P(no UAV arrives) falls ...
    assert diverse[-1] < same[-1]  # ... and so does P(all arrive)
    same_i = exact_outcome(indep.risk, team_paths(indep.risk, *args, "same"))
    div_i = exact_outcome(indep.risk, team_paths(indep.risk, *args, "disjoint"))
    for k in range(1, 4):  # independent: the same (safest) path is at least as good for every k
        assert same_i[k:].sum() >= div_i[k:].sum() - 1e-12


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"strategy": "random"}, "strategy='random' is unknown"),
        ({"strategy": "same", "k": 0}, "k=0"),
        ({"strategy": "same", "k": 4}, "k=4"),
        ({"strategy": "same", "n_uavs": 0}, "n_uavs=0"),
        ({"strategy": "same", "n_uavs": 2.5}, "n_uavs=2.5"),
        ({"strategy": "disjoint", "penalty": 1.0}, "penalty=1.0 applies"),
        # checked whatever the strategy: none of these is silently ignored
        ({"strategy": "same", "penalties": [float("nan")]}, "penalties"),
        ({"strategy": "disjoint", "penalties": [-1.0]}, "penalties"),
        ({"strategy": "same", "max_rounds": -1}, "max_rounds=-1"),
        ({"strategy": "sequential-penalty", "max_rounds": 1.5}, "max_rounds=1.5"),
        ({"strategy": "disjoint", "method": "a-star"}, "method='a-star' is unknown"),
    ],
)
def test_team_paths__bad_arguments_raise(kwargs, match):
    risk = RiskMap.from_kill_probability(SquareGrid(4, 4), 0.1)
    args = {"n_uavs": 3, **kwargs}
    with pytest.raises(ValueError, match=match):
        team_paths(risk, 0, 15, **args)


def test_team_paths__bad_risk_endpoints_and_penalties_raise():
    risk = RiskMap.from_kill_probability(SquareGrid(4, 4), 0.1)
    with pytest.raises(ValueError, match="not a RiskMap"):
        team_paths(np.zeros(16), 0, 15, 2, "same")
    with pytest.raises(ValueError, match="same cell"):
        disjoint_paths(risk, 5, 5, 2)
    with pytest.raises(ValueError, match="penalties"):
        penalty_sweep(risk, 0, 15, 2, penalties=[-1.0])
    with pytest.raises(ValueError, match="max_rounds"):
        optimize_paths(risk, 0, 15, 2, max_rounds=-1)
    with pytest.raises(ValueError, match="seeds\\[0\\] has 1 paths"):
        optimize_paths(risk, 0, 15, 2, seeds=[[[0, 5, 10, 15]]])


def test_strategies__constant_lists_every_strategy():
    risk = RiskMap.from_kill_probability(SquareGrid(4, 4), 0.1)
    for s in STRATEGIES:
        assert len(team_paths(risk, 0, 15, 2, s)) == 2


@pytest.mark.parametrize("strategy", ["optimize", "same"])
def test_team_paths__a_callback_that_cannot_be_called_is_refused(strategy):
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), 0.1)
    with pytest.raises(ValueError, match=r"^callback='stop' is not callable"):
        team_paths(risk, (0, 1), (2, 1), 2, strategy, callback="stop")
