"""``uavthreat plan``: plan one or several UAVs on a scenario, refine, write a figure and JSON.

Paper §5-§7: the minimum-risk path (Eq. 6/7 weights, Bellman-Ford or Dijkstra), for ``M > 1``
UAVs the §7 sequential penalties, each path refined by arcs of radius ``r_min`` (§6.2).
Outputs in ``--out``: ``plan.png`` (the map with the paths, Figures 6.5/6.6/6.9 style) and
``plan.json`` (its ``scenario_arg`` and ``scenario_params`` are the ``--scenario`` and the
``--set``/``--seed`` parameters that rebuild the map; its ``scenario_file`` names the
``scenario.npz`` that ``--save-scenario`` wrote beside it, else null).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path as FilePath

from planners import METHODS
from uavthreat.cli.args import (
    add_out_argument,
    add_team_arguments,
    penalty_value,
    positive_float,
    scenario_from_args,
    scenario_params_of,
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
    names = ["plan.png", "plan.json"] + (["scenario.npz"] if args.save_scenario else [])
    out = prepare_out_dir(args.out, names)
    plot_plan(
        scenario, result.paths, result.refined, title=plan_title(result), out=out / "plan.png"
    )
    saved = out / "scenario.npz"
    if args.save_scenario:
        save_scenario(scenario, saved)
    # plan.json names the scenario file of this plan, if any: another run's may lie beside it
    # and the --scenario and parameters that rebuild its map (a --seed of random-areas, ...)
    record = {
        **plan_record(result),
        "scenario_arg": args.scenario,
        "scenario_params": scenario_params_of(args),
        "scenario_file": saved.name if args.save_scenario else None,
    }
    write_json(out / "plan.json", record)
    print(markdown_table(summary_rows(scenario.name, result)))
    if not args.save_scenario and saved.exists() and not _given(args.scenario, saved):
        print(
            f"note: {saved} was not written by this run and need not be this plan's scenario "
            "(plan.json's scenario_file is null): pass --save-scenario to replace it."
        )
    infeasible = [k + 1 for k, r in enumerate(result.refined) if not r.feasible]
    if infeasible:
        print(
            f"note: r_min={result.r_min:g} m cannot smooth every turn of UAV(s) {infeasible}; see plan.json 'violations'."
        )
    print(f"wrote {out / 'plan.png'} and {out / 'plan.json'}")
    return 0


def _given(scenario: str, path: FilePath) -> bool:
    """Whether the scenario argument is the file ``path`` itself."""
    try:
        return os.path.samefile(scenario, path)
    except OSError:  # a scenario name, not a file
        return False
