"""Former home of ``uavthreat evaluate``: the names now live in :mod:`baselines.model_eval`
(the library) and :mod:`baselines.commands.evaluate` (the command); this module re-exports them.
"""

from .commands.evaluate import add_parser, run
from .model_eval import evaluate_model, report_summary

__all__ = ["add_parser", "run", "report_summary", "evaluate_model"]
