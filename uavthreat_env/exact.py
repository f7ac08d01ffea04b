"""Mission evaluation: how many of m UAVs reach the target (paper §3 Eq. 2-3, §7, §9).

Two ways to get the distribution of the number of UAVs that arrive:

* :func:`exact_outcome` computes it exactly for fixed paths on a static :class:`RiskMap`;
* :func:`monte_carlo` flies the paths open loop on the batched simulator
  (:class:`uavthreat_env.sim.BatchSim`, the one copy of the dynamics), and
  :func:`evaluate_policy` plays any policy with a ``predict(observation)`` method through
  the environment. Both return a :class:`MissionReport`.

The model (issue 3). At the start of an episode the presence E_i ~ Bernoulli(p_i) of a
threat is drawn once per cell and shared by every UAV. Every UAV starts in the origin and is
exposed there. On each entry into cell i a UAV is neutralised with
``q1_i = P(S|D) P(D|E)`` if the threat is present and ``q0_i = P(S|D) P(D|~E)`` if not,
independently of every other entry given the presences. A UAV arrives when it survives every
entry of its path (Eq. 3 for one UAV). Because presences are shared, UAVs whose paths share
cells are correlated: the joint survival of a set A of UAVs is

    S(A) = prod_i [ p_i prod_{u in A} (1 - q1_i)^{n_ui} + (1 - p_i) prod_{u in A} (1 - q0_i)^{n_ui} ]

with ``n_ui`` the number of entries of UAV u into cell i (§7 is the special case of one
latent adversary per path with q1 = 1, q0 = 0).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numba
import numpy as np
from numpy.typing import NDArray

from .grid import Grid
from .risk import RiskMap, exposure
from .scenario import Scenario

__all__ = [
    "MissionReport",
    "EvaluationError",
    "exact_outcome",
    "exact_report",
    "conditional_presence",
    "monte_carlo",
    "evaluate_policy",
    "Policy",
    "wilson_interval",
    "as_path_cells",
    "MAX_EXACT_STATES",
]

# Largest joint state space of the exact DP (product over groups of identical paths of
# (group size + 1)); 2**20 states is 8 MB per vector and about a second per 100 cells.
MAX_EXACT_STATES = 1 << 20


class EvaluationError(ValueError):
    """A bad argument to an evaluation function; the message names it and says what to do."""


# --------------------------------------------------------------------------- inputs
def as_path_cells(grid: Grid, paths: object, name: str = "paths") -> list[NDArray[np.int64]]:
    """Validate ``paths`` (a list of ``Path`` or of sequences of flat ids, origin first).

    Every path must have at least 2 cells, ids on the grid, and consecutive cells adjacent.
    Returns one read-only int64 array per path.
    """
    if (
        isinstance(paths, (str, bytes))
        or not isinstance(paths, Sequence)
        and not isinstance(paths, np.ndarray)
    ):
        if hasattr(paths, "cells"):
            raise EvaluationError(
                f"{name}={paths!r} is a single path: give a list of paths, e.g. [{name}]."
            )
        raise EvaluationError(
            f"{name}={paths!r} is not a list of paths: give a list of Path objects or of "
            "sequences of flat cell ids (origin first)."
        )
    if len(paths) == 0:
        raise EvaluationError(f"{name} is empty: give at least one path (one per UAV).")
    out = []
    nb = grid.neighbors
    for k, p in enumerate(paths):
        raw = p.cells if hasattr(p, "cells") else p
        if isinstance(raw, (int, np.integer)):
            raise EvaluationError(
                f"{name}[{k}]={raw!r} is a single cell id: {name} looks like one path; "
                f"wrap it in a list ([{name}]) to evaluate one UAV."
            )
        try:
            arr = np.asarray(raw)
        except (TypeError, ValueError):
            raise EvaluationError(
                f"{name}[{k}]={raw!r} is not a sequence of flat cell ids."
            ) from None
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
            raise EvaluationError(
                f"{name}[{k}] has shape {arr.shape} and dtype {arr.dtype}: give a 1-D "
                "sequence of integer flat cell ids (origin first)."
            )
        arr = arr.astype(np.int64)
        if arr.size < 2:
            raise EvaluationError(
                f"{name}[{k}]={arr.tolist()} has fewer than 2 cells: a path runs from the "
                "origin to the target."
            )
        if arr.min() < 0 or arr.max() >= grid.n_cells:
            bad = int(arr[(arr < 0) | (arr >= grid.n_cells)][0])
            raise EvaluationError(
                f"{name}[{k}] has cell id {bad}, outside [0, {grid.n_cells}) of the "
                f"{grid.rows}x{grid.cols} grid."
            )
        adjacent = (nb[arr[:-1]] == arr[1:, None]).any(axis=1)
        if not adjacent.all():
            i = int(np.flatnonzero(~adjacent)[0])
            raise EvaluationError(
                f"{name}[{k}] moves from cell {int(arr[i])} to {int(arr[i + 1])} (positions "
                f"{i}, {i + 1}), which are not adjacent: consecutive cells must be neighbours."
            )
        arr.setflags(write=False)
        out.append(arr)
    return out


def _check_risk(risk: object, name: str = "risk") -> RiskMap:
    if not isinstance(risk, RiskMap):
        raise EvaluationError(
            f"{name}={risk!r} is not a RiskMap: build one with RiskMap(...) or "
            "RiskMap.from_kill_probability(grid, p_kill, model)."
        )
    return risk


# --------------------------------------------------------------------------- exact DP
@dataclass(frozen=True)
class _Problem:
    """The exact problem reduced to visited cells and groups of exchangeable UAVs."""

    radix: NDArray[np.int64]  # (G,) group size + 1
    stride: NDArray[np.int64]  # (G,)
    n_states: int
    cells: NDArray[np.int64]  # (C,) visited cells
    p: NDArray[np.float64]  # (C,) P(E) of the visited cells
    s1: NDArray[np.float64]  # (C, G) survival of one group member over its entries, threat present
    s0: NDArray[np.float64]  # (C, G) same, threat absent
    digit_sum: NDArray[np.int64]  # (n_states,) number of UAVs alive in each joint state
    m: int


def _reduce(risk: RiskMap, cell_paths: list[NDArray[np.int64]]) -> _Problem:
    # UAVs that enter the same cells the same number of times are exchangeable: track how
    # many of each group are alive instead of which ones, so m UAVs on one path cost m + 1
    # states, not 2**m.
    keys: dict[bytes, int] = {}
    sizes: list[int] = []
    reps: list[NDArray[np.int64]] = []
    for cells in cell_paths:
        key = np.sort(cells).tobytes()
        g = keys.get(key)
        if g is None:
            keys[key] = len(sizes)
            sizes.append(1)
            reps.append(cells)
        else:
            sizes[g] += 1
    radix = np.asarray(sizes, dtype=np.int64) + 1
    n_states = int(np.prod(radix.astype(np.float64)))
    if n_states > MAX_EXACT_STATES:
        raise EvaluationError(
            f"paths: {len(cell_paths)} UAVs on {len(sizes)} distinct paths make {n_states} joint "
            f"states, above MAX_EXACT_STATES={MAX_EXACT_STATES}: use monte_carlo(...) instead, "
            "or fewer distinct paths."
        )
    stride = np.ones(len(sizes), dtype=np.int64)
    for g in range(1, len(sizes)):
        stride[g] = stride[g - 1] * radix[g - 1]
    n_groups = len(sizes)
    all_cells = np.concatenate(reps)
    all_groups = np.repeat(np.arange(n_groups), [len(r) for r in reps])
    pair, n_entries = np.unique(all_cells * n_groups + all_groups, return_counts=True)
    pair_cell, pair_group = np.divmod(pair, n_groups)
    cells, ci = np.unique(pair_cell, return_inverse=True)
    with np.errstate(divide="ignore"):
        log1 = np.log1p(-np.minimum(risk.p_kill_if_threat[pair_cell], 1.0))
        log0 = np.log1p(-np.minimum(risk.p_kill_if_clear[pair_cell], 1.0))
    s1 = np.ones((cells.size, n_groups))
    s0 = np.ones((cells.size, n_groups))
    with np.errstate(invalid="ignore"):  # -inf * count is -inf: exp gives 0 survival
        s1[ci, pair_group] = np.exp(log1 * n_entries)
        s0[ci, pair_group] = np.exp(log0 * n_entries)
    idx = np.arange(n_states)
    digit_sum = ((idx[:, None] // stride[None, :]) % radix[None, :]).sum(axis=1)
    return _Problem(
        radix,
        stride,
        n_states,
        cells,
        np.ascontiguousarray(risk.p_occupied[cells]),
        s1,
        s0,
        digit_sum.astype(np.int64),
        len(cell_paths),
    )


@numba.njit(cache=True)
def _thin(x, tmp, radix, stride, s):  # pragma: no cover - compiled
    # Binomial thinning along each group axis: given a alive members that each survive with
    # probability s independently, b survive with probability C(a, b) s^b (1-s)^(a-b).
    n = x.size
    for g in range(radix.size):
        sg = s[g]
        if sg >= 1.0:
            continue
        r = radix[g]
        st = stride[g]
        pmf = np.zeros((r, r))
        pmf[0, 0] = 1.0
        for a in range(1, r):
            pmf[a, 0] = pmf[a - 1, 0] * (1.0 - sg)
            for b in range(1, a + 1):
                pmf[a, b] = pmf[a - 1, b] * (1.0 - sg) + pmf[a - 1, b - 1] * sg
        for base in range(n):
            if (base // st) % r != 0:
                continue
            for b in range(r):
                acc = 0.0
                for a in range(b, r):
                    acc += pmf[a, b] * x[base + a * st]
                tmp[b] = acc
            for b in range(r):
                x[base + b * st] = tmp[b]


@numba.njit(cache=True)
def _outcome_kernel(radix, stride, n_states, p, s1, s0):  # pragma: no cover - compiled
    d = np.zeros(n_states)
    d[n_states - 1] = 1.0  # every UAV alive in the origin before its exposure there
    a = np.empty(n_states)
    b = np.empty(n_states)
    tmp = np.empty(radix.max())
    for c in range(p.size):
        pc = p[c]
        act1 = False
        act0 = False
        for g in range(radix.size):
            if s1[c, g] < 1.0:
                act1 = True
            if s0[c, g] < 1.0:
                act0 = True
        if pc <= 0.0:
            if act0:
                _thin(d, tmp, radix, stride, s0[c])
        elif pc >= 1.0:
            if act1:
                _thin(d, tmp, radix, stride, s1[c])
        elif act1 or act0:
            # Condition on the shared presence E_c: the mixture of the two thinned states.
            a[:] = d
            b[:] = d
            _thin(a, tmp, radix, stride, s1[c])
            _thin(b, tmp, radix, stride, s0[c])
            for i in range(n_states):
                d[i] = pc * a[i] + (1.0 - pc) * b[i]
    return d


def _solve(prob: _Problem, p: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    d = _outcome_kernel(
        prob.radix, prob.stride, prob.n_states, prob.p if p is None else p, prob.s1, prob.s0
    )
    return np.bincount(prob.digit_sum, weights=d, minlength=prob.m + 1)[: prob.m + 1]


def exact_outcome(risk: RiskMap, paths: Sequence[object]) -> NDArray[np.float64]:
    """Exact probability that exactly j of the m UAVs arrive, j = 0..m (§7, Eq. 2-3).

    Parameters
    ----------
    risk : RiskMap
        Any map: general P(D|E), P(D|~E), P(S|D) per cell, so both the ``latent`` and the
        ``independent`` model (and mixtures).
    paths : list of Path or of sequences of flat cell ids
        One path per UAV, origin first; every listed cell is one entry (the origin included,
        as in Eq. 3; a cell listed twice is entered twice).

    Returns
    -------
    ndarray, shape ``(m + 1,)``, non-negative, summing to 1.

    Notes
    -----
    A dynamic programme over the visited cells on the joint distribution of which UAVs are
    still alive (cells may be taken in any order, since presences are independent across
    cells and kills independent given them). In each cell the state is mixed over the
    shared presence: ``p_i T(1 - q1_i) + (1 - p_i) T(1 - q0_i)``, where ``T(s)`` kills each
    entering UAV independently. Every term is non-negative, so there is no cancellation (as
    inclusion-exclusion over subsets would suffer); UAVs with identical paths are grouped
    and counted, so identical paths are cheap. Cost: O(cells x states x group size).

    Examples
    --------
    The §7 example: two paths, each guarded by one latent adversary (P(S) = 0.1 and 0.2).

    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(2, 3), [[0, 0.1, 0], [0, 0.2, 0]])
    >>> exact_outcome(risk, [[0, 1, 2], [0, 1, 2]]).round(4).tolist()   # same path
    [0.1, 0.0, 0.9]
    >>> exact_outcome(risk, [[0, 1, 2], [0, 4, 2]]).round(4).tolist()   # different paths
    [0.02, 0.26, 0.72]
    """
    risk = _check_risk(risk)
    return _solve(_reduce(risk, as_path_cells(risk.grid, paths)))


def conditional_presence(
    risk: RiskMap, paths: Sequence[object], arrivals: int
) -> NDArray[np.float64]:
    """P(E_i | exactly ``arrivals`` of the UAVs on ``paths`` arrive), per cell (Bayes on §7's model).

    Cells no path visits keep their prior ``p_occupied``. Used by the ``optimize`` strategy:
    the best extra path for a mission "at least k of m" is the safest path under the belief
    conditioned on exactly k - 1 of the others arriving. Raises :class:`EvaluationError` when
    that outcome has probability 0.
    """
    risk = _check_risk(risk)
    prob = _reduce(risk, as_path_cells(risk.grid, paths))
    if (
        isinstance(arrivals, bool)
        or not isinstance(arrivals, (int, np.integer))
        or not 0 <= arrivals <= prob.m
    ):
        raise EvaluationError(f"arrivals={arrivals!r} must be an int in [0, {prob.m}].")
    base = _solve(prob)[arrivals]
    if base <= 0.0:
        raise EvaluationError(
            f"arrivals={arrivals}: the paths give this outcome probability 0, so there is "
            "nothing to condition on; choose another count."
        )
    post = np.array(risk.p_occupied, dtype=np.float64)
    forced = prob.p.copy()
    for c in range(prob.cells.size):
        pc = prob.p[c]
        if pc <= 0.0 or pc >= 1.0:
            continue
        forced[c] = 1.0
        post[prob.cells[c]] = min(1.0, pc * _solve(prob, forced)[arrivals] / base)
        forced[c] = pc
    return post


# --------------------------------------------------------------------------- report
def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (two-sided, ``confidence`` level)."""
    if n <= 0:
        raise EvaluationError(f"n={n!r}: a confidence interval needs at least one episode.")
    if not 0.0 < confidence < 1.0:
        raise EvaluationError(f"confidence={confidence!r} must lie strictly in (0, 1), e.g. 0.95.")
    from scipy.special import ndtri

    z = float(ndtri(0.5 + confidence / 2.0))
    phat = successes / n
    denom = 1.0 + z * z / n
    centre = (phat + z * z / (2 * n)) / denom
    half = z * math.sqrt(phat * (1 - phat) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True, eq=False)
class MissionReport:
    """Outcome of m UAVs on a mission: the distribution of the number that arrive.

    Attributes
    ----------
    distribution : ndarray, shape ``(m + 1,)``
        ``distribution[j]`` = P(exactly j arrive) (estimated, or exact when ``episodes == 0``).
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
        ``"exact"``, ``"monte-carlo"`` or ``"policy"``.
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
        d = np.asarray(self.distribution, dtype=np.float64).copy()
        d.setflags(write=False)
        object.__setattr__(self, "distribution", d)
        c = (
            np.zeros(d.size, dtype=np.int64)
            if self.counts is None
            else np.asarray(self.counts, dtype=np.int64).copy()
        )
        c.setflags(write=False)
        object.__setattr__(self, "counts", c)

    @property
    def n_uavs(self) -> int:
        return int(self.distribution.size - 1)

    def _check_k(self, k: object) -> int:
        if (
            isinstance(k, bool)
            or not isinstance(k, (int, np.integer))
            or not 0 <= int(k) <= self.n_uavs
        ):
            raise EvaluationError(
                f"k={k!r} must be an int in [0, {self.n_uavs}] (a number of UAVs)."
            )
        return int(k)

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


def _json_float(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _alive_prefix(risk: RiskMap, cells: NDArray[np.int64]) -> NDArray[np.float64]:
    """P(one UAV is alive after its entries 0..t), t = 0..L-1 (revisits included)."""
    p = risk.p_occupied
    q1 = risk.p_kill_if_threat
    q0 = risk.p_kill_if_clear
    seen: dict[int, int] = {}
    alive = np.empty(cells.size)
    a = 1.0
    for t, cell in enumerate(cells.tolist()):
        k = seen.get(cell, 0) + 1
        seen[cell] = k
        before = p[cell] * (1 - q1[cell]) ** (k - 1) + (1 - p[cell]) * (1 - q0[cell]) ** (k - 1)
        after = p[cell] * (1 - q1[cell]) ** k + (1 - p[cell]) * (1 - q0[cell]) ** k
        a = a * after / before if before > 0.0 else 0.0
        alive[t] = a
    return alive


def exact_report(risk: RiskMap, paths: Sequence[object]) -> MissionReport:
    """:func:`exact_outcome` as a :class:`MissionReport` (``episodes = 0``, ``method = "exact"``).

    The mean flight time and exposure are exact expectations under the same definitions as
    :func:`monte_carlo`: a UAV makes move t (t = 1..L-1) if it is alive after its first t
    entries; its exposure adds ``-log(1 - P(S))`` (Eq. 2, 6) of every cell it enters, the
    one where it is neutralised included.
    """
    risk = _check_risk(risk)
    cell_paths = as_path_cells(risk.grid, paths)
    dist = _solve(_reduce(risk, cell_paths))
    w = exposure(risk.p_kill)
    times, expo = [], []
    for cells in cell_paths:
        alive = _alive_prefix(risk, cells)
        reach = np.concatenate([[1.0], alive[:-1]])  # P(the UAV makes entry t)
        times.append(float(alive[:-1].sum()))
        wt = w[cells]
        expo.append(float(np.sum(np.where(reach > 0, reach * wt, 0.0))))
    return MissionReport(
        dist,
        episodes=0,
        mean_flight_time=float(np.mean(times)),
        mean_exposure=float(np.mean(expo)),
        method="exact",
    )


# --------------------------------------------------------------------------- Monte Carlo
DEFAULT_CHUNK = 4096  # episodes per batch: ~7 MB of lazy threat state on a 30x30 map; fastest with BatchSim.run in bench_montecarlo


def _check_count(name: str, value: object, hint: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < 1:
        raise EvaluationError(f"{name}={value!r} must be an int >= 1: {hint}.")
    return int(value)


def _progress_bar(progress: bool | None, total: int, desc: str):
    show = sys.stderr.isatty() if progress is None else bool(progress)
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="ep", unit_scale=True, leave=False)


def _mission_scenario(risk_or_scenario: object, cell_paths: list[NDArray[np.int64]] | None):
    """A Scenario for the simulator from a Scenario, a registered name or a RiskMap."""
    if isinstance(risk_or_scenario, Scenario):
        return risk_or_scenario
    if isinstance(risk_or_scenario, str):
        from .sim import resolve_scenario

        return resolve_scenario(risk_or_scenario)
    if isinstance(risk_or_scenario, RiskMap):
        if cell_paths is None:
            raise EvaluationError("a RiskMap alone has no origin and target: give a Scenario.")
        grid = risk_or_scenario.grid
        return Scenario(
            grid,
            risk_or_scenario,
            grid.row_col(int(cell_paths[0][0])),
            grid.row_col(int(cell_paths[0][-1])),
            n_uavs=len(cell_paths),
            name="monte-carlo",
        )
    raise EvaluationError(
        f"risk_or_scenario={risk_or_scenario!r} is not a RiskMap, a Scenario or a registered "
        "scenario name: give one of those."
    )


def monte_carlo(
    risk_or_scenario: RiskMap | Scenario | str,
    paths: Sequence[object],
    episodes: int,
    seed: int | np.random.Generator | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: bool | None = None,
    max_cycles: int | None = None,
) -> MissionReport:
    """Fly fixed paths open loop on the batched simulator and count arrivals (§7, issue 3 model).

    Parameters
    ----------
    risk_or_scenario : RiskMap, Scenario or str
        A map (origin and target are then the first and last cell of ``paths[0]``), a
        :class:`Scenario` (its events, moving threats and patrols apply) or a registered
        scenario name.
    paths : list of Path or of sequences of flat ids
        One per UAV; each starts at the origin, ends at the target and does not visit the
        target before its end, nor enter a cell with P(S) = 1 (the simulator masks such a
        move, so the UAV could not follow the path).
    episodes : int
        Number of episodes (missions).
    seed : int, numpy.random.Generator or None
        The same seed and the same ``chunk_size`` give the same report; a different
        chunk size draws the same distribution but other samples (the generator is consumed
        chunk by chunk).
    chunk_size : int
        Episodes simulated together; memory is O(chunk_size x n_cells) whatever ``episodes``.
    progress : bool or None
        A tqdm bar: ``None`` shows it only when stderr is a terminal.
    max_cycles : int, optional
        Time limit [steps]; default: the longest path's number of moves (every UAV can finish).

    Returns
    -------
    MissionReport
        ``method = "monte-carlo"``, with the counts, Wilson intervals, mean flight time
        [steps] and mean exposure (the simulator's ``-log`` survival of the entered cells).
    """
    from .sim import BatchSim, paths_to_actions

    episodes = _check_count("episodes", episodes, "give the number of simulated missions")
    chunk_size = _check_count("chunk_size", chunk_size, "give the episodes simulated per batch")
    if isinstance(risk_or_scenario, RiskMap):
        cell_paths = as_path_cells(risk_or_scenario.grid, paths)
        sc = _mission_scenario(risk_or_scenario, cell_paths)
    else:
        sc = _mission_scenario(risk_or_scenario, None)
        cell_paths = as_path_cells(sc.grid, paths)
    o, t = sc.origin_cell, sc.target_cell
    p_kill = sc.risk.p_kill
    for k, cells in enumerate(cell_paths):
        if cells[0] != o or cells[-1] != t:
            raise EvaluationError(
                f"paths[{k}] runs from cell {int(cells[0])} to {int(cells[-1])}: every path must start "
                f"at the origin {o} and end at the target {t} of the mission."
            )
        if np.any(cells[:-1] == t):
            raise EvaluationError(
                f"paths[{k}] enters the target {t} before its last cell: the UAV would arrive "
                "there; cut the path at its first visit of the target."
            )
        if np.any(p_kill[cells[1:]] >= 1.0):
            bad = int(cells[1:][p_kill[cells[1:]] >= 1.0][0])
            raise EvaluationError(
                f"paths[{k}] enters cell {bad}, which has P(S) = 1: no UAV survives it and the "
                "simulator masks the move; route around it (exact_outcome gives 0 arrivals)."
            )
    m = len(cell_paths)
    actions = paths_to_actions(sc.grid, cell_paths)  # (T, m) directions
    n_moves = actions.shape[0]
    if max_cycles is None:
        max_cycles = max(n_moves, 1)
    max_cycles = _check_count("max_cycles", max_cycles, "give the mission time limit in steps")
    table = np.ascontiguousarray(actions[: min(n_moves, max_cycles)])
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    seed_value = None if isinstance(seed, np.random.Generator) else seed
    chunk = min(chunk_size, episodes)
    counts = np.zeros(m + 1, dtype=np.int64)
    moves = 0
    exposure = 0.0
    sim = None
    bar = _progress_bar(progress, episodes, "monte carlo")
    try:
        done_eps = 0
        while done_eps < episodes:
            b = min(chunk, episodes - done_eps)
            if sim is None or sim.n_envs != b:
                sim = BatchSim(sc, n_envs=b, n_uavs=m, max_cycles=max_cycles, seed=rng)
            else:
                sim.reset(seed=rng)  # continue the one stream of ``seed``, chunk after chunk
            # episode by episode in the step kernel (BatchSim.run): the same dynamics as
            # step(), with each episode's state kept in cache
            sim.run(table)
            moves += int(sim.flight_time.sum())
            counts += np.bincount(sim.arrived.sum(axis=1), minlength=m + 1)
            exposure += float(sim.exposure.sum())
            done_eps += b
            if bar is not None:
                bar.update(b)
    finally:
        if bar is not None:
            bar.close()
    return MissionReport(
        counts / episodes,
        episodes=episodes,
        counts=counts,
        mean_flight_time=moves / (episodes * m),
        mean_exposure=exposure / (episodes * m),
        method="monte-carlo",
        seed=seed_value if isinstance(seed_value, (int, np.integer)) else None,
        chunk_size=chunk_size,
    )


# --------------------------------------------------------------------------- policies
@runtime_checkable
class Policy(Protocol):
    """Anything with ``predict(observation, ...)``: a stable-baselines3 model, the reference
    planner policy, a hand-written rule. ``predict`` returns an action or ``(action, state)``
    as SB3 does; it is called with ``deterministic=True`` when it accepts that keyword."""

    def predict(self, observation: Any, *args: Any, **kwargs: Any) -> Any: ...


def _predict(policy: Any, observation: Any, deterministic: bool, use_kw: list[bool]) -> Any:
    if use_kw[0]:
        try:
            out = policy.predict(observation, deterministic=deterministic)
        except TypeError:
            use_kw[0] = False  # e.g. predict(self, observation) without keywords
            out = policy.predict(observation)
    else:
        out = policy.predict(observation)
    if isinstance(out, tuple) and len(out) == 2:  # SB3: (action, recurrent state)
        out = out[0]
    if isinstance(out, np.ndarray) and out.size == 1:
        out = out.reshape(()).astype(np.int64)
    return out


def evaluate_policy(
    env_or_scenario: Any,
    policy: Policy,
    episodes: int,
    seed: int | None = None,
    *,
    deterministic: bool = True,
    progress: bool | None = None,
    **env_kwargs: Any,
) -> MissionReport:
    """Play a policy through the PettingZoo environment and count arrivals (issue 3 model).

    Parameters
    ----------
    env_or_scenario : ParallelEnv, Scenario or str
        An environment of :mod:`uavthreat_env.env` (or anything with the ParallelEnv API and
        its ``info`` keys ``reached`` and ``exposure``), or a scenario / registered name, for
        which ``uavthreat_env.parallel_env(scenario=..., **env_kwargs)`` is built.
    policy : Policy
        Called once per agent and step on that agent's observation; the same policy flies
        every UAV (decentralised execution). A *team* policy (class attribute
        ``team_policy = True``, e.g. the reference planner) is called once per step with the
        dict ``{agent: observation}`` of the agents in ``env.agents`` and returns
        ``{agent: action}`` (the UAVs are planned jointly).
    episodes : int
    seed : int, optional
        Episode e is reset with a seed drawn from ``numpy.random.SeedSequence(seed)``, so the
        report is reproducible whatever the environment's reset semantics.

    Returns
    -------
    MissionReport
        ``method = "policy"``; flight time = steps an agent was in ``env.agents``.
    """
    episodes = _check_count("episodes", episodes, "give the number of episodes to play")
    if not callable(getattr(policy, "predict", None)):
        raise EvaluationError(
            f"policy={policy!r} has no predict(observation) method: give a stable-baselines3 model, "
            "the reference policy or any object with predict()."
        )
    if isinstance(env_or_scenario, (Scenario, str)):
        from .env import parallel_env

        env = parallel_env(scenario=env_or_scenario, **env_kwargs)
    else:
        if env_kwargs:
            raise EvaluationError(
                f"environment options {sorted(env_kwargs)} apply only when a scenario is given, not an env."
            )
        env = env_or_scenario
        if not all(hasattr(env, a) for a in ("reset", "step", "possible_agents")):
            raise EvaluationError(
                f"env_or_scenario={env_or_scenario!r} is not a ParallelEnv, a Scenario or a scenario name."
            )
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
    ):
        raise EvaluationError(f"seed={seed!r} must be None or an int >= 0.")
    seeds = (
        np.random.SeedSequence(seed).generate_state(episodes, dtype=np.uint32)
        if seed is not None
        else None
    )
    m = len(env.possible_agents)
    counts = np.zeros(m + 1, dtype=np.int64)
    steps = 0
    exposure = 0.0
    use_kw = [True]
    team = bool(getattr(policy, "team_policy", False))
    bar = _progress_bar(progress, episodes, "policy")
    try:
        for e in range(episodes):
            obs, infos = env.reset(seed=None if seeds is None else int(seeds[e]))
            last = dict(infos)
            while env.agents:
                # a UAV lost in the origin at reset is in env.agents for one step, but does not fly
                steps += sum(1 for a in env.agents if not last[a]["neutralised"])
                if team:
                    actions = _predict(
                        policy, {a: obs[a] for a in env.agents}, deterministic, use_kw
                    )
                else:
                    actions = {
                        a: _predict(policy, obs[a], deterministic, use_kw) for a in env.agents
                    }
                obs, _, _, _, infos = env.step(actions)
                last.update(infos)
            counts[sum(bool(last[a]["reached"]) for a in env.possible_agents)] += 1
            exposure += sum(float(last[a]["exposure"]) for a in env.possible_agents)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return MissionReport(
        counts / episodes,
        episodes=episodes,
        counts=counts,
        mean_flight_time=steps / (episodes * m),
        mean_exposure=exposure / (episodes * m),
        method="policy",
        seed=None if seed is None else int(seed),
    )
