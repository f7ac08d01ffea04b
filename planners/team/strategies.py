"""Routing strategies for a team of m UAVs between one origin and one target (paper §7, §9).

=====================  =====================================================================
``same``               every UAV on the minimum-risk path (Eq. 4/5);
``sequential-penalty`` the §7 heuristic (:func:`planners.plan_team`): plan one UAV after
                       another, adding a penalty to the cells of earlier paths; with no
                       ``penalty`` given, :func:`penalty_sweep` picks the penalty that
                       maximises P(at least k arrive) by the exact evaluator;
``disjoint``           m paths that share no cell but the origin and the target, of minimum
                       total link weight (a min-cost flow on the node-split digraph,
                       :func:`disjoint_paths`);
``optimize``           the "more direct approach" of §9: maximise P(at least k of m arrive)
                       itself by local search scored by
                       :func:`uavthreat_env.evaluation.exact_outcome`, seeded by the other
                       strategies and never worse than the best of them
                       (:func:`optimize_paths`).
=====================  =====================================================================

Why diversity matters (§7): under the ``latent`` model a threat, once present, is present for
every UAV, so UAVs on one path die together; diverse paths make P(no UAV arrives) smaller
and P(all arrive) smaller too. Under ``independent`` every entry is an independent trial, and
the safest path for each UAV is the best for every k.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.exact import (
    MAX_EXACT_STATES,
    EvaluationError,
    conditional_presence,
    team_conditioned,
)
from uavthreat_env.risk import RiskMap, exposure, kill_probability
from uavthreat_env.validation import check_choice, check_int

from ..api import METHODS, plan_path
from ..checks import check_endpoints, check_n_uavs, check_risk
from ..path import NoPathError, Path, make_path, path_from_cells
from ..weights import MAX_PENALTY, as_reals, check_c, link_weights
from .disjoint import disjoint_cells, disjoint_paths
from .queries import avoiding_by_plans
from .scores import map_cache, planner_of, scores_of, tables_of
from .search import OK, greedy_replace, join_paths, split_paths
from .sequential import plan_team

__all__ = [
    "STRATEGIES",
    "DEFAULT_PENALTIES",
    "team_paths",
    "penalty_sweep",
    "PenaltySweep",
    "disjoint_paths",
    "optimize_paths",
    "OptimizeResult",
]

STRATEGIES = ("same", "sequential-penalty", "disjoint", "optimize")

# §7 penalties tried by the sweep [link-weight units]: one cell of P(S) = 0.1 weighs 0.105,
# so the range goes from "share unless it costs a little" to "never share".
DEFAULT_PENALTIES: tuple[float, ...] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)


# --------------------------------------------------------------------------- helpers
def _check_n_uavs(n_uavs: object) -> int:
    return check_n_uavs(n_uavs)


def _check_k(k: object, m: int) -> int:
    return check_int(
        "k",
        k,
        lo=1,
        hi=m,
        hint=f"the mission succeeds when at least k of the n_uavs={m} UAVs arrive, 1 <= k <= n_uavs",
    )


# --------------------------------------------------------------------------- §7 sweep
@dataclass(frozen=True, eq=False)
class PenaltySweep:
    """Result of :func:`penalty_sweep`: the best penalty, its paths and every score.

    ``scores[i]`` is the exact P(at least k arrive) with ``penalties[i]``.
    """

    best_penalty: float
    paths: list[Path]
    penalties: NDArray[np.float64]
    scores: NDArray[np.float64]


def penalty_sweep(
    risk: RiskMap,
    origin,
    target,
    n_uavs: int,
    k: int = 1,
    *,
    c: float = 0.0,
    penalties: Sequence[float] = DEFAULT_PENALTIES,
    method: str = "bellman-ford",
) -> PenaltySweep:
    """Run the §7 sequential planner for each penalty and keep the best by exact P(>= k).

    Ties go to the first (smallest, as listed) penalty.
    """
    risk = check_risk(risk)
    m = _check_n_uavs(n_uavs)
    k = _check_k(k, m)
    pens = _check_penalties(penalties)
    o, t = check_endpoints(risk, origin, target)
    c = check_c(c)
    target_planner, plan = planner_of(risk, o, t, c, method)
    first = plan()
    scores, best, teams = _sweep(
        risk, o, t, m, c, pens, method, target_planner, first, scores_of(risk, k)
    )
    if target_planner is not None:  # the Path objects of the best team only
        paths = target_planner.plan_team(o, m, float(pens[best]), first=first)
    else:
        paths = teams[best]
    return PenaltySweep(float(pens[best]), paths, pens, scores)


def _check_penalties(penalties: Sequence[float]) -> NDArray[np.float64]:
    want = f"a non-empty list of finite numbers in [0, {MAX_PENALTY:g}] (MAX_PENALTY)"
    if isinstance(penalties, (str, bytes, dict)) or not hasattr(penalties, "__iter__"):
        raise ValueError(f"penalties={penalties!r} is not a list: give {want}.")
    pens = as_reals("penalties", list(penalties))
    if pens.ndim != 1 or pens.size == 0 or not np.all((pens >= 0) & (pens <= MAX_PENALTY)):
        raise ValueError(f"penalties={list(penalties)!r} must be {want}.")
    return pens


def _sweep(risk, o, t, m, c, pens, method, target_planner, first, score):
    """``(scores, best index, teams)`` of the sweep of :func:`penalty_sweep`.

    Vehicle 1 (``first``, a Path or its cells) is the same for every penalty. With
    Bellman-Ford the teams are the cells of the compiled loop
    (:meth:`TargetPlanner.sweep_cells`, kept per map), else lists of ``Path``. The best is the
    first penalty whose score beats every earlier one by 1e-12.
    """
    teams = None
    if target_planner is not None:
        key = ("sweep", o, t, c, m, score.k, pens.tobytes())
        cache = map_cache(risk)
        got = cache.get(key)
        if got is None:
            got = target_planner.sweep_cells(
                o, m, pens, getattr(first, "cells", first), score.tables, MAX_EXACT_STATES,
                score.k,
            )  # fmt: skip
            if got is not None:
                cache[key] = got
        if got is not None:
            teams, scores = got
            scores = scores.copy()
    if teams is None:  # Dijkstra, or a step the compiled loop hands back
        teams, scores = [], np.empty(pens.size)
        for i, pen in enumerate(pens):
            if target_planner is not None:
                vehicle_1 = first if isinstance(first, Path) else None  # else planned again
                paths = target_planner.plan_team(o, m, float(pen), first=vehicle_1)
            else:
                paths = plan_team(risk, o, t, m, float(pen), c=c, method=method)
            teams.append(paths)
            scores[i] = score(paths)
    best = 0
    for i in range(1, pens.size):
        if scores[i] > scores[best] + 1e-12:
            best = i
    return scores, best, teams


# --------------------------------------------------------------------------- optimize
@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """Result of :func:`optimize_paths`.

    Attributes
    ----------
    paths : list of Path
    score : float
        Exact P(at least k arrive) of ``paths``.
    seed_scores : dict
        Score of each seed strategy (``"same"``, ``"sequential-penalty"``, ``"disjoint"``
        when it exists, ``"given-<i>"`` for seeds passed in).
    rounds : int
        Rounds of local search run (a round tries to replace every UAV's path once).
    """

    paths: list[Path]
    score: float
    seed_scores: dict[str, float]
    rounds: int


def _as_paths(risk: RiskMap, paths: Sequence[object], c: float, m: int, name: str) -> list[Path]:
    out = []
    for p in paths:
        out.append(p if isinstance(p, Path) else path_from_cells(risk, p, c))
    if len(out) != m:
        raise ValueError(f"{name} has {len(out)} paths: give one per UAV (n_uavs={m}).")
    return out


def _check_callback(callback: object) -> Callable[[], object] | None:
    if callback is not None and not callable(callback):
        raise ValueError(
            f"callback={callback!r} is not callable: give a function of no arguments, or None."
        )
    return callback


# The team planners' shared parameters (risk, origin, target, n_uavs, k, c) as penalty_sweep
# has them: public keywords, spelt out in each signature.
def optimize_paths(
    risk: RiskMap,
    origin,
    target,
    n_uavs: int,
    k: int = 1,
    *,
    c: float = 0.0,
    seeds: Sequence[Sequence[object]] = (),
    penalties: Sequence[float] = DEFAULT_PENALTIES,
    max_rounds: int = 10,
    method: str = "bellman-ford",
    callback: Callable[[], object] | None = None,
) -> OptimizeResult:
    """Paths that maximise P(at least ``k`` of ``n_uavs`` arrive) itself (the §9 direction).

    Local search over paths, one UAV at a time (coordinate ascent), each candidate scored by
    the exact evaluator. Seeds: ``same``, the best ``sequential-penalty`` of the sweep,
    ``disjoint`` (when m disjoint paths exist) and any ``seeds`` given; the search starts
    from the best and accepts only strict improvements, so the result is never worse than
    any seed. Candidates for UAV u, the others fixed:

    * the *conditional best response*: the mission succeeds through u exactly when k - 1 of
      the others arrive, so plan u's safest path on the belief conditioned on that event
      (:func:`uavthreat_env.evaluation.conditional_presence`, Bayes' rule on the shared
      presences; exact for u's own marginal when u's cells are conditionally independent);
    * the others' paths (joining a path: what ``latent`` missions needing all UAVs prefer);
    * the safest path avoiding the others' cells with a penalty from ``penalties``.

    ``c`` shapes the candidate paths (Eq. 7) but the score is the probability alone.
    ``callback()``, when given, is called between the steps of the search (after each seed's
    planning, before each UAV's replacement); an exception it raises stops the search (how a
    server cancels it).
    """
    callback = _check_callback(callback)
    risk = check_risk(risk)
    m = _check_n_uavs(n_uavs)
    k = _check_k(k, m)
    o, t = check_endpoints(risk, origin, target, passable_target=False)
    c = check_c(c)
    max_rounds = check_int("max_rounds", max_rounds, lo=0)
    pens = _check_penalties(penalties)
    target_planner, plan = planner_of(risk, o, t, c, method)
    score_of = scores_of(risk, k)
    cache = map_cache(risk)
    # Teams are lists of cell arrays; Path objects are built for the result only.
    candidates: dict[str, list[NDArray[np.int64]]] = {}
    safest = None  # the Path, needed as the result of a single UAV only
    if m == 1 or target_planner is None:
        safest = plan()
        safest_cells = safest.cells
    else:
        safest_cells = target_planner.cells_on(o, target_planner.weights)
        if safest_cells is None:
            plan()  # raises plan's NoPathError
    candidates["same"] = [safest_cells] * m
    reuse: dict[bytes, dict[int, NDArray[np.int64]]] = {}
    if m > 1:
        first = safest if safest is not None else safest_cells
        if callback is not None:
            callback()
        _, best, teams = _sweep(risk, o, t, m, c, pens, method, target_planner, first, score_of)
        candidates["sequential-penalty"] = [getattr(p, "cells", p) for p in teams[best]]
        key = ("sweep plans", o, t, c, m, method, pens.tobytes())
        if key not in cache:
            cache[key] = _sweep_plans(risk.grid.n_cells, teams, pens, target_planner is not None)
        reuse = cache[key]
        key = ("disjoint", o, t, m, c)
        if key not in cache:
            if callback is not None:
                callback()
            try:
                cache[key] = disjoint_cells(risk, o, t, m, c=c)[0]
            except NoPathError:
                cache[key] = None
        if cache[key] is not None:
            candidates["disjoint"] = list(cache[key])
    given = {"same": [safest]}
    for i, s in enumerate(seeds):
        given[f"given-{i}"] = _as_paths(risk, s, c, m, f"seeds[{i}]")
        candidates[f"given-{i}"] = [p.cells for p in given[f"given-{i}"]]
    seed_scores = {name: score_of(ps) for name, ps in candidates.items()}
    best_name = max(seed_scores, key=lambda nm: seed_scores[nm])
    team = [np.asarray(p, dtype=np.int64) for p in candidates[best_name]]
    score = seed_scores[best_name]
    rounds = 0
    if m == 1:
        # One UAV: the minimum-risk path maximises Eq. 3 (exactly, for c = 0).
        return OptimizeResult(list(given[best_name]), score, seed_scores, 0)
    pens_key = pens.tobytes()
    for rounds in range(1, max_rounds + 1):  # noqa: B007 - reported
        improved = False
        for u in range(m):
            if callback is not None:
                callback()
            others = team[:u] + team[u + 1 :]
            okey = tuple(p.tobytes() for p in others)
            pool: list[NDArray[np.int64]] = []
            key = ("conditioned", o, t, c, k, method, okey)
            if key not in cache:
                cache[key] = _conditioned_best(risk, o, t, c, k, method, others, target_planner)
            if cache[key] is not None:
                pool.append(cache[key])
            seen = {p.tobytes() for p in pool}
            for p in others:
                if p.tobytes() not in seen:
                    seen.add(p.tobytes())
                    pool.append(p)
            key = ("avoiding", o, t, c, method, pens_key, okey)
            if key not in cache:
                cache[key] = _avoiding(risk, o, others, pens, target_planner, plan, reuse)
            for p in cache[key]:
                if p.tobytes() not in seen:
                    seen.add(p.tobytes())
                    pool.append(p)
            team, score, better = _replace_vehicle(team, u, pool, score, score_of)
            improved |= better
        if not improved:
            break
    return OptimizeResult(_final_paths(risk, c, target_planner, team), score, seed_scores, rounds)


def _conditioned_best(risk, o, t, c, k, method, others, target_planner):
    """The safest path on the belief conditioned on exactly k - 1 of ``others`` arriving
    (cells), or None when that outcome is impossible or the target unreachable."""
    flat, bounds = join_paths(others)
    post = np.array(risk.p_occupied, dtype=np.float64)
    st = team_conditioned(flat, bounds, *tables_of(risk), MAX_EXACT_STATES, k - 1, post)
    if st == 3:
        return None  # the others never give exactly k - 1 arrivals
    try:
        if st != 0:  # a path entering a cell twice, too many states: the public call
            post = conditional_presence(risk, others, k - 1)
        if target_planner is not None and np.all((post >= 0.0) & (post <= 1.0)):
            return target_planner.cells_on(o, _conditioned_weights(risk, post, c))
        cond = risk.replace(p_occupied=post)  # checks post as it always did
        if target_planner is None:
            return plan_path(cond, o, t, c, method).cells
    except (EvaluationError, NoPathError):
        return None
    return target_planner.cells_on(o, link_weights(cond, c))


def _conditioned_weights(risk: RiskMap, post: NDArray[np.float64], c: float) -> NDArray[np.float64]:
    """``link_weights(risk.replace(p_occupied=post), c)`` for a ``post`` in [0, 1], without
    building (and checking again) the map: the same Eq. 2 and exposure calls, the same floats."""
    p_kill = kill_probability(
        post, risk.p_detect_given_threat, risk.p_detect_given_clear, risk.p_kill_given_detect
    )
    return np.ascontiguousarray(exposure(np.clip(p_kill, 0.0, 1.0)) + c)


def _sweep_plans(n: int, teams, pens, all_vehicles: bool) -> dict[bytes, dict[int, NDArray]]:
    """The sweep's plans as avoiding candidates: ``{avoided cells (bytes): {i: cells}}``.

    Vehicle 2 of team i is the safest path on ``w + pens[i]`` on vehicle 1's inner cells: the
    avoiding candidate, with that penalty, of any others whose inner cells are those. So is
    vehicle m with vehicles 1..m-1's inner cells (``all_vehicles``, the compiled sweep),
    when those do not overlap: its penalty is then ``pens[i]`` once on each, bit for bit.
    """
    out: dict[bytes, dict[int, NDArray]] = {}
    last = len(teams[0]) - 1 if all_vehicles else 1
    for i, (team, pen) in enumerate(zip(teams, pens, strict=True)):
        if pen <= 0:
            continue
        used = np.zeros(n)
        for j in range(1, last + 1):
            inner = getattr(team[j - 1], "cells", team[j - 1])[1:-1]
            if used[inner].any():
                break  # overlapping earlier vehicles: their penalties add up
            used[inner] = 1.0
            if j == 1 or j == last:
                cells = np.asarray(getattr(team[j], "cells", team[j]), dtype=np.int64)
                out.setdefault(used.tobytes(), {})[i] = cells
    return out


def _avoiding(risk, o, others, pens, target_planner, plan, reuse) -> list[NDArray[np.int64]]:
    """The safest paths that avoid the inner cells of ``others`` with each penalty > 0
    (``reuse``: those already planned, by the avoided cells and the penalty's index)."""
    used = np.zeros(risk.grid.n_cells)
    for p in others:
        used[p[1:-1]] = 1.0
    known = reuse.get(used.tobytes(), {})  # the same penalised weights, bit for bit
    if all(i in known for i, pen in enumerate(pens) if pen > 0):
        return [known[i] for i, pen in enumerate(pens) if pen > 0]
    if target_planner is not None:
        return target_planner.avoiding_cells(o, used, pens, known)
    return avoiding_by_plans(plan, used, pens, known)


def _replace_vehicle(team, u, pool, score, score_of):
    """Try each pool path for vehicle ``u`` (coordinate ascent, strict gains of > 1e-12).

    Compiled (:func:`planners.team.search.greedy_replace`); a team it hands back (a path
    entering a cell twice, too many joint states) is scored by :func:`p_at_least` here.
    """
    flat, bounds = join_paths(team)
    pool_flat, pool_bounds = (
        join_paths(pool) if pool else (np.zeros(0, np.int64), np.zeros(1, np.int64))
    )
    st, flat, bounds, new_score, better = greedy_replace(
        flat, bounds, u, pool_flat, pool_bounds, score, score_of.tables, MAX_EXACT_STATES,
        score_of.k,
    )  # fmt: skip
    if st == OK:
        return split_paths(flat, bounds), float(new_score), bool(better)
    better = False
    for cand in pool:
        if cand.tobytes() == team[u].tobytes():
            continue
        trial = team[:u] + [cand] + team[u + 1 :]
        s = score_of(trial)
        if s > score + 1e-12:
            team, score, better = trial, s, True
    return team, score, better


def _final_paths(risk, c, target_planner, team) -> list[Path]:
    """Each path's numbers on the plain map (conditioned plans carry other costs); the
    cells are planned or checked paths, adjacent already (fresh arrays: the candidates may
    be kept in the map cache)."""
    w = target_planner.weights if target_planner is not None else link_weights(risk, c)
    grid = risk.grid
    centers = grid.centers if grid.n_cells <= 1 << 18 else None  # as TargetPlanner's paths
    return [make_path(grid, p.copy(), w[p[1:]], risk.p_kill[p], None, centers) for p in team]


# --------------------------------------------------------------------------- entry point
def team_paths(
    risk: RiskMap,
    origin,
    target,
    n_uavs: int,
    strategy: str,
    *,
    c: float = 0.0,
    penalty: float | None = None,
    k: int = 1,
    method: str = "bellman-ford",
    penalties: Sequence[float] = DEFAULT_PENALTIES,
    max_rounds: int = 10,
    callback: Callable[[], object] | None = None,
) -> list[Path]:
    """m paths from ``origin`` to ``target`` by one of :data:`STRATEGIES` (§7, §9).

    Parameters
    ----------
    risk : RiskMap
    origin, target : (row, col) or int
    n_uavs : int
        Team size m.
    strategy : {"same", "sequential-penalty", "disjoint", "optimize"}
    c : float
        Eq. 7 per-move constant for the planners.
    penalty : float, optional
        ``sequential-penalty`` only: the §7 penalty [link-weight units]; ``None`` sweeps
        ``penalties`` and keeps the best by exact P(at least k arrive).
    k : int
        Mission success = at least k arrive (used by the sweep and by ``optimize``).
    callback : callable, optional
        ``optimize`` only: called between the steps of its search (:func:`optimize_paths`).

    Examples
    --------
    >>> from uavthreat_env import SquareGrid, RiskMap
    >>> risk = RiskMap.from_kill_probability(SquareGrid(3, 3), [[0, 0, 0], [0.1, 0.2, 0.3], [0, 0, 0]])
    >>> [p.cells.tolist() for p in team_paths(risk, (0, 1), (2, 1), 2, "disjoint")]
    [[1, 3, 7], [1, 4, 7]]
    """
    callback = _check_callback(callback)
    risk = check_risk(risk)
    m = _check_n_uavs(n_uavs)
    k = _check_k(k, m)
    check_choice("strategy", strategy, STRATEGIES)
    # checked whatever the strategy, so a bad value is never silently ignored
    _check_penalties(penalties)
    check_int("max_rounds", max_rounds, lo=0)
    check_choice("method", method, METHODS)
    if penalty is not None and strategy != "sequential-penalty":
        raise ValueError(
            f"penalty={penalty!r} applies to strategy 'sequential-penalty' only, not {strategy!r}."
        )
    if strategy == "same":
        return [plan_path(risk, origin, target, c, method)] * m
    if strategy == "sequential-penalty":
        if penalty is not None:
            return plan_team(risk, origin, target, m, penalty, c=c, method=method)
        return penalty_sweep(
            risk, origin, target, m, k, c=c, penalties=penalties, method=method
        ).paths
    if strategy == "disjoint":
        return disjoint_paths(risk, origin, target, m, c=c)
    return optimize_paths(
        risk,
        origin,
        target,
        m,
        k,
        c=c,
        penalties=penalties,
        max_rounds=max_rounds,
        method=method,
        callback=callback,
    ).paths
