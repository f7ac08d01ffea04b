"""RL baselines benchmark: trains the agents, then runs ``uavthreat benchmark-rl``.

Runs, with ``--timesteps`` steps each (default 300,000, the benchmark budget):

1. PPO, one UAV on the §8 map (``paper``), individual reward;
2. MaskablePPO, three UAVs on the §8 map with the ``at_least_k`` (k = 1) team reward (PPO's
   team policies reached the target in training but their deterministic versions cycled);
3. PPO, one UAV on random maps (``random-areas``, a fresh map per episode from seeds
   0:100000), evaluated on held-out maps 1000000:1000050.

and prints: the training speed of each run [env steps/s, wall time of ``learn`` without the
evaluations], the raw speed of the SB3 adapter under random actions side by side, the
benchmark table (P(>= 1), P(all), mean steps with 95 % intervals) and the targets of the RL baselines
(>= 95 % / 90 % / 80 % of the reference, >= 3,000 steps/s) with what was reached.

    .venv/bin/python benchmarks/bench_rl.py --out runs/bench_rl [--timesteps 300000] [--episodes 200]

With ``--suite``, the benchmark protocol instead (``uavthreat benchmark-rl --suite``,
:mod:`uavthreat.rlbench`), timed, and its leaderboard put into ``docs/leaderboard.md``
between the markers ``<!-- MARKER:begin -->`` and ``<!-- MARKER:end -->`` (``--marker``,
default ``leaderboard``); ``--address`` sends the runs to a Ray cluster (``local``: one started
on this machine, one run per core)::

    nice -n 5 .venv/bin/python benchmarks/bench_rl.py --suite v1 \
        --agents random,greedy,reference,ppo,dagger --seeds 5 --out /tmp/rlbench/v1 \
        --leaderboard docs/leaderboard.md
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from baselines.training.train_config import TrainConfig
from baselines.training.trainer import train
from baselines.training.vec_env import UAVVecEnv
from uavthreat.experiments.tables import markdown_table
from uavthreat.rlbench.models import DEFAULT_EVAL_SEEDS, benchmark, figure

#: The reward of these runs, in full: +1 on arrival and a small step cost, no shaping. Given
#: alone, the step cost would be merged into the training defaults (progress shaping 0.5 and
#: exposure 1.0, baselines.training.train_config.TRAIN_SIM), under which PPO loiters on the §8
#: map until the time limit (success 0.000 at 300,000 steps).
WEIGHTS = {"arrival": 1.0, "step_cost": 0.002, "progress": 0.0, "exposure": 0.0}

RUNS = {
    "ppo-paper-1uav": dict(scenario="paper", n_uavs=1, reward="individual", reward_weights=WEIGHTS),
    "maskable-ppo-paper-3uav-atleast1": dict(
        algo="maskable-ppo",
        scenario="paper",
        n_uavs=3,
        reward="at_least_k",
        k=1,
        reward_weights=WEIGHTS,
        eval_deterministic=False,
    ),
    "ppo-random-maps-1uav": dict(
        scenario="random-areas",
        n_uavs=1,
        reward="individual",
        reward_weights=WEIGHTS,
        train_seeds=(0, 100_000),
        eval_seeds=DEFAULT_EVAL_SEEDS,
    ),
}

TARGETS = {  # (mission label prefix, run, required fraction of the reference's P(>= 1))
    "ppo-paper-1uav": ("paper", 0.95),
    "maskable-ppo-paper-3uav-atleast1": ("paper", 0.90),
    "ppo-random-maps-1uav": ("held-out", 0.80),
}


def adapter_speed(scenario: str, n_episodes: int = 16, steps: int = 2000, **kw) -> float:
    """Agent-steps/s of the adapter alone under random actions."""
    env = UAVVecEnv(scenario, n_episodes=n_episodes, seed=0, **kw)
    env.reset()
    acts = np.random.default_rng(0).integers(0, env.action_space.n, size=(steps, env.num_envs))
    t = time.perf_counter()
    for a in acts:
        env.step(a)
    return steps * env.num_envs / (time.perf_counter() - t)


def markers(name: str) -> tuple[str, str]:
    """The begin and end markers of the block ``name`` in the leaderboard file."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def protocol(args: argparse.Namespace) -> int:
    """The benchmark protocol of ``--suite``, timed; its leaderboard into ``--leaderboard``."""
    import platform

    import torch

    from uavthreat.rlbench import get_suite, run_benchmark

    torch.set_num_threads(1)
    agents = [a for a in args.agents.split(",") if a]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    result = run_benchmark(
        args.suite,
        agents,
        args.seeds,
        args.out,
        progress=lambda s: print(s, flush=True),
        address=args.address,
    )
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    suite = get_suite(args.suite)
    budgets = sorted({t.budget for t in suite.tasks})
    note = (
        f"Made by `uavthreat benchmark-rl --suite {args.suite} --agents {','.join(agents)} "
        f"--seeds {args.seeds}"
        + (f" --address {args.address}" if args.address else "")
        + f"` (through `benchmarks/bench_rl.py`): {result.ran} runs in "
        f"{wall / 60:.1f} min wall ({result.skipped} runs reused from an interrupted start), "
        f"training budget {', '.join(f'{b:,}' for b in budgets)} UAV-steps per run, one torch "
        f"thread per run, on a {os.cpu_count()}-core machine (load average {load0:.1f} at the "
        f"start, {load1:.1f} at the end; {platform.python_version()}, torch {torch.__version__})."
    )
    board = (Path(args.out) / "leaderboard.md").read_text()
    board = board.replace("\n## ", "\n### ").replace("# Leaderboard", "## Leaderboard", 1)
    begin, end = markers(args.marker)
    block = f"{begin}\n{note}\n\n{board}{end}"
    print(note)
    if args.leaderboard:
        path = Path(args.leaderboard)
        text = path.read_text() if path.is_file() else f"{begin}\n{end}\n"
        if begin not in text or end not in text:
            raise SystemExit(f"{path} has no {begin} ... {end} markers")
        head, rest = text.split(begin, 1)
        tail = rest.split(end, 1)[1]
        path.write_text(head + block + tail)
        print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", help="run the benchmark protocol on this suite (module doc)")
    ap.add_argument("--agents", default="random,greedy,reference,ppo,dagger")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--leaderboard", help="the markdown file to put the leaderboard into")
    ap.add_argument("--marker", default="leaderboard", help="its block: <!-- MARKER:begin -->")
    ap.add_argument("--address", help="a Ray cluster for the runs (local: start one here)")
    ap.add_argument("--out", default="runs/bench_rl")
    ap.add_argument("--timesteps", type=int, default=300_000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--runs", nargs="*", default=list(RUNS), choices=list(RUNS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--reuse", action="store_true", help="skip the training of runs whose model.zip exists"
    )
    args = ap.parse_args(argv)
    if args.suite:
        return protocol(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    print("adapter alone (random actions), agent-steps/s:")
    print(f"  paper, 16 episodes x 1 UAV:        {adapter_speed('paper'):>10.0f}")
    print(f"  paper, 16 episodes x 3 UAVs:       {adapter_speed('paper', n_uavs=3):>10.0f}")
    print(
        "  random maps, 16 episodes x 1 UAV:  "
        f"{adapter_speed('random-areas', map_seeds=(0, 100_000)):>10.0f}"
    )

    speeds = {}
    for name in args.runs:
        if args.reuse and (out / name / "model.zip").is_file():
            print(f"{name}: reusing {out / name / 'model.zip'}")
            continue
        cfg = TrainConfig(
            timesteps=args.timesteps,
            seed=args.seed,
            eval_every=max(args.timesteps // 3, 1),
            eval_episodes=100,
            **RUNS[name],
        )
        t = time.perf_counter()
        res = train(cfg, out / name, progress=sys.stderr.isatty())
        speeds[name] = res.steps_per_second
        last = res.log[-1]
        print(
            f"{name}: {args.timesteps} steps in {time.perf_counter() - t:.0f} s wall "
            f"({res.steps_per_second:.0f} env steps/s in learn), last evaluation P(>= {last['k']}) "
            f"{last['agent_p_at_least_k']:.3f} vs reference {last['reference_p_at_least_k']:.3f}",
            flush=True,
        )

    rows = benchmark(
        [str(out / n) for n in args.runs],
        episodes=args.episodes,
        batches=10,
        seed=args.seed,
        names=list(args.runs),
    )
    table = markdown_table(rows)
    (out / "benchmark_rl.md").write_text(table + "\n")
    figure(rows, out / "benchmark_rl.png")
    print()
    print(table)
    print()
    print("targets of the RL baselines:")
    for name in args.runs:
        prefix, need = TARGETS[name]
        for pol in (name, f"{name} (sampled)"):
            got = [r for r in rows if r["policy"] == pol and r["mission"].startswith(prefix)]
            if got:
                frac = got[0]["vs reference"]
                ok = "met" if frac >= need else "MISSED"
                print(f"  {pol}: {frac:.3f} of the reference's P(>=1) (target >= {need}) {ok}")
    for name, s in speeds.items():
        ok = "met" if s >= 3000 else "MISSED"
        print(f"  {name}: {s:.0f} env steps/s (target >= 3000) {ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
