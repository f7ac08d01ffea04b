"""Former home of ``uavthreat plan``: the names now live in :mod:`baselines.planning` (the
library) and :mod:`baselines.commands.plan` (the command); this module re-exports them.
"""

from .commands.plan import add_parser, run
from .planning import PlanResult, plan_record, plan_scenario, plan_title, summary_rows

__all__ = [
    "PlanResult",
    "plan_scenario",
    "plan_record",
    "summary_rows",
    "plan_title",
    "add_parser",
    "run",
]
