"""Training speed: agent-steps/s of each trainer and policy, end to end, in one run.

Every candidate trains PPO on the same task (``random-areas`` 30x30, a fresh map per episode or
map group from seeds 0:100000, one UAV unless stated) for a few rollouts after a warm-up one;
the time covers rollouts and updates (``learn``), not building the trainer. Candidates:

* ``sb3 default``: stable-baselines3 PPO on :class:`~baselines.training.vec_env.UAVVecEnv` at
  today's ``uavthreat train --engine sb3 --algo ppo`` defaults (16 episodes, n_steps 32,
  minibatch 256, 10 epochs, MLP 64-64);
* ``sb3 large batch``: the same at B = 1024, n_steps 16, minibatch 4096, 4 epochs (the batched
  trainer's defaults);
* ``batched``: :class:`~baselines.training.batched_ppo.BatchedPPO` at its defaults (B = 1024,
  T = 16, minibatch 4096, 4 epochs), with the plain-torch loss (``native``) and with TorchRL's
  ``ClipPPOLoss`` and GAE (``torchrl``); the local-window MLP and the map-wide CNN on the
  ``grid`` observation (at the default 4 epochs and at ``CNN_PRESET``, 2 epochs), the
  planner-structured network (``policy="planner-vin"``) on the ``grid`` observation; IPPO and
  MAPPO with 3 UAVs on 8x8 random maps (the team task of ``bench_ppo_learning.py``).

Prints a markdown table with agent-steps/s of wall-clock time and per CPU-second of the process
(one torch thread, so what one core does when other jobs take the machine's other core and
more: wall-clock rates here moved 3x with the load while CPU-second rates held), the ratios to
``sb3 default``, and where the time goes (rollout and update shares).

    python benchmarks/bench_training.py            # about 3 minutes
    python benchmarks/bench_training.py --quick    # fewer steps
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time

import torch

from baselines.training.batched_ppo import BatchedPPO
from baselines.training.ppo_config import CNN_PRESET, PPOConfig

TASK = dict(scenario="random-areas", train_seeds=(0, 100_000), eval_seeds=(1_000_000, 1_000_200))
#: The team rows: 3 UAVs on 8x8 random maps (the MAPPO vs IPPO task of bench_ppo_learning.py).
TEAM8 = dict(scenario_kwargs={"rows": 8, "cols": 8}, n_uavs=3, reward="at_least_k", k=2)


def bench_sb3(n_episodes: int, hp: dict, steps: int) -> dict:
    from baselines.training.train_config import TrainConfig
    from baselines.training.trainer import make_model, make_vec_env

    cfg = TrainConfig(algo="ppo", **TASK, n_episodes=n_episodes, hyperparameters=hp)
    model = make_model(cfg, make_vec_env(cfg))
    warm = n_episodes * hp["n_steps"]
    model.learn(warm)
    t, c = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    dt, dc = time.perf_counter() - t, time.process_time() - c
    n = model.num_timesteps - warm
    return {"agent_steps_per_s": n / dt, "per_cpu_s": n / dc, "rollout": None}


def bench_batched(steps: int, **kwargs) -> dict:
    cfg = PPOConfig(**{**TASK, **kwargs}, torch_threads=1)
    tr = BatchedPPO(cfg)
    tr.learn(1)  # warm-up rollout and update (compiled kernels, allocations)
    start = tr.agent_steps
    roll = upd = 0.0

    def tally(t: BatchedPPO) -> None:
        nonlocal roll, upd
        roll += t.stats["rollout_seconds"]
        upd += t.stats["update_seconds"]

    t0, c0 = time.perf_counter(), time.process_time()
    tr.learn(start + steps, tally)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    n = tr.agent_steps - start
    return {"agent_steps_per_s": n / dt, "per_cpu_s": n / dc, "rollout": roll / (roll + upd)}


def pufferlib_status() -> str:
    """PufferLib 3.0.0 is an sdist whose build downloads Raylib from outside PyPI: it does not
    install on a machine that reaches only the package registries (tried with pip)."""
    if importlib.util.find_spec("pufferlib") is None:
        return "not installable here (3.0.0's build downloads Raylib)"
    return "installed (not wired to this env)"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    a = p.parse_args()
    torch.set_num_threads(1)
    q = 1 if a.quick else 3
    sb3_default = dict(n_steps=32, batch_size=256, n_epochs=10)
    sb3_large = dict(n_steps=16, batch_size=4096, n_epochs=4)
    runs = [
        ("sb3 default (B=16, n_steps 32, mb 256, 10 epochs)", "MLP local",
         lambda: bench_sb3(16, sb3_default, 6_000 * q)),
        ("sb3 large batch (B=1024, n_steps 16, mb 4096, 4 epochs)", "MLP local",
         lambda: bench_sb3(1024, sb3_large, 16_384 * q)),
        ("batched, native loss/GAE", "MLP local", lambda: bench_batched(16_384 * 2 * q)),
        ("batched, TorchRL ClipPPOLoss/GAE", "MLP local",
         lambda: bench_batched(16_384 * 2 * q, loss_impl="torchrl")),
        ("batched, native", "CNN grid 30x30",
         lambda: bench_batched(16_384 * q, observation="grid")),
        ("batched, native, CNN_PRESET (2 epochs)", "CNN grid 30x30",
         lambda: bench_batched(16_384 * q, observation="grid", **CNN_PRESET)),
        ("batched, native", "planner-vin grid 30x30",
         lambda: bench_batched(16_384 * q, observation="grid", policy="planner-vin")),
        ("batched, native, random15-1uav's pin (B=256, mb 1024), 15x15 maps", "planner-vin grid 15x15",
         lambda: bench_batched(16_384 * q, observation="grid", policy="planner-vin",
                               scenario_kwargs={"rows": 15, "cols": 15}, n_episodes=256,
                               batch_size=1024)),
        ("batched IPPO, 3 UAVs, 8x8 maps", "MLP local",
         lambda: bench_batched(16_384 * 2 * q, algo="ippo", **TEAM8)),
        ("batched MAPPO, 3 UAVs, 8x8 maps", "MLP local + state MLP",
         lambda: bench_batched(16_384 * 2 * q, algo="mappo", **TEAM8)),
    ]  # fmt: skip
    rows = []
    for name, policy, fn in runs:
        r = fn()
        rows.append((name, policy, r))
        print(f"{name} [{policy}]: {r['agent_steps_per_s']:,.0f} agent-steps/s", flush=True)
    base = rows[0][2]["agent_steps_per_s"]
    base_cpu = rows[0][2]["per_cpu_s"]
    print(f"\nrandom-areas 30x30, load average {os.getloadavg()[0]:.2f}, torch threads 1")
    print(
        "| trainer | policy | agent-steps/s (wall) | x sb3 default | agent-steps per CPU-s | "
        "x sb3 default | rollout share |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, policy, r in rows:
        share = "" if r["rollout"] is None else f"{r['rollout']:.0%}"
        print(
            f"| {name} | {policy} | {r['agent_steps_per_s']:,.0f} | "
            f"{r['agent_steps_per_s'] / base:.1f} | {r['per_cpu_s']:,.0f} | "
            f"{r['per_cpu_s'] / base_cpu:.1f} | {share} |"
        )
    print(f"| PufferLib | - | {pufferlib_status()} | | | | |")


if __name__ == "__main__":
    main()
