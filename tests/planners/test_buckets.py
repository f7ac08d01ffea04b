"""The bucket queue of the cold start (planners.buckets) against networkx, on every grid kind."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planners.buckets as buckets
from planners import cost_to_go, plan_path
from planners.buckets import bucket_cost_to_go, bucket_pair_labels, bucket_width
from tests.fuzzing import examples
from tests.oracles import oracle_cost_to_go
from uavthreat_env import HexGrid, RiskMap, SquareGrid


def make_grid(kind: str, rows: int, cols: int):
    if kind == "hex":
        return HexGrid(rows, cols)
    return SquareGrid(rows, cols, connectivity=4 if kind == "square4" else 8)


@st.composite
def weighted_grids(draw, max_side: int = 9):
    """Link weights with zero plateaus, walls (inf), a per-move floor c and a wide spread."""
    kind = draw(st.sampled_from(["square4", "square8", "hex"]))
    grid = make_grid(kind, draw(st.integers(1, max_side)), draw(st.integers(2, max_side)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scale = draw(st.sampled_from([1e-6, 1.0, 1e3]))
    w = rng.exponential(scale, grid.n_cells) ** draw(st.sampled_from([1.0, 3.0]))
    w[rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.4, 0.8]))] = 0.0
    w[rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.2]))] = np.inf
    w += draw(st.sampled_from([0.0, 0.1, 1.0]))  # the Eq. 7 constant: a floor under every weight
    target = int(rng.integers(grid.n_cells))
    return grid, w, target


def check_labels(grid, w, target, dist, succ):
    expected = oracle_cost_to_go(grid, w, target)
    np.testing.assert_array_equal(np.isinf(dist), np.isinf(expected))
    fin = np.isfinite(expected)
    np.testing.assert_allclose(dist[fin], expected[fin], rtol=1e-12, atol=1e-12)
    assert succ[target] == -1
    for i in np.flatnonzero(fin):
        # every chain of successors reaches the target along neighbours, without a loop
        seen, j = 0, int(i)
        while j != target:
            nxt = int(succ[j])
            assert grid.adjacent([j], [nxt]).all()
            assert dist[j] == pytest.approx(w[nxt] + dist[nxt], rel=1e-12, abs=1e-12)
            j, seen = nxt, seen + 1
            assert seen <= grid.n_cells, "successor loop"
    assert (succ[~fin] == -1).all()


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(weighted_grids())
def test_bucket_queue__labels_and_successors_match_networkx(case):
    grid, w, target = case
    got = bucket_cost_to_go(grid, w, target)
    assert got is not None
    check_labels(grid, w, target, got[0], got[1])


@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=weighted_grids())
def test_bucket_queue__wide_buckets_correct_labels_within_a_bucket(case):
    """Buckets wider than the least weight (three slots): labels are corrected, still exact."""
    grid, w, target = case
    with pytest.MonkeyPatch.context() as m:
        m.setattr(buckets, "MAX_BUCKETS", 1)
        m.setattr(buckets, "MAX_TAKES_PER_CELL", 10_000)  # never give up on these small maps
        _, nb = bucket_width(w)
        assert nb <= 3
        got = bucket_cost_to_go(grid, w, target)
    assert got is not None
    check_labels(grid, w, target, got[0], got[1])


def test_bucket_queue__restarts_with_a_larger_pool(monkeypatch):
    grid = SquareGrid(12, 15)
    w = np.random.default_rng(3).uniform(0.1, 2.0, grid.n_cells)
    monkeypatch.setattr(buckets, "_initial_chunks", lambda n, nb: 1)
    dist, succ, _ = bucket_cost_to_go(grid, w, 7)
    check_labels(grid, w, 7, dist, succ)


def test_cost_to_go__falls_back_to_the_sweeps_when_the_buckets_give_up(monkeypatch):
    grid = HexGrid(9, 11)
    w = np.random.default_rng(4).uniform(0.0, 2.0, grid.n_cells)
    monkeypatch.setattr(buckets, "MAX_TAKES_PER_CELL", 0)
    assert bucket_cost_to_go(grid, w, 5) is None
    lab = cost_to_go(grid, w, 5)
    assert lab.sweeps > 0  # the sweeps did the work
    np.testing.assert_allclose(lab.distance, oracle_cost_to_go(grid, w, 5), rtol=1e-9)


def test_bucket_queue__cold_plan_path_uses_it():
    grid = SquareGrid(20, 20)
    risk = RiskMap.from_kill_probability(grid, np.random.default_rng(5).uniform(0, 0.5, 400))
    lab = plan_path(risk, (19, 19), (0, 0), c=0.1).labels
    assert lab.sweeps == 0 and lab.relaxations >= grid.n_cells - 1


@pytest.mark.parametrize(("origin", "target"), [((0, 0), (0, 9)), ((9, 3), (0, 3))])
def test_bucket_queue__equal_cost_routes_run_straight(origin, target):
    """On uniform ground every 9-move route costs the same; the planner flies the straight one."""
    risk = RiskMap.from_kill_probability(SquareGrid(10, 10), 0.0)
    path = plan_path(risk, origin, target, c=0.1)
    assert path.n_moves == 9
    assert path.length == pytest.approx(9.0)


def test_bucket_width__floor_and_cap():
    assert bucket_width(np.array([0.0, np.inf, 0.0])) == (1.0, 2)
    delta, nb = bucket_width(np.array([0.1, 0.5, np.inf, 2.0]))
    assert delta == pytest.approx(0.1) and delta <= 0.1 and nb * delta > 2.0
    delta, nb = bucket_width(np.array([1e-12, 1.0]))
    assert nb <= buckets.MAX_BUCKETS + 2 and delta == pytest.approx(1.0 / buckets.MAX_BUCKETS)


@settings(max_examples=examples(80), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=weighted_grids())
def test_bucket_pair_labels__are_d_star_lites_own_labels(case):
    """(cost, moves) pairs equal those of D* Lite's own full search, bit for bit."""
    from planners import DStarLite

    grid, w, target = case
    p_kill = -np.expm1(-np.where(np.isinf(w), np.inf, w))  # weights of c = 0 back to P(S)
    p_kill[target] = min(p_kill[target], 0.5)
    risk = RiskMap.from_kill_probability(grid, p_kill)
    w0 = np.asarray(DStarLite(risk, target).weights)
    got = bucket_pair_labels(grid, w0, target)
    assert got is not None
    with pytest.MonkeyPatch.context() as m:
        m.setattr(buckets, "MAX_TAKES_PER_CELL", 0)  # the bucket queue gives up: D* Lite's search
        planner = DStarLite(risk, target)
        planner.settle()
    np.testing.assert_array_equal(got[0], planner._dstar.labels.gc)
    np.testing.assert_array_equal(got[1], planner._dstar.labels.gh)
    np.testing.assert_allclose(
        got[0][np.isfinite(got[0])],
        oracle_cost_to_go(grid, w0, target)[np.isfinite(got[0])],
        rtol=1e-12,
        atol=1e-12,
    )


