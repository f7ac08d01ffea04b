"""``uavthreat plan``: plan one or several UAVs on a scenario, refine, write a figure and JSON.

Paper §5-§7: the minimum-risk path (Eq. 6/7 weights, Bellman-Ford or Dijkstra), for ``M > 1``
UAVs the §7 sequential penalties, each path refined by arcs of radius ``r_min`` (§6.2).
Outputs in ``--out``: ``plan.png`` (the map with the paths, Figures 6.5/6.6/6.9 style) and
``plan.json``.
"""

from __future__ import annotations

import argparse

from planners import METHODS
from uavthreat.cli.args import (
    add_out_argument,
    add_team_arguments,
    penalty_value,
    positive_float,
    scenario_from_args,
)
from uavthreat.experiments.figures import plot_plan
from uavthreat.experiments.planning import plan_record, plan_scenario, plan_title, summary_rows
from uavthreat.experiments.tables import markdown_table
from uavthreat_env.atomic import prepare_out_dir, write_json
from uavthreat_env.scenarios import save_scenario

__all__ = ["add_arguments", "run"]

HELP = "plan minimum-risk paths on a scenario; write plan.png and plan.json"


# argparse calls, one per option (and the args helpers imported for them): alike in shape to
# other commands' (compare, sweep) by nature.
def add_arguments(p: argparse.ArgumentParser) -> None:
    add_team_arguments(p, None, 0.0)
    p.add_argument(
        "--penalty",
        type=penalty_value,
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
    add_out_argument(p)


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
