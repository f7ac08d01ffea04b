"""The statistics of the RL benchmark (uavthreat.rlbench.scores): known values and coverage."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import trim_mean

from uavthreat.rlbench.scores import (
    aggregate,
    iqm,
    mean,
    optimality_gap,
    performance_profile,
    probability_of_improvement,
    seed_interval,
    stratified_bootstrap,
    t_mean_interval,
)


def test_rlbench_scores__iqm_of_known_arrays():
    assert iqm(np.arange(8.0)) == pytest.approx(3.5)  # mean of 2, 3, 4, 5
    assert iqm(np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 100.0, -100.0])) == pytest.approx(0.75)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(7, 41))
    np.testing.assert_allclose(iqm(x), trim_mean(x, 0.25, axis=1))  # rliable's definition


def test_rlbench_scores__optimality_gap_caps_at_the_reference():
    assert optimality_gap(np.array([1.5, 1.0, 0.5, 0.0])) == pytest.approx(0.375)
    assert optimality_gap(np.array([2.0, 3.0])) == 0.0


def test_rlbench_scores__bootstrap_interval_covers_the_mean_about_95_percent():
    # synthetic scores: 5 tasks with known means, 8 runs each; the population mean over tasks
    # must fall inside the 95% stratified interval in about 95% of the draws
    rng = np.random.default_rng(1)
    mus = np.array([0.1, 0.4, 0.5, 0.8, 1.0])
    truth = mus.mean()
    hits = 0
    draws = 300
    for d in range(draws):
        scores = [rng.normal(m, 0.25, size=8) for m in mus]
        _, (lo, hi) = stratified_bootstrap(scores, mean, reps=400, seed=d)
        hits += lo <= truth <= hi
    assert 0.88 <= hits / draws <= 0.99, hits / draws


def test_rlbench_scores__interval_is_stratified_by_task():
    # one run per task: a stratified resample can only redraw that run, so no spread at all;
    # pooling the runs across tasks would give a wide interval
    scores = [[0.0], [1.0], [0.5]]
    value, (lo, hi) = stratified_bootstrap(scores, mean, reps=200)
    assert value == lo == hi == pytest.approx(0.5)


def test_rlbench_scores__aggregate_keys_and_point_values():
    scores = [[1.0, 1.0], [0.0, 0.5]]
    agg = aggregate(scores, reps=100)
    assert agg["mean"] == pytest.approx(0.625)
    assert agg["median"] == pytest.approx(0.75)
    assert agg["optimality_gap"] == pytest.approx(0.375)
    for k in ("iqm", "mean", "median", "optimality_gap"):
        lo, hi = agg[f"{k}_ci"]
        assert lo <= agg[k] <= hi


def test_rlbench_scores__probability_of_improvement():
    better = [[0.9, 1.0], [0.8, 0.7]]
    worse = [[0.1, 0.2], [0.3, 0.0]]
    assert probability_of_improvement(better, worse, reps=50)[0] == 1.0
    assert probability_of_improvement(worse, better, reps=50)[0] == 0.0
    assert probability_of_improvement(better, better, reps=50)[0] == pytest.approx(0.5)
    # task 1: 2 of 4 pairs win; task 2: all win -> (0.5 + 1) / 2
    p, (lo, hi) = probability_of_improvement([[1.0, 0.0], [1.0]], [[0.5, 0.5], [0.0]], reps=200)
    assert p == pytest.approx(0.75) and lo <= p <= hi


def test_rlbench_scores__performance_profile():
    taus = np.array([-0.1, 0.25, 0.75, 1.0])
    prof, lo, hi = performance_profile([[0.0, 0.5], [1.0, 1.0]], taus, reps=100)
    # task 1 fractions above tau: 1, 0.5, 0, 0; task 2: 1, 1, 1, 0 -> averaged
    np.testing.assert_allclose(prof, [1.0, 0.75, 0.5, 0.0])
    assert np.all(lo <= prof + 1e-12) and np.all(prof <= hi + 1e-12)


def test_rlbench_scores__bad_scores_are_refused():
    with pytest.raises(ValueError, match="at least one run"):
        stratified_bootstrap([[1.0], []], mean)
    with pytest.raises(ValueError, match="NaN"):
        stratified_bootstrap([[float("nan")]], mean)
    with pytest.raises(ValueError, match="reps"):
        stratified_bootstrap([[1.0]], mean, reps=0)


def test_rlbench_scores__t_interval_of_known_values():
    # 3 seeds: mean 0.4, s = 0.2, t(0.975, 2) = 4.3027 (the table) -> 0.4 -+ 4.3027 * 0.2 / sqrt(3)
    m, (lo, hi) = t_mean_interval([0.2, 0.4, 0.6])
    assert m == pytest.approx(0.4)
    assert (lo, hi) == pytest.approx((0.4 - 0.49683, 0.4 + 0.49683), abs=1e-4)
    # 2 seeds: s = sqrt(0.5), t(0.975, 1) = 12.7062 -> 0.5 -+ 12.7062 * sqrt(0.5) / sqrt(2)
    m, (lo, hi) = t_mean_interval([0.0, 1.0])
    assert (m, lo, hi) == pytest.approx((0.5, 0.5 - 6.3531, 0.5 + 6.3531), abs=1e-4)
    # 90 %: t(0.95, 2) = 2.9200
    _, (lo, _) = t_mean_interval([0.2, 0.4, 0.6], confidence=0.9)
    assert lo == pytest.approx(0.4 - 2.9200 * 0.2 / 3**0.5, abs=1e-4)
    assert t_mean_interval([1.0, 1.0, 1.0]) == (1.0, (1.0, 1.0))  # no spread over seeds


def test_rlbench_scores__one_seed_has_no_interval():
    assert t_mean_interval([0.7]) == (0.7, None)
    assert seed_interval([0.7]) is None
    # 2 seeds: resamples of (0, 1) have means 0, 0.5, 1 (a quarter each at the ends)
    assert seed_interval([0.0, 1.0]) == [0.0, 1.0]
    assert seed_interval([0.25, 0.25]) == [0.25, 0.25]
