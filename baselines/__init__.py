"""baselines: policies and how they learn.

- :mod:`~baselines.reference`: :class:`ReferencePolicy`, the paper's planner as a policy (§5-§7);
- :mod:`~baselines.agents`: :class:`SB3Policy`, :class:`RandomPolicy`, :func:`load_agent`;
  :mod:`~baselines.agent_evaluation`: :func:`evaluate_agent` on fixed or held-out maps;
- :mod:`~baselines.training`: :class:`TrainConfig`, :func:`train` (stable-baselines3),
  :class:`UAVVecEnv` (the SB3 vector env over the batched simulator), the RLlib engine;
- :mod:`~baselines.imitation`: the planner's expert labels, the dataset, behaviour cloning and
  DAgger;
- :mod:`~baselines.networks`: the planner-structured networks and their compiled value iteration;
- :mod:`~baselines.observed`: what a policy sees of the simulator (observations, masks);
  :mod:`~baselines.logits`: action logits; :mod:`~baselines.files`: bounded reads of model
  files; :mod:`~baselines.resize`: a trained SB3 policy rebuilt for maps of another size.

:class:`ReferencePolicy` needs only the core dependencies; the other names need the ``rl``
extra (torch, stable-baselines3) and are imported when first used.
"""

from __future__ import annotations

from typing import Any

from baselines.reference import ReferencePolicy

__all__ = [
    "ReferencePolicy",
    "SB3Policy",
    "RandomPolicy",
    "load_agent",
    "TrainConfig",
    "train",
    "evaluate_agent",
    "UAVVecEnv",
]

_LAZY = {
    "SB3Policy": "baselines.agents",
    "RandomPolicy": "baselines.agents",
    "load_agent": "baselines.agents",
    "TrainConfig": "baselines.training.train_config",
    "train": "baselines.training.trainer",
    "evaluate_agent": "baselines.agent_evaluation",
    "UAVVecEnv": "baselines.training.vec_env",
}


def __getattr__(name: str) -> Any:
    # PEP 562: the RL names import torch and stable-baselines3 only when asked for
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
