"""Throughput of the environments and the batched simulator; prints markdown tables.

    .venv/bin/python benchmarks/bench_env.py [--seconds 1.5] [--rounds 9] [--compare-with PATH ...]

Tables:
* ParallelEnv side by side: 3 UAVs on the §8 map (``scenario="paper"``), default ``"grid"``
  observation, random legal actions (sampled from the action mask), reset when every UAV is
  done. ``--compare-with PATH`` (repeatable) runs the same workload (this file's code) on the
  checkout at PATH in a worker process that has PATH first on ``sys.path`` and as its working
  directory, and writes no bytecode or numba cache into PATH; e.g. the commit the speed target
  names: ``git worktree add ../old 1e47297`` and ``--compare-with ../old``. MiniGrid's
  ``MiniGrid-Empty-8x8-v0`` (``gymnasium.make``, uniformly random actions, reset at the end of
  each episode) is the reference pure-Python environment; it needs the ``bench`` extra
  (``pip install -c constraints.txt -e '.[bench]'``). The rows run in turns, ``--rounds``
  times for ``--seconds`` each; the table gives the medians, the ratios of this tree's median
  to theirs and the range of the ratios within a round.
* BatchSim at B = 1, 64, 1024, 8192 episodes x 3 UAVs on the §8 map, uniformly random
  directions (masked moves stay), same-step autoreset.
* Open-loop fixed paths (the Monte Carlo workload): 3 UAVs fly a fixed path each, episodes in
  chunks of B = 1024 with ``BatchSim.run`` (episode by episode), lazy threat draws;
  reported as episodes/s.

Agent-steps/s counts one step of one active UAV. Peak memory is the peak of tracemalloc (numpy
allocations included) while building the object and running a few steps, measured apart from
the timing. The machine is shared and noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]  # the tree measured (the worker: --compare-with's)
MINIGRID_ID = "MiniGrid-Empty-8x8-v0"
MINIGRID_HINT = (
    "MiniGrid is not installed: pip install -c constraints.txt -e '.[bench]' "
    "(or pip install -c constraints.txt minigrid)"
)


def _peak_mb(fn) -> float:
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


# ------------------------------------------------------------------ the ParallelEnv workload
# Only ``uavthreat_env.parallel_env`` and the PettingZoo API are used, so the same code runs
# on older checkouts (--compare-with).
def _make_parallel_env():
    import uavthreat_env

    return uavthreat_env.parallel_env(scenario="paper", n_uavs=3)


class ParallelEnvWorkload:
    """Random legal moves of 3 UAVs on the §8 map, reset when every UAV is done: each agent
    draws uniformly from the moves its observation's action mask allows."""

    def __init__(self) -> None:
        self.env = _make_parallel_env()
        self.rng = np.random.default_rng(0)
        self.obs, _ = self.env.reset(seed=0)
        self.run(None, 300)  # warm-up (numba caches)

    def run(self, limit_s: float | None, max_steps: int | None = None) -> float:
        """Step for ``limit_s`` seconds (or ``max_steps`` agent-steps); agent-steps/s."""
        env, rng, obs = self.env, self.rng, self.obs
        n = 0
        t0 = time.perf_counter()
        while True:
            if not env.agents:
                obs, _ = env.reset()
            actions = {}
            for a in env.agents:
                # the mask's nonzero() directly: np.flatnonzero (ravel, then the same nonzero)
                # costs 0.7 us a call against 0.1 us, time the environment does not spend
                legal = obs[a]["action_mask"].nonzero()[0]
                actions[a] = int(legal[int(rng.random() * len(legal))])
            obs, *_ = env.step(actions)
            n += len(actions)
            if max_steps is not None and n >= max_steps:
                break
            if limit_s is not None and n % 300 < 3 and time.perf_counter() - t0 > limit_s:
                break
        self.obs = obs
        return n / (time.perf_counter() - t0)


def parallel_env_memory() -> float:
    """Peak MiB of building the ParallelEnv and running 3000 agent-steps."""

    def fresh() -> None:  # the environment's construction is included, as for BatchSim below
        ParallelEnvWorkload().run(None, 3000)

    return _peak_mb(fresh)


def _worker() -> None:
    """``--worker``: run the workload on request: read ``<seconds>`` lines from stdin, answer
    each with the agent-steps/s; an empty line ends. Prints ``ready`` once warmed up."""
    work = ParallelEnvWorkload()
    print("ready", flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        print(f"{work.run(float(line)):.1f}", flush=True)


class CheckoutWorker:
    """This file's ParallelEnv workload on another checkout, in a worker process."""

    def __init__(self, path: str) -> None:
        root = Path(path).resolve()
        if not (root / "uavthreat_env" / "__init__.py").is_file():
            raise SystemExit(f"--compare-with {path}: no uavthreat_env package there.")
        key = hashlib.sha1(str(root).encode()).hexdigest()[:12]
        env = dict(
            os.environ,
            PYTHONPATH=str(root),
            PYTHONDONTWRITEBYTECODE="1",  # leave the checkout as it is
            NUMBA_CACHE_DIR=str(Path(tempfile.gettempdir()) / f"bench-env-numba-{key}"),
        )
        self.label = f"{root} ({_commit(root)})"
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"],
            cwd=root,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        if self._read() != "ready":
            raise SystemExit(f"--compare-with {path}: the worker failed to start.")

    def _read(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline().strip()
        if not line:
            raise SystemExit("the --compare-with worker exited (see its error above).")
        return line

    def run(self, seconds: float) -> float:
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"{seconds}\n")
        self.proc.stdin.flush()
        return float(self._read())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write("\n")
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _commit(root: Path) -> str:
    """The checkout's commit, ``-dirty`` if it has changes (read only: no index refresh)."""
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=True,
            env=dict(os.environ, GIT_OPTIONAL_LOCKS="0"),
        )
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    return out.stdout.strip()