# --------------------------------------------------------------------------- copied plans
def kernel_args(grid):
    return buckets.BucketSolver(grid).kernel_args(buckets.pool_chunks(grid.n_cells))


def plan_of(w, args, target, origin):
    n = w.size
    out = np.empty(n, dtype=np.int64)
    dist = np.empty(n)
    st_, length = buckets.plan_cells(w, args, target, origin, dist, np.empty(n, np.int32), out)
    return st_, out[:length].copy(), dist


def test_stable_chain__a_larger_penalty_elsewhere_gives_the_same_path():
    # The premise of the plans the team loops copy (planners.team.search): a plan that enters
    # no penalised cell and whose chain is stable is the plan of every larger penalty on the
    # same cells, whenever settles_once vouches that search finishes. Maps of uniform ground
    # or patches (exact ties of every kind), every grid kind; among them a few where the
    # larger penalty does turn the path (an order-dependent tie), which must not be stable.
    certified = turned = 0
    for seed in range(2200):
        rng = np.random.default_rng(seed)
        grid = make_grid(("square8", "square4", "hex")[seed % 3], 4 + seed % 7, 5 + seed % 5)
        n = grid.n_cells
        w = 0.1 + (rng.choice([0.0, 0.0, 0.0, 0.05, 0.2, 0.7], n) if seed % 2 else np.zeros(n))
        w[rng.random(n) < 0.05] = np.inf
        origin, target = (int(x) for x in rng.choice(n, 2, replace=False))
        w[[origin, target]] = 0.1
        args = kernel_args(grid)
        st_, other, _ = plan_of(w + rng.uniform(0, 0.3, n), args, target, origin)
        if st_ != 0:
            continue
        used = np.zeros(n)
        used[other[1:-1]] = 1.0
        used[rng.random(n) < 0.1] = 1.0
        pen = float(rng.choice([0.01, 0.1, 0.5]))
        st_, chain, dist = plan_of(w + pen * used, args, target, origin)
        if st_ != 0 or used[chain[1:]].any():
            continue
        stable = buckets.stable_chain(w + pen * used, args, dist, chain, chain.size)
        for more in (1.5, 10.0, 1e3):
            w2 = w + pen * more * used
            if buckets.settles_once(w2, args):
                st2, chain2, _ = plan_of(w2, args, target, origin)
                assert st2 == 0
                if chain2.tolist() != chain.tolist():
                    assert not stable, (seed, more)
                    turned += 1
                elif stable:
                    certified += 1
    assert certified >= 300 and turned >= 2  # both sides of the premise are met


