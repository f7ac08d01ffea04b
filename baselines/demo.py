"""``uavthreat demo``: the paper's §8 results re-made, as figures and a summary table.

The demo is a list of steps, :data:`DEMO_STEPS`. A step is a function
``step(out_dir: pathlib.Path, seed: int) -> list[DemoSection]`` that writes its files into
``out_dir`` and returns sections for the summary; later issues add theirs (the strategy
comparison, the dynamic Figures 6.7/6.8) with one line each. ``summary.md`` gets one heading
and table per section, ``summary.csv`` every row with its section's title.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FilePath

from uavthreat_env.atomic import write_text_atomic
from uavthreat_env.scenarios import paper_section8

from .cli_common import markdown_table, prepare_out_dir, write_csv
from .demo_dynamic import dynamic_demo_step
from .figures import plot_plan
from .plan_cmd import plan_scenario, summary_rows

__all__ = ["DemoSection", "DEMO_STEPS", "static_examples", "run_demo", "add_parser", "run"]


@dataclass(frozen=True)
class DemoSection:
    """One part of the demo summary: a title, table rows, files written and a note."""

    title: str
    rows: list[dict] = field(default_factory=list)
    files: list[str] = field(default_factory=list)  # names relative to the demo directory
    notes: str = ""


# The §8 static examples. Figure 6.9 gives no c: with c = 0 every zero-risk path ties with
# every other, so the team's paths would be arbitrary members of the zero-risk plateau; c = 0.1
# makes them the short, distinct routes the figure shows. The penalty is in link-weight units.
TEAM_C = 0.1
TEAM_PENALTY = 1.0
# Figure 6.5 (Eq. 6, c = 0) has the same tie: among the many zero-risk routes the planner's
# choice is arbitrary (it may hug the map edges). A per-move cost far below any risk weight
# on the map picks the shortest of the safest routes without changing their risk.
FIG65_TIE_BREAK_C = 1e-3


def static_examples(out_dir: FilePath, seed: int = 0) -> list[DemoSection]:
    """Figures 6.5 (c = 0), 6.6 (c = 0.1) and 6.9 (three UAVs, §7 penalties) on the §8 map."""
    cases = [
        (
            "fig6_5",
            f"Fig 6.5: c=0 (ties broken by c={FIG65_TIE_BREAK_C:g})",
            paper_section8(seed),
            {"c": FIG65_TIE_BREAK_C},
        ),
        ("fig6_6", "Fig 6.6: c=0.1", paper_section8(seed), {"c": 0.1}),
        (
            "fig6_9",
            f"Fig 6.9: 3 UAVs, c={TEAM_C:g}, penalty={TEAM_PENALTY:g}",
            paper_section8(seed, n_uavs=3),
            {"c": TEAM_C, "penalty": TEAM_PENALTY},
        ),
    ]
    rows: list[dict] = []
    files: list[str] = []
    for stem, case, scenario, kw in cases:
        result = plan_scenario(scenario, **kw)
        plot_plan(
            scenario,
            result.paths,
            result.refined,
            title=f"{case}, r_min={result.r_min:.3g} m ({result.method})",
            out=out_dir / f"{stem}.png",
        )
        rows += summary_rows(case, result)
        files.append(f"{stem}.png")
    notes = (
        f"The §8 map (`paper`, seed {seed}): 30x30 square cells with oblique moves, origin (29, 29), "
        "target (2, 4) (0-based). With c = 0 (Eq. 6) the path is the safest and takes a non-direct "
        "zero-risk route; with c = 0.1 (Eq. 7) it is shorter but crosses cells of non-zero P(S). "
        "Cost is the sum of link weights, survival is Eq. 3, length is through the cell centres [m]."
    )
    return [DemoSection("§8 static examples (Figures 6.5, 6.6, 6.9)", rows, files, notes)]


#: The demo, in order. Later issues append their steps here.
DEMO_STEPS: list[Callable[[FilePath, int], list[DemoSection]]] = [static_examples]
DEMO_STEPS.append(
    __import__("baselines.compare", fromlist=["compare_demo_step"]).compare_demo_step
)  # issue 4
DEMO_STEPS.append(dynamic_demo_step)  # issue 5: Figures 6.7, 6.8
DEMO_STEPS.append(
    __import__("baselines.demo_turns", fromlist=["turns_demo_step"]).turns_demo_step
)  # issue 7


def run_demo(out: str | FilePath, seed: int = 0, steps: list | None = None) -> list[DemoSection]:
    """Run the demo steps into ``out``; write ``summary.md`` and ``summary.csv``."""
    out_dir = prepare_out_dir(out)
    sections: list[DemoSection] = []
    for step in DEMO_STEPS if steps is None else steps:
        sections += step(out_dir, seed)
    md = ["# uavthreat demo: the paper's §8 results", ""]
    for sec in sections:
        md += [f"## {sec.title}", ""]
        if sec.notes:
            md += [sec.notes, ""]
        if sec.rows:
            md += [markdown_table(sec.rows), ""]
        md += [f"![{name}]({name})" for name in sec.files if name.endswith(".png")]
        md += [""]
    write_text_atomic(out_dir / "summary.md", "\n".join(md))
    write_csv(
        out_dir / "summary.csv",
        [{"section": sec.title, **row} for sec in sections for row in sec.rows],
    )
    return sections


# ------------------------------------------------------------------------------ CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="re-make the paper's §8 figures and a summary table",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out", default="runs/demo", metavar="DIR", help="output directory (default runs/demo)"
    )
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
