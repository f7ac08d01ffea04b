"""Batched PPO against the reference planner, over training seeds (the learning recipe).

For each task, trains :class:`baselines.training.batched_ppo.BatchedPPO` with the defaults of
:class:`~baselines.training.ppo_config.PPOConfig` (the recipe: ``PPO_SIM`` rewards, B = 1024,
T = 16, 4 epochs, minibatch 4096) on ``--seeds`` and evaluates each trained policy through
:func:`baselines.agent_evaluation.evaluate_agent` (the PettingZoo env; the fixed map, or held-out
random maps disjoint from the training seeds), deterministic (most probable action) and sampled,
against the reference on the same episodes. Prints one markdown table: mean over seeds with its
95 % t-interval, the worst seed, and the ratio to the reference.

Tasks: ``tiny``; ``random8`` (``random-areas`` 8x8, training maps 0:100000, held-out maps
1000000:1001000); ``team`` (``--algos ippo mappo``: ``random8`` or ``tiny`` with ``--n-uavs 3``,
``at_least_k`` with k = ``--k``).

    python benchmarks/bench_ppo_learning.py --tasks tiny random8 --seeds 0:5
    python benchmarks/bench_ppo_learning.py --tasks random8 --algos ippo mappo --n-uavs 3 --k 2
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import reference_policy
from baselines.training.ppo_config import PPOConfig
from baselines.training.ppo_run import train_ppo

#: two-sided 97.5 % t quantiles by degrees of freedom (95 % intervals over seeds)
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}

TASKS = {
    "tiny": dict(scenario="tiny"),
    "random8": dict(
        scenario="random-areas",
        scenario_kwargs={"rows": 8, "cols": 8},
        train_seeds=(0, 100_000),
        eval_seeds=(1_000_000, 1_001_000),
    ),
}


def mean_ci(values) -> tuple[float, float, float]:
    """Mean and 95 % t-interval over seeds."""
    a = np.asarray(values, dtype=float)
    m = float(a.mean())
    if len(a) < 2:
        return m, float("nan"), float("nan")
    h = T975.get(len(a) - 1, 1.96) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return m, m - h, m + h


def run_task(task: str, algo: str, seeds, args) -> dict:
    team = {"n_uavs": args.n_uavs}
    if args.n_uavs > 1:
        team.update(reward="at_least_k", k=args.k)
    rows = []
    ref = None
    for seed in seeds:
        cfg = PPOConfig(algo=algo, **TASKS[task], **team, timesteps=args.timesteps, seed=seed)
        t = time.perf_counter()
        res = train_ppo(cfg, evaluate=False)
        seconds = time.perf_counter() - t
        k = cfg.sim.k if cfg.sim.reward == "at_least_k" else 1
        row = {"seed": seed, "agent_steps": res.agent_steps, "seconds": round(seconds, 1)}
        for det in (True, False):
            pol = res.trainer.policy(deterministic=det, seed=seed)
            rep = evaluate_agent(pol, cfg, args.episodes, seed=0)
            row["det" if det else "sampled"] = rep.p_at_least(k)
        if ref is None:
            rep = evaluate_agent(reference_policy(), cfg, args.episodes, 0, observation="grid")
            ref = rep.p_at_least(k)
        rows.append(row)
        print(json.dumps({"task": task, "algo": algo, **row}), flush=True)
    return {"task": task, "algo": algo, "rows": rows, "reference": ref}


def table(results) -> str:
    out = [
        "| task | algo | actions | mean success [95 % CI] | worst seed | reference | "
        "mean / ref | worst / ref |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        for kind in ("det", "sampled"):
            v = [row[kind] for row in r["rows"]]
            m, lo, hi = mean_ci(v)
            ref = r["reference"]
            out.append(
                f"| {r['task']} | {r['algo']} | {'deterministic' if kind == 'det' else 'sampled'} "
                f"| {m:.3f} [{lo:.3f}, {hi:.3f}] | {min(v):.3f} | {ref:.3f} | {m / ref:.3f} | "
                f"{min(v) / ref:.3f} |"
            )
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=["tiny", "random8"], choices=sorted(TASKS))
    p.add_argument("--algos", nargs="+", default=["ppo"], choices=["ppo", "ippo", "mappo"])
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--timesteps", type=int, default=1_000_000)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--n-uavs", type=int, default=1)
    p.add_argument("--k", type=int, default=1)
    a = p.parse_args()
    lo, hi = (int(x) for x in a.seeds.split(":"))
    results = [run_task(t, algo, range(lo, hi), a) for t in a.tasks for algo in a.algos]
    print(
        f"\n{a.timesteps} agent-steps per seed, seeds {a.seeds}, {a.episodes} evaluation "
        f"episodes, n_uavs={a.n_uavs}" + (f", at_least_k k={a.k}" if a.n_uavs > 1 else "")
    )
    print(table(results))


if __name__ == "__main__":
    main()
