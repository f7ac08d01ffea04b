"""Agents and policies flown through :func:`uavthreat_env.evaluation.evaluate_policy` (and, by
their ``act_batch``, :func:`uavthreat_env.batch_evaluation.evaluate_policy_batched`).

:class:`SB3Policy` (a trained stable-baselines3 model, parameter sharing), :class:`RandomPolicy`
(uniform legal moves), :func:`reference_policy` (the Bellman-Ford planner) and
:func:`load_agent` (a model and the config of its run: an SB3 ``model.zip`` with its
:class:`~baselines.training.train_config.TrainConfig`, or a batched-PPO ``model.pt`` with its
:class:`~baselines.training.ppo_config.PPOConfig`) and :func:`agent_policy` (the evaluation policy
of either).
"""

from __future__ import annotations

import os
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.logits import is_categorical, policy_logits
from baselines.observed import predict_by_batch
from baselines.training.train_config import TrainConfig
from uavthreat_env.validation import as_generator, check_bool, check_int, check_path

__all__ = [
    "SB3Policy",
    "RandomPolicy",
    "policy_logits",
    "reference_policy",
    "load_agent",
    "agent_policy",
]


def _policy_rng(seed: object) -> np.random.Generator:
    """A policy's generator: from a seed, a Generator, a ``SeedSequence``, or a list of
    non-negative ints (numpy's entropy, e.g. ``[seed, episode]`` of the RL benchmark)."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed)
    if isinstance(seed, (list, tuple)) and seed:
        return np.random.default_rng([check_int(f"seed[{i}]", s, lo=0) for i, s in enumerate(seed)])
    return as_generator(seed)


class SB3Policy:
    """A trained SB3 model as a team policy of :func:`evaluate_policy` (parameter sharing).

    ``predict`` takes the ParallelEnv's ``{agent: {"observation", "action_mask"}}`` and returns
    ``{agent: action}``: one batched forward pass for the whole team. MaskablePPO gets the
    masks; the other algorithms act on the observation alone (as in training).

    ``deterministic=True`` (SB3's usual evaluation) takes the most probable action;
    ``deterministic=False`` samples the policy's action distribution (PPO, MaskablePPO) with
    this object's own ``numpy.random.Generator`` (``seed``), so a stochastic evaluation is
    reproducible without touching torch's global generator. The policy's own setting wins over
    the ``deterministic`` keyword that :func:`evaluate_policy` passes.
    """

    team_policy = True

    def __init__(self, model: Any, deterministic: bool = True, seed: int | None = 0) -> None:
        if not (hasattr(model, "predict") and hasattr(model, "policy")):
            raise ValueError(
                f"model={model!r} is not a stable-baselines3 model: give one of load_agent(DIR) "
                "or PPO.load (a model with .predict and .policy)."
            )
        self.model = model
        self.deterministic = check_bool("deterministic", deterministic)
        self.rng = _policy_rng(seed)
        self._masked = type(model).__name__ == "MaskablePPO"
        self._sampled = not self.deterministic and hasattr(model.policy, "get_distribution")
        self._fast = not self._masked and is_categorical(model.policy)

    def predict(self, observation: Any, deterministic: bool | None = None, **_: Any):
        return predict_by_batch(observation, self._actions, masks=self._masked)

    def act_batch(self, observations: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """(N,) actions of (N, *obs) observations of any UAVs of any episodes (the batch
        policy of :func:`uavthreat_env.batch_evaluation.evaluate_policy_batched`): what
        :meth:`predict` chooses for each, in one forward pass."""
        obs = np.asarray(observations)
        return self._actions(obs, np.asarray(masks, dtype=bool) if self._masked else None)

    def _actions(self, obs: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """(N,) int64 actions of the stacked observations (masks: MaskablePPO only)."""
        kw = {"action_masks": masks} if self._masked else {}
        if self._fast:
            # SB3's predict / get_distribution without building a torch Categorical: the same
            # probabilities (softmax of the normalised logits) and the same argmax
            import torch

            policy = self.model.policy
            policy.set_training_mode(False)
            with torch.no_grad():
                probs_t = torch.softmax(policy_logits(policy, obs), dim=-1)
            if self._sampled:
                probs = probs_t.cpu().numpy().astype(np.float64)
            else:
                actions = probs_t.argmax(dim=1).cpu().numpy()
        elif self._sampled:
            import torch

            with torch.no_grad():
                t = self.model.policy.obs_to_tensor(obs)[0]
                dist = self.model.policy.get_distribution(t, **kw)
                probs = dist.distribution.probs.cpu().numpy().astype(np.float64)
        else:
            actions, _ = self.model.predict(obs, deterministic=True, **kw)
        if self._sampled:
            cum = np.cumsum(probs, axis=1)
            u = self.rng.random((len(obs), 1)) * cum[:, -1:]
            actions = np.minimum((cum < u).sum(axis=1), probs.shape[1] - 1)
        return np.asarray(actions).reshape(-1).astype(np.int64)


class RandomPolicy:
    """Uniformly random legal moves (from the observation's ``action_mask``), seeded."""

    def __init__(self, seed: int | None = 0) -> None:
        self.rng = _policy_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True, **_: Any):
        if not (isinstance(observation, dict) and "action_mask" in observation):
            raise ValueError(
                f"observation of type {type(observation).__name__} has no 'action_mask': "
                "RandomPolicy acts for one UAV; give one agent's observation dict of the "
                "ParallelEnv ({'observation': ..., 'action_mask': ...})."
            )
        mask = np.asarray(observation["action_mask"], dtype=bool)
        legal = np.flatnonzero(mask)
        if legal.size == 0:
            return 0, None
        return int(self.rng.choice(legal)), None

    def act_batch(self, observations: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """(N,) uniformly random legal moves, one per row of ``masks`` (0 where none is legal).

        The batch counterpart of :meth:`predict`: the same distribution, other draws (one
        uniform per row from this policy's generator)."""
        legal = np.asarray(masks, dtype=bool)
        n_legal = legal.sum(axis=1)
        pick = np.floor(self.rng.random(len(legal)) * n_legal).astype(np.int64)  # the pick-th legal
        rank = np.cumsum(legal, axis=1) - 1
        hit = legal & (rank == pick[:, None])
        return np.where(n_legal > 0, hit.argmax(axis=1), 0).astype(np.int64)


def reference_policy():
    """The Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, c = 0, Eq. 6)."""
    from baselines.reference import ReferencePolicy

    return ReferencePolicy()


def load_agent(model_path: str | os.PathLike) -> tuple[Any, TrainConfig]:
    """Load ``DIR/model.zip`` and the ``DIR/config.json`` written next to it by :func:`train`,
    or a batched-PPO run (``DIR`` or ``DIR/model.pt``; :func:`baselines.training.ppo_policy.
    load_run`: the network and its :class:`~baselines.training.ppo_config.PPOConfig`).

    Nothing in the file is unpickled: the model is rebuilt from the validated config and only
    its weights are read (:func:`baselines.training.model_io.load_model`, ``torch.load`` with
    ``weights_only=True`` for both kinds of run); a file that needs more, or holds another
    network, is refused with a ``ValueError`` naming it.
    """
    from baselines.training import model_io
    from baselines.training.ppo_config import WEIGHTS_NAME

    path = FilePath(check_path("model_path", model_path))
    if path.suffix == ".pt" or (path.is_dir() and (path / WEIGHTS_NAME).is_file()):
        from baselines.training.ppo_policy import load_run

        return load_run(path)
    path, config = model_io.run_config(model_path)
    import torch

    torch.set_num_threads(1)
    data = model_io.read_regular_file(path, model_io.MAX_MODEL_BYTES, "--model")
    model = model_io.load_model(path, config, data=data)
    try:  # the steps trained, from the run's own record of this file (if it has one)
        model.num_timesteps = model_io.read_record(path, data, config)["num_timesteps"]
    except (ValueError, OSError):
        pass
    return model, config


def agent_policy(model: Any, config: Any, deterministic: bool = True, seed: int | None = 0):
    """The :func:`evaluate_policy` policy of a model of :func:`load_agent`: an
    :class:`SB3Policy`, or a :class:`~baselines.training.ppo_policy.BatchedPPOPolicy` for a
    batched-PPO network."""
    from baselines.training.ppo_config import PPOConfig

    if isinstance(config, PPOConfig):
        from baselines.training.ppo_policy import BatchedPPOPolicy

        return BatchedPPOPolicy(model, config, deterministic=deterministic, seed=seed)
    return SB3Policy(model, deterministic=deterministic, seed=seed)
