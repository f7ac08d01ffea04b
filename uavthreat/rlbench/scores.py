"""Aggregate scores with interval estimates, after Agarwal et al. (2021) and their ``rliable``.

A small numpy implementation of rliable's algorithms (rliable is not a dependency):

* :func:`iqm` the interquartile mean (the mean of the middle 50 % of all runs, rliable's
  ``scipy.stats.trim_mean(scores, 0.25)`` over the flattened runs x tasks);
* :func:`optimality_gap` ``gamma - mean(min(score, gamma))`` with gamma = 1 (the reference);
* :func:`stratified_bootstrap` resamples the runs of every task with replacement,
  independently per task (the strata), and gives the percentile interval of a statistic over
  the resamples (rliable's ``StratifiedBootstrap`` and ``get_interval_estimates``, percentile
  method);
* :func:`probability_of_improvement` P(X > Y) of two agents: per task the Mann-Whitney
  statistic over all pairs of runs (ties count one half), averaged over tasks, with a
  stratified-bootstrap interval resampling both agents' runs;
* :func:`performance_profile` the fraction of runs with score > tau, with bootstrap bands;
* :func:`t_mean_interval` the Student-t interval of a mean over seeds,
  ``mean +- t(0.975, n - 1) s / sqrt(n)``, beside the bootstrap one
  (:func:`bootstrap_mean_interval`); both undefined (None) for a single run, whose spread
  over seeds nobody has seen.

Scores of an agent are a list per task of its runs' normalised scores (a task may have fewer
runs than another).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.stats import t as student_t

from uavthreat_env.validation import as_generator, check_int, check_real

__all__ = [
    "iqm",
    "mean",
    "median",
    "optimality_gap",
    "AGGREGATES",
    "stratified_bootstrap",
    "aggregate",
    "probability_of_improvement",
    "performance_profile",
    "bootstrap_mean_interval",
    "seed_interval",
    "t_mean_interval",
    "DEFAULT_REPS",
]

#: Bootstrap resamples (rliable's default is 50,000; 2,000 keeps the percentiles to ~0.01).
DEFAULT_REPS = 2_000


def _last_axis(x: NDArray) -> NDArray:
    return np.asarray(x, dtype=np.float64)


def iqm(x: NDArray) -> NDArray:
    """Interquartile mean along the last axis: the mean of the middle 50 % of the values.

    As ``scipy.stats.trim_mean(x, 0.25, axis=-1)``: ``int(0.25 n)`` values are cut at each end.

    >>> float(iqm(np.arange(8.0)))
    3.5
    """
    x = np.sort(_last_axis(x), axis=-1)
    n = x.shape[-1]
    cut = int(0.25 * n)
    return x[..., cut : n - cut].mean(axis=-1)


def mean(x: NDArray) -> NDArray:
    """Mean along the last axis."""
    return _last_axis(x).mean(axis=-1)


def median(x: NDArray) -> NDArray:
    """Median along the last axis."""
    return np.median(_last_axis(x), axis=-1)


def optimality_gap(x: NDArray, gamma: float = 1.0) -> NDArray:
    """``gamma - mean(min(x, gamma))`` along the last axis: how far below the reference."""
    return gamma - np.minimum(_last_axis(x), gamma).mean(axis=-1)


#: The aggregates of the leaderboard: name -> statistic along the last axis.
AGGREGATES: dict[str, Callable[[NDArray], NDArray]] = {
    "iqm": iqm,
    "mean": mean,
    "median": median,
    "optimality_gap": optimality_gap,
}


def _strata(scores: Sequence[Sequence[float]]) -> list[NDArray]:
    tasks = [np.asarray(s, dtype=np.float64).reshape(-1) for s in scores]
    if not tasks or any(t.size == 0 for t in tasks):
        raise ValueError("scores need at least one run on every task: give a list per task.")
    if any(not np.isfinite(t).all() for t in tasks):
        raise ValueError("scores hold NaN or inf: normalise by a reference with P > 0.")
    return tasks


def _resample(tasks: list[NDArray], reps: int, rng: np.random.Generator) -> NDArray:
    """``(reps, total runs)``: each task's runs drawn with replacement, task by task."""
    parts = [t[rng.integers(0, t.size, size=(reps, t.size))] for t in tasks]
    return np.concatenate(parts, axis=1)


def stratified_bootstrap(
    scores: Sequence[Sequence[float]],
    statistic: Callable[[NDArray], NDArray],
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
) -> tuple[float, tuple[float, float]]:
    """Point value and percentile interval of ``statistic`` over all runs of all tasks.

    Parameters
    ----------
    scores : list (one per task) of lists of run scores
    statistic : callable
        Reduces the last axis (the pooled runs), e.g. :func:`iqm`.
    reps : int
        Bootstrap resamples.
    confidence : float
        In (0, 1).
    seed : int or Generator

    Returns
    -------
    (value, (lo, hi))
    """
    reps = check_int("reps", reps, 1, hint="give the number of resamples")
    check_real("confidence", confidence, 0.0, 1.0, hint="give a level in (0, 1), e.g. 0.95")
    tasks = _strata(scores)
    rng = as_generator(seed)
    point = float(statistic(np.concatenate(tasks)))
    boot = statistic(_resample(tasks, reps, rng))
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    return point, (float(lo), float(hi))


