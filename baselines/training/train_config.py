"""The settings of a ``uavthreat train`` run: :class:`TrainConfig` and the default hyperparameters.

A :class:`TrainConfig` carries the simulation options as one validated
:class:`~uavthreat_env.config.SimConfig` (``config.sim``), passed down unchanged to the training
env (:class:`baselines.training.vec_env.UAVVecEnv`) and, with the shaping terms off, to the evaluation
env. The flat option names of earlier runs (``n_uavs``, ``observation``, ``local_size``,
``reward``, ``k``, ``step_cost``, ``progress_reward``, ``progress``, ``exposure_cost``,
``max_cycles``) are accepted by the constructor and readable as attributes; they read and
write ``config.sim``. ``config.json`` (:meth:`TrainConfig.to_dict`) stores the SimConfig under
``"sim"`` (version 2); version 1 files (flat fields, written before the SimConfig) still load.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from baselines.files import read_regular_file
from baselines.training.hyperparameters import (
    HP_RANGES,
    SB3_PPO_RANGES,
    SettingError,
    check_setting,
)
from baselines.training.sim_options import IMAGE_OBSERVATIONS, RunConfig, short
from uavthreat_env.config import SimConfig
from uavthreat_env.validation import check_int, check_path

__all__ = [
    "ALGOS",
    "algo_class",
    "CONFIG_NAME",
    "MODEL_NAME",
    "TRAIN_SIM",
    "POLICIES",
    "GRID_POLICIES",
    "IMAGE_OBSERVATIONS",
    "IMITATION_DEFAULTS",
    "RANDOM_MAP_SCENARIOS",
    "DEFAULT_TRAIN_SEEDS",
    "DEFAULT_EVAL_SEEDS",
    "TrainConfig",
    "default_hyperparameters",
    "read_config_json",
]

ALGOS = ("ppo", "maskable-ppo", "dqn", "bc", "dagger", "bc+ppo")
#: ``--policy`` names (:mod:`baselines.training.learners`); the map-wide ones read an image observation,
#: one of :data:`IMAGE_OBSERVATIONS` (``team-planner-vin``: ``grid`` only).
POLICIES = ("mlp", "cnn", "planner-vin", "vin", "team-planner-vin")
GRID_POLICIES = ("cnn", "planner-vin", "vin", "team-planner-vin")
#: Scenarios whose factory draws a random map from ``seed``: their defaults train on a seed
#: range and evaluate on disjoint held-out maps (:func:`random_map_defaults`).
RANDOM_MAP_SCENARIOS = ("random-areas",)
#: The default seed ranges of random-map runs: training maps and held-out evaluation maps.
DEFAULT_TRAIN_SEEDS = (0, 100_000)
DEFAULT_EVAL_SEEDS = (1_000_000, 1_000_200)
#: Imitation settings (``--hp``) of ``bc``, ``dagger`` and ``bc+ppo`` (module doc of
#: :mod:`uavthreat.cli.train`): DAgger rounds, maps flown per round, episodes per map in
#: round 0 (the expert, ``expert_noise`` random moves) and later rounds (the policy), BC
#: epochs / step size / minibatch per round, the expert's per-move constant c (Eq. 7), the
#: team expert's §7 penalty on earlier UAVs' paths (0: every UAV on one route; ignored for
#: one UAV), the share of the budget that ``bc+ppo`` gives to cloning and the action head of
#: ``planner-vin`` (``"q"``: ``-(Q - min Q) / T``, the same on maps of any size; ``"linear"``:
#: the head of earlier runs, :class:`~baselines.networks.planner_vin.PlannerPolicy`;
#: ``team-planner-vin`` keeps ``"linear"`` unless the option is given).
IMITATION_DEFAULTS: dict[str, Any] = dict(
    rounds=4,
    maps_per_round=50,
    episodes_first=8,
    episodes_later=3,
    expert_noise=0.2,
    bc_epochs=2,
    bc_learning_rate=3e-3,
    bc_batch_size=256,
    expert_c=0.05,
    expert_penalty=1.0,
    imitation_fraction=0.5,
    planner_head="q",
)
CONFIG_NAME = "config.json"
MODEL_NAME = "model.zip"
FORMAT = "uavthreat-train-config"
VERSION = 2

#: The simulation defaults of ``uavthreat train`` (module doc of :mod:`baselines.train`): one
#: UAV, the ``local`` observation, progress shaping 0.5 on the hop potential, exposure cost 1.
TRAIN_SIM = SimConfig(
    n_uavs=1,
    observation="local",
    reward_weights={"arrival": 1.0, "step_cost": 0.0, "progress": 0.5, "exposure": 1.0},
)


def default_hyperparameters(algo: str, observation: str = "local") -> dict[str, Any]:
    """The documented defaults (module doc) of ``algo``: keyword arguments of the SB3 class,
    plus :data:`IMITATION_DEFAULTS` for the imitation algorithms (their model is a PPO)."""
    if algo in ("bc", "dagger", "bc+ppo"):
        return {**default_hyperparameters("ppo", observation), **IMITATION_DEFAULTS}
    # The PPO and DQN tables and IMITATION_DEFAULTS are alike in shape only (name=value
    # settings of different algorithms): kept apart.
    if algo in ("ppo", "maskable-ppo"):
        hp: dict[str, Any] = dict(
            n_steps=32,
            batch_size=256,
            n_epochs=10,
            learning_rate=1e-3,
            gamma=0.99,
            gae_lambda=0.95,
            ent_coef=0.01,
            clip_range=0.2,
        )
    elif algo == "dqn":
        hp = dict(
            learning_rate=5e-4,
            buffer_size=100_000,
            learning_starts=5_000,
            batch_size=128,
            train_freq=1,
            gradient_steps=1,
            target_update_interval=2_000,
            exploration_fraction=0.3,
            exploration_final_eps=0.05,
            gamma=0.99,
        )
    else:
        raise ValueError(f"algo={algo!r} is unknown: use one of {ALGOS}.")
    return hp


#: Largest ``config.json`` read [bytes] (one is about 1 kB).
MAX_CONFIG_BYTES = 1 << 20


def read_config_json(path: FilePath, missing: str, context: str = "") -> Any:
    """The JSON of a run's ``config.json`` at ``path``. ``ValueError`` (its message begins
    with ``context``, e.g. ``"--resume: "``, and names the file) when the file is missing
    (``missing`` says what to give instead), is not a regular file (a FIFO is not opened, so
    it cannot hang), is larger than :data:`MAX_CONFIG_BYTES`, is not UTF-8, or is not valid
    JSON (nested too deeply, a number of too many digits)."""
    name = os.fspath(path)
    if not os.path.lexists(name):
        raise ValueError(f"{context}{name!r} is missing: {missing}")
    try:
        raw = read_regular_file(path, MAX_CONFIG_BYTES)
    except ValueError as exc:
        raise ValueError(f"{context}{' '.join(str(exc).split()).rstrip('.')}: {missing}") from None
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{context}{name!r} is not UTF-8 text ({exc.reason} at byte {exc.start}): {missing}"
        ) from None
    except RecursionError:
        raise ValueError(f"{context}{name!r} is nested too deeply to be a config.") from None
    except ValueError as exc:  # JSONDecodeError, or an integer of too many digits
        raise ValueError(f"{context}{name!r} is not valid JSON: {exc}") from None


def _check_net_arch(arch: object) -> None:
    """SB3's ``net_arch``: a list of layer widths, or ``{"pi": [...], "vf": [...]}``."""
    if arch is None:
        return

    def widths(value: object) -> bool:
        return isinstance(value, (list, tuple)) and all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in value
        )

    if not (
        widths(arch)
        or isinstance(arch, dict)
        and set(arch) <= {"pi", "vf"}
        and all(widths(v) for v in arch.values())
    ):
        raise SettingError(
            "hyperparameters['net_arch']",
            arch,
            "is not a list of layer widths (ints >= 1) nor a dict {'pi': [...], 'vf': [...]} "
            "of them: e.g. [64, 64].",
            key="net_arch",
        )


