"""The clairvoyant ceiling of every task of a suite: reference, ceiling and headroom.

For each task, the reference flies its test episodes as the benchmark protocol flies them and
the clairvoyant planner, which knows each episode's true threat field, is scored on the same
episodes (:mod:`uavthreat.rlbench.ceiling`). Prints the table of ``docs/leaderboard.md``
(P(>= k) with 95 % stratified-bootstrap intervals over the test maps, headroom, match-only
marker) and the seconds each task took. Under a minute for ``v1`` on a 2-core machine once
numba's cache is warm::

    nice -n 10 .venv/bin/python benchmarks/bench_ceiling.py [--suite v1]
    nice -n 10 .venv/bin/python benchmarks/bench_ceiling.py --suite v2 --tasks partial-sensing

``--tasks`` (comma-separated names) measures only those tasks of the suite, in its order;
``--episodes-per-map N`` flies the first N test episodes of every map (default: all of them,
as the protocol does).
"""

from __future__ import annotations

import argparse
import time

from uavthreat.rlbench import get_suite
from uavthreat.rlbench.ceiling import ceiling_on_task
from uavthreat.rlbench.outputs import ceiling_markdown_lines
from uavthreat.rlbench.runs import run_header


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="v1")
    ap.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    ap.add_argument("--episodes-per-map", type=int, default=None)
    args = ap.parse_args()
    suite = get_suite(args.suite)
    tasks = list(suite.tasks)
    if args.tasks:
        names = [n.strip() for n in args.tasks.split(",") if n.strip()]
        for n in names:
            suite.task(n)  # ValueError naming the suite's tasks
        tasks = [t for t in tasks if t.name in names]
    summaries = {}
    for task in tasks:
        t0 = time.perf_counter()
        scores = ceiling_on_task(task, args.episodes_per_map)
        rec = {**run_header(suite, task, "ceiling", 0), **scores}
        summaries[task.name] = rec
        print(
            f"{task.name}: {rec['episodes']} episodes in {time.perf_counter() - t0:.1f} s, "
            f"violations {rec['violations']}",
            flush=True,
        )
    print("\n".join(ceiling_markdown_lines(suite, summaries)))
    marked = [t for t, r in summaries.items() if r["match_only"]]
    print(f"\nmatch-only: {', '.join(marked) or 'none'}")


if __name__ == "__main__":
    main()
