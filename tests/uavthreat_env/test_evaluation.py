"""Tests of uavthreat_env.evaluation: Monte Carlo of fixed paths and policy play."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import (
    EvaluationError,
    evaluate_policy,
    exact_outcome,
    exact_report,
    monte_carlo,
)

from .evaluation_cases import LOWER, SEC7, UPPER, random_general_risk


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
    # + 3 episodes: for a probability near 0 (n p << 1) a single count is already many sigmas
    # (the Poisson regime), and P(count >= 4) at n p = 0.04 is 1e-7
    assert np.all(np.abs(report.distribution - exact) <= 4 * sigma + 3 / n), (
        report.distribution,
        exact,
    )


@settings(max_examples=examples(8), deadline=None)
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


@pytest.mark.parametrize("seed", [1.5, "abc", True, -3])
def test_monte_carlo__refuses_bad_seeds(seed):
    with pytest.raises(EvaluationError, match="seed="):
        monte_carlo(SEC7, [UPPER], 10, seed=seed)


def test_monte_carlo__numpy_int_seed_is_reported():
    rep = monte_carlo(SEC7, [UPPER], 10, seed=np.int64(4))
    assert rep.seed == 4
    assert rep.counts.tolist() == monte_carlo(SEC7, [UPPER], 10, seed=4).counts.tolist()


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


# ------------------------------------------------------------------ memory-bounded batches
def test_monte_carlo__batch_size_follows_the_memory_budget():
    from uavthreat_env.evaluation import DEFAULT_CHUNK, chunk_for_budget, episode_state_bytes

    assert episode_state_bytes(90_000, 1) == 2 * 90_000 + 128
    assert episode_state_bytes(100, 2, per_episode_beliefs=True, n_events=3) == 1000 + 3 + 192
    assert chunk_for_budget(900, 3) == DEFAULT_CHUNK  # small maps: the fastest batch
    assert chunk_for_budget(2000 * 2000, 1) == 64 * 2**20 // (8_000_000 + 128)
    assert chunk_for_budget(10**8, 1, memory_budget=1) == 1  # never 0
    assert chunk_for_budget(10**6, 1, memory_budget=None, cap=77) == 77
    g = SquareGrid(300, 300)
    risk = RiskMap.from_kill_probability(g, 0.01)
    path = [[g.index(299 - i, 299 - i) for i in range(300)]]
    # only the path's 300 cells are simulated: the budget counts them, not the map's 90,000
    rep = monte_carlo(risk, path, 200, seed=0, memory_budget=4 * 2**20)
    assert rep.chunk_size == DEFAULT_CHUNK
    rep = monte_carlo(risk, path, 200, seed=0, memory_budget=20_000)
    assert rep.chunk_size == 20_000 // (2 * 300 + 128) == 27
    assert monte_carlo(risk, path, 200, seed=0, chunk_size=10).chunk_size == 10
    assert monte_carlo(risk, path, 50, seed=0, memory_budget=None).chunk_size == DEFAULT_CHUNK


def test_monte_carlo__peak_memory_is_bounded_by_the_budget():
    import tracemalloc

    g = SquareGrid(300, 300)
    risk = RiskMap.from_kill_probability(g, 0.01)
    path = [[g.index(299 - i, 299 - i) for i in range(300)]]
    monte_carlo(risk, path, 10, seed=0)  # build the grid's tables outside the measurement
    tracemalloc.start()
    monte_carlo(risk, path, 3000, seed=0, memory_budget=8 * 2**20)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # 8 MiB of batch state + the simulator's per-map tables (~20 MB at 90k cells); the old
    # fixed batch of 4096 episodes held 4096 x 180 kB = 737 MB of threat tables
    assert peak < 40 * 2**20, peak / 2**20


def test_monte_carlo__reproducible_for_a_given_batch_size_whatever_the_budget():
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), np.linspace(0, 0.4, 9))
    paths = [[0, 4, 8], [0, 1, 5, 8]]
    a = monte_carlo(risk, paths, 5003, seed=5, chunk_size=100, memory_budget=None)
    per = 2 * 5 + 64 * 2 + 64  # the budget counts the paths' 5 distinct cells
    b = monte_carlo(risk, paths, 5003, seed=5, memory_budget=100 * per + per - 1)
    assert b.chunk_size == 100 and a.counts.tolist() == b.counts.tolist()
    assert a.mean_exposure == b.mean_exposure and a.mean_flight_time == b.mean_flight_time
    assert a.counts.sum() == 5003  # the last, partial batch counts its 3 episodes only
    c = monte_carlo(risk, paths, 5003, seed=5, chunk_size=101, memory_budget=None)
    assert c.chunk_size == 101  # another batch size is recorded, so it can be reproduced too
    assert_within_4_sigma(c, exact_outcome(risk, paths))
    assert_within_4_sigma(a, exact_outcome(risk, paths))


@pytest.mark.parametrize("bad", [1.5, -1, True, 2**40])
def test_episode_seeds__episodes_is_a_count(bad):
    """1.5 had given numpy's TypeError, -1 'negative dimensions', 10**10 a MemoryError."""
    from uavthreat_env.evaluation import EvaluationError, episode_seeds

    with pytest.raises(EvaluationError, match=rf"episodes={bad!r}"):
        episode_seeds(0, bad)
