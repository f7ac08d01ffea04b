"""``uavthreat evaluate``: a trained model against the reference and the random policy.

``uavthreat evaluate --model DIR/model.zip [--scenario NAME] [--episodes N] [--json]`` reloads
the model and the ``config.json`` that ``uavthreat train`` wrote next to it, rebuilds the
mission (the training scenario, or its held-out maps for a random-maps run, or ``--scenario``)
and plays three policies through :func:`uavthreat_env.evaluation.evaluate_policy` with the same
episode seeds: the model, the Bellman-Ford reference (on the ``grid`` observation it needs; the
dynamics are the same) and uniformly random legal moves. ``--eval-seeds LO:HI`` flies held-out
random maps of the training scenario (one episode per map, or the episodes spread over them);
ranges overlapping the run's ``train_seeds`` are refused.

With ``--json`` it prints ONE JSON object ``{"model": {...}, "reference": {...}, "random":
{...}}``; each entry has ``p_at_least_1``, ``p_all``, ``mean_steps`` and ``episodes`` (plus the
95 % Wilson intervals ``p_at_least_1_ci`` and ``p_all_ci``).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from uavthreat.cli.args import add_command, add_set_argument, positive_int, seed_range
from uavthreat.experiments.model_eval import evaluate_model, report_summary
from uavthreat.experiments.scenario_params import build_scenario

__all__ = ["add_parser", "run"]


def add_parser(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "evaluate",
        "evaluate a trained model against the reference and the random policy",
        "Reload DIR/model.zip (and DIR/config.json) and print the success of the model, of the "
        "Bellman-Ford reference and of the random policy on the same episodes.",
    )
    p.add_argument("--model", required=True, help="DIR/model.zip written by 'uavthreat train'")
    p.add_argument(
        "--scenario",
        default=None,
        help="registered scenario (default: the training mission, or its held-out maps)",
    )
    add_set_argument(p, "parameter of --scenario, repeatable")
    # options alike in shape to train's (--local-size, --reward), other options: kept apart
    p.add_argument("--episodes", type=positive_int, default=100)
    p.add_argument(
        "--eval-seeds",
        type=seed_range,
        default=None,
        metavar="LO:HI",
        help="evaluate on these random maps of the training scenario (held out: a range "
        "overlapping the run's train_seeds is refused)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    p.add_argument(
        "--stochastic",
        action="store_true",
        help="sample the model's actions (default: its most probable action)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative: give a seed >= 0.")
    if args.scenario_params and args.scenario is None:
        raise ValueError("--set needs --scenario: parameters apply to a named scenario.")
    scenario = build_scenario(args.scenario, dict(args.scenario_params)) if args.scenario else None
    reports = evaluate_model(
        args.model,
        args.episodes,
        args.seed,
        scenario,
        deterministic=not args.stochastic,
        eval_seeds=args.eval_seeds,
    )
    summary = {name: report_summary(rep) for name, rep in reports.items()}
    if args.json:
        print(json.dumps(summary, allow_nan=False))
        return 0
    print(f"{'policy':<10} {'P(>=1)':>8} {'95% interval':>17} {'P(all)':>8} {'mean steps':>11}")
    for name, s in summary.items():
        lo, hi = s["p_at_least_1_ci"]
        print(
            f"{name:<10} {s['p_at_least_1']:>8.3f}  [{lo:.3f}, {hi:.3f}] {s['p_all']:>8.3f} "
            f"{s['mean_steps']:>11.1f}"
        )
    print(f"({summary['model']['episodes']} episodes each, {summary['model']['n_uavs']} UAV(s))")
    return 0