@dataclass(frozen=True, init=False)
class TrainConfig(RunConfig):
    """Everything a training run needs; saved as ``config.json`` next to the model.

    The fields of :class:`~baselines.training.sim_options.RunConfig` (``sim`` default
    :data:`TRAIN_SIM`; any SimConfig field given as a keyword overrides it:
    ``TrainConfig(n_uavs=3, reward="at_least_k", k=2)``), and ``checkpoint_every`` [agent-steps],
    ``hyperparameters`` (they override :func:`default_hyperparameters`; each one within its
    row of :data:`~baselines.training.hyperparameters.HP_RANGES`, else a
    :class:`~baselines.training.hyperparameters.SettingError` naming ``hyperparameters[KEY]``)
    and ``init_from`` (a run whose weights PPO starts from).
    """

    # The defaults of a `uavthreat train` run. RunConfig leaves these to each kind of run:
    # PPOConfig's lines are alike in shape (the same fields, other values).
    scenario: str = "paper"
    sim: SimConfig = TRAIN_SIM
    timesteps: int = 300_000
    n_episodes: int = 16
    eval_every: int = 50_000
    eval_episodes: int = 100
    checkpoint_every: int | None = None
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    init_from: str | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        if self.checkpoint_every is not None:  # 0 would read as "every eval_every" (trainer)
            put(self, "checkpoint_every", check_int("checkpoint_every", self.checkpoint_every, 1))
        if self.init_from is not None:
            put(self, "init_from", check_path("init_from", self.init_from))
        if not isinstance(self.hyperparameters, dict):
            raise ValueError(
                f"hyperparameters={self.hyperparameters!r} is not a dict: give "
                "{name: value}, e.g. {'learning_rate': 3e-4} (or leave it out)."
            )
        _check_net_arch(self.hyperparameters.get("net_arch"))
        self._check_run(ALGOS, POLICIES, "drop --set seed=...")
        if self.policy in GRID_POLICIES and self.sim.observation not in IMAGE_OBSERVATIONS:
            raise ValueError(
                f"policy={self.policy!r} reads the whole map and needs observation='grid' or "
                f"'egocentric', not {self.sim.observation!r}: give --observation grid or "
                "egocentric (or leave it out)."
            )
        if self.policy == "team-planner-vin" and self.sim.observation != "grid":
            raise ValueError(
                f"policy='team-planner-vin' places the team's §7 penalties on the map's own "
                f"cells and needs observation='grid', not {self.sim.observation!r}: give "
                "--observation grid (or leave it out)."
            )
        if self.sim.kinematics == "turn-limited" and (
            self.policy == "team-planner-vin"
            or (self.policy == "planner-vin" and self.sim.observation != "grid")
        ):
            raise ValueError(
                f"policy={self.policy!r} with observation={self.sim.observation!r} under "
                "kinematics='turn-limited': the heading-aware network (planner-vin on the "
                "(cell, heading) states) reads the 'grid' observation and plans each UAV on its "
                "own; give --policy planner-vin --observation grid (or leave them out)."
            )
        if self.policy in ("planner-vin", "vin", "team-planner-vin") and self.algo in (
            "dqn",
            "maskable-ppo",
        ):
            raise ValueError(
                f"policy={self.policy!r} is an actor-critic policy: use --algo ppo, bc, dagger "
                f"or bc+ppo, not {self.algo!r}."
            )
        unknown = set(self.hyperparameters) - set(default_hyperparameters(self.algo))
        extra_ok = {"net_arch", "features_dim", "max_grad_norm"}
        if self.algo != "dqn":  # DQN has no value loss
            extra_ok.add("vf_coef")
        if self.init_from is not None and self.algo not in ("ppo", "maskable-ppo"):
            raise ValueError(
                f"init_from={self.init_from!r} starts PPO from a run's weights: use --algo ppo "
                f"or maskable-ppo, not {self.algo!r}."
            )
        if unknown - extra_ok:
            raise ValueError(
                f"hyperparameters {sorted(unknown - extra_ok)} are not known for {self.algo}: use "
                f"{sorted(set(default_hyperparameters(self.algo)) | extra_ok)}."
            )
        self._check_hyperparameters()

    def _check_hyperparameters(self) -> None:
        """Each given hyperparameter within its range (:data:`HP_RANGES`), refused as
        ``hyperparameters[KEY]`` (:class:`SettingError`, its ``key`` the KEY) before anything
        is built or written. SB3's PPO (also the model of the imitation algorithms) normalises
        advantages: it needs minibatches and rollouts of 2 transitions or more."""
        ppo_model = self.algo != "dqn"
        defaults = default_hyperparameters(self.algo, self.sim.observation)
        for key, value in self.hyperparameters.items():
            accepted = (SB3_PPO_RANGES if ppo_model else {}).get(key, HP_RANGES.get(key))
            if accepted is None:  # net_arch: the network's shape, read by SB3
                continue
            hint = f"e.g. the default {defaults[key]!r}" if key in defaults else ""
            check_setting(f"hyperparameters[{key!r}]", value, accepted, hint, key=key)
        n_envs = self.n_episodes * int(self.sim.n_uavs or 1)
        n_steps = self.hp["n_steps"] if ppo_model else None
        if n_steps is not None and n_steps * n_envs < 2:
            raise SettingError(
                "hyperparameters['n_steps']",
                n_steps,
                f"with {n_envs} sub-environment (n_episodes={self.n_episodes} x n_uavs="
                f"{self.sim.n_uavs}) makes rollouts of one transition, and PPO normalises "
                "advantages over the rollout: give n_steps >= 2 or more episodes.",
                key="n_steps",
            )

    @property
    def hp(self) -> dict[str, Any]:
        """Defaults updated by :attr:`hyperparameters`."""
        return {**default_hyperparameters(self.algo, self.sim.observation), **self.hyperparameters}

    def _learner_gamma(self) -> tuple[Any, str]:
        return self.hp["gamma"], "hyperparameters['gamma']"

    _FORMAT = FORMAT
    _VERSION = VERSION

    @classmethod
    def from_dict(cls, data: object) -> TrainConfig:
        """A config of :meth:`to_dict`: version 2 (``"sim"``) or version 1 (flat fields).

        Version 1 files keep the simulation options at the top level under their names of
        then (``step_cost``, ``progress_reward``, ``progress``, ``exposure_cost``, ...); they
        are read into ``sim``. Anything else raises ``ValueError`` naming the problem.
        """
        if not isinstance(data, dict):
            raise ValueError(
                f"config is {type(data).__name__} {short(data)}, not a JSON object: give the "
                "config.json that uavthreat train wrote."
            )
        if data.get("format", FORMAT) != FORMAT:
            raise ValueError(f"config has format {data.get('format')!r}: expected {FORMAT!r}.")
        version = data.get("version", 1)
        if type(version) is not int or version not in (1, VERSION):
            raise ValueError(
                f"config has version {short(version)}: this release reads versions 1 and {VERSION}."
            )
        data = {k: v for k, v in data.items() if k not in ("format", "version")}
        if version == 1:
            data = _from_version_1(data)
        return cls._from_fields(data)


