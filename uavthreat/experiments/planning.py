"""Planning a team on a scenario and refining its paths (paper §5-§7, §6.2).

:func:`plan_scenario` plans the minimum-risk path (Eq. 6/7 weights, Bellman-Ford or Dijkstra)
or, for ``M > 1`` UAVs, the §7 sequential penalties, and refines each path by arcs of radius
``r_min`` (§6.2); :func:`plan_record` and :func:`summary_rows` describe the result. Used by
``uavthreat plan`` (:mod:`uavthreat.cli.plan`) and the demo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planners import plan_path, plan_team
from planners.path import Path
from planners.refine import RefinedPath, max_r_min, refine_path
from uavthreat_env.scenario import Scenario
from uavthreat_env.validation import check_int

__all__ = ["PlanResult", "plan_scenario", "plan_record", "summary_rows", "plan_title"]


@dataclass(frozen=True)
class PlanResult:
    """Paths of a team on a scenario, their refined curves and the planning settings."""

    scenario: Scenario
    paths: list[Path]
    refined: list[RefinedPath]
    c: float
    penalty: float | None
    method: str
    r_min: float  # [m]


def plan_scenario(
    scenario: Scenario,
    c: float = 0.0,
    n_uavs: int | None = None,
    penalty: float = 1.0,
    method: str = "bellman-ford",
    r_min: float | None = None,
) -> PlanResult:
    """Plan ``n_uavs`` (default ``scenario.n_uavs``) UAVs and refine every path.

    One UAV: :func:`planners.plan_path`; several: :func:`planners.plan_team` with ``penalty``
    (§7). ``r_min`` [m] defaults to :func:`planners.refine.max_r_min`, the largest radius
    with which every turn the grid allows can be smoothed inside its cell; a larger one is
    allowed and the vertices it cannot smooth are flagged (``feasible`` false).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(
            f"scenario={scenario!r} is not a Scenario: give make_scenario(name) or a loaded one."
        )
    n = scenario.n_uavs if n_uavs is None else n_uavs
    n = check_int("n_uavs", n, lo=1, hint="give the team size, an int >= 1")
    if n == 1:
        paths = [plan_path(scenario.risk, scenario.origin, scenario.target, c=c, method=method)]
        used_penalty = None
    else:
        paths = plan_team(
            scenario.risk, scenario.origin, scenario.target, n, penalty, c=c, method=method
        )
        used_penalty = float(penalty)
    radius = max_r_min(scenario.grid) if r_min is None else r_min
    refined = [refine_path(scenario.grid, p, radius, on_violation="flag") for p in paths]
    return PlanResult(scenario, paths, refined, float(c), used_penalty, method, float(radius))


def plan_record(result: PlanResult) -> dict:
    """The JSON-ready description of a plan written to ``plan.json``."""
    s = result.scenario
    grid = s.grid
    uavs = []
    for k, (p, r) in enumerate(zip(result.paths, result.refined, strict=True)):
        uavs.append(
            {
                "uav": k + 1,
                "cells": [list(grid.row_col(int(c))) for c in p.cells],
                "cell_ids": [int(c) for c in p.cells],
                "cost": float(p.cost),
                "survival": float(p.survival),
                "length": float(p.length),
                "refined_length": float(r.length),
                "feasible": bool(r.feasible),
                "violations": [
                    {
                        "vertex": v.vertex,
                        "cell": v.cell,
                        "turn_deg": math.degrees(v.turn),
                        "max_r_min": v.max_r_min,
                    }
                    for v in r.violations
                ],
            }
        )
    return {
        "scenario": s.name,
        "grid": grid.spec(),
        "origin": list(s.origin),
        "target": list(s.target),
        "risk_model": s.risk.model,
        "c": result.c,
        "method": result.method,
        "n_uavs": len(result.paths),
        "penalty": result.penalty,
        "r_min": result.r_min,
        "uavs": uavs,
    }


def summary_rows(case: str, result: PlanResult) -> list[dict]:
    """One summary row per UAV: case, UAV, cells, cost, survival, length [m]."""
    return [
        {
            "case": case,
            "UAV": k + 1,
            "cells": len(p.cells),
            "cost": float(p.cost),
            "survival": float(p.survival),
            "length": float(p.length),
        }
        for k, p in enumerate(result.paths)
    ]


def plan_title(result: PlanResult) -> str:
    """The figure title of a plan: scenario, c, team and penalty, r_min, method."""
    s = result.scenario
    team = (
        f", {len(result.paths)} UAVs, penalty={result.penalty:g}"
        if result.penalty is not None
        else ""
    )
    return f"{s.name}: c={result.c:g}{team}, r_min={result.r_min:.3g} m ({result.method})"
