"""The exact outcome of a mission: how many of m UAVs on fixed paths arrive (paper §3 Eq. 2-3, §7).

:func:`exact_outcome` computes the distribution of the number of arrivals exactly for fixed
paths on a static :class:`RiskMap`; :func:`exact_report` wraps it, with the exact mean flight
time and exposure, in a :class:`~uavthreat_env.report.MissionReport`;
:func:`conditional_presence` gives the posterior presence of threats given an outcome (the
``optimize`` team strategy). Monte Carlo and policy play are in :mod:`uavthreat_env.evaluation`;
this module does not reach the simulator, so planners can use it.

The model. At the start of an episode the presence E_i ~ Bernoulli(p_i) of a threat is drawn
once per cell and shared by every UAV. Every UAV starts in the origin and is exposed there. On
each entry into cell i a UAV is neutralised with ``q1_i = P(S|D) P(D|E)`` if the threat is
present and ``q0_i = P(S|D) P(D|~E)`` if not, independently of every other entry given the
presences. A UAV arrives when it survives every entry of its path (Eq. 3 for one UAV). Because
presences are shared, UAVs whose paths share cells are correlated: the joint survival of a set
A of UAVs is

    S(A) = prod_i [ p_i prod_{u in A} (1 - q1_i)^{n_ui} + (1 - p_i) prod_{u in A} (1 - q0_i)^{n_ui} ]

with ``n_ui`` the number of entries of UAV u into cell i (§7 is the special case of one
latent adversary per path with q1 = 1, q0 = 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from .flight_paths import as_path_cells, check_flyable
from .report import EvaluationError, MissionReport
from .risk import RiskMap, check_risk_map, exposure
from .validation import check_int

__all__ = [
    "EvaluationError",
    "ExactStatesError",
    "exact_outcome",
    "exact_report",
    "conditional_presence",
    "MAX_EXACT_STATES",
    "entry_survival",
    "team_outcome",
    "team_conditioned",
    "at_least",
    "pairwise_sum",
]

# Largest joint state space of the exact DP (product over groups of identical paths of
# (group size + 1)); 2**20 states is 8 MB per vector and about a second per 100 cells.
MAX_EXACT_STATES = 1 << 20


class ExactStatesError(EvaluationError):
    """The paths make more joint states than the exact DP takes (``MAX_EXACT_STATES``).

    ``n_uavs``, ``n_paths`` (distinct) and ``n_states`` say by how much, so that a caller (a
    command line) can give its own advice.
    """

    def __init__(self, message: str, n_uavs: int, n_paths: int, n_states: int) -> None:
        super().__init__(message)
        self.n_uavs, self.n_paths, self.n_states = n_uavs, n_paths, n_states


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
        raise ExactStatesError(
            f"paths: {len(cell_paths)} UAVs on {len(sizes)} distinct paths make {n_states} joint "
            f"states, above MAX_EXACT_STATES={MAX_EXACT_STATES}: use monte_carlo(...) instead, "
            "or fewer distinct paths.",
            len(cell_paths),
            len(sizes),
            n_states,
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
def _thin(x, tmp, radix, stride, s, pmf):  # pragma: no cover - compiled
    # Binomial thinning along each group axis: given a alive members that each survive with
    # probability s independently, b survive with probability C(a, b) s^b (1-s)^(a-b).
    # ``pmf`` is (max radix, max radix) scratch (allocating it per cell and group was most of
    # the cost of small problems).
    n = x.size
    for g in range(radix.size):
        sg = s[g]
        if sg >= 1.0:
            continue
        r = radix[g]
        st = stride[g]
        pmf[:r, :r] = 0.0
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
    r = radix.max()
    tmp = np.empty(r)
    pmf = np.empty((r, r))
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
                _thin(d, tmp, radix, stride, s0[c], pmf)
        elif pc >= 1.0:
            if act1:
                _thin(d, tmp, radix, stride, s1[c], pmf)
        elif act1 or act0:
            # Condition on the shared presence E_c: the mixture of the two thinned states.
            a[:] = d
            b[:] = d
            _thin(a, tmp, radix, stride, s1[c], pmf)
            _thin(b, tmp, radix, stride, s0[c], pmf)
            for i in range(n_states):
                d[i] = pc * a[i] + (1.0 - pc) * b[i]
    return d


def _solve(prob: _Problem, p: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    d = _outcome_kernel(
        prob.radix, prob.stride, prob.n_states, prob.p if p is None else p, prob.s1, prob.s0
    )
    return np.bincount(prob.digit_sum, weights=d, minlength=prob.m + 1)[: prob.m + 1]


def _checked(risk: object, paths: object) -> tuple[RiskMap, list[NDArray[np.int64]]]:
    """The map and the paths of an exact evaluation, checked: cells of the grid, adjacent,
    each path ending at its first visit of its target (:mod:`uavthreat_env.flight_paths`)."""
    risk = check_risk_map(risk, error=EvaluationError)
    cell_paths = as_path_cells(risk.grid, paths)
    check_flyable(cell_paths)
    return risk, cell_paths


def _distribution(prob: _Problem) -> NDArray[np.float64]:
    """P(exactly j arrive), j = 0..m: the DP's sums, clipped to [0, 1]. Rounding can leave an
    outcome that is nearly certain (every UAV lost on a path of P(S) close to 1) a few units
    in the last place above 1; the clip changes nothing else, so the compiled team loops,
    which sum the same terms in the same order, give the same numbers bit for bit."""
    return np.clip(_solve(prob), 0.0, 1.0)


def exact_outcome(risk: RiskMap, paths: Sequence[object]) -> NDArray[np.float64]:
    """Exact probability that exactly j of the m UAVs arrive, j = 0..m (§7, Eq. 2-3).

    Parameters
    ----------
    risk : RiskMap
        Any map: general P(D|E), P(D|~E), P(S|D) per cell, so both the ``latent`` and the
        ``independent`` model (and mixtures).
    paths : list of Path or of sequences of flat cell ids
        One path per UAV, origin first; every listed cell is one entry (the origin included,
        as in Eq. 3; a cell listed twice is entered twice). A path ends at its first visit
        of its last cell, the target (:func:`check_flyable`): the UAV arrives there.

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
    risk, cell_paths = _checked(risk, paths)
    return _distribution(_reduce(risk, cell_paths))