def algo_class(algo: str):
    """The SB3 class of ``algo`` (one of :data:`ALGOS`; the imitation algorithms save a PPO)."""
    if algo in ("ppo", "bc", "dagger", "bc+ppo"):
        from stable_baselines3 import PPO

        return PPO
    if algo == "maskable-ppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "dqn":
        from stable_baselines3 import DQN

        return DQN
    raise ValueError(f"algo={algo!r} is unknown: use one of {ALGOS}.")


#: Version-1 config keys of the simulation: key -> SimConfig field (a reward term's weight
#: for the ``reward_weights`` ones).
_V1_SIM_FIELDS = {
    "n_uavs": "n_uavs",
    "observation": "observation",
    "local_size": "local_size",
    "reward": "reward",
    "k": "k",
    "max_cycles": "max_cycles",
    "progress": "progress_potential",
}
_V1_WEIGHTS = {"step_cost": "step_cost", "progress_reward": "progress", "exposure_cost": "exposure"}


def _from_version_1(data: dict[str, Any]) -> dict[str, Any]:
    """A version-1 config (simulation options at the top level) as version-2 fields."""
    out = {k: v for k, v in data.items() if k not in _V1_SIM_FIELDS and k not in _V1_WEIGHTS}
    sim = {_V1_SIM_FIELDS[k]: v for k, v in data.items() if k in _V1_SIM_FIELDS}
    weights = {_V1_WEIGHTS[k]: v for k, v in data.items() if k in _V1_WEIGHTS}
    base = TRAIN_SIM.to_dict()
    base.update(sim)
    if weights:
        base["reward_weights"] = {**TRAIN_SIM.reward_weights, **weights}
    out["sim"] = base
    return out
