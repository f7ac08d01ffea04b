"""The closed-loop mission: adaptive vs open-loop reference, and imitation agents over seeds.

On ``closed-loop`` (:mod:`uavthreat_env.scenarios.closed_loop_mission`: 3 UAVs taking off 4 steps
apart, a loss fused into the belief by Eq. 1) this prints

* ``references``: the adaptive :class:`~baselines.reference.ReferencePolicy` (replans on every
  loss) and the open-loop one (the same plan, ``loss_evidence=False``), for the ``same`` and
  ``sequential-penalty`` team strategies, with the open-loop plan's exact outcome;
* ``train``: ``uavthreat train --scenario closed-loop --n-uavs 3 --policy planner-vin --seed S
  --out OUT/seedS`` (DAgger of the planner, planner-vin network, grid observation; planner-vin
  does not read the identity, so every UAV learns its own minimum-risk move on the belief) for each
  seed, one after another (nice, one torch thread);
* ``agents``: every trained model with deterministic and sampled actions, and the mean over
  seeds with a 95% t interval and the worst seed;
* ``paired``: the references on the agents' episodes (same count and seed, so the same threat
  fields: a paired comparison), and the first seed's agent with ``loss_evidence=False`` (what
  it does without the evidence).

Expected arrivals (of 3) with 95% intervals, P(>= 1 arrives) with Wilson intervals. Commands::

    python benchmarks/bench_closed_loop.py references --episodes 2000
    python benchmarks/bench_closed_loop.py train --seeds 0 1 2 3 4 --out /tmp/closedloop
    python benchmarks/bench_closed_loop.py agents --out /tmp/closedloop --seeds 0 1 2 3 4
    python benchmarks/bench_closed_loop.py paired --out /tmp/closedloop --seeds 0 --episodes 250

(``all`` runs the first three.) Results are also written to ``OUT/results.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavthreat.experiments.closed_loop_study import (  # noqa: E402
    MISSION,
    agent_reports,
    mean_arrivals,
    open_loop_exact,
    reference_reports,
    seed_summary,
)
from uavthreat_env.evaluation import MissionReport  # noqa: E402


def _row(name: str, rep: MissionReport) -> tuple[str, dict]:
    m, lo, hi = mean_arrivals(rep)
    p1 = rep.p_at_least(1)
    entry = {"mean_arrivals": m, "mean_ci": [lo, hi], "p_at_least_1": p1}
    if rep.episodes:
        plo, phi = rep.interval(1)
        entry["p_at_least_1_ci"] = [plo, phi]
        text = f"| {name} | {m:.3f} [{lo:.3f}, {hi:.3f}] | {p1:.3f} [{plo:.3f}, {phi:.3f}] | {rep.episodes} |"
    else:
        text = f"| {name} | {m:.3f} (exact) | {p1:.3f} (exact) | exact |"
    return text, entry


def references(episodes: int, seed: int) -> dict:
    print("| reference | expected arrivals (of 3) [95%] | P(>= 1 arrives) [95%] | episodes |")
    print("|---|---|---|---|")
    out = {}
    for strategy in ("same", "sequential-penalty"):
        t0 = time.perf_counter()
        reps = reference_reports(MISSION, episodes, seed, strategy=strategy)
        for name in ("adaptive", "open-loop"):
            text, entry = _row(f"{strategy}, {name}", reps[name])
            print(text)
            out[f"{strategy}/{name}"] = entry
        text, entry = _row(f"{strategy}, open-loop plan", open_loop_exact(MISSION, strategy))
        print(text)
        out[f"{strategy}/exact-open-loop"] = entry
        print(f"<!-- {strategy}: {time.perf_counter() - t0:.0f} s -->", flush=True)
    return out


def train(seeds: list[int], out: Path, extra: list[str]) -> None:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    for s in seeds:
        cmd = ["nice", "-n", "5", sys.executable, "-m", "uavthreat.cli.parser", "train"]
        cmd += ["--scenario", MISSION, "--n-uavs", "3", "--policy", "planner-vin", "--seed", str(s)]
        cmd += ["--out", str(out / f"seed{s}"), "--no-progress", *extra]
        t0 = time.perf_counter()
        print("$", " ".join(cmd[3:]), flush=True)
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
        print(f"seed {s}: {time.perf_counter() - t0:.0f} s", flush=True)


def agents(seeds: list[int], out: Path, episodes: int, seed: int) -> dict:
    import torch

    torch.set_num_threads(1)
    print("| agent | actions | expected arrivals (of 3) [95%] | P(>= 1 arrives) [95%] |")
    print("|---|---|---|---|")
    results: dict = {"per_seed": {}, "summary": {}}
    means: dict[str, list[float]] = {"deterministic": [], "sampled": []}
    p1s: dict[str, list[float]] = {"deterministic": [], "sampled": []}
    for s in seeds:
        reps = agent_reports(str(out / f"seed{s}"), episodes, seed)
        for mode, rep in reps.items():
            text, entry = _row(f"seed {s}", rep)
            cells = text.split(" | ")
            print(" | ".join([cells[0], mode, *cells[1:3]]) + " |", flush=True)
            results["per_seed"][f"{s}/{mode}"] = entry
            means[mode].append(entry["mean_arrivals"])
            p1s[mode].append(entry["p_at_least_1"])
    print()
    print(
        "| agent (seeds) | actions | expected arrivals: mean [95% t] | worst seed | P(>= 1): mean [95% t] | worst seed |"
    )
    print("|---|---|---|---|---|---|")
    for mode in ("deterministic", "sampled"):
        a, b = seed_summary(means[mode]), seed_summary(p1s[mode])
        results["summary"][mode] = {"mean_arrivals": a, "p_at_least_1": b}
        print(
            f"| DAgger planner-vin ({len(seeds)}) | {mode} | {a['mean']:.3f} [{a['low']:.3f}, "
            f"{a['high']:.3f}] | {a['worst']:.3f} | {b['mean']:.3f} [{b['low']:.3f}, "
            f"{b['high']:.3f}] | {b['worst']:.3f} |"
        )
    return results


def paired(seeds: list[int], out: Path, episodes: int, seed: int) -> dict:
    import torch

    from uavthreat_env.scenarios import closed_loop

    torch.set_num_threads(1)
    print("| policy | expected arrivals (of 3) [95%] | P(>= 1 arrives) [95%] | episodes |")
    print("|---|---|---|---|")
    results = {}
    reps = reference_reports(MISSION, episodes, seed, strategy="same")
    for name, rep in reps.items():
        text, results[f"same/{name}"] = _row(f"reference (same), {name}", rep)
        print(text, flush=True)
    no_evidence = closed_loop(loss_evidence=False)
    for mode, rep in agent_reports(
        str(out / f"seed{seeds[0]}"), episodes, seed, no_evidence
    ).items():
        text, results[f"agent-no-evidence/{mode}"] = _row(
            f"agent seed {seeds[0]}, {mode}, loss_evidence=False", rep
        )
        print(text, flush=True)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("references", "train", "agents", "paired", "all"))
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="training seeds")
    ap.add_argument("--out", type=Path, default=Path("/tmp/closedloop"))
    ap.add_argument("--train-args", nargs=argparse.REMAINDER, default=[])
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "results.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    if args.part in ("references", "all"):
        results["references"] = references(args.episodes, args.seed)
    if args.part in ("train", "all"):
        train(args.seeds, args.out, args.train_args)
    if args.part in ("agents", "all"):
        results["agents"] = agents(args.seeds, args.out, args.episodes, args.seed)
    if args.part == "paired":
        results["paired"] = paired(args.seeds, args.out, args.episodes, args.seed)
    path.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