def conditional_presence(
    risk: RiskMap, paths: Sequence[object], arrivals: int
) -> NDArray[np.float64]:
    """P(E_i | exactly ``arrivals`` of the UAVs on ``paths`` arrive), per cell (Bayes on §7's model).

    Cells no path visits keep their prior ``p_occupied``. Used by the ``optimize`` strategy:
    the best extra path for a mission "at least k of m" is the safest path under the belief
    conditioned on exactly k - 1 of the others arriving. Raises :class:`EvaluationError` when
    that outcome has probability 0.
    """
    risk, cell_paths = _checked(risk, paths)
    prob = _reduce(risk, cell_paths)
    arrivals = check_int(
        "arrivals",
        arrivals,
        lo=0,
        hi=prob.m,
        hint=f"give a number of arriving UAVs in [0, {prob.m}]",
        error=EvaluationError,
    )
    base = _solve(prob)[arrivals]
    if base <= 0.0:
        raise EvaluationError(
            f"arrivals={arrivals}: the paths give this outcome probability 0, so there is "
            "nothing to condition on; choose another count."
        )
    post = np.array(risk.p_occupied, dtype=np.float64)
    post[prob.cells] = _conditioned_kernel(
        prob.radix, prob.stride, prob.n_states, prob.p, prob.s1, prob.s0, prob.digit_sum,
        arrivals, base,
    )  # fmt: skip
    return post


