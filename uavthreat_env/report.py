"""Mission reports: the distribution of the number of UAVs that arrive, and its statistics (§7).

:class:`MissionReport` is the one result type of every evaluation (the exact dynamic programme
of :mod:`uavthreat_env.exact`, Monte Carlo and policy play of :mod:`uavthreat_env.evaluation`):
``distribution[j]`` = P(exactly j of the m UAVs arrive), the episode counts it was estimated
from, Wilson score intervals (:func:`wilson_interval`) for P(at least k arrive), and the mean
flight time and exposure (``-log`` of the Eq. 3 survival of the cells entered).
:func:`combine_reports` pools reports of one mission.

This module imports nothing else of the package, so every evaluation module can build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .validation import check_choice, check_int, check_probabilities, check_real, try_asarray

__all__ = [
    "EvaluationError",
    "MissionReport",
    "combine_reports",
    "wilson_interval",
    "REPORT_METHODS",
]

#: How a report's distribution was obtained: computed exactly, by Monte Carlo of fixed paths,
#: by flying a policy in the ParallelEnv, or a policy in the batched simulator.
REPORT_METHODS = ("exact", "monte-carlo", "policy", "policy-batched")

_INT64_MAX = np.iinfo(np.int64).max
_FREQ_TOL = 1e-9  # |distribution - counts / episodes| allowed: rounding, not another estimate


class EvaluationError(ValueError):
    """A bad argument to an evaluation function; the message names it and says what to do."""


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (two-sided, ``confidence`` level).

    Parameters
    ----------
    successes : int
        Number of successes, in ``[0, n]``.
    n : int
        Number of trials (episodes), ``>= 1``.
    confidence : float
        Level of the interval, strictly in (0, 1).

    Examples
    --------
    >>> [round(x, 4) for x in wilson_interval(5, 10)]
    [0.2366, 0.7634]
    """
    n = check_int(
        "n", n, lo=1, hint="a confidence interval needs at least one episode", error=EvaluationError
    )
    successes = check_int(
        "successes",
        successes,
        lo=0,
        hi=n,
        hint=f"give the number of successes among the n={n} episodes, in [0, {n}]",
        error=EvaluationError,
    )
    confidence = check_real("confidence", confidence, hint="give e.g. 0.95", error=EvaluationError)
    if not 0.0 < confidence < 1.0:
        raise EvaluationError(f"confidence={confidence!r} must lie strictly in (0, 1), e.g. 0.95.")
    from scipy.special import ndtri

    z = float(ndtri(0.5 + confidence / 2.0))
    phat = successes / n
    denom = 1.0 + z * z / n
    centre = (phat + z * z / (2 * n)) / denom
    half = z * math.sqrt(phat * (1 - phat) / n + z * z / (4 * n * n)) / denom
    # the interval holds phat, and reaches 0 (1) at no (every) success: exactly, not up to
    # the rounding of centre -/+ half
    lo = 0.0 if successes == 0 else min(phat, max(0.0, centre - half))
    hi = 1.0 if successes == n else max(phat, min(1.0, centre + half))
    return lo, hi


