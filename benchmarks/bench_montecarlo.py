"""Mission evaluation speed: exact evaluation and Monte Carlo on the §8 map.

Prints markdown tables:

1. ``exact_outcome`` of 3 paths (target: < 1 ms), and of 12 UAVs on distinct paths;
2. ``monte_carlo`` of 1,000,000 episodes x 3 UAVs (target: < 3 s on one core, peak memory
   < 512 MB) for several chunk sizes: seconds, episodes/s, agent-steps/s (moves actually
   flown), peak traced memory of the call and the process's peak RSS.

The paths are the three ``disjoint`` paths with c = 0.1 (Eq. 7) on ``paper_section8(0)``,
the routes of Figure 6.9's setting, latent model. Run: ``python benchmarks/bench_montecarlo.py
[--episodes N] [--chunks 8192 32768 ...]``. The machine is shared: compare rows of one run.
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

from planners.strategies import team_paths
from uavthreat_env.evaluation import monte_carlo
from uavthreat_env.exact import exact_outcome
from uavthreat_env.scenarios import paper_section8


def timeit(fn, repeat: int) -> float:
    """Median wall time of ``fn()`` [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def table(rows: list[dict]) -> str:
    cols = list(rows[0])
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    out += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--episodes", type=int, default=1_000_000)
    ap.add_argument("--chunks", type=int, nargs="+", default=[4096, 16384, 32768, 131072])
    args = ap.parse_args()

    sc = paper_section8(0, model="latent", n_uavs=3)
    paths = team_paths(sc.risk, sc.origin, sc.target, 3, "disjoint", c=0.1)
    moves = [p.n_moves for p in paths]
    exact_outcome(sc.risk, paths)  # compile / load the cached kernel
    many = team_paths(sc.risk, sc.origin, sc.target, 12, "sequential-penalty", penalty=0.05, c=0.1)
    distinct = len({p.cells.tobytes() for p in many})
    rows = [
        {
            "evaluation": f"exact_outcome, 3 UAVs ({'/'.join(map(str, moves))} moves)",
            "time [ms]": f"{1e3 * timeit(lambda: exact_outcome(sc.risk, paths), 200):.3f}",
        },
        {
            "evaluation": f"exact_outcome, 12 UAVs ({distinct} distinct paths)",
            "time [ms]": f"{1e3 * timeit(lambda: exact_outcome(sc.risk, many), 5):.3f}",
        },
        {
            "evaluation": "exact_outcome, 12 UAVs on one path",
            "time [ms]": f"{1e3 * timeit(lambda: exact_outcome(sc.risk, [paths[0]] * 12), 50):.3f}",
        },
    ]
    print("## Exact evaluation (§8 map, latent)\n")
    print(table(rows) + "\n")

    monte_carlo(sc, paths, 2000, seed=0, progress=False)  # compile / load the simulator kernels
    exact = exact_outcome(sc.risk, paths)
    rows = []
    for chunk in args.chunks:
        tracemalloc.start()
        t0 = time.perf_counter()
        rep = monte_carlo(sc, paths, args.episodes, seed=1, chunk_size=chunk, progress=False)
        dt = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        agent_steps = rep.mean_flight_time * rep.episodes * rep.n_uavs
        z = np.max(
            np.abs(rep.distribution - exact)
            / np.sqrt(np.maximum(exact * (1 - exact), 1e-300) / rep.episodes)
        )
        rows.append(
            {
                "chunk": chunk,
                "episodes": rep.episodes,
                "time [s]": f"{dt:.2f}",
                "episodes/s": f"{rep.episodes / dt:,.0f}",
                "agent-steps/s": f"{agent_steps / dt:,.0f}",
                "peak traced [MB]": f"{peak / 2**20:.0f}",
                "max |MC - exact| [sigma]": f"{z:.2f}",
            }
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # [MB] (Linux: KiB)
    print(
        f"## Monte Carlo, {args.episodes:,} episodes x 3 UAVs (§8 map, latent, disjoint paths c = 0.1)\n"
    )
    print(table(rows) + "\n")
    print(f"process peak RSS: {rss:.0f} MB (includes numpy/numba/scipy and the largest chunk)")


if __name__ == "__main__":
    main()
