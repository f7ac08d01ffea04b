"""Settings dataclasses that carry a :class:`~uavthreat_env.config.SimConfig` (``.sim``).

:class:`~baselines.training.train_config.TrainConfig`,
:class:`~baselines.training.ppo_config.PPOConfig` and
:class:`~baselines.training.rllib_engine.RLlibTrainConfig` hold their simulation options as one
SimConfig field ``sim``, read as ``config.sim.n_uavs``. Their constructors also take the
SimConfig's fields as keywords, which override ``sim``, as the environments' constructors do
(``TrainConfig(n_uavs=3)`` is ``TrainConfig(sim=TRAIN_SIM.replace(n_uavs=3))``).
:class:`RunConfig` is what the first two share: the fields of every run that trains on random
maps and evaluates on held-out ones, their checks, the evaluation env and the JSON of the
shared fields. Light on purpose: imported by the RLlib engine, which must not need
stable-baselines3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING, dataclass, field
from typing import Any, ClassVar, TypeVar

from baselines.training.hyperparameters import SEED_RANGE, check_setting
from uavthreat_env.config import SimConfig, check_options, option_names
from uavthreat_env.validation import (
    check_bool,
    check_choice,
    check_count,
    check_map_seeds,
)

__all__ = [
    "IMAGE_OBSERVATIONS",
    "RunConfig",
    "check_seed_split",
    "check_sim_gamma",
    "init_with_sim",
    "short",
]

#: The observations that are images of the map (read by the map-wide networks, ``cnn`` and up).
IMAGE_OBSERVATIONS = ("grid", "egocentric")

_Run = TypeVar("_Run", bound="RunConfig")


def short(value: object) -> str:
    """A repr of ``value`` cut to 60 characters (errors quote what a file held)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_seed_split(
    train_seeds: tuple[int, int] | None,
    eval_seeds: tuple[int, int] | None,
    scenario_kwargs: dict[str, Any],
    drop: str,
) -> None:
    """Check checked ``(lo, hi)`` seed ranges of training and held-out maps as a pair: both or
    neither, disjoint, and no fixed ``seed`` among ``scenario_kwargs`` (``drop`` ends that
    error: how the caller's user removes it)."""
    tr, ev = train_seeds, eval_seeds
    if (tr is None) != (ev is None):
        raise ValueError(
            f"train_seeds={tr} and eval_seeds={ev}: give both (random maps, held-out "
            "evaluation maps) or neither (one fixed map)."
        )
    if tr is not None and ev is not None and tr[0] < ev[1] and ev[0] < tr[1]:
        raise ValueError(
            f"train_seeds={tr} and eval_seeds={ev} overlap: held-out maps must not be "
            "trained on; give disjoint ranges."
        )
    if tr is not None and "seed" in scenario_kwargs:
        raise ValueError(
            "scenario_kwargs has 'seed' and train_seeds is set: the maps' seeds come from "
            f"the seed ranges; {drop}."
        )


def init_with_sim(obj: Any, sim: SimConfig | None, kwargs: dict[str, Any]) -> None:
    """``__init__`` of a frozen dataclass with a ``sim`` field: the other fields from
    ``kwargs`` (or their defaults), ``sim`` = ``sim`` (default: the field's default) overridden
    by the SimConfig options among ``kwargs``; then ``__post_init__``. Unknown names raise
    :class:`~uavthreat_env.config.UnknownOptionError` (a ``TypeError``, as a generated
    ``__init__`` would raise)."""
    # a name that is a field of the run and a SimConfig option (``gamma``) is the run's field
    fields = {f.name for f in dataclasses.fields(obj)}
    names = option_names() - fields
    sim_options = {k: kwargs.pop(k) for k in list(kwargs) if k in names}
    for f in dataclasses.fields(obj):
        if f.name == "sim":
            default_sim = f.default
            continue
        if f.name in kwargs:
            value = kwargs.pop(f.name)
        elif f.default is not MISSING:
            value = f.default
        else:
            value = f.default_factory()  # type: ignore[misc]
        object.__setattr__(obj, f.name, value)
    if kwargs:
        check_options(kwargs, fields | names, type(obj).__name__)
    object.__setattr__(
        obj, "sim", SimConfig.build(default_sim if sim is None else sim, **sim_options)
    )
    post = getattr(obj, "__post_init__", None)
    if post is not None:
        post()


