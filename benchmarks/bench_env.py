"""Throughput of the environments and the batched simulator; prints a markdown table.

    .venv/bin/python benchmarks/bench_env.py [--seconds 1.5]

Rows:
* ParallelEnv: 3 UAVs on the §8 map (``scenario="paper"``), default ``"grid"`` observation,
  random legal actions (sampled from the action mask), reset when every UAV is done.
* BatchSim at B = 1, 64, 1024, 8192 episodes x 3 UAVs on the §8 map, uniformly random
  directions (masked moves stay), same-step autoreset.
* Open-loop fixed paths (the Monte Carlo workload): 3 UAVs fly a fixed path each, episodes in
  chunks of B = 1024 with ``BatchSim.run`` (episode by episode), lazy threat draws;
  reported as episodes/s.

Agent-steps/s counts one step of one active UAV. Peak memory is the peak of tracemalloc (numpy allocations included) while
building the object and running a few steps, measured apart from the timing.
The machine is shared and noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import BatchSim, paths_to_actions


def _peak_mb(fn) -> float:
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def bench_parallel_env(seconds: float) -> tuple[float, float]:
    env = parallel_env(scenario="paper", n_uavs=3)
    rng = np.random.default_rng(0)

    def run(limit_s: float | None, max_steps: int | None = None) -> int:
        obs, _ = env.reset(seed=0)
        n = 0
        t0 = time.perf_counter()
        while True:
            if not env.agents:
                obs, _ = env.reset()
            actions = {}
            for a in env.agents:
                legal = np.flatnonzero(obs[a]["action_mask"])
                actions[a] = int(legal[int(rng.random() * len(legal))])
            obs, *_ = env.step(actions)
            n += len(actions)
            if max_steps is not None and n >= max_steps:
                return n
            if limit_s is not None and n % 300 < 3 and time.perf_counter() - t0 > limit_s:
                return n

    run(None, 300)  # warm-up (numba caches)
    t0 = time.perf_counter()
    n = run(seconds)
    rate = n / (time.perf_counter() - t0)

    def fresh() -> None:  # the environment's construction is included, as for BatchSim below
        nonlocal env
        env = parallel_env(scenario="paper", n_uavs=3)
        run(None, 3000)

    return rate, _peak_mb(fresh)


def bench_batch(B: int, seconds: float, m: int = 3) -> tuple[float, float]:
    sc = make_scenario("paper")
    sim = BatchSim(sc, B, m, seed=0, auto_reset=True)
    rng = np.random.default_rng(0)
    pool = rng.integers(0, sim.max_degree, size=(16, B, m))
    for k in range(3):
        sim.step(pool[k])
    n = 0
    steps = 0
    t0 = time.perf_counter()
    while True:
        active = int(sim.active.sum())
        sim.step(pool[steps % 16])
        n += active
        steps += 1
        if steps % 8 == 0 and time.perf_counter() - t0 > seconds:
            break
    rate = n / (time.perf_counter() - t0)

    def few() -> None:
        s = BatchSim(sc, B, m, seed=0, auto_reset=True)
        for k in range(8):
            s.step(pool[k])

    return rate, _peak_mb(few)


def _greedy_path(grid, a: int, b: int) -> list[int]:
    """A straight-ish path of adjacent cells from a to b (step towards b in row and column)."""
    path = [a]
    r, c = grid.row_col(a)
    tr, tc = grid.row_col(b)
    while (r, c) != (tr, tc):
        r += int(np.sign(tr - r))
        c += int(np.sign(tc - c))
        path.append(grid.index(r, c))
    return path


def bench_fixed_paths(n_episodes: int, chunk: int = 1024) -> tuple[float, float, float]:
    sc = make_scenario("paper")
    g = sc.grid
    direct = _greedy_path(g, sc.origin_cell, sc.target_cell)
    # three paths: the direct one and two detours through corner-ish waypoints
    w1, w2 = g.index(sc.origin[0], sc.target[1]), g.index(sc.target[0], sc.origin[1])
    up = _greedy_path(g, sc.origin_cell, w1)[:-1] + _greedy_path(g, w1, sc.target_cell)
    side = _greedy_path(g, sc.origin_cell, w2)[:-1] + _greedy_path(g, w2, sc.target_cell)
    paths = [direct, up, side]
    table = paths_to_actions(g, paths)
    sim = BatchSim(sc, chunk, 3, seed=0, max_cycles=len(table))
    sim.run(table)  # warm-up
    done = 0
    t0 = time.perf_counter()
    while done < n_episodes:
        sim.reset()
        sim.run(table)  # episode by episode: the open-loop entry of the simulator
        done += chunk
    dt = time.perf_counter() - t0

    def one_chunk() -> None:
        s = BatchSim(sc, chunk, 3, seed=1, max_cycles=len(table))
        s.run(table)

    return done / dt, max(len(p) for p in paths), _peak_mb(one_chunk)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.5, help="timing budget per row [s]")
    ap.add_argument("--episodes", type=int, default=1_000_000, help="fixed-path episodes")
    args = ap.parse_args()
    rows = []
    rate, mem = bench_parallel_env(args.seconds)
    rows.append(
        (
            "ParallelEnv (3 UAVs, §8 map, grid obs, random legal actions)",
            "1",
            f"{rate:,.0f}",
            f"{mem:.1f}",
        )
    )
    for B in (1, 64, 1024, 8192):
        rate, mem = bench_batch(B, args.seconds)
        rows.append(
            (
                "BatchSim (3 UAVs, §8 map, random directions, autoreset)",
                str(B),
                f"{rate:,.0f}",
                f"{mem:.1f}",
            )
        )
    eps, length, mem = bench_fixed_paths(args.episodes)
    print("| workload | B | agent-steps/s | peak memory [MiB] |")
    print("|---|---:|---:|---:|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    print(
        "| open-loop fixed paths (Monte Carlo workload) | chunk B | episodes/s | peak memory [MiB] |"
    )
    print("|---|---:|---:|---:|")
    print(
        f"| {args.episodes:,} episodes x 3 UAVs, §8 map, paths of <= {length} cells, lazy draws "
        f"| 1024 | {eps:,.0f} ({args.episodes / eps:.2f} s) | {mem:.1f} |"
    )


if __name__ == "__main__":
    main()
