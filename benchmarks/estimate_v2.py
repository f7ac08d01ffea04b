"""Estimate the wall-clock of a whole v2 leaderboard from short measured runs.

    python benchmarks/estimate_v2.py [--seeds 5] [--cores 2] [--train-steps 200000]

For every (agent, task) of suite v2 that the pinned configs fly, one run of
:func:`uavthreat.rlbench.pinned_runs.run_pinned` at a reduced training budget and on the first
10 test maps (the task's episodes per map; ``tiny``: 490 episodes of its one map), then scales
the measured times: training by full budget / measured budget (the trainers' time is linear in
agent-steps beyond their start), evaluation by 9,800 / the episodes flown. The reference runs
once per task (the normaliser). Prints a markdown table per (task, agent) and the total, on
``--cores`` cores (one run per core, as ``benchmark-rl`` on Ray, one torch thread each).
"""

from __future__ import annotations

import argparse
import dataclasses

from uavthreat.rlbench.pinned import suite_configs
from uavthreat.rlbench.pinned_runs import run_budget, run_pinned
from uavthreat.rlbench.suites import get_suite

AGENTS = ("random", "greedy", "reference", "ppo", "mappo", "dagger-vin")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--cores", type=int, default=2)
    p.add_argument("--train-steps", type=int, default=200_000, help="PPO/MAPPO steps measured")
    p.add_argument("--imitation-steps", type=int, default=20_000, help="DAgger steps measured")
    p.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    args = p.parse_args()
    suite = get_suite("v2")
    pinned = suite_configs(suite)
    chosen = [t for t in suite.tasks if args.tasks is None or t.name in args.tasks.split(",")]
    # warm-up: the kernels' first compilation is no part of a run's time
    warm = dataclasses.replace(suite.task("tiny"), budget=20_000, episodes_per_map=20)
    run_pinned(suite, warm, "ppo", 0)
    print(
        "| task | tier | agent | budget | measured train [s] @ steps | train [s] | "
        "eval [s] (9,800 episodes) | run [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    total = 0.0
    for task in chosen:
        n_maps = len(task.test_map_seeds())
        if n_maps > 1:
            small = dataclasses.replace(
                task, test_seeds=(task.test_seeds[0], task.test_seeds[0] + 10)
            )
        else:
            small = dataclasses.replace(task, episodes_per_map=490)
        for agent in AGENTS:
            cfg = pinned.agent(agent, task)
            if not cfg.applies_to(task):
                continue
            full = run_budget(suite, task, agent)
            steps = {"batched-ppo": args.train_steps, "imitation": args.imitation_steps}.get(
                cfg.kind, 0
            )
            steps = min(steps, full)
            rec = run_pinned(suite, dataclasses.replace(small, budget=max(steps, 1)), agent, 0)
            train = rec["train_seconds"] * (full / steps if steps else 0.0)
            evaluate = rec["eval_seconds"] * task.test_episodes / max(rec["episodes"], 1)
            runs = 1 if agent == "reference" else args.seeds
            total += runs * (train + evaluate)
            print(
                f"| {task.name} | {task.tier} | {agent} | {full:,} | {rec['train_seconds']:.1f} @ "
                f"{steps:,} | {train:.0f} | {evaluate:.1f} | {train + evaluate:.0f} |",
                flush=True,
            )
    print(
        f"\nTotal {total:,.0f} CPU-s for {args.seeds} seeds: {total / args.cores / 3600:.2f} h "
        f"on {args.cores} cores",
        flush=True,
    )


if __name__ == "__main__":
    main()