def _json_value(value: Any) -> Any:
    """A field's value as :meth:`RunConfig.to_dict` writes it."""
    if isinstance(value, SimConfig):
        return value.to_dict()
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, dict):
        return dict(value)
    return value


#: SimConfig's default discount: a run's ``sim`` that keeps it takes the learner's.
_SIM_GAMMA = SimConfig().gamma


def check_sim_gamma(sim: SimConfig, gamma: float, where: str) -> None:
    """ValueError unless ``sim``'s discount is the learner's ``gamma`` (named ``where``) or
    SimConfig's default: the run's env gets the learner's, as the progress shaping
    ``gamma Phi(s') - Phi(s)`` must discount as the learner does, so another one would be lost.
    A ``gamma`` that is not a number is left to the run's own check, which names it."""
    number = isinstance(gamma, (int, float)) and not isinstance(gamma, bool)
    if number and sim.gamma not in (gamma, _SIM_GAMMA):
        raise ValueError(
            f"sim gamma={sim.gamma} is not the learner's discount {where}={gamma}: the progress "
            f"shaping discounts by the learner's gamma, so give it once, as {where}."
        )


@dataclass(frozen=True, init=False)
class RunConfig:
    """The settings every training run of :class:`~baselines.training.train_config.TrainConfig`
    (stable-baselines3 and imitation) and :class:`~baselines.training.ppo_config.PPOConfig`
    (batched PPO) has.

    ``algo`` the learner; ``scenario`` a registered name, ``scenario_kwargs`` its parameters;
    ``sim`` the simulation options; ``timesteps`` the budget [agent-steps]; ``seed`` the training
    seed; ``n_episodes`` the episodes stepped together; ``train_seeds`` (lo, hi) flies a fresh
    map per episode (the scenario's factory takes ``seed``) and ``eval_seeds`` (lo, hi) are the
    held-out maps of the evaluations (disjoint ranges); every ``eval_every`` agent-steps
    ``eval_episodes`` episodes are flown (greedy with ``eval_deterministic``); ``policy`` the
    network, ``"auto"`` stored as ``"cnn"`` for an image observation and ``"mlp"`` otherwise.

    The fields without a default here get their run's defaults in the subclass (the default
    ``sim`` is what keyword options override), so RunConfig itself is not built. A subclass's ``__post_init__`` begins with
    :meth:`_check_run`; it sets the ``format`` and ``version`` of its ``config.json``
    (``_FORMAT``, ``_VERSION``), which :meth:`to_dict` writes and its ``from_dict`` checks
    before :meth:`_from_fields`.
    """

    _FORMAT: ClassVar[str]
    _VERSION: ClassVar[int]

    algo: str = "ppo"
    scenario: str
    scenario_kwargs: dict[str, Any] = field(default_factory=dict)
    sim: SimConfig
    timesteps: int
    seed: int = 0
    n_episodes: int
    train_seeds: tuple[int, int] | None = None
    eval_seeds: tuple[int, int] | None = None
    eval_every: int
    eval_episodes: int
    eval_deterministic: bool = True
    policy: str = "auto"

    def __init__(self, sim: SimConfig | None = None, **kwargs: Any) -> None:
        init_with_sim(self, sim, kwargs)

    def _check_run(self, algos: tuple[str, ...], policies: tuple[str, ...], drop: str) -> None:
        """Check the shared fields (``algo`` one of ``algos``, ``policy`` ``"auto"`` or one of
        ``policies``), store them normalised and ``policy`` resolved (so ``config.json`` names
        the network); ``drop`` ends the error of a fixed map seed (:func:`check_seed_split`)."""
        put = object.__setattr__
        check_choice("algo", self.algo, algos)
        if not isinstance(self.scenario, str):
            raise ValueError(f"scenario={self.scenario!r}: give a registered scenario name.")
        if not isinstance(self.scenario_kwargs, dict):
            raise ValueError(f"scenario_kwargs={self.scenario_kwargs!r}: give a dict.")
        for name in ("timesteps", "n_episodes", "eval_every", "eval_episodes"):
            put(self, name, check_count(name, getattr(self, name), 1))  # before any training
        put(self, "seed", check_setting("seed", self.seed, SEED_RANGE))
        put(self, "eval_deterministic", check_bool("eval_deterministic", self.eval_deterministic))
        check_choice("policy", self.policy, ("auto", *policies))
        if self.policy == "auto":
            put(self, "policy", "cnn" if self.sim.observation in IMAGE_OBSERVATIONS else "mlp")
        if self.sim.n_uavs is None:
            raise ValueError("n_uavs=None: a training run needs a team size, give an int >= 1.")
        if self.sim.k > self.sim.n_uavs:
            raise ValueError(f"k={self.sim.k} exceeds n_uavs={self.sim.n_uavs}: give k <= n_uavs.")
        check_sim_gamma(self.sim, *self._learner_gamma())
        tr = check_map_seeds(self.train_seeds, "train_seeds")
        ev = check_map_seeds(self.eval_seeds, "eval_seeds")
        put(self, "train_seeds", tr)
        put(self, "eval_seeds", ev)
        check_seed_split(tr, ev, self.scenario_kwargs, drop)

    def _learner_gamma(self) -> tuple[Any, str]:
        """The learner's discount as given (checked by the subclass) and its name (subclass)."""
        raise NotImplementedError

    def train_sim(self) -> SimConfig:
        """The SimConfig of the training env: ``sim`` with the learner's discount (the progress
        shaping ``gamma Phi(s') - Phi(s)`` must discount as the learner does)."""
        return self.sim.replace(gamma=float(self._learner_gamma()[0]))

    def eval_sim(self, observation: str | None = None) -> SimConfig:
        """The SimConfig of the evaluation env: ``sim`` without the shaping terms (they do not
        change arrivals) and with ``observation`` if given (``"grid"`` for the reference)."""
        weights = {**self.sim.reward_weights, "progress": 0.0, "exposure": 0.0}
        return self.sim.replace(
            reward_weights=weights, observation=observation or self.sim.observation
        )

    def env_kwargs(self, observation: str | None = None) -> dict[str, Any]:
        """Keyword arguments of ``uavthreat_env.parallel_env`` for the evaluation env (the
        interface :func:`baselines.agent_evaluation.evaluate_agent` reads)."""
        return {"config": self.eval_sim(observation)}

    def to_dict(self) -> dict[str, Any]:
        """``config.json``: the ``format`` and ``version`` of the subclass, then every field as
        a JSON value in field order (``sim`` as :meth:`SimConfig.to_dict`, tuples such as the
        seed ranges as lists, dicts copied)."""
        d = {f.name: _json_value(getattr(self, f.name)) for f in dataclasses.fields(self)}
        return {"format": self._FORMAT, "version": self._VERSION, **d}

    @classmethod
    def _from_fields(cls: type[_Run], data: dict[str, Any]) -> _Run:
        """The config of the fields of :meth:`to_dict` (``format`` and ``version`` already
        read and removed); ``ValueError`` naming a bad seed range or unknown or missing fields."""
        data = dict(data)
        for key in ("train_seeds", "eval_seeds"):
            if data.get(key) is not None:
                if not isinstance(data[key], list | tuple):
                    raise ValueError(f"config has {key}={short(data[key])}: give [lo, hi] or null.")
                data[key] = tuple(data[key])
        try:
            if "sim" in data:
                data["sim"] = SimConfig.from_dict(data["sim"])
            return cls(**data)
        except TypeError as exc:
            raise ValueError(f"config has unknown or missing fields: {exc}") from None
