"""RLlib engine of ``uavthreat train --engine rllib``: multi-agent PPO with one shared policy.

The PettingZoo environment (:mod:`uavthreat_env.envs.pettingzoo_env`) reaches RLlib's multi-agent API through
RLlib's own :class:`ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv`, with two thin
layers and no second copy of the dynamics:

* :class:`FlatObservation`, a PettingZoo wrapper that turns each agent's observation dict into
  one float32 vector, ``observation`` (flattened) followed by ``action_mask`` (as 0/1), by
  :func:`flat_observation`; the :meth:`RLlibPolicy.predict` adapter calls the same function,
  so training and evaluation see the same input. RLlib's default PPO module is an MLP that
  needs a flat Box; the mask is an input feature (a masked move is legal in the environment:
  the UAV stays in its cell and is exposed again, so the policy learns to avoid it).
* ``ParallelPettingZooEnv`` sets ``__all__`` when every agent of the *last step* is
  terminated, or every one truncated. A step in which one UAV arrives while the others are
  truncated by the time limit is neither: RLlib 2.60's ``MultiAgentEpisode`` then ends the
  episode by itself, as *terminated*. The subclass made by :func:`make_rllib_env` says what
  happened: the episode ends when no agent is left in ``env.agents``, terminated if every
  agent of its last step was, truncated otherwise.

PPO configuration (:func:`ppo_config`; RLlib's new API stack: RLModule, Learner, EnvRunners)
-------------------------------------------------------------------------------------------
==============================  =============================================================
policies                        one module ``"shared"``; every UAV maps to it (parameter
                                sharing, decentralised execution as in the SB3 baselines)
model                           MLP ``hidden`` = (64, 64), tanh, separate value network
``train_batch_size_per_learner``  2000 agent steps per iteration
``minibatch_size`` / epochs     250 / 5
``lr``, ``gamma``, ``lambda_``  3e-4, 0.99, 0.95
``clip_param``                  0.2
``entropy_coeff``               0.01 (a small bonus: 8 moves, most of them useless)
``num_env_runners``             ``--num-env-runners N`` sampling actors (0 = sample in the
                                driver); one learner in the driver process
observation / reward            ``"local"`` window (same size on every map), ``individual``
                                reward (+1 on arrival) with ``step_cost`` 0.01 per step
                                (:data:`RLLIB_SIM`; the env config is the SimConfig)
==============================  =============================================================

Outputs of :func:`run` in ``--out``: ``checkpoint/`` (``Algorithm.save_to_path``; the shared
module alone loads with :meth:`RLlibPolicy.from_checkpoint`), ``rllib_config.json`` (enough to
rebuild the environment), ``rllib_log.csv`` (one row per iteration) and
``rllib_eval.json`` (the final evaluation through
:func:`uavthreat_env.evaluation.evaluate_policy`).

Ray is imported inside the functions only: ``import baselines.training.rllib_engine`` works without it,
and nothing of Ray is imported by the rest of the package.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pettingzoo.utils.wrappers import BaseParallelWrapper

from baselines.training.sim_options import check_sim_gamma, init_with_sim
from uavthreat_env.config import SimConfig
from uavthreat_env.validation import check_int, check_real, is_int

__all__ = [
    "RLlibTrainConfig",
    "RLlibTrainResult",
    "RLlibPolicy",
    "FlatObservation",
    "flat_observation",
    "make_rllib_env",
    "ppo_config",
    "train_rllib",
    "train_and_evaluate",
    "ENV_NAME",
    "MODULE_ID",
    "RLLIB_SIM",
]

ENV_NAME = "uavthreat-rllib"  # the name registered with ray.tune.registry.register_env
MODULE_ID = "shared"  # the one policy every UAV maps to


def _require_ray() -> None:
    try:
        import ray  # noqa: F401
        import ray.rllib  # noqa: F401
    except ImportError:
        raise ValueError(
            "--engine rllib needs Ray RLlib, which is not installed here: pip install -c "
            "constraints.txt -e '.[ray]' (or use .venv-ray, made by `make test-ray`)."
        ) from None


# ----------------------------------------------------------------------------- config
#: The simulation defaults of the RLlib engine: 2 UAVs, a 5 x 5 local window, step cost 0.01.
RLLIB_SIM = SimConfig(
    n_uavs=2,
    observation="local",
    local_size=5,
    max_cycles=30,  # [steps]
    reward_weights={"step_cost": 0.01},  # [reward per step]
)


@dataclass(frozen=True, init=False)
class RLlibTrainConfig:
    """Environment and PPO settings of one RLlib training run (see the module docstring).

    ``sim`` holds the simulation options (default :data:`RLLIB_SIM`), read as ``cfg.sim.n_uavs``;
    SimConfig fields given as keywords override it (``RLlibTrainConfig(n_uavs=1, max_cycles=None)``).
    """

    scenario: str = "tiny"
    scenario_kwargs: Mapping[str, Any] = field(default_factory=dict)
    sim: SimConfig = RLLIB_SIM
    timesteps: int = 20000  # [agent steps sampled]
    num_env_runners: int = 1
    train_batch_size: int = 2000  # [agent steps per iteration]
    minibatch_size: int = 250
    num_epochs: int = 5
    lr: float = 3e-4
    gamma: float = 0.99
    lambda_: float = 0.95
    clip_param: float = 0.2
    entropy_coeff: float = 0.01
    hidden: tuple[int, ...] = (64, 64)
    seed: int = 0

    def __init__(self, sim: SimConfig | None = None, **kwargs: Any) -> None:
        init_with_sim(self, sim, kwargs)

    def __post_init__(self) -> None:
        if self.sim.n_uavs is None:
            raise ValueError("n_uavs=None: an RLlib run needs a team size, give an int >= 1.")
        for name in ("timesteps", "train_batch_size", "minibatch_size", "num_epochs"):
            check_int(name, getattr(self, name), 1)
        check_int(
            "num_env_runners",
            self.num_env_runners,
            0,
            hint="give an int >= 0 (0 = sample in the driver process)",
        )
        if self.minibatch_size > self.train_batch_size:
            raise ValueError(
                f"minibatch_size={self.minibatch_size} exceeds train_batch_size="
                f"{self.train_batch_size}: give a minibatch no larger than the batch."
            )
        for name in ("lr", "gamma", "lambda_", "clip_param"):
            v = check_real(name, getattr(self, name), 0.0, hint="give a finite number > 0")
            if v <= 0.0:
                raise ValueError(f"{name}={v!r} must be a finite number > 0.")
        if not self.hidden or not all(is_int(h) and h >= 1 for h in self.hidden):
            raise ValueError(f"hidden={self.hidden!r} must be a non-empty tuple of ints >= 1.")
        check_int("seed", self.seed, 0, hint="give a training seed, an int >= 0")
        check_sim_gamma(self.sim, self.gamma, "gamma")

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``uavthreat_env.parallel_env`` for this run (the RLlib
        ``env_config``): the scenario, its parameters and the SimConfig, with the learner's
        discount (the progress shaping's)."""
        return {
            "scenario": self.scenario,
            "scenario_kwargs": dict(self.scenario_kwargs) or None,
            "config": self.sim.replace(gamma=self.gamma),
        }

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["scenario_kwargs"] = dict(self.scenario_kwargs)
        d["sim"] = self.sim.to_dict()
        d["hidden"] = list(self.hidden)
        return d


