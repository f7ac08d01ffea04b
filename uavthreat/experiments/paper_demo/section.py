"""What every demo step returns, and the constant the §8 demo steps share.

The steps (:mod:`uavthreat.experiments.paper_demo.run`, :mod:`uavthreat.experiments.comparison`, :mod:`uavthreat.experiments.paper_demo.dynamic`,
:mod:`uavthreat.experiments.paper_demo.turns`) import this small module and never each other, so that the demo
(:data:`uavthreat.experiments.paper_demo.run.DEMO_STEPS`) composes them without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["DemoSection", "FIG65_TIE_BREAK_C"]

# Figure 6.5 (Eq. 6, c = 0) has a tie: among the many zero-risk routes the planner's choice is
# arbitrary (it may hug the map edges). A per-move cost far below any risk weight on the map
# picks the shortest of the safest routes without changing their risk.
FIG65_TIE_BREAK_C = 1e-3


@dataclass(frozen=True)
class DemoSection:
    """One part of the demo summary: a title, table rows, files written and a note."""

    title: str
    rows: list[dict] = field(default_factory=list)
    files: list[str] = field(default_factory=list)  # names relative to the demo directory
    notes: str = ""
