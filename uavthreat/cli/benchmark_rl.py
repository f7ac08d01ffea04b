"""``uavthreat benchmark-rl``: the RL benchmark protocol, and the one-table comparison of models.

The protocol (:mod:`uavthreat.rlbench`)::

    uavthreat benchmark-rl --suite v1 --agents random,greedy,reference,ppo,dagger \
        --seeds 5 --out DIR [--address ADDR]

trains every (agent, task, seed) of the frozen suite and flies it on the suite's test maps,
after checking their checksums; a run whose result file ``DIR/runs/AGENT/TASK/seed_S.json`` is
there is skipped (an interrupted benchmark resumes). With ``--address`` the runs are Ray
tasks on that cluster. ``--policy module:callable --name X`` (repeatable) evaluates the object
that the callable returns (anything with ``predict(observation)``) on the same test maps, with
no training, and adds it to the leaderboard; each of its runs is made in a child process, so a
policy that raises (``SystemExit`` included), dies or runs longer than ``--run-timeout``
seconds (default one hour) gives a failed run: reported (``FAILED ...`` lines and
``DIR/failures.json``), left out of the scores, run again by the next command, and the exit
code is 1. A module that cannot be imported is refused before any run. ``--seeds`` is at most
1000. A run file whose content no longer matches its sha256 (edited, damaged) is named and run
again. ``--tasks A,B`` limits the run to some tasks;
``--print-checksums`` prints the test-map checksums the generators make now (for a new suite
version) and exits. Writes ``DIR/results.json``, ``DIR/statistics.json``,
``DIR/leaderboard.md``, ``DIR/aggregates.png``, ``DIR/profiles.png``,
``DIR/learning_curves.png`` and ``DIR/animations/TASK.gif`` (``docs/leaderboard.md``).

Without ``--suite``, the earlier comparison of trained models::

    uavthreat benchmark-rl --model DIR [--model DIR ...] --out OUT

evaluates, on the §8 scenario (``paper``, with each model's team size) and on held-out random
maps (``random-areas`` with map seeds ``--eval-seeds``, disjoint from every model's training
seeds), the random policy, the Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`,
Eq. 6 / §7) and every trained model with a matching team size, all through
:func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds. Each model is
evaluated twice: with its most probable action (deterministic, as SB3 evaluates) and sampling
its action distribution (``(sampled)``; reproducible, from a seeded generator). Reported per
(mission, policy): P(at least one arrives) and P(all arrive) with 95 % Wilson intervals, the
mean steps flown per UAV with a 95 % t interval over ``--batches`` batch means (independent
batches of episodes, or of maps), and P(>= 1) as a fraction of the reference's. Writes
``OUT/benchmark_rl.md`` (the markdown table), ``OUT/benchmark_rl.json`` and
``OUT/benchmark_rl.png`` (P(>= 1) per mission and policy, with the intervals).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from uavthreat.cli.args import positive_float, positive_int, seed_range
from uavthreat.experiments.tables import markdown_table
from uavthreat.rlbench.figures import plot_benchmark_rl
from uavthreat.rlbench.models import DEFAULT_EVAL_SEEDS, benchmark
from uavthreat.rlbench.policy_worker import DEFAULT_RUN_TIMEOUT
from uavthreat.rlbench.protocol import FAILURES, MAX_SEEDS
from uavthreat.rlbench.recipes import AGENTS
from uavthreat_env.atomic import prepare_out_dir, write_json, write_text_atomic

__all__ = ["add_arguments", "run"]

#: Flags of the one-table comparison only (``--model`` mode), with their defaults.
_MODEL_FLAGS = {
    "episodes": ("--episodes", 200),
    "batches": ("--batches", 10),
    "seed": ("--seed", 0),
    "eval_seeds": ("--eval-seeds", DEFAULT_EVAL_SEEDS),
}


def _name_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not text.strip() or any(not n for n in names):
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of names")
    return names


HELP = "the RL benchmark protocol (--suite), or trained models on the §8 and held-out maps"
DESCRIPTION = (
    "With --suite: train every (agent, task, seed) of a frozen suite, fly it on the "
    "suite's test maps and write results.json, a leaderboard, figures and animations to "
    "--out (resumable). Without: evaluate the random policy, the Bellman-Ford reference "
    "and trained models (--model, from 'uavthreat train') on the §8 scenario and on "
    "held-out random maps; write a markdown table, a JSON file and a figure to --out."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("the benchmark protocol")
    g.add_argument(
        "--suite",
        help="a frozen suite: smoke, v1 or v2 (v2: the agents of its pinned configs, uavthreat/rlbench/configs/v2.json)",
    )
    g.add_argument(
        "--agents",
        type=_name_list,
        metavar="A,B,...",
        help=f"named agents: {', '.join(AGENTS)}; with --suite v2, the agents of its pinned "
        "configs (mappo among them: uavthreat/rlbench/configs/v2.json)",
    )
    g.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        help=f"runs per (agent, task) [5, at most {MAX_SEEDS}]",
    )
    g.add_argument("--address", help="a Ray cluster (auto, HOST:PORT, or local: one started here)")
    g.add_argument(
        "--policy",
        dest="policies",
        action="append",
        default=[],
        metavar="MODULE:CALLABLE",
        help="your agent: the callable returns an object with predict(observation); with "
        "--name, repeatable",
    )
    g.add_argument(
        "--run-timeout",
        type=positive_float,
        default=None,
        metavar="SECONDS",
        help="seconds one run of a --policy may take; a longer run fails (its process is "
        f"ended) [{DEFAULT_RUN_TIMEOUT:g}]",
    )
    g.add_argument("--tasks", type=_name_list, metavar="A,B,...", help="only these tasks")
    g.add_argument(
        "--print-checksums",
        action="store_true",
        help="print the test-map checksums of --suite as generated now, then exit",
    )
    g.add_argument("--no-figures", action="store_true", help="no figures and animations")
    m = p.add_argument_group("the comparison of trained models (without --suite)")
    m.add_argument(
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
        help="label of each --model in the table, or of each --policy (same order)",
    )
    m.add_argument("--episodes", type=positive_int, default=None, help="[200]")
    m.add_argument(
        "--batches",
        type=positive_int,
        default=None,
        help="independent batches for the interval of the mean steps [10]",
    )
    m.add_argument("--seed", type=int, default=None, help="[0]")
    m.add_argument("--eval-seeds", type=seed_range, default=None, metavar="LO:HI")
    m.add_argument(
        "--no-sampled",
        action="store_true",
        help="only the deterministic evaluation of the models (no sampled rows)",
    )
    p.add_argument("--out", help="output directory")


def _run_suite(args: argparse.Namespace) -> int:
    from uavthreat.rlbench import get_suite, run_benchmark, suite_checksums

    for dest, (flag, _) in _MODEL_FLAGS.items():
        if getattr(args, dest) is not None:
            raise ValueError(f"{flag} applies to the comparison of --model runs, not to --suite.")
    if args.models:
        raise ValueError("--model applies without --suite: give --agents or --policy instead.")
    if args.no_sampled:
        raise ValueError("--no-sampled applies to the comparison of --model runs, not to --suite.")
    suite = _get_suite(args.suite, get_suite)
    if args.print_checksums:
        for task, checksum in suite_checksums(suite).items():
            print(f"{task} {checksum}")
        return 0
    if args.out is None:
        raise ValueError("--out is required: give the directory of the benchmark's outputs.")
    if not args.agents and not args.policies:
        raise ValueError("--suite needs --agents A,B,... or --policy MODULE:CALLABLE --name X.")
    if len(args.names) != len(args.policies):
        raise ValueError(
            f"{len(args.names)} --name for {len(args.policies)} --policy: give one --name per "
            "--policy."
        )
    result = run_benchmark(
        suite,
        list(args.agents or []),
        5 if args.seeds is None else args.seeds,
        args.out,
        address=args.address,
        policies=list(zip(args.names, args.policies, strict=True)),
        tasks=args.tasks,
        progress=print,
        figures=not args.no_figures,
        run_timeout=DEFAULT_RUN_TIMEOUT if args.run_timeout is None else args.run_timeout,
    )
    print(f"leaderboard: {args.out}/leaderboard.md")
    if result.failed:  # as a sweep's failed cells: reported, kept out of the scores, retried
        for f in result.failed:
            print(
                f"FAILED {f['agent']} on {f['task']}, seed {f['seed']}: {f['error']}",
                file=sys.stderr,
            )
        print(
            f"uavthreat: {len(result.failed)} run(s) of --policy failed (see {args.out}/"
            f"{FAILURES}); run the same command again to retry them.",
            file=sys.stderr,
        )
        return 1
    return 0


def _get_suite(name: str, get_suite: Any) -> Any:
    try:
        return get_suite(name)
    except ValueError:
        from uavthreat.rlbench import SUITES

        raise ValueError(f"--suite {name!r} is unknown: use one of {sorted(SUITES)}.") from None


def run(args: argparse.Namespace) -> int:
    if args.suite is not None:
        return _run_suite(args)
    for flag, value in (
        ("--agents", args.agents),
        ("--address", args.address),
        ("--tasks", args.tasks),
        ("--seeds", args.seeds),
    ):
        if value is not None:
            raise ValueError(f"{flag} applies to the benchmark protocol: give --suite NAME.")
    if args.policies:
        raise ValueError("--policy applies to the benchmark protocol: give --suite NAME.")
    if args.run_timeout is not None:
        raise ValueError(
            "--run-timeout applies to the --policy runs of --suite: give --suite NAME."
        )
    if args.print_checksums:
        raise ValueError("--print-checksums needs --suite NAME.")
    if not args.models:
        raise ValueError(
            "no --model given: pass at least one training run (DIR/model.zip), or --suite NAME "
            "for the benchmark protocol."
        )
    if args.out is None:
        raise ValueError("--out is required: give the directory of the outputs.")
    if args.names and len(args.names) != len(args.models):
        raise ValueError(
            f"{len(args.names)} --name for {len(args.models)} --model: give one name per model or none."
        )
    for dest, (_, default) in _MODEL_FLAGS.items():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative: give a seed >= 0.")
    names = ["benchmark_rl.md", "benchmark_rl.json", "benchmark_rl.png"]
    out = prepare_out_dir(args.out, names)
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
    if not args.no_figures:
        plot_benchmark_rl(rows, out / "benchmark_rl.png")
    print(table)
    return 0
