"""``uavthreat benchmark-rl``: random, reference and trained agents side by side.

``uavthreat benchmark-rl --model DIR [--model DIR ...] --out OUT`` evaluates, on the §8 scenario
(``paper``, with each model's team size) and on held-out random maps (``random-areas`` with map
seeds ``--eval-seeds``, disjoint from every model's training seeds), the random policy, the
Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, Eq. 6 / §7) and every
trained model with a matching team size, all through
:func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds.

Each model is evaluated twice: with its most probable action (deterministic, as SB3 evaluates)
and sampling its action distribution (``(sampled)``; reproducible, from a seeded generator).
Reported per (mission, policy): P(at least one arrives) and P(all arrive) with 95 % Wilson
intervals, the mean steps flown per UAV with a 95 % t interval over ``--batches`` batch means
(independent batches of episodes, or of maps), and P(>= 1) as a fraction of the reference's.
Writes ``OUT/benchmark_rl.md`` (the markdown table), ``OUT/benchmark_rl.json`` and
``OUT/benchmark_rl.png`` (P(>= 1) per mission and policy, with the intervals).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from uavthreat_env.atomic import write_text_atomic

from ..benchmark_rl import DEFAULT_EVAL_SEEDS, benchmark
from ..cli_common import markdown_table, positive_int, prepare_out_dir, seed_range, write_json
from ..figures import plot_benchmark_rl

__all__ = ["add_parser", "run"]


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "benchmark-rl",
        help="random, reference and trained agents on the §8 map and held-out random maps",
        description=(
            "Evaluate the random policy, the Bellman-Ford reference and trained models (from "
            "'uavthreat train') on the §8 scenario and on held-out random maps; write a "
            "markdown table, a JSON file and a figure to --out."
        ),
    )
    p.add_argument(
        "--model",
        dest="models",
        action="append",
        default=[],
        metavar="DIR",
        help="a training run (DIR or DIR/model.zip), repeatable",
    )
    p.add_argument(
        "--name",
        dest="names",
        action="append",
        default=[],
        help="label of each --model in the table (same order)",
    )
    p.add_argument("--episodes", type=positive_int, default=200)
    p.add_argument(
        "--batches",
        type=positive_int,
        default=10,
        help="independent batches for the interval of the mean steps",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-seeds", type=seed_range, default=DEFAULT_EVAL_SEEDS, metavar="LO:HI")
    p.add_argument(
        "--no-sampled",
        action="store_true",
        help="only the deterministic evaluation of the models (no sampled rows)",
    )
    p.add_argument("--out", required=True)


def run(args: argparse.Namespace) -> int:
    if not args.models:
        raise ValueError("no --model given: pass at least one training run (DIR/model.zip).")
    if args.names and len(args.names) != len(args.models):
        raise ValueError(
            f"{len(args.names)} --name for {len(args.models)} --model: give one name per model or none."
        )
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative: give a seed >= 0.")
    out = prepare_out_dir(args.out)
    rows = benchmark(
        args.models,
        args.episodes,
        args.batches,
        args.seed,
        args.eval_seeds,
        args.names or None,
        sampled=not args.no_sampled,
    )
    table = markdown_table(rows)
    write_text_atomic(out / "benchmark_rl.md", table + "\n")
    write_json(
        out / "benchmark_rl.json",
        [
            {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows
        ],
    )
    plot_benchmark_rl(rows, out / "benchmark_rl.png")
    print(table)
    return 0
