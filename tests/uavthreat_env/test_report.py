"""Tests of uavthreat_env.report: MissionReport, Wilson intervals and pooled reports."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.report import EvaluationError, MissionReport, combine_reports, wilson_interval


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


def test_wilson_interval__reaches_0_and_1_exactly_and_holds_its_estimate():
    # centre -/+ half rounds: 20,000 of 20,000 once gave an upper end of 0.9999999999999999
    for n in range(1, 20_001):
        assert wilson_interval(n, n)[1] == 1.0
        assert wilson_interval(0, n)[0] == 0.0
    for n in (1, 2, 7, 100, 12_345):
        for s in range(0, n + 1, max(1, n // 50)):
            lo, hi = wilson_interval(s, n)
            assert 0.0 <= lo <= s / n <= hi <= 1.0
    # a report of a certain mission: its interval holds its point estimate, 1
    rep = MissionReport(np.array([0.0, 1.0]), episodes=2000, counts=np.array([0, 2000]))
    assert rep.interval(1) == (wilson_interval(2000, 2000)[0], 1.0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((5, 3), "successes=5 is out of range"),
        ((-1, 3), "successes=-1"),
        ((1.5, 3), "successes=1.5 is not an integer"),
        ((1, 2.0), "n=2.0 is not an integer"),
        ((True, 3), "successes=True"),
    ],
)
def test_wilson_interval__refuses_bad_counts(args, match):
    with pytest.raises(EvaluationError, match=match):
        wilson_interval(*args)


def test_wilson_interval__all_successes_is_a_valid_interval():
    lo, hi = wilson_interval(3, 3)
    assert 0.0 < lo < 1.0 and hi == 1.0


def test_combine_reports__pools_counts_and_weights_means():
    a = MissionReport(np.array([0.5, 0.5]), episodes=2, counts=[1, 1], mean_flight_time=4.0)
    b = MissionReport(np.array([0.0, 1.0]), episodes=6, counts=[0, 6], mean_flight_time=8.0)
    pooled = combine_reports([a, b])
    assert pooled.episodes == 8 and pooled.p_at_least(1) == 7 / 8
    assert pooled.counts.tolist() == [1, 7]
    assert pooled.mean_flight_time == pytest.approx(7.0)


def test_combine_reports__refuses_empty_and_mixed_team_sizes():
    a = MissionReport(np.array([0.5, 0.5]), episodes=2, counts=[1, 1])
    b = MissionReport(np.array([0.0, 0.0, 1.0]), episodes=2, counts=[0, 0, 2])
    with pytest.raises(EvaluationError, match="empty"):
        combine_reports([])
    with pytest.raises(EvaluationError, match="different team sizes"):
        combine_reports([a, b])


def test_combine_reports__one_seed_twice_is_refused_and_the_pool_names_its_seeds():
    """The same seed is the same sample: pooling it twice would halve the interval for nothing."""
    from uavthreat_env.evaluation import monte_carlo

    risk = RiskMap.from_kill_probability(SquareGrid(1, 3), 0.3)
    a, b = (monte_carlo(risk, [[0, 1, 2]], 200, seed=s) for s in (0, 1))
    with pytest.raises(EvaluationError, match="two reports of seed 0"):
        combine_reports([a, a])
    pooled = combine_reports([a, b])
    assert pooled.seed is None and pooled.extra["seeds"] == [0, 1]
    assert combine_reports([a]).seed == 0


def test_mission_report__method_is_one_of_the_known_ones():
    with pytest.raises(EvaluationError, match=r"method='foo' is unknown: use one of 'exact'"):
        MissionReport(np.array([0.5, 0.5]), method="foo")