@numba.njit(cache=True)
def _conditioned_kernel(
    radix, stride, n_states, p, s1, s0, digit_sum, arrivals, base
):  # pragma: no cover - compiled
    """P(E_c | the outcome) for each visited cell c: Bayes' rule with E_c forced present.

    ``P(outcome | E_c) P(E_c) / P(outcome)``; the outcome's probability is summed over the
    states in index order, as ``np.bincount`` sums them in :func:`_solve`.
    """
    post = p.copy()
    forced = p.copy()
    for c in range(p.size):
        pc = p[c]
        if pc <= 0.0 or pc >= 1.0:
            continue
        forced[c] = 1.0
        d = _outcome_kernel(radix, stride, n_states, forced, s1, s0)
        x = 0.0
        for i in range(n_states):
            if digit_sum[i] == arrivals:
                x += d[i]
        post[c] = min(1.0, pc * x / base)
        forced[c] = pc
    return post


# --------------------------------------------------------------------------- many teams
def entry_survival(
    risk: RiskMap,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per-cell tables of :func:`team_outcome`: ``(P(E_i), 1 - q1_i, 1 - q0_i)`` for one entry.

    The survivals are the values the exact DP of :func:`exact_outcome` uses for a cell that a
    path enters once (computed by the same numpy expressions, cell by cell), so a team scored
    from these tables gets the same floats.
    """
    with np.errstate(divide="ignore"):
        log1 = np.log1p(-np.minimum(risk.p_kill_if_threat, 1.0))
        log0 = np.log1p(-np.minimum(risk.p_kill_if_clear, 1.0))
    once = np.ones(log1.size, dtype=np.int64)  # entries per cell: one
    with np.errstate(invalid="ignore"):
        s1 = np.exp(log1 * once)
        s0 = np.exp(log0 * once)
    return np.ascontiguousarray(risk.p_occupied, dtype=np.float64), s1, s0


@numba.njit(cache=True)
def _reduce_simple(flat, bounds, p_cell, s1_cell, s0_cell, max_states):  # pragma: no cover
    """:func:`_reduce` of a team of simple paths from the per-cell tables, compiled.

    Returns ``(status, radix, stride, n_states, cells, p, s1, s0, digit_sum)``; status 1
    when a path enters a cell twice, 2 when the joint states exceed ``max_states``.
    """
    m = bounds.size - 1
    srt = np.empty(flat.size, dtype=np.int64)
    rep = np.empty(m, dtype=np.int64)  # first path of each group
    sizes = np.zeros(m, dtype=np.int64)
    n_groups = 0
    total = 0
    status = 0
    for u in range(m):
        a, b = bounds[u], bounds[u + 1]
        srt[a:b] = np.sort(flat[a:b])
        for j in range(a + 1, b):
            if srt[j] == srt[j - 1]:
                status = 1
        g = -1
        for h in range(n_groups):
            ra, rb = bounds[rep[h]], bounds[rep[h] + 1]
            if rb - ra == b - a:
                same = True
                for j in range(b - a):
                    if srt[ra + j] != srt[a + j]:
                        same = False
                        break
                if same:
                    g = h
                    break
        if g < 0:
            g = n_groups
            rep[g] = u
            n_groups += 1
            total += b - a
        sizes[g] += 1
    states = 1.0
    for g in range(n_groups):
        states *= sizes[g] + 1.0
    if status == 0 and states > max_states:
        status = 2
    if status != 0:
        states = 1.0
    n_states = np.int64(states)
    radix = sizes[:n_groups] + 1
    stride = np.ones(n_groups, dtype=np.int64)
    for g in range(1, n_groups):
        stride[g] = stride[g - 1] * radix[g - 1]
    every = np.empty(total, dtype=np.int64)
    k = 0
    for g in range(n_groups):
        a, b = bounds[rep[g]], bounds[rep[g] + 1]
        every[k : k + b - a] = srt[a:b]
        k += b - a
    every.sort()
    cells = np.empty(total, dtype=np.int64)
    n_cells = 0
    for j in range(total):
        if n_cells == 0 or every[j] != cells[n_cells - 1]:
            cells[n_cells] = every[j]
            n_cells += 1
    cells = cells[:n_cells]
    s1 = np.ones((n_cells, n_groups))
    s0 = np.ones((n_cells, n_groups))
    for g in range(n_groups):
        a, b = bounds[rep[g]], bounds[rep[g] + 1]
        for j in range(a, b):
            i = np.searchsorted(cells, flat[j])
            s1[i, g] = s1_cell[flat[j]]
            s0[i, g] = s0_cell[flat[j]]
    p = np.empty(n_cells)
    for i in range(n_cells):
        p[i] = p_cell[cells[i]]
    digit_sum = np.zeros(n_states, dtype=np.int64)
    for i in range(n_states):
        for g in range(n_groups):
            digit_sum[i] += (i // stride[g]) % radix[g]
    return status, radix, stride, n_states, cells, p, s1, s0, digit_sum


@numba.njit(cache=True)
def team_outcome(flat, bounds, p_cell, s1_cell, s0_cell, max_states, out):  # pragma: no cover
    """:func:`exact_outcome` of a team of simple paths, compiled, from :func:`entry_survival`.

    Path ``u`` is ``flat[bounds[u]:bounds[u + 1]]`` (checked flat ids, origin first);
    ``out`` (m + 1,) receives P(exactly j arrive). Returns 0, or 1 when a path enters a cell
    twice (its survival is not in the tables: use :func:`exact_outcome`), or 2 when the joint
    states exceed ``max_states`` (:data:`MAX_EXACT_STATES`). The reduction is the one of
    :func:`exact_outcome` (groups of identical paths in order of first appearance, visited
    cells ascending) and the DP the same kernel, so the floats are the same.
    """
    status, radix, stride, n_states, cells, p, s1, s0, digit_sum = _reduce_simple(
        flat, bounds, p_cell, s1_cell, s0_cell, max_states
    )
    if status != 0:
        return status
    d = _outcome_kernel(radix, stride, n_states, p, s1, s0)
    out[:] = 0.0
    for i in range(n_states):  # np.bincount's order: states ascending
        out[digit_sum[i]] += d[i]
    return 0


@numba.njit(cache=True)
def team_conditioned(
    flat, bounds, p_cell, s1_cell, s0_cell, max_states, arrivals, post
):  # pragma: no cover
    """:func:`conditional_presence` of a team of simple paths, compiled, into ``post``.

    ``post`` (n,) holds the prior ``p_occupied`` and receives the posterior of the visited
    cells. Returns :func:`team_outcome`'s status, or 3 when the outcome has probability 0.
    """
    status, radix, stride, n_states, cells, p, s1, s0, digit_sum = _reduce_simple(
        flat, bounds, p_cell, s1_cell, s0_cell, max_states
    )
    if status != 0:
        return status
    d = _outcome_kernel(radix, stride, n_states, p, s1, s0)
    base = 0.0
    for i in range(n_states):
        if digit_sum[i] == arrivals:
            base += d[i]
    if base <= 0.0:
        return 3
    got = _conditioned_kernel(radix, stride, n_states, p, s1, s0, digit_sum, arrivals, base)
    for i in range(cells.size):
        post[cells[i]] = got[i]
    return 0


@numba.njit(cache=True)
def pairwise_sum(x):  # pragma: no cover - compiled
    """``x.sum()`` of a contiguous float64 vector, bit for bit: numpy's pairwise summation
    (a plain loop under 8 terms, 8 interleaved partial sums up to 128, halves beyond)."""
    n = x.size
    if n < 8:
        res = -0.0
        for i in range(n):
            res += x[i]
        return res
    if n <= 128:
        r = x[:8].copy()
        top = n - n % 8
        for i in range(8, top, 8):
            for j in range(8):
                r[j] += x[i + j]
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for i in range(top, n):
            res += x[i]
        return res
    half = n // 2
    half -= half % 8
    return pairwise_sum(x[:half]) + pairwise_sum(x[half:])


@numba.njit(cache=True)
def at_least(dist, k):  # pragma: no cover - compiled
    """``min(1, P(at least k arrive))`` from :func:`team_outcome`'s ``dist``, as
    ``float(min(1.0, dist[k:].sum()))`` gives it."""
    return min(1.0, pairwise_sum(dist[k:]))


# --------------------------------------------------------------------------- report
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
    risk, cell_paths = _checked(risk, paths)
    dist = _distribution(_reduce(risk, cell_paths))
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
