"""Tests of uavthreat_env.evaluation: exact outcome (against brute force), reports, Monte Carlo."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import (
    MAX_EXACT_STATES,
    EvaluationError,
    MissionReport,
    conditional_presence,
    evaluate_policy,
    exact_outcome,
    exact_report,
    monte_carlo,
    wilson_interval,
)


# --------------------------------------------------------------------------- oracles
def brute_outcome(risk: RiskMap, paths) -> np.ndarray:
    """Enumerate every presence configuration of the visited cells (2**cells terms)."""
    paths = [np.asarray(p) for p in paths]
    m = len(paths)
    cells = np.unique(np.concatenate(paths))
    p = risk.p_occupied
    out = np.zeros(m + 1)
    for bits in itertools.product([0, 1], repeat=cells.size):
        e = dict(zip(cells.tolist(), bits, strict=True))
        weight = np.prod([p[c] if b else 1 - p[c] for c, b in e.items()])
        if weight == 0.0:
            continue
        q = {c: risk.p_kill_if_threat[c] if b else risk.p_kill_if_clear[c] for c, b in e.items()}
        dist = np.zeros(m + 1)
        dist[0] = 1.0
        for path in paths:  # given the presences the UAVs are independent: Poisson-binomial
            s = np.prod([1 - q[c] for c in path.tolist()])
            dist[1:] = dist[1:] * (1 - s) + dist[:-1] * s
            dist[0] *= 1 - s
        out += weight * dist
    return out


def random_general_risk(grid, rng) -> RiskMap:
    n = grid.n_cells
    return RiskMap(
        grid,
        p_occupied=rng.uniform(0, 1, n),
        p_detect_given_threat=rng.uniform(0, 1, n),
        p_detect_given_clear=rng.uniform(0, 0.3, n),
        p_kill_given_detect=rng.uniform(0, 1, n),
    )


def random_walk(grid, start, length, rng) -> list[int]:
    cells = [start]
    for _ in range(length - 1):
        nb = grid.neighbors[cells[-1]]
        cells.append(int(rng.choice(nb[nb >= 0])))
    return cells


# --------------------------------------------------------------------------- exact: by hand
SEC7 = RiskMap.from_kill_probability(SquareGrid(2, 3), [[0, 0.1, 0], [0, 0.2, 0]])
UPPER, LOWER = [0, 1, 2], [0, 4, 2]  # through P(S) = 0.1 and through 0.2


def test_exact_outcome__section7_same_path_by_hand():
    # Both UAVs on the safer path: both arrive with 1 - p1, none with p1 (§7).
    assert exact_outcome(SEC7, [UPPER, UPPER]) == pytest.approx([0.1, 0.0, 0.9], abs=1e-15)


def test_exact_outcome__section7_different_paths_by_hand():
    p1, p2 = 0.1, 0.2
    expected = [p1 * p2, p1 * (1 - p2) + p2 * (1 - p1), (1 - p1) * (1 - p2)]
    assert exact_outcome(SEC7, [UPPER, LOWER]) == pytest.approx(expected, abs=1e-15)


def test_exact_outcome__independent_model_same_path_is_binomial():
    risk = RiskMap.from_kill_probability(SEC7.grid, SEC7.p_kill, model="independent")
    assert exact_outcome(risk, [UPPER, UPPER]) == pytest.approx([0.01, 0.18, 0.81], abs=1e-15)


def test_exact_outcome__one_path_is_eq3_survival():
    rng = np.random.default_rng(3)
    grid = SquareGrid(4, 4)
    risk = random_general_risk(grid, rng)
    path = [0, 5, 6, 11, 15]  # no revisits: Eq. 3 is exact for one UAV
    assert exact_outcome(risk, [path])[1] == pytest.approx(risk.survival(path), rel=1e-13)


def test_exact_outcome__accepts_path_objects_and_arrays():
    class P:  # anything with .cells, like planners.Path
        cells = np.array(UPPER)

    assert exact_outcome(SEC7, [P(), np.array(LOWER)]) == pytest.approx(
        exact_outcome(SEC7, [UPPER, LOWER])
    )


# --------------------------------------------------------------------------- exact: brute force
def test_exact_outcome__m12_matches_brute_force_enumeration():
    rng = np.random.default_rng(12)
    grid = SquareGrid(2, 3)
    risk = random_general_risk(grid, rng)
    # 12 UAVs on 8 distinct paths, some repeated, some revisiting cells (2**6 presence configs).
    base = [
        [0, 1, 2, 5],
        [0, 4, 5],
        [0, 1, 4, 5],
        [0, 3, 4, 1, 2, 5],
        [0, 1, 0, 1, 2, 5],
        [0, 3, 4, 5],
    ]
    base += [random_walk(grid, 0, 6, rng), random_walk(grid, 0, 8, rng)]
    paths = base + base[:4]
    got = exact_outcome(risk, paths)
    want = brute_outcome(risk, paths)
    assert got.shape == (13,)
    assert np.abs(got - want).max() < 1e-15
    # relative accuracy even in the tails (no cancellation)
    assert np.max(np.abs(got - want) / want) < 1e-12
    assert got.sum() == pytest.approx(1.0, abs=1e-14)


def test_exact_outcome__m12_tiny_tail_probabilities_are_relatively_accurate():
    # Almost-safe cells: P(none arrive) is ~1e-30, which inclusion-exclusion would lose.
    grid = SquareGrid(2, 3)
    risk = RiskMap.from_kill_probability(grid, np.full(6, 1e-3), model="independent")
    paths = [[0, 1, 2, 5]] * 6 + [[0, 4, 5]] * 6
    got = exact_outcome(risk, paths)
    want = brute_outcome(risk, paths)
    assert got[0] > 0
    assert np.max(np.abs(got - want) / want) < 1e-10


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 5),
    model=st.sampled_from(["latent", "independent", "general"]),
)
def test_exact_outcome__matches_brute_force_on_random_paths(seed, m, model):
    rng = np.random.default_rng(seed)
    grid = SquareGrid(3, 3)
    if model == "general":
        risk = random_general_risk(grid, rng)
    else:
        risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.6, grid.n_cells), model)
    paths = [random_walk(grid, 0, int(rng.integers(2, 7)), rng) for _ in range(m)]
    got = exact_outcome(risk, paths)
    assert got == pytest.approx(brute_outcome(risk, paths), abs=1e-14)
    assert np.all(got >= 0)
    # order of the UAVs does not matter
    assert exact_outcome(risk, paths[::-1]) == pytest.approx(got, abs=1e-15)


def test_exact_outcome__impassable_cell_kills_every_entrant():
    grid = SquareGrid(1, 3)
    risk = RiskMap.from_kill_probability(grid, [0.0, 1.0, 0.0])
    assert exact_outcome(risk, [[0, 1, 2], [0, 1, 2]]).tolist() == [1.0, 0.0, 0.0]


def test_conditional_presence__matches_bayes_by_brute_force():
    rng = np.random.default_rng(5)
    grid = SquareGrid(2, 3)
    risk = random_general_risk(grid, rng)
    paths = [[0, 1, 2, 5], [0, 4, 5], [0, 1, 4, 5]]
    for j in range(4):
        post = conditional_presence(risk, paths, j)
        base = brute_outcome(risk, paths)[j]
        for cell in range(grid.n_cells):
            forced = risk.replace(p_occupied=np.where(np.arange(6) == cell, 1.0, risk.p_occupied))
            want = risk.p_occupied[cell] * brute_outcome(forced, paths)[j] / base
            assert post[cell] == pytest.approx(want, rel=1e-10, abs=1e-14)


def test_conditional_presence__rejects_impossible_outcome():
    risk = RiskMap.from_kill_probability(SquareGrid(1, 3), [0.0, 0.0, 0.0])
    with pytest.raises(EvaluationError, match="probability 0"):
        conditional_presence(risk, [[0, 1, 2]], 0)
    with pytest.raises(EvaluationError, match="arrivals=5"):
        conditional_presence(risk, [[0, 1, 2]], 5)


# --------------------------------------------------------------------------- exact: bad input
@pytest.mark.parametrize(
    ("paths", "match"),
    [
        ([], "empty"),
        ([0, 1, 2], "single cell id"),
        ("012", "not a list of paths"),
        ([[0]], "fewer than 2 cells"),
        ([[0, 1, 9]], "outside"),
        ([[0, -1]], "outside"),
        ([[0, 2]], "not adjacent"),
        ([[0.0, 1.0]], "integer"),
        ([[[0, 1]]], "1-D"),
    ],
)
def test_exact_outcome__bad_paths_raise(paths, match):
    with pytest.raises(EvaluationError, match=match):
        exact_outcome(SEC7, paths)


def test_exact_outcome__single_path_object_is_rejected_with_advice():
    class P:
        cells = np.array(UPPER)

    with pytest.raises(EvaluationError, match="single path"):
        exact_outcome(SEC7, P())


def test_exact_outcome__bad_risk_raises():
    with pytest.raises(EvaluationError, match="not a RiskMap"):
        exact_outcome(np.zeros(6), [UPPER])


def test_exact_outcome__too_many_distinct_paths_raise():
    grid = SquareGrid(1, 30)
    risk = RiskMap.from_kill_probability(grid, 0.1)
    # 21 distinct paths (lengths differ by a back-and-forth step) -> 2**21 states
    paths = [[0, 1] * (i + 1) + [2] for i in range(21)]
    assert 2**21 > MAX_EXACT_STATES
    with pytest.raises(EvaluationError, match="monte_carlo"):
        exact_outcome(risk, paths)


def test_exact_outcome__many_uavs_on_one_path_are_cheap():
    risk = RiskMap.from_kill_probability(SquareGrid(1, 3), [0.0, 0.3, 0.0])
    d = exact_outcome(risk, [[0, 1, 2]] * 200)
    assert d[0] == pytest.approx(0.3) and d[-1] == pytest.approx(0.7) and d[1:-1].sum() < 1e-15


# --------------------------------------------------------------------------- reports
def test_exact_report__flight_time_and_exposure_by_hand():
    # One UAV on 0 -> 1 -> 2 with P(S) = (0, 0.5, 0) latent: it makes move 1 surely and
    # move 2 with probability 0.5; it always enters cell 1 (exposure log 2).
    risk = RiskMap.from_kill_probability(SquareGrid(1, 3), [0.0, 0.5, 0.0])
    rep = exact_report(risk, [[0, 1, 2]])
    assert rep.mean_flight_time == pytest.approx(1.5)
    assert rep.mean_exposure == pytest.approx(np.log(2.0))
    assert rep.episodes == 0 and rep.method == "exact"
    assert rep.interval(1) == (0.5, 0.5)


def test_mission_report__probabilities_and_json():
    rep = MissionReport(
        np.array([0.1, 0.2, 0.7]),
        episodes=1000,
        counts=np.array([100, 200, 700]),
        method="monte-carlo",
    )
    assert rep.p_all == pytest.approx(0.7)
    assert rep.p_none == pytest.approx(0.1)
    assert rep.p_at_least(1) == pytest.approx(0.9)
    assert rep.p_at_least(0) == pytest.approx(1.0)
    lo, hi = rep.interval(1)
    assert lo < 0.9 < hi and hi - lo < 0.05
    d = json.loads(json.dumps(rep.to_dict()))
    assert d["distribution"] == [0.1, 0.2, 0.7] and d["interval_method"] == "wilson"
    assert d["mean_flight_time"] is None  # NaN is not JSON
    with pytest.raises(EvaluationError, match="k=3"):
        rep.p_at_least(3)
    with pytest.raises(EvaluationError, match="k=-1"):
        rep.interval(-1)


def test_mission_report__is_frozen():
    rep = MissionReport(np.array([0.5, 0.5]))
    with pytest.raises(AttributeError):
        rep.episodes = 3  # type: ignore[misc]
    with pytest.raises(ValueError):
        rep.distribution[0] = 1.0


def test_wilson_interval__known_values_and_errors():
    # Wilson 95% for 0 of 10: (0, 0.2775); for 5 of 10: (0.2366, 0.7634)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-4)
    with pytest.raises(EvaluationError, match="n=0"):
        wilson_interval(0, 0)
    with pytest.raises(EvaluationError, match="confidence=1.5"):
        wilson_interval(1, 2, confidence=1.5)


# --------------------------------------------------------------------------- Monte Carlo
def walk_to_target(grid, o, t, rng, max_len=25) -> list[int]:
    """A random walk from o stopped at its first visit of t (revisits other cells)."""
    while True:
        cells = [o]
        while cells[-1] != t and len(cells) < max_len:
            nb = grid.neighbors[cells[-1]]
            cells.append(int(rng.choice(nb[nb >= 0])))
        if cells[-1] == t:
            return cells


def assert_within_4_sigma(report, exact):
    n = report.episodes
    sigma = np.sqrt(np.maximum(exact * (1 - exact), 1e-12) / n)
    assert np.all(np.abs(report.distribution - exact) <= 4 * sigma + 1e-12), (
        report.distribution,
        exact,
    )


@settings(max_examples=8, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 4),
    model=st.sampled_from(["latent", "independent", "general"]),
)
def test_monte_carlo__within_4_sigma_of_exact_on_random_maps(seed, m, model):
    rng = np.random.default_rng(seed)
    grid = SquareGrid(3, 3)
    if model == "general":
        risk = random_general_risk(grid, rng)
    else:
        risk = RiskMap.from_kill_probability(grid, rng.uniform(0, 0.5, 9), model)
    o, t = 0, 8
    # paths that share cells, revisit cells, and may be identical
    paths = [walk_to_target(grid, o, t, rng) for _ in range(m)]
    if m > 1 and rng.random() < 0.5:
        paths[1] = paths[0]
    rep = monte_carlo(risk, paths, 20000, seed=int(rng.integers(2**31)), chunk_size=8192)
    assert_within_4_sigma(rep, exact_outcome(risk, paths))
    assert rep.counts.sum() == 20000


def test_monte_carlo__section7_two_paths_match_by_hand():
    # Same path: both arrive together (1 - p1); different paths: none arrive with p1 p2.
    same = monte_carlo(SEC7, [UPPER, UPPER], 40000, seed=1)
    assert same.counts[1] == 0
    assert_within_4_sigma(same, np.array([0.1, 0.0, 0.9]))
    diff = monte_carlo(SEC7, [UPPER, LOWER], 40000, seed=2)
    assert_within_4_sigma(diff, np.array([0.02, 0.26, 0.72]))


def test_monte_carlo__flight_time_and_exposure_match_exact_report():
    rng = np.random.default_rng(7)
    grid = SquareGrid(3, 4)
    risk = random_general_risk(grid, rng)
    paths = [walk_to_target(grid, 0, 11, rng) for _ in range(3)]
    mc = monte_carlo(risk, paths, 30000, seed=3)
    ex = exact_report(risk, paths)
    assert mc.mean_flight_time == pytest.approx(ex.mean_flight_time, rel=0.02)
    assert mc.mean_exposure == pytest.approx(ex.mean_exposure, rel=0.02)


def test_monte_carlo__reproducible_from_seed_and_chunked():
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), np.linspace(0, 0.4, 9))
    paths = [[0, 4, 8], [0, 1, 5, 8], [0, 3, 7, 8]]
    a = monte_carlo(risk, paths, 5000, seed=11, chunk_size=700)
    b = monte_carlo(risk, paths, 5000, seed=11, chunk_size=700)
    c = monte_carlo(risk, paths, 5000, seed=12, chunk_size=700)
    assert a.counts.tolist() == b.counts.tolist()
    assert a.counts.tolist() != c.counts.tolist()
    assert a.chunk_size == 700 and a.seed == 11 and a.episodes == 5000
    # a generator is consumed: two calls on one generator differ
    g = np.random.default_rng(0)
    assert (
        monte_carlo(risk, paths, 2000, seed=g).counts.tolist()
        != monte_carlo(risk, paths, 2000, seed=g).counts.tolist()
    )


def test_monte_carlo__scenario_name_and_max_cycles():
    from uavthreat_env.scenarios import make_scenario

    sc = make_scenario("tiny")
    detour = [sc.origin_cell] + [
        sc.grid.index(r, c)
        for r, c in [(1, 1), (2, 1), (3, 1), (4, 2), (4, 3), (4, 4), (3, 5), (2, 5), (1, 6), (0, 6)]
    ]
    rep = monte_carlo("tiny", [detour], 200, seed=0)
    assert rep.p_all == 1.0 and rep.mean_flight_time == len(detour) - 1
    cut = monte_carlo("tiny", [detour], 200, seed=0, max_cycles=5)  # time limit before the target
    assert cut.p_all == 0.0 and cut.mean_flight_time == 5


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"episodes": 0}, "episodes=0"),
        ({"episodes": 10, "chunk_size": 0}, "chunk_size=0"),
        ({"episodes": 10, "paths": [[0, 1, 2], [1, 2]]}, "start at the origin"),
        ({"episodes": 10, "paths": [[0, 1, 2, 1, 2]]}, "before its last cell"),
        ({"episodes": 10, "max_cycles": 0}, "max_cycles=0"),
        ({"episodes": 10, "risk_or_scenario": 3}, "not a RiskMap, a Scenario"),
    ],
)
def test_monte_carlo__bad_arguments_raise(kwargs, match):
    args = {"risk_or_scenario": SEC7, "paths": [UPPER], **kwargs}
    with pytest.raises(EvaluationError, match=match):
        monte_carlo(**args)


def test_monte_carlo__impassable_cell_on_path_raises():
    risk = RiskMap.from_kill_probability(SquareGrid(1, 3), [0.0, 1.0, 0.0])
    with pytest.raises(EvaluationError, match="P\\(S\\) = 1"):
        monte_carlo(risk, [[0, 1, 2]], 10)


# --------------------------------------------------------------------------- policies
class FollowPath:
    """A policy flying fixed paths from the grid observation (own-cell channel 1)."""

    def __init__(self, grid, path):
        self.grid = grid
        self.next = {a: b for a, b in zip(path[:-1], path[1:], strict=True)}

    def predict(self, observation, deterministic=True):
        cell = int(np.argmax(observation["observation"][1]))
        return np.array(self.grid.direction_between(cell, self.next[cell])), None


def test_evaluate_policy__path_policy_matches_exact_outcome():
    from uavthreat_env.scenario import Scenario

    grid = SquareGrid(3, 3)
    risk = RiskMap.from_kill_probability(grid, [0, 0.3, 0, 0.2, 0.4, 0.1, 0, 0.2, 0], "latent")
    sc = Scenario(grid, risk, (0, 0), (2, 2), n_uavs=2)
    path = [0, 1, 4, 5, 8]
    rep = evaluate_policy(sc, FollowPath(grid, path), 3000, seed=5)
    assert rep.method == "policy" and rep.episodes == 3000
    assert_within_4_sigma(rep, exact_outcome(risk, [path, path]))
    ex = exact_report(risk, [path, path])
    assert rep.mean_flight_time == pytest.approx(ex.mean_flight_time, rel=0.03)
    again = evaluate_policy(sc, FollowPath(grid, path), 300, seed=5)
    assert (
        again.counts.tolist()
        == evaluate_policy(sc, FollowPath(grid, path), 300, seed=5).counts.tolist()
    )


def test_evaluate_policy__bad_arguments_raise():
    from uavthreat_env.scenario import Scenario

    grid = SquareGrid(3, 3)
    sc = Scenario(grid, RiskMap.from_kill_probability(grid, 0.0), (0, 0), (2, 2))
    with pytest.raises(EvaluationError, match="no predict"):
        evaluate_policy(sc, object(), 10)
    with pytest.raises(EvaluationError, match="episodes=0"):
        evaluate_policy(sc, FollowPath(grid, [0, 4, 8]), 0)
    with pytest.raises(EvaluationError, match="not a ParallelEnv"):
        evaluate_policy(42, FollowPath(grid, [0, 4, 8]), 1)
    with pytest.raises(EvaluationError, match="seed=-1"):
        evaluate_policy(sc, FollowPath(grid, [0, 4, 8]), 1, seed=-1)
