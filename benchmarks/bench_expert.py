"""Throughput of the batched expert labels (:class:`baselines.imitation.expert.PlannerExpert`).

    .venv/bin/python benchmarks/bench_expert.py [--seconds 1.0]

Rows: labels/s (one label = the expert's move of one active UAV) on ``random-areas`` 30x30
with B episodes x m UAVs, after the map's table is cached (the steady state of training),
with and without the set of optimal moves; and the cost of one table (one Bellman-Ford per
map) on 30x30 and 100x100 maps. Random legal moves keep the UAVs spread over the map.
The machine is shared and noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.imitation.expert import PlannerExpert, expert_table
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import BatchSim


def bench_labels(B: int, m: int, optimal: bool, seconds: float) -> float:
    """Labels per second on one shared map (B episodes x m UAVs)."""
    sim = BatchSim(make_scenario("random-areas", seed=0), B, m, auto_reset=True, seed=0)
    expert = PlannerExpert()
    rng = np.random.default_rng(0)
    for _ in range(10):  # spread the UAVs
        sim.step(rng.integers(0, sim.n_actions, size=(B, m)))
    expert.labels(sim, return_optimal=optimal)  # table cached
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        expert.labels(sim, return_optimal=optimal)
        n += int(sim.active.sum())
    return n / (time.perf_counter() - t0)


def bench_table(rows: int, repeats: int = 5) -> float:
    """Milliseconds of one expert table (a Bellman-Ford per map)."""
    ts = []
    for s in range(repeats):
        sc = make_scenario("random-areas", rows=rows, cols=rows, seed=s)
        t0 = time.perf_counter()
        expert_table(sc.grid, sc.risk.p_kill, sc.target_cell)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    args = ap.parse_args()
    expert_table(*(lambda s: (s.grid, s.risk.p_kill, s.target_cell))(make_scenario("tiny")))
    print("| workload | labels/s |")
    print("|---|---|")
    for B, m in ((64, 1), (1024, 1), (1024, 3), (8192, 1)):
        for opt in (False, True):
            rate = bench_labels(B, m, opt, args.seconds)
            what = "actions + optimal set" if opt else "actions"
            print(f"| B = {B} x m = {m}, {what} | {rate / 1e6:.2f} M |")
    print()
    print("| expert table (one Bellman-Ford) | ms |")
    print("|---|---|")
    for rows in (30, 100):
        print(f"| random-areas {rows}x{rows} | {bench_table(rows):.2f} |")


if __name__ == "__main__":
    main()
