"""``uavthreat demo``: the paper's §8 results re-made, as figures and a summary table.

Runs every step of :data:`uavthreat.experiments.paper_demo.run.DEMO_STEPS` into ``--out``: the §8 static examples
(Figures 6.5, 6.6, 6.9), the team strategy comparison, the dynamic examples (Figures 6.7,
6.8) and turn-limited flight; writes their figures, ``summary.md`` (one heading and table per
section) and ``summary.csv`` (every row with its section's title).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path as FilePath

from uavthreat.cli.args import add_out_argument
from uavthreat.experiments.paper_demo.run import run_demo
from uavthreat.experiments.tables import markdown_table

__all__ = ["add_arguments", "run"]

HELP = "re-make the paper's §8 figures and a summary table"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_out_argument(p, "runs/demo")
    p.add_argument("--seed", type=int, default=0, help="seed of the §8 map (default 0)")


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} must be >= 0.")
    t0 = time.perf_counter()
    sections = run_demo(args.out, args.seed)
    for sec in sections:
        print(f"## {sec.title}\n")
        if sec.rows:
            print(markdown_table(sec.rows) + "\n")
    out = FilePath(args.out)
    print(
        f"wrote {', '.join(f for sec in sections for f in sec.files)}, summary.md, summary.csv to {out} in {time.perf_counter() - t0:.1f} s"
    )
    return 0