class MiniGridWorkload:
    """``MiniGrid-Empty-8x8-v0`` with uniformly random actions; steps/s."""

    def __init__(self) -> None:
        import gymnasium
        import minigrid  # noqa: F401  (registers the MiniGrid ids)

        self.env = gymnasium.make(MINIGRID_ID)
        self.env.reset(seed=0)
        self.env.action_space.seed(0)
        self.run(None, 300)

    def run(self, limit_s: float | None, max_steps: int | None = None) -> float:
        env, sample = self.env, self.env.action_space.sample
        n = 0
        t0 = time.perf_counter()
        while True:
            _, _, terminated, truncated, _ = env.step(sample())
            n += 1
            if terminated or truncated:
                env.reset()
            if max_steps is not None and n >= max_steps:
                break
            if limit_s is not None and n % 100 == 0 and time.perf_counter() - t0 > limit_s:
                break
        return n / (time.perf_counter() - t0)


def minigrid_workload() -> MiniGridWorkload | None:
    try:
        return MiniGridWorkload()
    except ImportError:
        return None


def side_by_side(seconds: float, rounds: int, compare_with: list[str]) -> tuple[list, float]:
    """Rows (label, median rate, ratio of this tree's median to it, range of the per-round
    ratios) of the ParallelEnv here, on each checkout of ``compare_with`` and of MiniGrid, run
    in turns; and this tree's median agent-steps/s."""
    ours = ParallelEnvWorkload()
    others = [CheckoutWorker(path) for path in compare_with]
    grid = minigrid_workload()
    labels = ["ParallelEnv, this tree"] + [f"ParallelEnv, {w.label}" for w in others]
    runs: list[list[float]] = [[] for _ in labels]
    if grid is not None:
        labels.append(f"MiniGrid `{MINIGRID_ID}` (one agent)")
        runs.append([])
    try:
        for _ in range(rounds):
            for rates, work in zip(runs, [ours, *others, *([grid] if grid else [])], strict=True):
                rates.append(work.run(seconds))
    finally:
        for w in others:
            w.close()
    mine = statistics.median(runs[0])
    rows = []
    for label, rates in zip(labels, runs, strict=True):
        per_round = [a / b for a, b in zip(runs[0], rates, strict=True)]
        med = statistics.median(rates)
        rows.append((label, med, mine / med, (min(per_round), max(per_round))))
    if grid is None:
        rows.append((f"MiniGrid `{MINIGRID_ID}`: {MINIGRID_HINT}", float("nan"), None, None))
    return rows, mine


# ------------------------------------------------------------------ the simulator
def bench_batch(B: int, seconds: float, m: int = 3) -> tuple[float, float]:
    from uavthreat_env.scenarios import make_scenario
    from uavthreat_env.sim import BatchSim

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
    from uavthreat_env.scenarios import make_scenario
    from uavthreat_env.sim import BatchSim, paths_to_actions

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


# ------------------------------------------------------------------ the tables
def _print_side_by_side(rows: list, seconds: float, rounds: int) -> None:
    print(f"ParallelEnv side by side ({rounds} rounds of {seconds:g} s in turns, medians):")
    print()
    print("| workload | agent-steps/s | this tree's ParallelEnv / it | range over the rounds |")
    print("|---|---:|---:|---:|")
    for label, rate, ratio, spread in rows:
        if ratio is None:
            print(f"| {label} | — | — | — |")
            continue
        print(f"| {label} | {rate:,.0f} | {ratio:.2f}x | {spread[0]:.2f}x – {spread[1]:.2f}x |")
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.5, help="timing budget per row [s]")
    ap.add_argument("--rounds", type=int, default=9, help="turns of the side-by-side rows")
    ap.add_argument(
        "--compare-with",
        metavar="PATH",
        action="append",
        default=[],
        help="a checkout (e.g. a worktree of an older commit) to run the ParallelEnv row on too "
        "(repeat it for several)",
    )
    ap.add_argument("--episodes", type=int, default=1_000_000, help="fixed-path episodes")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:  # PYTHONPATH puts the other checkout first
        _worker()
        return
    sys.path.insert(0, str(ROOT))
    side, rate = side_by_side(args.seconds, args.rounds, args.compare_with)
    rows = [
        (
            "ParallelEnv (3 UAVs, §8 map, grid obs, random legal actions)",
            "1",
            f"{rate:,.0f}",
            f"{parallel_env_memory():.1f}",
        )
    ]
    for B in (1, 64, 1024, 8192):
        batch_rate, mem = bench_batch(B, args.seconds)
        rows.append(
            (
                "BatchSim (3 UAVs, §8 map, random directions, autoreset)",
                str(B),
                f"{batch_rate:,.0f}",
                f"{mem:.1f}",
            )
        )
    eps, length, mem = bench_fixed_paths(args.episodes)
    _print_side_by_side(side, args.seconds, args.rounds)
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
