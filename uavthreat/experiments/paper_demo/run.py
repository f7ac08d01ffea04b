"""The paper's §8 results re-made, as figures and a summary table (``uavthreat demo``).

The demo is a list of steps, :data:`DEMO_STEPS`. A step is a function
``step(out_dir: pathlib.Path, seed: int) -> list[DemoSection]`` that writes its files into
``out_dir`` and returns sections for the summary: the §8 static examples (here), the strategy
comparison (:func:`uavthreat.experiments.comparison.compare_demo_step`), the dynamic Figures 6.7/6.8
(:func:`uavthreat.experiments.paper_demo.dynamic.dynamic_demo_step`) and turn-limited flight
(:func:`uavthreat.experiments.paper_demo.turns.turns_demo_step`). The steps share only
:mod:`uavthreat.experiments.paper_demo.section`, so this module composes them without an import cycle.
:func:`run_demo` writes ``summary.md`` (one heading and table per section) and ``summary.csv``
(every row with its section's title). The command is :mod:`uavthreat.cli.demo`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path as FilePath

from uavthreat.experiments.comparison import compare_demo_step
from uavthreat.experiments.figures import plot_plan
from uavthreat.experiments.paper_demo.dynamic import dynamic_demo_step
from uavthreat.experiments.paper_demo.section import FIG65_TIE_BREAK_C, DemoSection
from uavthreat.experiments.paper_demo.turns import turns_demo_step
from uavthreat.experiments.planning import plan_scenario, summary_rows
from uavthreat.experiments.tables import markdown_table
from uavthreat_env.atomic import check_out, prepare_out_dir, write_csv, write_text_atomic
from uavthreat_env.scenarios import paper_section8

__all__ = [
    "DemoSection",
    "DEMO_STEPS",
    "FIG65_TIE_BREAK_C",
    "TEAM_C",
    "TEAM_PENALTY",
    "static_examples",
    "run_demo",
]


# The §8 static examples. Figure 6.9 gives no c: with c = 0 every zero-risk path ties with
# every other, so the team's paths would be arbitrary members of the zero-risk plateau; c = 0.1
# makes them the short, distinct routes the figure shows. The penalty is in link-weight units.
TEAM_C = 0.1
TEAM_PENALTY = 1.0
# Figure 6.5 (Eq. 6, c = 0) has the same tie, broken by FIG65_TIE_BREAK_C (demo_section.py).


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


#: The demo, in order: a new step is one more entry.
DEMO_STEPS: list[Callable[[FilePath, int], list[DemoSection]]] = [
    static_examples,  # Figures 6.5, 6.6, 6.9
    compare_demo_step,  # team strategies (§7, §9)
    dynamic_demo_step,  # Figures 6.7, 6.8
    turns_demo_step,  # turn-limited flight (§6.2, §9)
]


def run_demo(out: str | FilePath, seed: int = 0, steps: list | None = None) -> list[DemoSection]:
    """Run the demo steps into ``out``; write ``summary.md`` and ``summary.csv``."""
    # the demo writes .png, .csv and .md files: any such name that is not a file is refused first
    taken = [p.name for p in check_out(out).glob("*") if p.suffix in (".png", ".csv", ".md")]
    out_dir = prepare_out_dir(out, ["summary.md", "summary.csv", *taken])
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
