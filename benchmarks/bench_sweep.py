"""Sweep throughput: cells/s and Monte Carlo episodes/s with 1 and 2 local workers.

Runs one grid (random-areas maps x strategies, 3 UAVs, latent model) through
:func:`uavthreat.experiments.sweeps.run_sweep` with each backend and worker count, every run into a fresh
output directory (nothing reused), and prints a markdown table with the speed-up of 2 workers
over 1 measured side by side in this run. Backends: ``local`` (``--local --workers N``: N
processes) and, when Ray is installed, ``ray`` (a new local Ray instance with ``num_cpus=N``;
its start-up is not timed, the workers' start is).

    .venv-ray/bin/python benchmarks/bench_sweep.py            # or: make bench-sweep
    .venv-ray/bin/python benchmarks/bench_sweep.py --maps 8 --episodes 100000

The machine has 2 cores and may be shared: compare the ratios of one run, not absolute times.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from uavthreat.experiments.sweeps import expand_cells, parse_config, run_cell, run_sweep
from uavthreat.experiments.tables import markdown_table


def grid(maps: int, episodes: int, size: int) -> dict:
    return {
        "scenarios": [
            {
                "name": "random-areas",
                "seeds": list(range(maps)),
                "params": {"rows": size, "cols": size},
            }
        ],
        "strategies": ["same", "sequential-penalty", "disjoint"],
        "n_uavs": [3],
        "k": [1],
        "models": ["latent"],
        "episodes": episodes,
        "retries": 0,
    }


def measure(cfg, backend: str, workers: int) -> dict:
    ray = None
    if backend == "ray":
        import ray

        ray.init(num_cpus=workers, include_dashboard=False, logging_level="ERROR")
    try:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            res = run_sweep(cfg, out, backend=backend, workers=workers, figure=False)
            dt = time.perf_counter() - t0
    finally:
        if ray is not None:
            ray.shutdown()
    if res.failures:
        raise RuntimeError(f"{len(res.failures)} cells failed: {res.failures[0]['error']}")
    return {
        "backend": backend,
        "workers": workers,
        "cells": len(res.computed),
        "episodes": res.episodes,
        "seconds": round(dt, 2),
        "cells/s": len(res.computed) / dt,
        "episodes/s": round(res.episodes / dt),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=8, help="random-areas maps (default 8)")
    ap.add_argument(
        "--episodes", type=int, default=200000, help="episodes per cell (default 200000)"
    )
    ap.add_argument("--size", type=int, default=30, help="map rows = cols (default 30)")
    ap.add_argument("--backends", nargs="+", default=["local", "ray"], choices=["local", "ray"])
    ap.add_argument(
        "--repeats", type=int, default=2, help="runs of each setting, best kept (default 2)"
    )
    args = ap.parse_args()
    cfg = parse_config(grid(args.maps, args.episodes, args.size))
    cells = expand_cells(cfg)
    run_cell(cells[0])  # compile (and cache) the numba kernels before any timing
    backends = list(args.backends)
    if "ray" in backends:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray is not installed here: only the local backend (use .venv-ray for both)\n")
            backends.remove("ray")
    load = os.getloadavg()[0]
    rows = []
    for backend in backends:
        best: dict[int, dict] = {}
        for _ in range(args.repeats):  # 1 and 2 workers alternate, so drift hits both alike
            for workers in (1, 2):
                row = measure(cfg, backend, workers)
                if workers not in best or row["seconds"] < best[workers]["seconds"]:
                    best[workers] = row
        one, two = best[1], best[2]
        one["speed-up"] = 1.0
        two["speed-up"] = two["cells/s"] / one["cells/s"]
        rows += [one, two]
    print(
        f"## Sweep throughput: {len(cells)} cells ({args.maps} random-areas {args.size}x{args.size} "
        f"maps x 3 strategies, 3 UAVs, latent), {args.episodes} Monte Carlo episodes per cell; "
        f"best of {args.repeats}; load average before the runs {load:.2f} on {os.cpu_count()} CPUs\n"
    )
    print(markdown_table(rows))


if __name__ == "__main__":
    main()
