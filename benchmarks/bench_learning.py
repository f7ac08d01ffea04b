"""Does the default ``uavthreat train`` recipe learn, over training seeds? (held-out maps)

``python benchmarks/bench_learning.py random-areas --seeds 0:5 --timesteps 300000`` trains the
default random-map recipe (``uavthreat train --scenario random-areas --n-uavs 1 --timesteps N
--seed S``: DAgger + planner-vin, see :mod:`baselines.commands.train`) for each seed and
evaluates it on the run's held-out maps (``eval_seeds``, disjoint from ``train_seeds``, one
episode per map), with the most probable action (deterministic) and with sampled actions,
against the Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, c = 0) on the
same maps and episode seeds. ``tiny`` does the same for ``uavthreat train --scenario tiny
--timesteps N`` (one map). Seeds run one after another with one torch thread. Writes
``OUT/<scenario>.json`` (after every seed) and ``OUT/<scenario>.md`` (per seed, mean with a 95 %
t interval over seeds, worst seed).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import SB3Policy, reference_policy
from baselines.cli import build_parser
from baselines.commands.train import config_from_args
from baselines.training import train

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def mean_ci(xs: list[float]) -> tuple[float, float, float]:
    """Mean and 95 % Student-t interval over seeds."""
    a = np.asarray(xs, float)
    m = float(a.mean())
    if len(a) < 2:
        return m, float("nan"), float("nan")
    h = T975.get(len(a) - 1, 1.96) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return m, m - h, m + h


def run_seed(scenario: str, seed: int, timesteps: int, episodes: int, out: Path) -> dict:
    argv = ["train", "--scenario", scenario, "--n-uavs", "1", "--timesteps", str(timesteps)]
    argv += ["--seed", str(seed), "--out", str(out / f"{scenario}-{seed}"), "--no-progress"]
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    t = time.perf_counter()
    res = train(config, args.out)
    train_s = time.perf_counter() - t
    flown = int(res.log[-1]["timesteps"]) if res.log else timesteps
    row = {"seed": seed, "transitions": flown, "train_seconds": round(train_s, 1)}
    row["algo"], row["policy"], row["observation"] = (
        config.algo,
        config.policy,
        config.sim.observation,
    )
    row["train_seeds"], row["eval_seeds"] = config.train_seeds, config.eval_seeds
    ref = evaluate_agent(reference_policy(), config, episodes, seed=0, observation="grid")
    row["reference"] = ref.p_at_least(1)
    for name, det in (("deterministic", True), ("sampled", False)):
        rep = evaluate_agent(SB3Policy(res.model, deterministic=det, seed=0), config, episodes, 0)
        row[name] = rep.p_at_least(1)
        row[name + "_ratio"] = rep.p_at_least(1) / max(ref.p_at_least(1), 1e-12)
    return row


def table(scenario: str, rows: list[dict], cmd: str) -> str:
    lines = [
        f"### {scenario}: `{cmd}`",
        "",
        "| seed | transitions | train s | P(arrive) det | ratio det | P(arrive) sampled "
        "| ratio sampled | reference |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {r['transitions']} | {r['train_seconds']} | {r['deterministic']:.3f} "
            f"| {r['deterministic_ratio']:.3f} | {r['sampled']:.3f} | {r['sampled_ratio']:.3f} "
            f"| {r['reference']:.3f} |"
        )
    for label, agg in (("mean [95% t CI]", mean_ci), ("worst seed", None)):
        cells = []
        for key in ("deterministic", "deterministic_ratio", "sampled", "sampled_ratio"):
            xs = [r[key] for r in rows]
            if agg is None:
                cells.append(f"{min(xs):.3f}")
            else:
                m, lo, hi = agg(xs)
                cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
        lines.append(f"| {label} | | | " + " | ".join(cells) + " | |")
    return "\n".join(lines) + "\n"


def main() -> None:
    import torch

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=("random-areas", "tiny"))
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--timesteps", type=int, default=None)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--out", default="/tmp/learn")
    a = p.parse_args()
    lo, hi = (int(x) for x in a.seeds.split(":"))
    steps = a.timesteps or (300_000 if a.scenario == "random-areas" else 20_000)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = f"uavthreat train --scenario {a.scenario} --n-uavs 1 --timesteps {steps} --seed S"
    rows = []
    for seed in range(lo, hi):
        rows.append(run_seed(a.scenario, seed, steps, a.episodes, out))
        print(json.dumps(rows[-1]), flush=True)
        (out / f"{a.scenario}.json").write_text(
            json.dumps({"command": cmd, "rows": rows}, indent=1)
        )
        (out / f"{a.scenario}.md").write_text(table(a.scenario, rows, cmd))
    print(table(a.scenario, rows, cmd))


if __name__ == "__main__":
    main()