def test_stable_chain__a_tie_between_two_diagonal_moves_is_not_stable():
    # From (0, 1) to (2, 1) around a costly (1, 1): (1, 0) and (1, 2) offer the same cost by
    # two diagonal moves, and which one the search meets first decides.
    grid = SquareGrid(3, 3)
    w = np.full(9, 0.1)
    w[4] = 5.0
    args = kernel_args(grid)
    st_, chain, dist = plan_of(w, args, 7, 1)
    assert st_ == 0 and chain.tolist() in ([1, 3, 7], [1, 5, 7])
    assert not buckets.stable_chain(w, args, dist, chain, chain.size)
    w[5] = 0.2  # now (1, 0) is the only least-cost route
    st_, chain, dist = plan_of(w, args, 7, 1)
    assert chain.tolist() == [1, 3, 7] and buckets.stable_chain(w, args, dist, chain, chain.size)


def test_settles_once__refuses_searches_that_could_hand_back(monkeypatch):
    grid = SquareGrid(6, 7)
    rng = np.random.default_rng(3)
    w = 0.1 + rng.random(grid.n_cells)
    args = kernel_args(grid)
    assert buckets.settles_once(w, args)
    for bad in (0.0, 1e-9):  # a zero weight re-takes; a tiny one raises delta to max / MAX_BUCKETS
        w2 = w.copy()
        w2[5] = bad
        assert not buckets.settles_once(w2, args)
    wide = SquareGrid(20, 20)  # labels up to 400 / 1e-4 bucket widths, over _SAFE_SPAN
    w_wide = np.ones(wide.n_cells)
    w_wide[7] = 1e-4
    assert not buckets.settles_once(w_wide, kernel_args(wide))
    w_wide[7] = 1e-2
    assert buckets.settles_once(w_wide, kernel_args(wide))
    small = buckets.BucketSolver(grid).kernel_args(1)  # a pool of one chunk
    assert not buckets.settles_once(w, small)
    monkeypatch.setattr(buckets, "MAX_TAKES_PER_CELL", 0)
    assert not buckets.settles_once(w, kernel_args(grid))  # no take allowed
