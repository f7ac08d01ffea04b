"""Plans and numbers of the planning page: team paths, refined curves, exact and Monte Carlo.

Every number comes from the library: paths from :func:`planners.team.strategies.team_paths`
(§5-§7, §9), curves from :func:`planners.refine_path` (§6.2), the distribution of arrivals
from :func:`uavthreat_env.evaluation.exact_outcome` (the exact DP, §7, as a ``MissionReport``) and
:func:`uavthreat_env.evaluation.monte_carlo` (the batched simulator), under both risk models of
:meth:`RiskMap.from_kill_probability`. Monte Carlo runs in a background :class:`Job`, whose
progress is the number of (strategy, model) runs finished.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from planners import Path, refine_path
from planners.refine import ArcSegment
from planners.team.strategies import STRATEGIES, team_paths
from uavthreat.web.mission import Mission, WebError, check_team
from uavthreat_env import RISK_MODELS
from uavthreat_env.evaluation import MissionReport, exact_outcome, monte_carlo
from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_choice, check_int, check_seed

__all__ = [
    "ALL",
    "plan_strategies",
    "evaluate_exact",
    "evaluate_monte_carlo",
    "check_paths",
    "Job",
    "JobBoard",
    "MAX_EPISODES",
]

#: The strategy value that plans every strategy side by side (small multiples on the page).
ALL = "all"
#: Largest Monte Carlo request (episodes per strategy and model).
MAX_EPISODES = 1_000_000
_MC_CELL_EPISODES = 20_000_000  # cells x episodes per simulator chunk: ~40 MB of threat state


def _strategies(strategy: object) -> tuple[str, ...]:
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


def plan_strategies(mission: Mission, team: object) -> dict[str, Any]:
    """Plan the team by the requested strategy (one, a list, or ``"all"``); evaluate each exactly.

    Returns ``{"team": settings, "plans": {strategy: {...}}}`` where each plan has ``paths``
    (flat cell ids, origin first), ``cost``, ``survival``, ``length`` per UAV, ``curves``
    (refined with ``r_min``, or null), ``exact`` (both models) and ``ms`` (planning time).
    A strategy that fails (e.g. no ``m`` disjoint paths exist) gets ``{"error": message}``.
    """
    settings = check_team(team)
    risk = mission.risk()
    out: dict[str, Any] = {}
    for strategy in _strategies(settings["strategy"]):
        t0 = time.perf_counter()
        penalty = settings["penalty"] if strategy == "sequential-penalty" else None
        try:
            paths = team_paths(
                risk,
                mission.origin,
                mission.target,
                settings["n_uavs"],
                strategy,
                c=settings["c"],
                penalty=penalty,
                k=settings["k"],
            )
        except ValueError as exc:  # NoPathError, no disjoint paths, ...
            out[strategy] = {"error": str(exc)}
            continue
        planned = time.perf_counter()
        curves = None
        if settings["r_min"] is not None:
            curves = [_curve(mission, p, settings["r_min"]) for p in paths]
        out[strategy] = {
            "paths": [p.cells.tolist() for p in paths],
            "cost": [float(p.cost) for p in paths],
            "survival": [float(p.survival) for p in paths],
            "length": [float(p.length) for p in paths],
            "curves": curves,
            "exact": evaluate_exact(mission, paths),
            "ms": round(1000.0 * (planned - t0), 3),
        }
    return {"team": settings, "plans": out}


def check_paths(mission: Mission, paths: object) -> list[list[int]]:
    """Paths of a request as lists of flat cell ids (adjacency is checked by the evaluator)."""
    if not isinstance(paths, list) or not paths or len(paths) > 64:
        raise WebError("paths must be a non-empty list (at most 64) of lists of flat cell ids.")
    out = []
    n = mission.grid.n_cells
    for j, cells in enumerate(paths):
        if not isinstance(cells, list) or not cells:
            raise WebError(f"paths[{j}] must be a non-empty list of flat cell ids.")
        out.append([check_int(f"paths[{j}] cell", c, 0, n - 1, error=WebError) for c in cells])
    return out


def _chunk(mission: Mission, episodes: int) -> int:
    return int(max(64, min(4096, episodes, _MC_CELL_EPISODES // mission.grid.n_cells)))


def check_mc(obj: object, mission: Mission) -> dict[str, Any]:
    """Monte Carlo settings: ``episodes``, ``seed``, ``chunk_size`` (default from the map size)."""
    if not isinstance(obj, dict):
        raise WebError("monte_carlo must be an object {'episodes': N, 'seed': S}.")
    episodes = check_int("episodes", obj.get("episodes", 10_000), 1, MAX_EPISODES, error=WebError)
    seed = check_seed("seed", obj.get("seed", 0), error=WebError)
    chunk = obj.get("chunk_size")
    chunk = _chunk(mission, episodes) if chunk is None else chunk
    chunk = check_int("chunk_size", chunk, 1, 65536, error=WebError)
    return {"episodes": episodes, "seed": seed, "chunk_size": chunk}


def evaluate_monte_carlo(
    mission: Mission, paths: Sequence[object], settings: dict[str, Any], model: str
) -> dict[str, Any]:
    """:func:`monte_carlo` of fixed paths on the mission's map under ``model`` (95% Wilson)."""
    report = monte_carlo(
        mission.risk(model),
        paths,
        settings["episodes"],
        seed=settings["seed"],
        chunk_size=settings["chunk_size"],
        progress=False,
    )
    return report.to_dict()


class Job:
    """A background Monte Carlo check: one :func:`monte_carlo` run per (strategy, model)."""

    def __init__(self, mission: Mission, plans: dict[str, list[list[int]]], settings: dict) -> None:
        self.id = uuid.uuid4().hex
        self.settings = settings
        self.runs = [(s, m) for s in plans for m in RISK_MODELS]
        self.done = 0
        self.status = "running"
        self.error: str | None = None
        self.result: dict[str, dict[str, Any]] = {s: {} for s in plans}
        self.started = time.time()
        self._mission, self._plans = mission, plans
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"mc-{self.id[:8]}", daemon=True)

    def start(self) -> Job:
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    def _run(self) -> None:
        try:
            for strategy, model in self.runs:
                if self._cancel.is_set():
                    self.status = "cancelled"
                    return
                self.result[strategy][model] = evaluate_monte_carlo(
                    self._mission, self._plans[strategy], self.settings, model
                )
                self.done += 1
            self.status = "done"
        except ValueError as exc:
            self.status, self.error = "error", str(exc)
        except Exception as exc:  # reported to the page, never lost in a thread
            self.status, self.error = "error", f"{type(exc).__name__}: {exc}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "job": self.id,
            "status": self.status,
            "done": self.done,
            "total": len(self.runs),
            "elapsed": round(time.time() - self.started, 3),
            "settings": self.settings,
            "error": self.error,
            "result": self.result if self.status == "done" else None,
        }


class JobBoard:
    """The server's Monte Carlo jobs; a new job cancels the running ones (one core each)."""

    def __init__(self, keep: int = 16) -> None:
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._keep = keep
        self._lock = threading.Lock()

    def submit(self, job: Job) -> Job:
        with self._lock:
            for old in self._jobs.values():
                old.cancel()
            self._jobs[job.id] = job
            while len(self._jobs) > self._keep:
                self._jobs.popitem(last=False)
        return job.start()

    def get(self, job_id: str) -> Job:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise WebError(f"job {job_id!r} is unknown (finished long ago or never started).", 404)
        return job
