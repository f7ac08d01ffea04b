"""Action logits of stable-baselines3 actor-critic policies, without a torch ``Categorical``.

:func:`policy_logits` is the forward pass that :class:`baselines.agents.SB3Policy` acts with and
that behaviour cloning (:mod:`baselines.imitation.dagger`) trains through; it lives below both,
so that loading a run (:func:`baselines.agents.load_agent`, which builds the run's network) and
imitation do not import each other.
"""

from __future__ import annotations

from typing import Any

__all__ = ["is_categorical", "policy_logits"]


def is_categorical(policy: Any) -> bool:
    """Whether ``policy`` is an SB3 actor-critic with a Categorical action distribution."""
    from stable_baselines3.common.distributions import CategoricalDistribution

    return isinstance(getattr(policy, "action_dist", None), CategoricalDistribution) and hasattr(
        policy, "mlp_extractor"
    )


def policy_logits(policy: Any, obs: Any):
    """(N, D) action logits of an SB3 actor-critic policy (normalised log-probabilities)."""
    import torch

    t = obs if isinstance(obs, torch.Tensor) else torch.as_tensor(obs, device=policy.device)
    if not is_categorical(policy):
        return policy.get_distribution(t).distribution.logits
    # the path of get_distribution without building a torch Categorical (whose argument
    # checks cost as much as the small networks here); the same normalisation as Categorical
    features = policy.extract_features(t, policy.pi_features_extractor)
    logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
    return logits - logits.logsumexp(dim=-1, keepdim=True)
