"""Heading-aware planning against the plain planner on the same map.

Square-8 1000x1000 with 5 random threat areas (``random_areas``, §8-style uniform P(S_i)),
origin and target in opposite corners. For each per-move constant ``c`` (Eq. 7), in the same
run and interleaved: ``planners.plan_path`` (the plain planner, Bellman-Ford and Dijkstra)
and :func:`planners.heading.plan_heading` for several turn penalties and turn limits. Times
are medians of ``repeats`` runs after one warm-up call; the ratio is against the plain
Bellman-Ford planner (``plan_path``'s default) of the same map. The target: at most 10x.

``c = 0`` is the hard case for the heading-aware A*: outside the threat areas every cell has
weight 0, so the plain cost-to-go heuristic is 0 there and the search is plain Dijkstra over
the (cell, heading) states the turn cost does not exclude.

    python benchmarks/bench_heading.py [--size 1000] [--seed 1] [--repeats 3]

runs the random-risk map of ``--seed`` and a map of impassable areas (seed + 2).

``benchmarks/bench_planners.py`` calls :func:`bench_heading` too.
"""

from __future__ import annotations

import argparse
import statistics
import time

from planners import plan_path
from planners.heading import plan_heading
from uavthreat_env.scenarios import random_areas

# (label, turn_penalty, max_turn [direction steps], r_min [m])
SETTINGS = (
    ("no penalty, no limit", 0.0, None, None),
    ("turn_penalty 0.1", 0.1, None, None),
    ("turn_penalty 1", 1.0, None, None),
    ("max_turn 1 (45°)", 0.0, 1, None),
    ("turn_penalty 0.1, max_turn 1", 0.1, 1, None),
    ("r_min 1 cell", 0.1, None, 1.0),
)


def _median_time(fn, repeats: int):
    fn()  # warm-up: numba compilation or cache load, first-touch of the arrays
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_heading(
    size: int = 1000, seed: int = 1, repeats: int = 3, cs=(0.1, 0.0), walls: bool = False
) -> list[dict]:
    """Time heading-aware planning against the plain planner on one map; print a table.

    ``walls=True`` makes the 5 areas impassable (P(S) = 1) instead of uniform random risk.
    Returns the rows (dicts) of the table.
    """
    sc = random_areas(size, size, k=5, seed=seed, grid="square8", walls=walls)
    risk, o, t = sc.risk, sc.origin, sc.target
    rows: list[dict] = []
    kind = "impassable" if walls else "random-risk"
    print(
        f"\nheading-aware planning, square-8 {size}x{size}, 5 {kind} areas (seed {seed}), "
        f"origin {o} -> target {t}; median of {repeats}"
    )
    header = f"{'c':>4}  {'planner':<34} {'time [ms]':>10} {'x plain BF':>10} {'states closed':>14} {'risk cost':>10} {'turns':>6}"
    print(header)
    print("-" * len(header))
    for c in cs:
        t_bf, p_bf = _median_time(lambda c=c: plan_path(risk, o, t, c), repeats)
        t_dj, _ = _median_time(lambda c=c: plan_path(risk, o, t, c, method="dijkstra"), repeats)
        for label, tm in (
            ("plain plan_path (bellman-ford)", t_bf),
            ("plain plan_path (dijkstra)", t_dj),
        ):
            print(
                f"{c:>4}  {label:<34} {tm * 1e3:>10.0f} {tm / t_bf:>10.2f} {'':>14} {p_bf.cost:>10.4f} {'':>6}"
            )
            rows.append({"c": c, "planner": label, "time_s": tm, "ratio": tm / t_bf})
        for label, tp, mt, r_min in SETTINGS:

            def run(c=c, tp=tp, mt=mt, r_min=r_min):
                return plan_heading(risk, o, t, c, turn_penalty=tp, max_turn=mt, r_min=r_min)

            th, plan = _median_time(run, repeats)
            print(
                f"{c:>4}  {'heading: ' + label:<34} {th * 1e3:>10.0f} {th / t_bf:>10.2f} "
                f"{plan.n_expanded:>14,} {plan.path.cost:>10.4f} {plan.n_turns:>6}"
            )
            rows.append(
                {
                    "c": c,
                    "planner": "heading: " + label,
                    "time_s": th,
                    "ratio": th / t_bf,
                    "n_expanded": plan.n_expanded,
                    "cost": plan.path.cost,
                    "turn_cost": plan.turn_cost,
                    "n_turns": plan.n_turns,
                }
            )
    worst = max(r["ratio"] for r in rows if r["planner"].startswith("heading"))
    print(f"worst heading-aware / plain Bellman-Ford ratio: {worst:.1f}x (target <= 10x)")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    bench_heading(args.size, args.seed, args.repeats)
    bench_heading(args.size, args.seed + 2, args.repeats, walls=True)


if __name__ == "__main__":
    main()
