"""``baselines.train``: the names of the training library, importable from here as before.

The code lives in :mod:`baselines.train_config` (:class:`TrainConfig`, default
hyperparameters), :mod:`baselines.training` (the training env and model, :func:`train`),
:mod:`baselines.agents` (policies, :func:`load_agent`), :mod:`baselines.agent_evaluation`
(:func:`evaluate_agent`, :func:`evaluation_maps`) and :mod:`baselines.commands.train` (the
``uavthreat train`` command). :func:`combine_reports` is
:func:`uavthreat_env.report.combine_reports`.
"""

from __future__ import annotations

from uavthreat_env.report import combine_reports

from .agent_evaluation import evaluate_agent, evaluation_maps
from .agents import RandomPolicy, SB3Policy, load_agent, reference_policy
from .cli_common import seed_range
from .commands.train import add_parser, config_from_args, run
from .train_config import (
    ALGOS,
    CONFIG_NAME,
    MODEL_NAME,
    TRAIN_SIM,
    TrainConfig,
    default_hyperparameters,
)
from .training import TrainResult, algo_class, grid_cnn_class, make_model, make_vec_env, train

__all__ = [
    "ALGOS",
    "CONFIG_NAME",
    "MODEL_NAME",
    "TRAIN_SIM",
    "TrainConfig",
    "TrainResult",
    "default_hyperparameters",
    "make_vec_env",
    "make_model",
    "algo_class",
    "grid_cnn_class",
    "train",
    "load_agent",
    "SB3Policy",
    "RandomPolicy",
    "reference_policy",
    "evaluate_agent",
    "evaluation_maps",
    "combine_reports",
    "add_parser",
    "config_from_args",
    "run",
    "seed_range",
]


def __getattr__(name: str):
    # the learning-curve plot lives in baselines.figures; imported on demand (matplotlib)
    if name == "learning_curve":
        from .figures import learning_curve

        return learning_curve
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