@dataclass(frozen=True, eq=False)
class MissionReport:
    """Outcome of m UAVs on a mission: the distribution of the number that arrive.

    Attributes
    ----------
    distribution : ndarray, shape ``(m + 1,)``
        ``distribution[j]`` = P(exactly j arrive): exact when ``episodes == 0``, else the
        estimate ``counts[j] / episodes`` (checked, to 1e-9).
    episodes : int
        Number of simulated episodes; 0 for an exact evaluation.
    counts : ndarray of int64, shape ``(m + 1,)``
        Episodes with exactly j arrivals (zeros for an exact evaluation).
    mean_flight_time : float
        Mean over UAVs and episodes of the number of steps flown before arriving, being
        neutralised or the time limit [steps].
    mean_exposure : float
        Mean over UAVs and episodes of the exposure at the end of the flight,
        ``-log`` of the Eq. 3 survival probability of the cells entered (origin included).
    method : str
        One of :data:`REPORT_METHODS`: ``"exact"``, ``"monte-carlo"``, ``"policy"`` or
        ``"policy-batched"``.
    seed : int or None
    chunk_size : int or None
    """

    distribution: NDArray[np.float64]
    episodes: int = 0
    counts: NDArray[np.int64] | None = None
    mean_flight_time: float = float("nan")
    mean_exposure: float = float("nan")
    method: str = "exact"
    seed: int | None = None
    chunk_size: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        d = check_probabilities("distribution", self.distribution, error=EvaluationError).copy()
        if d.ndim != 1 or d.size < 2:
            raise EvaluationError(
                f"distribution has shape {d.shape}: give (m + 1,) probabilities of 0..m arrivals, m >= 1."
            )
        if abs(float(d.sum()) - 1.0) > 1e-6:
            raise EvaluationError(
                f"distribution sums to {float(d.sum())!r}: give probabilities of 0..m arrivals summing to 1."
            )
        d.setflags(write=False)
        object.__setattr__(self, "distribution", d)
        episodes = check_int(
            "episodes",
            self.episodes,
            lo=0,
            hint="give 0 (exact) or the episode count",
            error=EvaluationError,
        )
        object.__setattr__(self, "episodes", episodes)
        if self.counts is None:
            if episodes:
                raise EvaluationError(
                    f"counts is None with episodes={episodes}: give the episodes with 0..m arrivals."
                )
            c = np.zeros(d.size, dtype=np.int64)
        else:
            c = _counts(self.counts)
            if c.shape != d.shape:
                raise EvaluationError(
                    f"counts has shape {c.shape}: give one episode count per entry of distribution {d.shape}."
                )
            total = sum(int(x) for x in c)  # Python ints: an int64 sum could wrap
            if episodes and total != episodes:
                raise EvaluationError(
                    f"counts sum to {total}, not episodes={episodes}: give the episodes with 0..m arrivals."
                )
            if episodes:
                # the estimate is the counts' frequencies (to rounding): else p_at_least and
                # interval, which come from distribution and counts, would disagree
                freq = c / episodes
                off = np.abs(d - freq)
                if off.max() > _FREQ_TOL:
                    j = int(np.argmax(off))
                    raise EvaluationError(
                        f"distribution[{j}]={float(d[j])!r} is not counts[{j}] / episodes = "
                        f"{int(c[j])}/{episodes} = {float(freq[j])!r}: a report of simulated "
                        "episodes gives distribution = counts / episodes (or episodes=0 and no "
                        "counts for an exact distribution)."
                    )
        c.setflags(write=False)
        object.__setattr__(self, "counts", c)
        for name in ("mean_flight_time", "mean_exposure"):
            raw = getattr(self, name)
            if isinstance(raw, (float, np.floating)) and math.isnan(raw):
                object.__setattr__(self, name, float("nan"))  # not measured (the default)
                continue
            v = check_real(name, raw, finite=False, error=EvaluationError)
            if v < 0.0:
                raise EvaluationError(f"{name}={v!r} is negative: give a mean >= 0 (or NaN).")
            object.__setattr__(self, name, v)
        method = check_choice("method", self.method, REPORT_METHODS, error=EvaluationError)
        object.__setattr__(self, "method", method)
        if self.seed is not None:
            object.__setattr__(
                self, "seed", check_int("seed", self.seed, lo=0, error=EvaluationError)
            )
        if self.chunk_size is not None:
            object.__setattr__(
                self,
                "chunk_size",
                check_int("chunk_size", self.chunk_size, lo=1, error=EvaluationError),
            )
        if not isinstance(self.extra, dict):
            raise EvaluationError(f"extra={self.extra!r} is not a dict of JSON-ready values.")

    @property
    def n_uavs(self) -> int:
        return int(self.distribution.size - 1)

    def _check_k(self, k: object) -> int:
        return check_int(
            "k",
            k,
            lo=0,
            hi=self.n_uavs,
            hint=f"give a number of UAVs in [0, {self.n_uavs}]",
            error=EvaluationError,
        )

    def p_at_least(self, k: int) -> float:
        """P(at least ``k`` UAVs arrive)."""
        k = self._check_k(k)
        return float(min(1.0, self.distribution[k:].sum()))

    @property
    def p_all(self) -> float:
        """P(every UAV arrives)."""
        return float(self.distribution[-1])

    @property
    def p_none(self) -> float:
        """P(no UAV arrives)."""
        return float(self.distribution[0])

    def interval(self, k: int, confidence: float = 0.95) -> tuple[float, float]:
        """Wilson score interval for P(at least ``k`` arrive); the point itself when exact."""
        k = self._check_k(k)
        if self.episodes == 0:
            p = self.p_at_least(k)
            return (p, p)
        return wilson_interval(int(self.counts[k:].sum()), self.episodes, confidence)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (plain floats, ints and lists)."""
        m = self.n_uavs
        return {
            "method": self.method,
            "n_uavs": m,
            "episodes": int(self.episodes),
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            "distribution": [float(x) for x in self.distribution],
            "counts": [int(x) for x in self.counts],
            "p_all": self.p_all,
            "p_none": self.p_none,
            "p_at_least": {str(k): self.p_at_least(k) for k in range(m + 1)},
            "interval_95": {str(k): list(self.interval(k)) for k in range(m + 1)},
            "interval_method": "wilson",
            "mean_flight_time": _json_float(self.mean_flight_time),
            "mean_exposure": _json_float(self.mean_exposure),
            **{k: v for k, v in self.extra.items()},
        }


def _counts(value: object) -> NDArray[np.int64]:
    """Episode counts: a 1-D array of non-negative ints (floats and bools refused)."""
    raw = try_asarray(value)
    if raw is None or raw.ndim != 1 or (raw.size and raw.dtype.kind not in "iu"):
        raise EvaluationError(
            f"counts={value!r} is not a 1-D array of ints: give the episodes with 0..m arrivals."
        )
    if raw.size and raw.dtype.kind == "u" and raw.max() > _INT64_MAX:  # before the cast wraps
        raise EvaluationError(
            f"counts has an entry {int(raw.max())} above 2**63 - 1: give episode counts that "
            "fit in 64-bit signed ints."
        )
    c = raw.astype(np.int64)
    if c.size and c.min() < 0:
        raise EvaluationError(f"counts has a negative entry {int(c.min())}: counts are >= 0.")
    return c


def _json_float(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def combine_reports(reports: list[MissionReport]) -> MissionReport:
    """Pool Monte Carlo / policy reports of the same team size (counts add up).

    Reports of one seed are refused (the same episodes twice). The pool of several reports
    has ``seed=None`` and the reports' seeds in ``extra["seeds"]``.
    """
    if isinstance(reports, (str, bytes, dict)) or not isinstance(reports, (list, tuple)):
        raise EvaluationError(f"reports={reports!r} is not a list of MissionReport objects.")
    if not reports:
        raise EvaluationError("reports is empty: give at least one MissionReport to combine.")
    for k, r in enumerate(reports):
        if not isinstance(r, MissionReport):
            raise EvaluationError(f"reports[{k}]={r!r} is not a MissionReport.")
    if any(r.episodes == 0 for r in reports):
        raise EvaluationError(
            "reports holds an exact report (episodes=0): combine Monte Carlo or policy reports."
        )
    m = reports[0].n_uavs
    if any(r.n_uavs != m for r in reports):
        raise EvaluationError("reports have different team sizes: combine reports of one mission.")
    seeds = [r.seed for r in reports if r.seed is not None]
    if len(set(seeds)) < len(seeds):
        twice = next(x for x in seeds if seeds.count(x) > 1)
        raise EvaluationError(
            f"reports holds two reports of seed {twice}: one seed draws the same episodes, so "
            "the pool would count them twice; combine reports of different seeds."
        )
    n = sum(r.episodes for r in reports)
    counts = np.sum([r.counts for r in reports], axis=0)
    w = np.array([r.episodes for r in reports], dtype=np.float64) / n
    return MissionReport(
        counts / n,
        episodes=n,
        counts=counts,
        mean_flight_time=float(np.dot(w, [r.mean_flight_time for r in reports])),
        mean_exposure=float(np.dot(w, [r.mean_exposure for r in reports])),
        method=reports[0].method,
        # the pool of several seeds is no one seed's run (the seeds are in extra)
        seed=reports[0].seed if len(reports) == 1 else None,
        extra={"seeds": [r.seed for r in reports]} if len(reports) > 1 else {},
    )
