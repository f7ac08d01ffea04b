"""Mission evaluation speed: exact evaluation and Monte Carlo on the §8 map.

Prints markdown tables:

1. ``exact_outcome`` of 3 paths (target: < 1 ms), and of 12 UAVs on distinct paths;
2. ``monte_carlo`` of 1,000,000 episodes x 3 UAVs (target: < 3 s on one core, peak memory
   < 512 MB) for several chunk sizes: seconds, episodes/s, agent-steps/s (moves actually
   flown), peak traced memory of the call and the process's peak RSS.

3. ``--memory``: time and peak RSS of ``monte_carlo`` with its defaults (the memory budget
   sizes the batches) on large maps, for N = 300, 1000, 2000 (or ``--sizes``):

   a. 1,000,000 episodes x 3 UAVs (or ``--episodes``) of the paths of 1-2 on the §8 map and on
      N x N maps that hold the §8 map in their top-left 30 x 30 corner (its four probability
      tables copied cell for cell) and ``random_areas(N, N, k=5, seed=0)`` elsewhere: the
      same paths and the same cell probabilities on every map, so the time should not grow
      with N, and the counts must equal the §8 row's for the same seed and batch size;
   b. 20,000 episodes of 1 UAV on the diagonal of ``random_areas(N, N, k=5,
      seed=0)`` from the origin ``(N-1, N-1)`` to the target ``(0, 0)`` (a path of N cells).

   Each run is a fresh subprocess whose peak RSS is read by its parent with
   ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``; "before MC" is the worker's own peak
   after imports and building the scenario and paths, so the difference is monte_carlo's.

4. ``--moving [--compare-with PATH ...]``: ``monte_carlo`` of the paths of 1-2 with the threats
   moving (``threat_speed`` 0.3; 50,000 episodes or ``--episodes``), stepped one step at a
   time as such maps are; with ``--compare-with`` the same workload (this file's code) runs on
   another checkout too (e.g. ``git worktree add ../old HEAD~1``), in turns, in subprocesses,
   and the counts must be the same.

The paths of 1-2 are the three ``disjoint`` paths with c = 0.1 (Eq. 7) on ``paper_section8(0)``,
the routes of Figure 6.9's setting, latent model. Run: ``python benchmarks/bench_montecarlo.py
[--episodes N] [--chunks 8192 32768 ...]`` or ``python benchmarks/bench_montecarlo.py --memory
[--sizes 300 1000 2000] [--episodes N]`` or ``python benchmarks/bench_montecarlo.py --moving
[--compare-with PATH]``. The machine is shared: compare rows of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from planners.team.strategies import team_paths
from uavthreat_env import RiskMap, Scenario, SquareGrid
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


def section8_paths(sc: Scenario) -> list:
    """The three ``disjoint`` paths of 1-2 (c = 0.1, Eq. 7) on the §8 scenario ``sc``."""
    return team_paths(sc.risk, sc.origin, sc.target, 3, "disjoint", c=0.1)


def embedded_section8(n: int) -> tuple[Scenario, list[list[int]]]:
    """An n x n scenario holding the §8 map in its top-left 30 x 30 corner (its probability
    tables copied cell for cell), ``random_areas(n, n, k=5, seed=0)`` elsewhere, and the §8
    paths moved onto it (same rows and columns): the §8 mission on a large map."""
    from uavthreat_env.scenarios import random_areas

    small = paper_section8(0, model="latent", n_uavs=3)
    paths = section8_paths(small)
    if n == small.grid.rows:
        return small, [p.cells.tolist() for p in paths]
    rows, cols = small.grid.rows, small.grid.cols
    p = np.array(random_areas(n, n, k=5, seed=0).risk.p_occupied).reshape(n, n)
    p[:rows, :cols] = small.risk.p_occupied.reshape(rows, cols)
    grid = SquareGrid(n, n)
    # both maps are latent: P(D|E) = P(S|D) = 1, P(D|~E) = 0 everywhere (from_kill_probability)
    risk = RiskMap(grid, p.reshape(-1), 1.0, 0.0, 1.0)
    sc = Scenario(grid, risk, small.origin, small.target, n_uavs=3, name=f"section8-in-{n}")

    def moved(cells: np.ndarray) -> list[int]:
        r, c = np.divmod(np.asarray(cells), cols)
        return (r * n + c).tolist()

    return sc, [moved(p.cells) for p in paths]


def _memory_worker(kind: str, n: int, episodes: int) -> None:
    """One monte_carlo run with the defaults on an n x n map; prints a JSON line."""
    from uavthreat_env.scenarios import random_areas

    if kind == "section8":
        sc, paths = embedded_section8(n)
        seed = 1
    else:
        sc = random_areas(n, n, k=5, seed=0)
        paths = [[sc.grid.index(n - 1 - i, n - 1 - i) for i in range(n)]]  # diagonal to (0, 0)
        seed = 0
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    rep = monte_carlo(sc, paths, episodes, seed=seed, progress=False)
    dt = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "before": before,
                "time": dt,
                "chunk": rep.chunk_size,
                "p_all": rep.p_all,
                "counts": rep.counts.tolist(),
                "cells": int(np.unique(np.concatenate([np.asarray(p) for p in paths])).size),
            }
        )
    )


def _memory_child(kind: str, n: int, episodes: int) -> None:
    """Run the worker as this process's only child and print its peak RSS with its output."""
    out = subprocess.run(
        [sys.executable, __file__, "--memory-worker", kind, str(n), "--episodes", str(episodes)],
        capture_output=True,
        text=True,
        check=True,
    )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["peak"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # [MB]
    print(json.dumps(row))


def _measure(kind: str, n: int, episodes: int) -> dict:
    # one intermediate process per size, so RUSAGE_CHILDREN sees only that size's worker
    out = subprocess.run(
        [sys.executable, __file__, "--memory-child", kind, str(n), "--episodes", str(episodes)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ},
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def scale_table(sizes: list[int], episodes: int) -> None:
    # a warm-up run compiles or loads the kernels, so no row pays for it
    _measure("section8", 30, 1000)
    rows, base = [], None
    for n in [30, *sizes]:
        r = _measure("section8", n, episodes)
        base = base or r
        rows.append(
            {
                "map": f"{n}x{n}" + (" (§8)" if n == 30 else " (§8 in a corner)"),
                "cells": f"{n * n:,}",
                "path cells": r["cells"],
                "batch (chunk_size)": r["chunk"],
                "monte_carlo [s]": f"{r['time']:.2f}",
                "ratio to 30x30": f"{r['time'] / base['time']:.2f}",
                "same counts as 30x30": "yes" if r["counts"] == base["counts"] else "NO",
                "peak RSS before MC [MB]": f"{r['before']:.0f}",
                "peak RSS [MB]": f"{r['peak']:.0f}",
            }
        )
        print(" | ".join(str(v) for v in rows[-1].values()), flush=True)
    print(
        f"\n## monte_carlo, {episodes:,} episodes x 3 UAVs, defaults, seed 1: the §8 paths on "
        "maps of growing size\n"
    )
    print(table(rows) + "\n")


def memory_table(sizes: list[int], episodes: int) -> None:
    rows = []
    for n in sizes:
        r = _measure("diagonal", n, episodes)
        rows.append(
            {
                "map": f"{n}x{n}",
                "cells": f"{n * n:,}",
                "batch (chunk_size)": r["chunk"],
                "monte_carlo [s]": f"{r['time']:.1f}",
                "peak RSS before MC [MB]": f"{r['before']:.0f}",
                "peak RSS [MB]": f"{r['peak']:.0f}",
            }
        )
        print(" | ".join(str(v) for v in rows[-1].values()), flush=True)
    print(
        f"\n## monte_carlo memory, defaults, 1 UAV, {episodes:,} episodes (random-areas, diagonal path)\n"
    )
    print(table(rows))


def _moving_once(episodes: int) -> tuple[float, list[int]]:
    """Seconds and counts of ``monte_carlo`` of the §8 paths with threats moving (speed 0.3)."""
    import dataclasses

    sc = dataclasses.replace(paper_section8(0, model="latent", n_uavs=3), threat_speed=0.3)
    paths = section8_paths(sc)
    monte_carlo(sc, paths, 500, seed=0, progress=False)  # compile / load the kernels
    t0 = time.perf_counter()
    rep = monte_carlo(sc, paths, episodes, seed=1, progress=False)
    return time.perf_counter() - t0, rep.counts.tolist()


def moving_table(episodes: int, compare_with: list[str], rounds: int = 3) -> None:
    """Item 4: this tree and each ``compare_with`` checkout in turns, ``rounds`` times."""
    trees = [("this tree", None)] + [(path, path) for path in compare_with]
    times: dict[str, list[float]] = {name: [] for name, _ in trees}
    counts: dict[str, list[int]] = {}
    for _ in range(rounds):
        for name, path in trees:
            env = dict(os.environ)
            if path is not None:
                if not os.path.isdir(os.path.join(path, "uavthreat_env")):
                    raise SystemExit(f"--compare-with {path}: no uavthreat_env package there.")
                env["PYTHONPATH"] = os.path.abspath(path)
            out = subprocess.run(
                [sys.executable, __file__, "--moving-worker", str(episodes)],
                env=env, capture_output=True, text=True, check=True,
            )  # fmt: skip
            dt, got = json.loads(out.stdout.strip().splitlines()[-1])
            times[name].append(dt)
            counts[name] = got
    base = float(np.median(times["this tree"]))
    rows = []
    for name, _ in trees:
        med = float(np.median(times[name]))
        rows.append(
            {
                "tree": name,
                "time [s] (median)": f"{med:.2f}",
                "episodes/s": f"{episodes / med:,.0f}",
                "this tree is faster by": f"{med / base:.2f}x",
                "rounds [s]": ", ".join(f"{t:.2f}" for t in times[name]),
                "counts": counts[name],
            }
        )
    same = len({json.dumps(c) for c in counts.values()}) == 1
    print(
        f"## Monte Carlo with moving threats (speed 0.3), {episodes:,} episodes x 3 UAVs "
        f"(§8 map, latent, disjoint paths c = 0.1), {rounds} rounds in turns\n"
    )
    print(table(rows) + "\n")
    print(f"the same counts in every tree: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--episodes", type=int, default=None)
    ap.add_argument("--chunks", type=int, nargs="+", default=[4096, 16384, 32768, 131072])
    ap.add_argument("--memory", action="store_true", help="the peak-RSS table (item 3)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 1000, 2000])
    ap.add_argument("--memory-worker", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--memory-child", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--moving", action="store_true", help="the moving-threats table (item 4)")
    ap.add_argument("--compare-with", action="append", default=[], metavar="PATH")
    ap.add_argument("--rounds", type=int, default=3, help="--moving: turns per tree")
    ap.add_argument("--moving-worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.moving_worker is not None:
        print(json.dumps(_moving_once(args.moving_worker)))
        return None
    if args.moving:
        return moving_table(args.episodes or 50_000, args.compare_with, args.rounds)
    if args.memory_worker is not None:
        return _memory_worker(args.memory_worker[0], int(args.memory_worker[1]), args.episodes)
    if args.memory_child is not None:
        return _memory_child(args.memory_child[0], int(args.memory_child[1]), args.episodes)
    if args.memory:
        scale_table(args.sizes, args.episodes or 1_000_000)
        return memory_table(args.sizes, 20_000)
    args.episodes = args.episodes or 1_000_000

    sc = paper_section8(0, model="latent", n_uavs=3)
    paths = section8_paths(sc)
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