# ------------------------------------------------------------------------ environment
def flat_observation(observation: Mapping[str, Any] | NDArray) -> NDArray[np.float32]:
    """One agent's observation dict as a float32 vector: ``observation`` then ``action_mask``.

    An array is taken as already flat and returned as float32.
    """
    if isinstance(observation, Mapping):
        try:
            obs, mask = observation["observation"], observation["action_mask"]
        except KeyError:
            raise ValueError(
                f"observation has keys {sorted(observation)}: expected 'observation' and "
                "'action_mask' (an agent's observation of uavthreat_env.parallel_env)."
            ) from None
        return np.concatenate(
            [np.asarray(obs, dtype=np.float32).ravel(), np.asarray(mask, dtype=np.float32)]
        )
    return np.asarray(observation, dtype=np.float32).ravel()


class FlatObservation(BaseParallelWrapper):
    """PettingZoo ParallelEnv wrapper: every observation through :func:`flat_observation`."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        from gymnasium.spaces import Box

        self._spaces = {}
        for agent in env.possible_agents:
            space = env.observation_space(agent)
            n = int(np.prod(space["observation"].shape)) + int(space["action_mask"].shape[0])
            low = np.concatenate(
                [np.ravel(space["observation"].low), np.zeros(space["action_mask"].shape)]
            ).astype(np.float32)
            high = np.concatenate(
                [np.ravel(space["observation"].high), np.ones(space["action_mask"].shape)]
            ).astype(np.float32)
            self._spaces[agent] = Box(low, high, (n,), np.float32)

    def observation_space(self, agent: str):
        return self._spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return {a: flat_observation(o) for a, o in obs.items()}, infos

    def step(self, actions: dict[str, Any]):
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return {a: flat_observation(o) for a, o in obs.items()}, rewards, terms, truncs, infos


@lru_cache(maxsize=1)
def _rllib_env_class() -> type:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    class UAVThreatRLlibEnv(ParallelPettingZooEnv):
        """``ParallelPettingZooEnv`` whose episode ends when no UAV is left flying."""

        def step(self, action_dict):
            obs, rewards, terms, truncs, infos = self.par_env.step(action_dict)
            over = not self.par_env.agents
            terms["__all__"] = over and all(terms.values())
            truncs["__all__"] = over and not terms["__all__"]
            return obs, rewards, terms, truncs, infos

    return UAVThreatRLlibEnv


def make_rllib_env(env_config: Mapping[str, Any] | None = None):
    """The RLlib multi-agent env: ``ParallelPettingZooEnv(FlatObservation(parallel_env(...)))``.

    ``env_config`` holds the keyword arguments of ``uavthreat_env.parallel_env`` (as
    :meth:`RLlibTrainConfig.env_kwargs`); RLlib passes it to every EnvRunner.
    """
    _require_ray()
    import uavthreat_env

    kwargs = {k: v for k, v in dict(env_config or {}).items() if v is not None}
    if isinstance(kwargs.get("config"), Mapping):  # a SimConfig that went through JSON
        kwargs["config"] = SimConfig.from_dict(kwargs["config"])
    return _rllib_env_class()(FlatObservation(uavthreat_env.parallel_env(**kwargs)))


def ppo_config(cfg: RLlibTrainConfig):
    """The documented PPO configuration (module docstring) as an RLlib ``PPOConfig``."""
    _require_ray()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_rllib_env)
    model = {"fcnet_hiddens": list(cfg.hidden), "fcnet_activation": "tanh"}
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=cfg.env_kwargs())
        .multi_agent(
            policies={MODULE_ID},
            policy_mapping_fn=_shared_policy,
        )
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={MODULE_ID: RLModuleSpec(model_config=model)}
            )
        )
        .env_runners(
            num_env_runners=cfg.num_env_runners,
            num_envs_per_env_runner=1,
            rollout_fragment_length="auto",
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=cfg.train_batch_size,
            minibatch_size=cfg.minibatch_size,
            num_epochs=cfg.num_epochs,
            lr=cfg.lr,
            gamma=cfg.gamma,
            lambda_=cfg.lambda_,
            clip_param=cfg.clip_param,
            entropy_coeff=cfg.entropy_coeff,
        )
        .debugging(seed=cfg.seed, log_level="ERROR")
        .reporting(metrics_num_episodes_for_smoothing=20)
    )


def _shared_policy(agent_id: Any, *args: Any, **kwargs: Any) -> str:
    return MODULE_ID  # every UAV flies the same policy


# ------------------------------------------------------------------------- the policy
class RLlibPolicy:
    """A trained RLlib module behind the ``predict(observation)`` of the evaluation module.

    ``predict`` takes one agent's observation dict of ``uavthreat_env.parallel_env`` (or its
    flat vector), and returns an int action: the most probable one when ``deterministic``,
    else a draw from the policy's distribution (with the policy's own ``rng``). With
    ``mask_actions`` the logits of masked moves are set to -inf first (a masked move only
    wastes a step).
    """

    def __init__(self, module: Any, *, mask_actions: bool = True, seed: int | None = 0) -> None:
        if not hasattr(module, "forward_inference"):
            raise ValueError(
                f"module={module!r} is not an RLlib RLModule: give algo.get_module('{MODULE_ID}') "
                "or use RLlibPolicy.from_checkpoint(path)."
            )
        self.module = module
        self.mask_actions = bool(mask_actions)
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_algorithm(cls, algo: Any, **kwargs: Any) -> RLlibPolicy:
        """The shared module of a built (trained) ``Algorithm``."""
        return cls(algo.get_module(MODULE_ID), **kwargs)

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike, **kwargs: Any) -> RLlibPolicy:
        """Load the shared module from an ``Algorithm.save_to_path`` directory (no Ray instance)."""
        _require_ray()
        from ray.rllib.core import (
            COMPONENT_LEARNER,
            COMPONENT_LEARNER_GROUP,
            COMPONENT_RL_MODULE,
        )
        from ray.rllib.core.rl_module.rl_module import RLModule

        root = FilePath(path)
        module_dir = (
            root / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE / MODULE_ID
        )
        if not module_dir.is_dir():
            raise ValueError(
                f"checkpoint {os.fspath(path)!r} has no module {MODULE_ID!r} at {module_dir}: give "
                "the checkpoint/ directory written by uavthreat train --engine rllib."
            )
        return cls(RLModule.from_checkpoint(os.fspath(module_dir)), **kwargs)

    def _logits(self, flat: NDArray[np.float32]) -> NDArray[np.float64]:
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.from_numpy(flat[None, :])})
        return out["action_dist_inputs"][0].detach().cpu().numpy().astype(np.float64)

    # The evaluation module's predict, as RandomPolicy's: SB3's other keywords (state,
    # episode_start) are accepted and unused, a module without memory has no use for them.
    def predict(self, observation: Any, deterministic: bool = True, **_: Any) -> tuple[int, None]:
        flat = flat_observation(observation)
        logits = self._logits(flat)
        if self.mask_actions and isinstance(observation, Mapping):
            mask = np.asarray(observation["action_mask"], dtype=bool)
            if mask.any():
                logits = np.where(mask, logits, -np.inf)
        if deterministic:
            return int(np.argmax(logits)), None
        p = np.exp(logits - logits.max())
        p /= p.sum()
        return int(self.rng.choice(p.size, p=p)), None


# --------------------------------------------------------------------------- training
@dataclass
class RLlibTrainResult:
    """A finished training: the algorithm (still built), its log and the checkpoint path."""

    algo: Any
    history: list[dict[str, Any]]
    checkpoint: str | None
    seconds: float

    @property
    def policy(self) -> RLlibPolicy:
        return RLlibPolicy.from_algorithm(self.algo)


def _metric(result: Mapping[str, Any], *keys: str) -> float:
    cur: Any = result
    for k in keys:
        if not isinstance(cur, Mapping) or k not in cur:
            return float("nan")
        cur = cur[k]
    try:
        return float(cur)
    except (TypeError, ValueError):
        return float("nan")


def train_rllib(
    cfg: RLlibTrainConfig,
    *,
    out_dir: str | os.PathLike | None = None,
    max_seconds: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> RLlibTrainResult:
    """Train PPO until ``cfg.timesteps`` agent steps are sampled (or ``max_seconds`` passed).

    Uses the Ray instance already initialised in this process, or starts a local one (and
    leaves it running for the caller's later use; :func:`run` shuts it down). ``out_dir``
    gets the checkpoint. The returned ``algo`` must be stopped by the caller
    (``result.algo.stop()``).
    """
    _require_ray()
    import ray

    if not ray.is_initialized():
        ray.init(include_dashboard=False, logging_level="WARNING")
    t0 = time.perf_counter()
    algo = ppo_config(cfg).build_algo()
    history: list[dict[str, Any]] = []
    try:
        while True:
            res = algo.train()
            row = {
                "iteration": len(history) + 1,
                "agent_steps": _metric(res, "env_runners", "num_agent_steps_sampled_lifetime"),
                "env_steps": _metric(res, "env_runners", "num_env_steps_sampled_lifetime"),
                "episode_return_mean": _metric(res, "env_runners", "episode_return_mean"),
                "episode_len_mean": _metric(res, "env_runners", "episode_len_mean"),
                "seconds": time.perf_counter() - t0,
            }
            if math.isnan(row["agent_steps"]):  # older key layouts: fall back to env steps
                row["agent_steps"] = row["env_steps"]
            history.append(row)
            if progress is not None:
                progress(
                    f"iteration {row['iteration']}: {row['agent_steps']:.0f} agent steps, "
                    f"return {row['episode_return_mean']:.3f}, {row['seconds']:.1f} s"
                )
            if row["agent_steps"] >= cfg.timesteps:
                break
            if max_seconds is not None and row["seconds"] >= max_seconds:
                break
        checkpoint = None
        if out_dir is not None:
            path = FilePath(out_dir) / "checkpoint"
            checkpoint = str(algo.save_to_path(os.fspath(path.resolve())))
    except BaseException:
        algo.stop()
        raise
    return RLlibTrainResult(algo, history, checkpoint, time.perf_counter() - t0)


# ---------------------------------------------------------------------------- a whole run
def train_and_evaluate(
    cfg: RLlibTrainConfig,
    out: str | os.PathLike,
    *,
    eval_episodes: int = 200,
    address: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], Any]:
    """Train ``cfg`` (in a new local Ray instance, or on the cluster at ``address``), write
    ``rllib_config.json``, ``rllib_log.csv`` and ``rllib_eval.json`` into ``out``, evaluate the
    policy on ``eval_episodes`` episodes apart from the training ones; return the summary and
    the :class:`~uavthreat_env.report.MissionReport`."""
    _require_ray()
    import ray

    from uavthreat_env.atomic import prepare_out_dir, write_csv, write_json
    from uavthreat_env.evaluation import evaluate_policy

    out_dir = prepare_out_dir(out)
    check_int("eval_episodes", eval_episodes, 1)
    write_json(out_dir / "rllib_config.json", {"engine": "rllib", **cfg.to_dict()})
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "WARNING"}
        if address:
            kwargs["address"] = address
        ray.init(**kwargs)
    try:
        result = train_rllib(cfg, out_dir=out_dir, progress=progress)
        try:
            write_csv(out_dir / "rllib_log.csv", result.history)
            env_kwargs = {k: v for k, v in cfg.env_kwargs().items() if v is not None}
            report = evaluate_policy(
                env_kwargs.pop("scenario"),
                result.policy,
                eval_episodes,
                seed=cfg.seed + 1_000_000,  # evaluation episodes apart from training ones
                progress=False,
                **env_kwargs,
            )
        finally:
            result.algo.stop()
    finally:
        if started:
            ray.shutdown()
    summary = {
        "engine": "rllib",
        "checkpoint": result.checkpoint,
        "agent_steps": result.history[-1]["agent_steps"],
        "iterations": len(result.history),
        "train_seconds": result.seconds,
        "evaluation": report.to_dict(),
    }
    write_json(out_dir / "rllib_eval.json", summary)
    return summary, report
