"""``uavthreat evaluate``: a trained model against the reference and the random policy.

``uavthreat evaluate --model DIR/model.zip [--scenario NAME] [--episodes N] [--json]`` reloads
the model and the ``config.json`` that ``uavthreat train`` wrote next to it, rebuilds the
mission (the training scenario, or its held-out maps for a random-maps run, or ``--scenario``)
and plays three policies through :func:`uavthreat_env.evaluation.evaluate_policy` with the same
episode seeds: the model, the Bellman-Ford reference (on the ``grid`` observation it needs; the
dynamics are the same) and uniformly random legal moves. ``--eval-seeds LO:HI`` flies held-out
random maps of the training scenario (one episode per map, or the episodes spread over them);
ranges overlapping the run's ``train_seeds`` are refused; with it, ``--set KEY=VALUE`` overrides
the generator's parameters of those maps (``--eval-seeds 3000000:3000100 --set rows=120 --set
cols=120``: maps 4x the training side). ``--map-set NAME`` flies a named held-out set of maps
unlike the training maps instead (:data:`uavthreat.experiments.generalisation.MAP_SETS`: sizes,
textures, densities, area counts, walls, hex; one episode per map). ``--sim KEY=VALUE`` overrides
a field of the run's evaluation SimConfig (``--sim threat_speed=0.1``), validated as the Python
API validates it; the kinematics and the observation stay the model's. A map-wide network
(``planner-vin``, ``team-planner-vin``, ``vin``) flies maps of another size rebuilt for them,
its weights kept; ``--vin-rounds`` sets its value-iteration rounds K there (default: the
network's default for the map, 2 (rows + cols); ``train``: the trained K; ``fixed-point``:
rows x cols, the fixed point).

With ``--json`` it prints ONE JSON object ``{"model": {...}, "reference": {...}, "random":
{...}}``; each entry has ``p_at_least_1``, ``p_all``, ``mean_steps`` and ``episodes`` (plus the
95 % Wilson intervals ``p_at_least_1_ci`` and ``p_all_ci``).
"""

from __future__ import annotations

import argparse
import json

from uavthreat.cli.args import (
    add_seeds_argument,
    add_set_argument,
    add_sim_argument,
    positive_int,
    sim_options,
)
from uavthreat.experiments.generalisation import MAP_SETS
from uavthreat.experiments.model_eval import evaluate_model, report_summary
from uavthreat.experiments.scenario_params import build_scenario

__all__ = ["add_arguments", "run"]

HELP = "evaluate a trained model against the reference and the random policy"
DESCRIPTION = (
    "Reload DIR/model.zip (and DIR/config.json) and print the success of the model, of the "
    "Bellman-Ford reference and of the random policy on the same episodes."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="DIR/model.zip written by 'uavthreat train'")
    p.add_argument(
        "--scenario",
        default=None,
        help="registered scenario (default: the training mission, or its held-out maps)",
    )
    add_set_argument(
        p,
        "parameter of --scenario, or with --eval-seeds of the training scenario's generator "
        "(e.g. --set rows=120 --set cols=120), repeatable",
    )
    p.add_argument("--episodes", type=positive_int, default=100)
    add_seeds_argument(
        p,
        "--eval-seeds",
        "evaluate on these random maps of the training scenario (held out: a range "
        "overlapping the run's train_seeds is refused)",
    )
    p.add_argument(
        "--map-set",
        choices=sorted(MAP_SETS),
        default=None,
        help="a named held-out set of maps unlike the training maps (one episode per map)",
    )
    p.add_argument(
        "--vin-rounds",
        type=vin_rounds,
        default=None,
        metavar="train|fixed-point|K",
        help="value-iteration rounds of a map-wide network on maps of another size (default: "
        "2 (rows + cols) of the map)",
    )
    add_sim_argument(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    p.add_argument(
        "--stochastic",
        action="store_true",
        help="sample the model's actions (default: its most probable action)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def vin_rounds(text: str) -> int | str:
    """argparse type of ``--vin-rounds``: ``train``, ``fixed-point`` or an int K >= 1."""
    if text in ("train", "fixed-point"):
        return text
    try:
        int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not train, fixed-point or a whole number K >= 1"
        ) from None
    return positive_int(text)  # its own words for K < 1 and K beyond 2**31 - 1


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative: give a seed >= 0.")
    if args.scenario_params and args.scenario is None and args.eval_seeds is None:
        raise ValueError(
            "--set needs --scenario (parameters of that scenario) or --eval-seeds (parameters "
            "of the training scenario's generator for those held-out maps)."
        )
    scenario = build_scenario(args.scenario, dict(args.scenario_params)) if args.scenario else None
    reports = evaluate_model(
        args.model,
        args.episodes,
        args.seed,
        scenario,
        deterministic=not args.stochastic,
        eval_seeds=args.eval_seeds,
        scenario_params=None if scenario is not None else dict(args.scenario_params),
        sim_options=sim_options(args, {}),
        map_set=args.map_set,
        rounds=args.vin_rounds,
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
