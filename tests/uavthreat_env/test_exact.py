"""Tests of uavthreat_env.exact: the exact outcome (against brute force) and the exact report."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import monte_carlo
from uavthreat_env.exact import (
    MAX_EXACT_STATES,
    EvaluationError,
    conditional_presence,
    exact_outcome,
    exact_report,
)

from .evaluation_cases import LOWER, SEC7, UPPER, brute_outcome, random_general_risk, random_walk


# --------------------------------------------------------------------------- exact: by hand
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


@settings(max_examples=examples(25), deadline=None)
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
    with pytest.raises(EvaluationError, match="arrivals=0.0 is not an integer"):
        conditional_presence(risk, [[0, 1, 2]], 0.0)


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


def test_exact__a_nearly_certain_loss_is_still_a_distribution():
    """On corridors of P(S) close to 1 the DP's sums once left P(0 arrive) a few units in the
    last place above 1, and exact_report (a MissionReport) refused its own valid mission."""
    from planners import plan_path
    from uavthreat_env.exact import exact_report

    rng = np.random.default_rng(0)
    for trial in range(300):
        length, m = int(rng.integers(3, 12)), int(rng.integers(1, 6))
        p = 1 - 10.0 ** -rng.uniform(3, 15, length)
        p[0] = rng.uniform(0, 0.99)
        model = ("independent", "latent")[trial % 2]
        risk = RiskMap.from_kill_probability(SquareGrid(1, length), p, model)
        paths = [plan_path(risk, 0, length - 1)] * m
        d = exact_outcome(risk, paths)
        assert d.min() >= 0.0 and d.max() <= 1.0 and d.sum() == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_array_equal(exact_report(risk, paths).distribution, d)
    g = SquareGrid(1, 2)  # a P(S) = 1 cell: every UAV lost, exactly
    d = exact_outcome(RiskMap.from_kill_probability(g, [0.9, 1.0], "independent"), [[0, 1]] * 4)
    assert d.tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]


def test_exact_and_monte_carlo__a_bool_in_a_path_is_refused():
    risk = RiskMap.from_kill_probability(SquareGrid(1, 4), 0.1)
    for call in (exact_outcome, lambda r, p: monte_carlo(r, p, episodes=10)):
        with pytest.raises(EvaluationError, match=r"paths\[0\] holds a bool"):
            call(risk, [[True, 2, 3]])
