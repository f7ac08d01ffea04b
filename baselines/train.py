"""``baselines.train``: the names of the training library, importable from here as before.

The code lives in :mod:`baselines.train_config` (:class:`TrainConfig`, default
hyperparameters), :mod:`baselines.training` (the training env and model, :func:`train`),
:mod:`baselines.agents` (policies, :func:`load_agent`), :mod:`baselines.agent_evaluation`
(:func:`evaluate_agent`, :func:`evaluation_maps`) and :mod:`baselines.commands.train` (the
``uavthreat train`` command). :func:`combine_reports` is defined here until it moves to
``uavthreat_env.report``.
"""

from __future__ import annotations

import numpy as np

from uavthreat_env.evaluation import MissionReport

from .agent_evaluation import evaluate_agent, evaluation_maps
from .agents import RandomPolicy, SB3Policy, load_agent, reference_policy
from .commands.train import add_parser, config_from_args, run, seed_range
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


def combine_reports(reports: list[MissionReport]) -> MissionReport:
    """Pool Monte Carlo / policy reports of the same team size (counts add up)."""
    if not reports:
        raise ValueError("reports is empty: give at least one MissionReport to combine.")
    m = reports[0].n_uavs
    if any(r.n_uavs != m for r in reports):
        raise ValueError("reports have different team sizes: combine reports of one mission.")
    n = sum(r.episodes for r in reports)
    counts = np.sum([r.counts for r in reports], axis=0)
    w = np.array([r.episodes for r in reports], dtype=np.float64) / n
    return MissionReport(
        counts / n,
        episodes=n,
        counts=counts,
        mean_flight_time=float(np.dot(w, [r.mean_flight_time for r in reports])),
        mean_exposure=float(np.dot(w, [r.mean_exposure for r in reports])),
        method=reports[0].method,
        seed=reports[0].seed,
    )


def __getattr__(name: str):
    # the learning-curve plot lives in baselines.figures; imported on demand (matplotlib)
    if name == "learning_curve":
        from .figures import learning_curve

        return learning_curve
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
