"""The work the team strategies keep per map: exact team scores, planners and tables.

- :func:`p_at_least`: exact P(at least k of the UAVs on some paths arrive), the strategies'
  score, and :class:`Scores`, that score remembered per team of one map;
- :func:`map_cache`: the kept work of the last :data:`MAP_CACHE_MAPS` maps (planners with
  their labels, scores, disjoint and conditioned paths), :func:`clear_map_cache` to forget it;
- :func:`planner_of` and :func:`tables_of`: a map's planner toward a target and its per-cell
  tables, built once.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.exact import MAX_EXACT_STATES, entry_survival, exact_outcome, team_outcome
from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_choice

from ..api import METHODS, plan_path
from ..path import Path
from .queries import TargetPlanner
from .search import join_paths

__all__ = [
    "p_at_least",
    "Scores",
    "MAP_CACHE_MAPS",
    "map_cache",
    "clear_map_cache",
    "scores_of",
    "tables_of",
    "planner_of",
]


def p_at_least(risk: RiskMap, paths: Sequence[Path], k: int) -> float:
    """Exact P(at least ``k`` of the UAVs on ``paths`` arrive) (the strategies' score)."""
    return float(min(1.0, exact_outcome(risk, paths)[k:].sum()))


#: Maps whose work (planners with their labels, team scores, disjoint and conditioned paths)
#: is kept between calls, most recent first: users evaluate strategies by calling
#: :func:`team_paths`, :func:`penalty_sweep` and :func:`optimize_paths` many times on one map.
MAP_CACHE_MAPS = 2

_MAP_CACHE: OrderedDict[int, tuple[RiskMap, dict[Any, Any]]] = OrderedDict()


def map_cache(risk: RiskMap) -> dict[Any, Any]:
    """The kept work of ``risk`` (by identity: a RiskMap is immutable), the last
    ``MAP_CACHE_MAPS`` maps only. Every entry is a deterministic function of the map and its
    key, so a result from the cache is the one a fresh computation would give."""
    entry = _MAP_CACHE.get(id(risk))
    if entry is None or entry[0] is not risk:
        entry = (risk, {})
        _MAP_CACHE[id(risk)] = entry
        while len(_MAP_CACHE) > MAP_CACHE_MAPS:
            _MAP_CACHE.popitem(last=False)
    _MAP_CACHE.move_to_end(id(risk))
    return entry[1]


def clear_map_cache() -> None:
    """Forget the work kept between calls (see :data:`MAP_CACHE_MAPS`)."""
    _MAP_CACHE.clear()


def scores_of(risk: RiskMap, k: int) -> Scores:
    cache = map_cache(risk)
    score = cache.get(("scores", k))
    if score is None:
        score = cache[("scores", k)] = Scores(risk, k)
    return score


class Scores:
    """:func:`p_at_least` of one map and k, remembered per (ordered) team of paths.

    Teams are lists of ``Path`` or of cell arrays. Scored by the compiled exact DP on the
    map's per-cell tables (:func:`uavthreat_env.exact.team_outcome`, the floats of
    :func:`p_at_least`), or by :func:`p_at_least` itself for a path that enters a cell
    twice (and for too many joint states, which it refuses by name). A sweep and the local
    search meet the same teams many times; a team in the same order gets the same float.
    """

    def __init__(self, risk: RiskMap, k: int) -> None:
        self.risk, self.k = risk, k
        self.tables = tables_of(risk)
        self._memo: dict[tuple[bytes, ...], float] = {}

    def __call__(self, paths: Sequence[Path] | Sequence[NDArray[np.int64]]) -> float:
        cells = [np.asarray(getattr(p, "cells", p), dtype=np.int64) for p in paths]
        key = tuple(c.tobytes() for c in cells)
        score = self._memo.get(key)
        if score is None:
            score = self._memo[key] = self._score(cells)
        return score

    def _score(self, cells: list[NDArray[np.int64]]) -> float:
        flat, bounds = join_paths(cells)
        out = np.empty(len(cells) + 1)
        st = team_outcome(flat, bounds, *self.tables, MAX_EXACT_STATES, out)
        if st != 0:
            return p_at_least(self.risk, cells, self.k)
        return float(min(1.0, out[self.k :].sum()))  # as p_at_least sums it


def tables_of(risk: RiskMap) -> tuple:
    cache = map_cache(risk)
    tables = cache.get("tables")
    if tables is None:
        tables = cache["tables"] = entry_survival(risk)
    return tables


def planner_of(risk: RiskMap, o: int, t: int, c: float, method: str):
    """``plan(penalty=None) -> Path`` from ``o`` to ``t``: plan_path's answer, weights built once."""
    check_choice("method", method, METHODS)
    if method == "bellman-ford":
        cache = map_cache(risk)
        target_planner = cache.get(("planner", t, c))
        if target_planner is None:
            target_planner = cache[("planner", t, c)] = TargetPlanner(risk, t, c)
        return target_planner, lambda penalty=None: target_planner.plan(o, penalty)
    return None, lambda penalty=None: plan_path(risk, o, t, c, method, penalty=penalty)
