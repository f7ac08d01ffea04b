"""baselines: policies and experiments on the environment (reference policy, RL agents, CLI)."""

from .reference import ReferencePolicy

__all__ = ["ReferencePolicy"]
