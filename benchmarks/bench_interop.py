"""Throughput of the TorchRL paths to the simulator; prints a markdown table.

    .venv/bin/python benchmarks/bench_interop.py [--seconds 3] [--envs 1024]

Rows (3 UAVs each, ``observation="local"``, uniformly random directions, episodes reset as
they end):
* native ``UAVThreatTorchRLEnv`` at B = ``--envs`` on ``"tiny"`` (5 x 7) and on a 30 x 30
  ``"random-areas"`` map, with and without the ``"state"`` entry, and without the state also
  without the named reward terms (``reward_terms=False``), stepped with
  ``step_and_maybe_reset`` (what TorchRL's collectors call): partial resets included;
* TorchRL's stock ``PettingZooWrapper(parallel_env(..., finished_agents="pad"),
  use_mask=True)`` on ``"tiny"``, one episode, ``rollout``.

Agent-steps/s counts every agent of every episode per step (the native env's batch entries).
"wall" is elapsed time; "CPU" is this process's CPU time, which is what a loaded shared machine
does not distort (other processes take the cores in between). torch runs on one thread: with
the cores shared, more threads spin and slow it down.
"""

from __future__ import annotations

import argparse
import time

import torch

from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

M = 3


def bench_native(
    scenario: str, kwargs: dict, B: int, with_state: bool, terms: bool, seconds: float
):
    env = UAVThreatTorchRLEnv(
        scenario,
        B,
        n_uavs=M,
        observation="local",
        scenario_kwargs=kwargs,
        with_state=with_state,
        reward_terms=terms,
        seed=0,
    )
    td = env.reset()
    gen = torch.Generator().manual_seed(0)
    actions = torch.randint(0, env.n_actions, (64, B, M), generator=gen)
    for k in range(5):  # warm up (numba kernels compiled, caches filled)
        td["uav", "action"] = actions[k]
        _, td = env.step_and_maybe_reset(td)
    steps, w0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - w0 < seconds:
        td["uav", "action"] = actions[steps % 64]
        _, td = env.step_and_maybe_reset(td)
        steps += 1
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return steps * B * M / wall, steps * B * M / cpu


def bench_wrapper(seconds: float):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    pz = parallel_env(
        scenario="tiny",
        n_uavs=M,
        observation="local",
        finished_agents="pad",
    )
    env = PettingZooWrapper(pz, use_mask=True, categorical_actions=True, seed=0)
    env.rollout(5, break_when_any_done=False)
    n, w0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - w0 < seconds:
        env.rollout(100, break_when_any_done=False)
        n += 100
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return n * M / wall, n * M / cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--envs", type=int, default=1024)
    args = ap.parse_args()
    torch.set_num_threads(1)
    B = args.envs
    rows = []
    for name, scenario, kwargs in (
        ("tiny 5x7", "tiny", {}),
        ("random-areas 30x30", "random-areas", {"seed": 0}),
    ):
        for with_state, terms in ((True, True), (False, True), (False, False)):
            wall, cpu = bench_native(scenario, kwargs, B, with_state, terms, args.seconds)
            rows.append(
                (
                    f"native UAVThreatTorchRLEnv, B={B}",
                    name,
                    "yes" if with_state else "no",
                    "yes" if terms else "no",
                    wall,
                    cpu,
                )
            )
    wall, cpu = bench_wrapper(args.seconds)
    rows.append(("PettingZooWrapper(parallel_env), B=1", "tiny 5x7", "no", "yes", wall, cpu))
    print("| env | map | state | reward terms | agent-steps/s (wall) | agent-steps/s (CPU) |")
    print("|---|---|---|---|---:|---:|")
    for env, name, st, terms, wall, cpu in rows:
        print(f"| {env} | {name} | {st} | {terms} | {wall:,.0f} | {cpu:,.0f} |")


if __name__ == "__main__":
    main()