def aggregate(
    scores: Sequence[Sequence[float]], reps: int = DEFAULT_REPS, seed: int = 0
) -> dict[str, float | list[float]]:
    """Every aggregate of :data:`AGGREGATES` with its 95 % interval (keys ``NAME`` and
    ``NAME_ci``)."""
    out: dict[str, float | list[float]] = {}
    for name, fn in AGGREGATES.items():
        value, ci = stratified_bootstrap(scores, fn, reps, seed=seed)
        out[name] = value
        out[f"{name}_ci"] = [ci[0], ci[1]]
    return out


def _improvement(x: list[NDArray], y: list[NDArray]) -> float:
    per_task = []
    for a, b in zip(x, y, strict=True):
        gt = (a[:, None] > b[None, :]).mean()
        eq = (a[:, None] == b[None, :]).mean()
        per_task.append(gt + 0.5 * eq)
    return float(np.mean(per_task))


def probability_of_improvement(
    x: Sequence[Sequence[float]],
    y: Sequence[Sequence[float]],
    reps: int = 500,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
) -> tuple[float, tuple[float, float]]:
    """P(X > Y): the chance that a run of X on a random task beats a run of Y (module doc)."""
    tx, ty = _strata(x), _strata(y)
    if len(tx) != len(ty):
        raise ValueError(f"x has {len(tx)} tasks and y {len(ty)}: give the same tasks.")
    rng = as_generator(seed)
    point = _improvement(tx, ty)
    boot = np.empty(reps)
    for r in range(reps):
        bx = [t[rng.integers(0, t.size, t.size)] for t in tx]
        by = [t[rng.integers(0, t.size, t.size)] for t in ty]
        boot[r] = _improvement(bx, by)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    return point, (float(lo), float(hi))


def performance_profile(
    scores: Sequence[Sequence[float]],
    taus: NDArray,
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
) -> tuple[NDArray, NDArray, NDArray]:
    """Fraction of runs with score > tau for each tau, and its percentile band.

    Each task weighs the same (the fraction is averaged over tasks), as rliable's run-score
    distributions. Returns ``(profile, lo, hi)``, each of shape ``(len(taus),)``.
    """
    tasks = _strata(scores)
    taus = np.asarray(taus, dtype=np.float64)
    rng = as_generator(seed)

    def profile(per_task: list[NDArray]) -> NDArray:
        # per_task[t]: (..., n_t) -> (..., len(taus)) averaged over tasks
        return np.mean([(p[..., None, :] > taus[:, None]).mean(axis=-1) for p in per_task], axis=0)

    point = profile(tasks)
    boot = profile([t[rng.integers(0, t.size, size=(reps, t.size))] for t in tasks])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha], axis=0)
    return point, lo, hi


def bootstrap_mean_interval(
    values: Sequence[float], reps: int = DEFAULT_REPS, seed: int = 0
) -> tuple[float, tuple[float, float]]:
    """Mean of ``values`` (e.g. one task's runs) and its 95 % percentile-bootstrap interval."""
    return stratified_bootstrap([values], mean, reps, seed=seed)


def seed_interval(
    values: Sequence[float], reps: int = DEFAULT_REPS, seed: int = 0
) -> list[float] | None:
    """The 95 % bootstrap interval of the mean of ``values`` as ``[lo, hi]``, or None for
    fewer than two values (one run resamples to itself: a zero-width interval that would
    claim a certainty no second seed has tested)."""
    if len(values) < 2:
        return None
    _, (lo, hi) = bootstrap_mean_interval(values, reps, seed)
    return [lo, hi]


def t_mean_interval(
    values: Sequence[float], confidence: float = 0.95
) -> tuple[float, tuple[float, float] | None]:
    """Mean of ``values`` and its Student-t interval ``mean +- t(q, n - 1) s / sqrt(n)``.

    ``s`` is the sample standard deviation (``ddof=1``) and ``q = (1 + confidence) / 2``; the
    interval is None for a single value (no spread to measure). With 2 seeds
    ``t(0.975, 1) = 12.706``: the interval is wide, as it should be.

    >>> m, (lo, hi) = t_mean_interval([0.0, 1.0])
    >>> m, round(lo, 3), round(hi, 3)
    (0.5, -5.853, 6.853)
    >>> t_mean_interval([0.7])
    (0.7, None)
    """
    check_real("confidence", confidence, 0.0, 1.0, hint="give a level in (0, 1), e.g. 0.95")
    (x,) = _strata([values])
    m = float(x.mean())
    if x.size < 2:
        return m, None
    half = float(
        student_t.ppf(0.5 + confidence / 2.0, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size)
    )
    return m, (m - half, m + half)
