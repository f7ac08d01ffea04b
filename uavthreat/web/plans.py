"""Plans and numbers of the planning page: team paths, refined curves, exact and Monte Carlo.

Every number comes from the library: paths from :func:`planners.team.strategies.team_paths`
(§5-§7, §9), curves from :func:`planners.refine_path` (§6.2), the distribution of arrivals
from :func:`uavthreat_env.evaluation.exact_outcome` (the exact DP, §7, as a ``MissionReport``) and
:func:`uavthreat_env.evaluation.monte_carlo` (the batched simulator), under both risk models of
:meth:`RiskMap.from_kill_probability`. Each plan carries the hash of its mission and paths
(:mod:`uavthreat.web.provenance`).

Plans are kept by mission hash and team settings (:data:`PLAN_CACHE_SIZE`), so an undo, a
report or a Monte Carlo job of the plan on screen is not planned again; planning is
deterministic, so a kept plan is the plan. A Monte Carlo job (:func:`monte_carlo_work`)
reports progress per simulator batch and stops within one batch of a cancel; its reports are
kept by plan (:class:`MonteCarloStore`) so that the report can verify what the page sends.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from planners import Path, refine_path
from planners.refine import ArcSegment
from planners.team.strategies import DEFAULT_PENALTIES, STRATEGIES, team_paths
from uavthreat.web.jobs import Job
from uavthreat.web.mission import Mission, WebError, check_keys, check_seed, check_team
from uavthreat.web.provenance import mission_hash, plan_hash
from uavthreat_env import RISK_MODELS
from uavthreat_env.evaluation import (
    DEFAULT_MEMORY_BUDGET,
    MissionReport,
    check_flyable,
    chunk_for_budget,
    exact_outcome,
    monte_carlo,
)
from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_choice, check_int

__all__ = [
    "ALL",
    "SLOW_STRATEGIES",
    "MAX_EPISODES",
    "PLAN_CACHE_SIZE",
    "MonteCarloStore",
    "plan_strategies",
    "strategies_of",
    "plan_work",
    "evaluate_exact",
    "evaluate_monte_carlo",
    "monte_carlo_work",
    "evaluate_work",
    "mc_batches",
    "check_paths",
    "check_mc",
]

#: The strategy value that plans every strategy side by side (small multiples on the page).
ALL = "all"
#: Strategies whose plans run as background jobs (a local search on the exact evaluator).
SLOW_STRATEGIES = frozenset({"optimize"})
#: Largest Monte Carlo request (episodes per strategy and model).
MAX_EPISODES = 1_000_000
#: Plans kept by (mission hash, team settings, strategy).
PLAN_CACHE_SIZE = 64
_MC_CELL_EPISODES = 20_000_000  # cells x episodes per simulator chunk: ~40 MB of threat state


def strategies_of(strategy: object) -> tuple[str, ...]:
    """One strategy, ``"all"``, or a list of strategies (the page asks for the slow
    ``optimize`` after the others, so an edit is redrawn before the local search ends)."""
    if isinstance(strategy, list):
        if not strategy or len(set(map(repr, strategy))) != len(strategy):
            raise WebError(f"strategy={strategy!r}: give a non-empty list without repeats.")
        for s in strategy:
            check_choice("strategy", s, STRATEGIES, error=WebError)
        return tuple(strategy)
    check_choice("strategy", strategy, (*STRATEGIES, ALL), error=WebError)
    return tuple(STRATEGIES) if strategy == ALL else (str(strategy),)


def plan_work(team: object) -> int | None:
    """The single-UAV plans a request's ``team`` asks for before any slow strategy: UAVs x
    fast strategies x penalties (:data:`DEFAULT_PENALTIES` when ``sequential-penalty`` sweeps,
    ``penalty=None``); ``None`` for settings that are refused at once."""
    try:
        settings = check_team(team)
        names = [s for s in strategies_of(settings["strategy"]) if s not in SLOW_STRATEGIES]
    except WebError:
        return None
    sweep = len(DEFAULT_PENALTIES) if settings["penalty"] is None else 1
    per_uav = sum(sweep if s == "sequential-penalty" else 1 for s in names)
    return settings["n_uavs"] * per_uav


@lru_cache(maxsize=256)
def _curve_of(grid: Grid, cells: tuple[int, ...], r_min: float) -> dict[str, Any]:
    # cached: an edit usually changes some of the team's paths, not all of them
    curve = refine_path(grid, list(cells), r_min, on_violation="flag")
    segments = []
    for seg in curve.segments:
        if isinstance(seg, ArcSegment):
            cx, cy = seg.center
            segments.append(
                {"arc": [cx, cy, seg.radius, seg.start_angle, seg.end_angle, seg.direction]}
            )
        else:
            segments.append({"line": [*seg.start, *seg.end]})
    return {
        "segments": segments,
        "feasible": bool(curve.feasible),
        "length": float(curve.length),
        "violations": len(curve.violations),
    }


def _curve(mission: Mission, path: Path, r_min: float) -> dict[str, Any]:
    """The §6.2 curve as drawable pieces: ``{"line": [x0, y0, x1, y1]}`` and ``{"arc": [cx,
    cy, r, start_angle, end_angle, direction]}`` [m, rad] (direction +1 counter-clockwise)."""
    if len(path.cells) < 2:
        return {"segments": [], "feasible": True, "length": 0.0, "violations": 0}
    return _curve_of(mission.grid, tuple(path.cells.tolist()), float(r_min))


def evaluate_exact(mission: Mission, paths: Sequence[object]) -> dict[str, Any]:
    """``{model: MissionReport.to_dict()}`` of :func:`exact_outcome` under both risk models."""
    return {
        model: MissionReport(exact_outcome(mission.risk(model), paths)).to_dict()
        for model in RISK_MODELS
    }


_PLANS: OrderedDict[tuple[str, str, str], dict[str, Any]] = OrderedDict()
_PLANS_LOCK = threading.Lock()


def _plan_one(
    mission: Mission,
    settings: dict[str, Any],
    strategy: str,
    digest: str,
    check: Callable[[], object] | None = None,
) -> dict:
    key = (digest, strategy, json.dumps({**settings, "strategy": None}, sort_keys=True))
    with _PLANS_LOCK:
        hit = _PLANS.get(key)
        if hit is not None:
            _PLANS.move_to_end(key)
            return {**hit, "cached": True}
    t0 = time.perf_counter()
    penalty = settings["penalty"] if strategy == "sequential-penalty" else None
    try:
        paths = team_paths(
            mission.risk(),
            mission.origin,
            mission.target,
            settings["n_uavs"],
            strategy,
            c=settings["c"],
            penalty=penalty,
            k=settings["k"],
            callback=check,  # a cancelled job stops inside optimize's local search
        )
    except ValueError as exc:  # NoPathError, no disjoint paths, ...
        return {"error": str(exc)}
    planned = time.perf_counter()
    curves = None
    if settings["r_min"] is not None:
        curves = [_curve(mission, p, settings["r_min"]) for p in paths]
    cells = [p.cells.tolist() for p in paths]
    plan = {
        "paths": cells,
        "cost": [float(p.cost) for p in paths],
        "survival": [float(p.survival) for p in paths],
        "length": [float(p.length) for p in paths],
        "curves": curves,
        "exact": evaluate_exact(mission, paths),
        "ms": round(1000.0 * (planned - t0), 3),
        "plan_hash": plan_hash(digest, cells),
    }
    with _PLANS_LOCK:
        _PLANS[key] = plan
        while len(_PLANS) > PLAN_CACHE_SIZE:
            _PLANS.popitem(last=False)
    return plan


def plan_strategies(
    mission: Mission,
    team: object,
    *,
    job: Job | None = None,
    digest: str | None = None,
    check: Callable[[], object] | None = None,
) -> dict[str, Any]:
    """Plan the team by the requested strategy (one, a list, or ``"all"``); evaluate each exactly.

    Returns ``{"team": settings, "mission_hash", "plans": {strategy: {...}}}`` where each plan
    has ``paths`` (flat cell ids, origin first), ``cost``, ``survival``, ``length`` per UAV,
    ``curves`` (refined with ``r_min``, or null), ``exact`` (both models), ``ms`` (planning
    time) and ``plan_hash``. A strategy that fails (e.g. no ``m`` disjoint paths exist) gets
    ``{"error": message}``. Inside a ``job``, each strategy is a step, and ``optimize``'s
    search checks the job between its steps (a cancel stops it there). ``check``, when given,
    is called there instead (e.g. ``job.check`` of a job whose steps count something else).
    """
    settings = check_team(team)
    names = strategies_of(settings["strategy"])
    digest = digest or mission_hash(mission)
    if check is None and job is not None:
        check = job.check
    out: dict[str, Any] = {}
    for strategy in names:
        out[strategy] = _plan_one(mission, settings, strategy, digest, check)
        if job is not None:
            job.step()
    return {"team": settings, "mission_hash": digest, "plans": out}


def check_paths(mission: Mission, paths: object) -> list[list[int]]:
    """Paths of a request as lists of flat cell ids, each from the mission's origin to its
    target (adjacency is checked by the evaluator)."""
    if not isinstance(paths, list) or not paths or len(paths) > 64:
        raise WebError("paths must be a non-empty list (at most 64) of lists of flat cell ids.")
    out = []
    n = mission.grid.n_cells
    for j, cells in enumerate(paths):
        if not isinstance(cells, list) or not cells:
            raise WebError(f"paths[{j}] must be a non-empty list of flat cell ids.")
        if len(cells) > 4 * n:
            raise WebError(f"paths[{j}] has {len(cells)} cells: a path visits at most {4 * n}.")
        out.append([check_int(f"paths[{j}] cell", c, 0, n - 1, error=WebError) for c in cells])
    # numbers of a path that is not this mission's flight would be reported as its numbers
    check_flyable(
        [np.asarray(cells, dtype=np.int64) for cells in out],
        origin=mission.origin_cell,
        target=mission.target_cell,
    )
    return out


def _chunk(mission: Mission, episodes: int) -> int:
    return int(max(64, min(4096, episodes, _MC_CELL_EPISODES // mission.grid.n_cells)))


def check_mc(obj: object, mission: Mission) -> dict[str, Any]:
    """Monte Carlo settings: ``episodes``, ``seed``, ``chunk_size`` (default from the map size)."""
    if not isinstance(obj, dict):
        raise WebError("monte_carlo must be an object {'episodes': N, 'seed': S}.")
    check_keys(obj, ("episodes", "seed", "chunk_size"), "monte_carlo")
    episodes = check_int("episodes", obj.get("episodes", 10_000), 1, MAX_EPISODES, error=WebError)
    seed = check_seed(obj.get("seed", 0))
    chunk = obj.get("chunk_size")
    chunk = _chunk(mission, episodes) if chunk is None else chunk
    chunk = check_int("chunk_size", chunk, 1, 65536, error=WebError)
    return {"episodes": episodes, "seed": seed, "chunk_size": chunk}


class _BatchClock(np.random.Generator):
    """The seed's generator, which counts the simulator's batches and stops a cancelled job.

    :func:`monte_carlo` consumes its generator batch by batch: one draw seeds each batch's
    simulator. Drawing through this subclass changes no number (the same bit generator, the
    same values), and lets the job report a step per batch and raise :class:`JobCancelled`
    between two batches.
    """

    def __init__(self, seed: int, job: Job) -> None:
        super().__init__(np.random.PCG64(seed))  # as numpy.random.default_rng(seed)
        self._job = job
        self._first = True

    def integers(self, *args: Any, **kwargs: Any) -> Any:
        if self._first:
            self._first = False
            self._job.check()
        else:
            self._job.step()  # the batch before this draw is done
        return super().integers(*args, **kwargs)


def mc_batches(mission: Mission, m: int, settings: dict[str, Any]) -> int:
    """Simulator batches of one :func:`evaluate_monte_carlo` run (for the progress bar)."""
    cap = chunk_for_budget(
        mission.grid.n_cells, m, DEFAULT_MEMORY_BUDGET, cap=settings["chunk_size"]
    )
    return math.ceil(settings["episodes"] / min(cap, settings["episodes"]))


def evaluate_monte_carlo(
    mission: Mission,
    paths: Sequence[object],
    settings: dict[str, Any],
    model: str,
    job: Job | None = None,
) -> dict[str, Any]:
    """:func:`monte_carlo` of fixed paths on the mission's map under ``model`` (95% Wilson);
    inside a ``job``, a step per simulator batch."""
    seed: Any = settings["seed"] if job is None else _BatchClock(settings["seed"], job)
    report = monte_carlo(
        mission.risk(model),
        paths,
        settings["episodes"],
        seed=seed,
        chunk_size=settings["chunk_size"],
        progress=False,
    ).to_dict()
    if job is not None:
        job.step()  # the last batch
        report["seed"] = settings["seed"]  # the generator stands for this seed
    return report


class MonteCarloStore:
    """Finished Monte Carlo reports by plan hash, model and settings (the last ``keep``).

    The report export takes Monte Carlo numbers only from here: what the page sends names the
    report, the server writes its own copy.
    """

    def __init__(self, keep: int = 512) -> None:
        self._reports: OrderedDict[tuple, dict[str, Any]] = OrderedDict()
        self._keep = keep
        self._lock = threading.Lock()

    @staticmethod
    def key(plan_digest: str, model: str, report: dict[str, Any]) -> tuple:
        return (plan_digest, model, report["episodes"], report["seed"], report["chunk_size"])

    def add(self, plan_digest: str, model: str, report: dict[str, Any]) -> None:
        with self._lock:
            key = self.key(plan_digest, model, report)
            self._reports[key] = report
            self._reports.move_to_end(key)
            while len(self._reports) > self._keep:
                self._reports.popitem(last=False)

    def get(self, key: tuple) -> dict[str, Any] | None:
        with self._lock:
            return self._reports.get(key)


def monte_carlo_work(
    mission: Mission, team: object, settings: dict[str, Any], store: MonteCarloStore
):
    """The work of a Monte Carlo job: plan the team (kept plans are reused), then one
    :func:`evaluate_monte_carlo` per (strategy, model). The job's ``meta`` gets the mission
    and plan hashes; ``partial`` holds the reports finished so far."""

    def work(job: Job) -> dict[str, dict[str, Any]]:
        planned = plan_strategies(mission, team, check=job.check)  # its steps are batches
        plans = {s: p for s, p in planned["plans"].items() if "paths" in p}
        if not plans:
            raise WebError("no strategy found a plan: there is nothing to simulate.")
        job.meta["mission_hash"] = planned["mission_hash"]
        job.meta["plan_hashes"] = {s: p["plan_hash"] for s, p in plans.items()}
        m = planned["team"]["n_uavs"]
        job.total = len(plans) * len(RISK_MODELS) * mc_batches(mission, m, settings)
        result: dict[str, dict[str, Any]] = {s: {} for s in plans}
        for strategy, plan in plans.items():
            for model in RISK_MODELS:
                report = evaluate_monte_carlo(mission, plan["paths"], settings, model, job)
                store.add(plan["plan_hash"], model, report)
                result[strategy][model] = report
                job.partial = {s: dict(r) for s, r in result.items()}  # a copy: polled meanwhile
        return result

    return work


def evaluate_work(
    mission: Mission,
    paths: list[list[int]],
    settings: dict[str, Any],
    store: MonteCarloStore,
    hashes: dict[str, str],
):
    """The work of the Monte Carlo job of ``/api/evaluate``: the exact numbers of the given
    paths, then one :func:`evaluate_monte_carlo` per model (a step per simulator batch, so a
    cancel stops it within one batch); ``partial`` holds the reports finished so far."""

    def work(job: Job) -> dict[str, Any]:
        out: dict[str, Any] = {"exact": evaluate_exact(mission, paths), **hashes}
        reports: dict[str, Any] = {}
        for model in RISK_MODELS:
            reports[model] = evaluate_monte_carlo(mission, paths, settings, model, job)
            store.add(hashes["plan_hash"], model, reports[model])
            job.partial = dict(reports)  # a copy: polled meanwhile
        return {**out, "monte_carlo": reports}

    return work
