"""A trained batched-PPO network as a policy, and its run directory on disk.

:class:`BatchedPPOPolicy` has the ``predict(observation)`` of the
:class:`~uavthreat_env.evaluation.Policy` protocol (as :class:`baselines.agents.SB3Policy`), so
:func:`uavthreat_env.evaluation.evaluate_policy` flies it like any other agent, and the
``act_batch`` of :func:`uavthreat_env.batch_evaluation.evaluate_policy_batched` (many episodes
of a map in one simulator).

A run directory holds ``config.json`` (:meth:`PPOConfig.to_dict`) and ``model.pt``, the network's
``state_dict`` as a plain dict of tensors (:func:`save_run`). :func:`load_run` validates the
config, rebuilds the network from it and loads the weights with ``torch.load(...,
weights_only=True)``: nothing else is unpickled, so a foreign file cannot run code.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path as FilePath
from typing import Any

import numpy as np
import torch

from baselines.files import read_regular_file
from baselines.observed import predict_by_batch
from baselines.training.ppo_config import CONFIG_NAME, WEIGHTS_NAME, PPOConfig
from baselines.training.ppo_networks import make_network, masked_logits
from uavthreat_env.atomic import atomic_write, write_json
from uavthreat_env.observations import observation_box
from uavthreat_env.sim import BatchSim, resolve_scenario

__all__ = ["BatchedPPOPolicy", "save_run", "load_run", "network_for"]

#: The largest ``config.json`` and ``model.pt`` a run may hold [bytes] (read whole, never a FIFO).
MAX_CONFIG_BYTES = 1 << 20
MAX_WEIGHTS_BYTES = 1 << 30


class BatchedPPOPolicy:
    """The actor of a batched-PPO network as a team policy (parameter sharing).

    ``predict`` takes the ParallelEnv's ``{agent: {"observation", "action_mask"}}`` (or one
    agent's dict) and returns ``({agent: action}, None)``: one forward pass for the team. The
    MAPPO critic is not needed to act. ``deterministic=True`` takes the most probable legal
    action; ``False`` samples the policy with this object's own generator (``seed``). Masked
    moves are never chosen when the run trained with ``mask_actions``.
    """

    team_policy = True

    def __init__(
        self,
        model: torch.nn.Module,
        config: PPOConfig,
        deterministic: bool = True,
        seed: int | None = 0,
    ) -> None:
        self.model = model
        self.config = config
        self.deterministic = bool(deterministic)
        self.rng = np.random.default_rng(seed)

    def action_probabilities(self, obs: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        """(N, A) action probabilities of (N, *obs) observations."""
        self.model.eval()
        with torch.no_grad():
            logits = self.model.logits(torch.as_tensor(np.asarray(obs, dtype=np.float32)))
            m = None
            if mask is not None and self.config.mask_actions:
                m = torch.as_tensor(np.asarray(mask, dtype=bool))
                m = m | ~m.any(dim=1, keepdim=True)  # no legal move: any
            return torch.softmax(masked_logits(logits, m), dim=-1).numpy().astype(np.float64)

    def predict(self, observation: Any, deterministic: bool | None = None, **_: Any):
        return predict_by_batch(observation, self.act_batch, masks=None)

    def act_batch(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """(N,) actions of (N, *obs) observations of any UAVs of any episodes, with their (N, A)
        masks (the batch policy of :func:`uavthreat_env.batch_evaluation.
        evaluate_policy_batched`): the most probable legal action, or a sample (module doc)."""
        probs = self.action_probabilities(observations, masks)
        if self.deterministic:
            return probs.argmax(axis=1).astype(np.int64)
        cum = np.cumsum(probs, axis=1)
        u = self.rng.random((len(probs), 1)) * cum[:, -1:]
        return np.minimum((cum < u).sum(axis=1), probs.shape[1] - 1).astype(np.int64)


def network_for(config: PPOConfig) -> torch.nn.Module:
    """A fresh network of ``config``'s shape (observation, actions, state, team size), built
    from the mission without training anything."""
    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    sc = resolve_scenario(config.scenario, **params)
    sim = config.eval_sim()  # no shaping terms: the shapes only
    probe = BatchSim(sc, 1, config=sim)
    box = observation_box(sim.observation, sc.grid, sim.local_size, sim.kinematics)
    m = probe.n_uavs
    state_shape = (2 + m, sc.grid.rows, sc.grid.cols)
    return make_network(config, tuple(box.shape), int(probe.n_actions), state_shape, m)


def save_run(out: str | os.PathLike, config: PPOConfig, model: torch.nn.Module) -> FilePath:
    """Write ``config.json`` and ``model.pt`` (a ``state_dict`` of tensors) into ``out``."""
    path = FilePath(out)
    path.mkdir(parents=True, exist_ok=True)
    write_json(path / CONFIG_NAME, config.to_dict())
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    buf = io.BytesIO()
    torch.save(state, buf)
    with atomic_write(path / WEIGHTS_NAME, "wb") as f:
        f.write(buf.getvalue())
    return path / WEIGHTS_NAME


def load_run(model_path: str | os.PathLike) -> tuple[torch.nn.Module, PPOConfig]:
    """The network and config of a run directory (or its ``model.pt``), validated (module doc)."""
    path = FilePath(model_path)
    if path.is_dir():
        path = path / WEIGHTS_NAME
    cfg_path = path.parent / CONFIG_NAME
    if not path.is_file() or not cfg_path.is_file():
        raise ValueError(
            f"--model {os.fspath(model_path)!r}: expected a run directory with {WEIGHTS_NAME} "
            f"and {CONFIG_NAME} written by 'uavthreat train --engine batched'."
        )
    text = read_regular_file(cfg_path, MAX_CONFIG_BYTES, "config", error=ValueError)
    try:
        data = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{os.fspath(cfg_path)!r} is not a JSON config: {exc}") from None
    config = PPOConfig.from_dict(data)
    model = network_for(config)
    raw = read_regular_file(path, MAX_WEIGHTS_BYTES, "weights", error=ValueError)
    try:
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # a foreign or corrupt file: weights_only refuses to run code
        raise ValueError(
            f"cannot load the weights {os.fspath(path)!r}: it is not a torch state_dict saved "
            f"by a batched-PPO run ({type(exc).__name__}: {str(exc)[:200]}); train the run again "
            "or give the directory of another run."
        ) from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{os.fspath(path)!r} is not a state_dict of tensors.")
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(
            f"{os.fspath(path)!r} does not fit the network of {os.fspath(cfg_path)!r}: {exc}"
        ) from None
    model.eval()
    return model, config
