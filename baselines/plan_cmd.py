"""``uavthreat plan``: plan one or several UAVs on a scenario, refine, write a figure and JSON.

Paper §5-§7: the minimum-risk path (Eq. 6/7 weights, Bellman-Ford or Dijkstra), for ``M > 1``
UAVs the §7 sequential penalties, each path refined by arcs of radius ``r_min`` (§6.2).
Outputs in ``--out``: ``plan.png`` (the map with the paths, Figures 6.5/6.6/6.9 style) and
``plan.json``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from planners import METHODS, plan_path, plan_team
from planners.path import Path
from planners.refine import RefinedPath, max_r_min, refine_path
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import save_scenario

from .cli_common import (
    add_scenario_arguments,
    markdown_table,
    non_negative_float,
    positive_float,
    positive_int,
    prepare_out_dir,
    scenario_from_args,
    write_json,
)
from .figures import plot_plan

__all__ = ["PlanResult", "plan_scenario", "plan_record", "summary_rows", "add_parser", "run"]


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
    n = scenario.n_uavs if n_uavs is None else n_uavs
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n_uavs={n!r} must be an int >= 1.")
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
    s = result.scenario
    team = (
        f", {len(result.paths)} UAVs, penalty={result.penalty:g}"
        if result.penalty is not None
        else ""
    )
    return f"{s.name}: c={result.c:g}{team}, r_min={result.r_min:.3g} m ({result.method})"


# ------------------------------------------------------------------------------ CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan minimum-risk paths on a scenario; write plan.png and plan.json",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--c",
        type=non_negative_float,
        default=0.0,
        help="per-move cost of Eq. 7 (default 0: Eq. 6)",
    )
    p.add_argument(
        "--n-uavs", type=positive_int, default=None, help="team size (default: the scenario's)"
    )
    p.add_argument(
        "--penalty",
        type=non_negative_float,
        default=1.0,
        help="§7 penalty on earlier UAVs' cells, link-weight units (default 1)",
    )
    p.add_argument(
        "--r-min",
        type=positive_float,
        default=None,
        help="minimum turn radius [m] for refinement (default: the grid's largest safe one)",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="bellman-ford",
        help="shortest-path algorithm (default bellman-ford)",
    )
    p.add_argument(
        "--save-scenario", action="store_true", help="also write the scenario as scenario.npz"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    result = plan_scenario(scenario, args.c, args.n_uavs, args.penalty, args.method, args.r_min)
    out = prepare_out_dir(args.out)
    plot_plan(
        scenario, result.paths, result.refined, title=plan_title(result), out=out / "plan.png"
    )
    write_json(out / "plan.json", plan_record(result))
    if args.save_scenario:
        save_scenario(scenario, out / "scenario.npz")
    print(markdown_table(summary_rows(scenario.name, result)))
    infeasible = [k + 1 for k, r in enumerate(result.refined) if not r.feasible]
    if infeasible:
        print(
            f"note: r_min={result.r_min:g} m cannot smooth every turn of UAV(s) {infeasible}; see plan.json 'violations'."
        )
    print(f"wrote {out / 'plan.png'} and {out / 'plan.json'}")
    return 0
