"""One validated configuration of the simulation and its adapters: :class:`SimConfig`.

Every adapter (the PettingZoo ``ParallelEnv``, the Gymnasium env and vector env, the SB3
``UAVVecEnv``, the RLlib env) and both training configurations carry a :class:`SimConfig` and
pass it down to :class:`~uavthreat_env.sim.BatchSim`. It is validated once, here; what depends on
the scenario (default team size, time limit and threat speed, ``k <= n_uavs``, the initial
heading's range and default) is resolved by ``BatchSim``, where the scenario is known.

Keyword options and a config
----------------------------
The public constructors take ``config=SimConfig(...)`` and/or the options as keywords
(``parallel_env(scenario="paper", reward="team", k=2)``). Given both, **the keywords override
the config's fields** (as :func:`dataclasses.replace`): ``parallel_env(config=cfg,
observation="grid")`` is ``cfg`` with a grid observation. :meth:`SimConfig.build` does this.
Each setting has one name, its field's: the weight of a reward term is an entry of
``reward_weights`` (``reward_weights={"step_cost": 0.01}``), the kind of the progress
potential is ``progress_potential``. An unknown keyword raises :class:`UnknownOptionError`, a
``TypeError`` worded as Python's own (``got an unexpected keyword argument 'x'``), so that
wrappers that retry without an option they pass (TorchRL's ``GymEnv`` with ``frameskip``)
work, and a ``ValueError`` like every other bad input.

Rewards (HighwayEnv style: named terms, weighted)
-------------------------------------------------
The reward of a UAV in a step is the sum of the weighted terms of :data:`REWARD_TERMS`, each
reported by the environments as the info entry ``info["reward_<term>"]``:

``arrival``    weight x the arrival credit of the ``reward`` mode [reward per arrival]:
               ``"individual"`` 1 to a UAV that arrives; ``"team"`` every UAV still in the
               episode gets the number of the team's arrivals of the step; ``"at_least_k"``
               every UAV still in the episode gets 1 at the step at which the k-th arrives.
``step_cost``  -weight per step an active UAV flies [reward per step].
``progress``   potential-based shaping ``gamma Phi(s') - Phi(s)`` (Ng, Harada & Russell 1999:
               the optimal policies are unchanged), ``Phi = weight (1 - D(cell) / D(origin))``
               and ``Phi = 0`` once terminated; D is the distance to the target named by
               ``progress_potential`` (:mod:`uavthreat_env.rewards`).
``exposure``   -weight x ``-log(1 - P(S_j))`` of the entered cell j under the belief (the Eq. 6
               link weight) [nats], capped at 50 per step: the return then sums to
               ``arrival - weight x (-log survival)`` (Eq. 3, 5).

``reward_weights`` is stored as a read-only :class:`RewardWeights` mapping with every term,
each weight a finite number in [0, :data:`MAX_REWARD_WEIGHT`].

JSON: :meth:`SimConfig.to_dict` / :meth:`SimConfig.from_dict` round-trip.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import SimError
from .kinematics import check_kinematics
from .validation import (
    check_bool,
    check_choice,
    check_count,
    check_int,
    check_probability,
    check_real,
)

__all__ = [
    "SimConfig",
    "REWARD_MODES",
    "REWARD_TERMS",
    "DEFAULT_REWARD_WEIGHTS",
    "PROGRESS_POTENTIALS",
    "OBSERVATIONS",
    "MAX_REWARD_WEIGHT",
    "MAX_SENSOR_RADIUS",
    "SENSOR_FIELDS",
    "RewardWeights",
    "UnknownOptionError",
    "option_names",
    "check_options",
]

REWARD_MODES = ("individual", "team", "at_least_k")
#: The named reward terms, in the order of ``StepResult.reward_terms``.
REWARD_TERMS = ("arrival", "step_cost", "progress", "exposure")
#: The weights of the plain mission reward: +1 per credited arrival, no shaping.
DEFAULT_REWARD_WEIGHTS: Mapping[str, float] = {
    "arrival": 1.0,  # [reward per credited arrival]
    "step_cost": 0.0,  # [reward per step flown]
    "progress": 0.0,  # [reward from the origin to the target]
    "exposure": 0.0,  # [reward per nat of exposure]
}
#: Distances of the progress potential: ``"hops"`` (moves to the target, ignoring risk),
#: ``"risk"`` (the planner's Bellman-Ford cost-to-go at c = 0.05) or ``"survival"`` (the cost-to-go
#: of the most probable arrival, never negative); the last two are supplied by ``baselines``,
#: see :mod:`uavthreat_env.rewards`.
PROGRESS_POTENTIALS = ("hops", "risk", "survival")
OBSERVATIONS = ("grid", "local", "egocentric")
#: The largest weight of a reward term: a return stays far from overflow over any mission.
MAX_REWARD_WEIGHT = 1e6
#: The largest sensor radius [cells]: a reading of more than ~31k cells per UAV and step.
MAX_SENSOR_RADIUS = 100
#: The sensor's fields (``to_dict`` leaves out those at their defaults).
SENSOR_FIELDS = ("sensor_radius", "sensor_p_detect", "sensor_p_false_alarm")
FORMAT = "uavthreat-sim-config"
VERSION = 1


class UnknownOptionError(SimError, TypeError):
    """An unknown keyword option: a ``ValueError`` (as every bad input) and a ``TypeError``
    worded as Python's own, which wrappers such as TorchRL's ``GymEnv`` recognise."""


class RewardWeights(Mapping[str, float]):
    """The weights of the reward terms, read-only and hashable (a :class:`SimConfig` is frozen,
    and used as a cache key)."""

    __slots__ = ("_items",)

    def __init__(self, weights: Mapping[str, float]) -> None:
        self._items = tuple((t, float(weights[t])) for t in REWARD_TERMS)

    def __getitem__(self, term: str) -> float:
        for t, w in self._items:
            if t == term:
                return w
        raise KeyError(term)

    def __iter__(self) -> Iterator[str]:
        return (t for t, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(self._items)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self._items) == dict(other)
        return NotImplemented

    def __repr__(self) -> str:
        return repr(dict(self._items))

    def __reduce__(self):
        return (RewardWeights, (dict(self._items),))


def _default_weights() -> RewardWeights:
    return RewardWeights(DEFAULT_REWARD_WEIGHTS)


@dataclass(frozen=True)
class SimConfig:
    """The options of the simulation and its adapters, validated once (module doc).

    Fields (units in brackets; None = resolved from the scenario by ``BatchSim``):

    ``n_uavs`` team size m [UAVs] (None: the scenario's); ``max_cycles`` mission time limit
    [steps] (None: the scenario's time limit, else ``4 (rows + cols)``); ``reward`` how arrival
    is credited (:data:`REWARD_MODES`); ``k`` arrivals needed by ``"at_least_k"``;
    ``reward_weights`` weight of each of :data:`REWARD_TERMS` (missing terms take
    :data:`DEFAULT_REWARD_WEIGHTS`); ``progress_potential`` distance of the progress term
    (:data:`PROGRESS_POTENTIALS`); ``gamma`` discount of the progress term (give the learning
    algorithm's); ``observation`` ``"grid"``, ``"local"`` or ``"egocentric"``
    (:mod:`uavthreat_env.observations`); ``local_size`` odd side of the
    local window [cells]; ``kinematics`` ``"free"`` or ``"turn-limited"``; ``initial_heading``
    direction index (None: toward the target); ``threat_speed`` probability that a threat unit
    moves per step (None: the scenario's); ``report_every`` steps between map reports (None:
    none); ``report_p_detect`` / ``report_p_false_alarm`` per-cell rates of a report's sensor;
    ``draw_all_threats`` draw the whole threat field at reset (None/False: lazily where that
    is identical in distribution); ``launch_interval`` steps between take-offs [steps]: UAV i
    takes off at step ``i * launch_interval`` and waits in the origin until then (None: the
    scenario's, else 0, all at once); ``loss_evidence`` fuse every loss into the belief as a
    detection report on the loss cell (Eq. 1; None: the scenario's, else False). Both are the
    closed-loop mission's options (:mod:`uavthreat_env.scenarios.closed_loop_mission`).
    ``sensor_radius`` the UAVs' own sensor [cells of grid distance, the hops of the grid's
    moves; 0: no sensor]: at reset and after every step each active UAV reads every cell within
    it, D with probability ``sensor_p_detect`` = P(D|E) where a threat is and
    ``sensor_p_false_alarm`` = P(D|~E) where none is, fused into the team's belief by Eq. 1
    (:func:`~uavthreat_env.sim_evidence.fuse_sensing`); P(D|E) must exceed P(D|~E).
    """

    n_uavs: int | None = None
    max_cycles: int | None = None
    reward: str = "individual"
    k: int = 1
    reward_weights: Mapping[str, float] = field(default_factory=_default_weights)
    progress_potential: str = "hops"
    gamma: float = 0.99
    observation: str = "grid"
    local_size: int = 7
    kinematics: str = "free"
    initial_heading: int | None = None
    threat_speed: float | None = None
    report_every: int | None = None
    report_p_detect: float = 0.9
    report_p_false_alarm: float = 0.1
    draw_all_threats: bool | None = None
    launch_interval: int | None = None
    loss_evidence: bool | None = None
    sensor_radius: int = 0  # [cells] grid distance the UAVs sense; 0: off
    sensor_p_detect: float = 0.9  # P(D|E) of one reading
    sensor_p_false_alarm: float = 0.1  # P(D|~E) of one reading

    def __post_init__(self) -> None:
        e = SimError

        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        def put_optional_int(name: str, lo: int, hint: str) -> None:
            # None (resolved by BatchSim) stays None
            value = getattr(self, name)
            if value is not None:
                put(name, check_count(name, value, lo, hint=hint, error=e))

        put_optional_int("n_uavs", 1, "give the team size")
        put_optional_int("max_cycles", 1, "give the mission time limit in steps")
        check_choice("reward", self.reward, REWARD_MODES, error=e)
        k_hint = "give the number of arrivals needed by reward='at_least_k'"
        put("k", check_count("k", self.k, 1, hint=k_hint, error=e))
        put("reward_weights", _check_weights(self.reward_weights))
        check_choice("progress_potential", self.progress_potential, PROGRESS_POTENTIALS, error=e)
        g = check_real("gamma", self.gamma, 0.0, 1.0, hint="give a discount in (0, 1]", error=e)
        if g == 0.0:
            raise SimError(
                f"gamma={self.gamma!r} is out of range: give the discount of the learning "
                "algorithm, in (0, 1]."
            )
        put("gamma", g)
        check_choice("observation", self.observation, OBSERVATIONS, error=e)
        ls = check_int(
            "local_size", self.local_size, 1, hint="give an odd window side >= 1", error=e
        )
        if ls % 2 == 0:
            raise SimError(
                f"local_size={ls!r} must be an odd int >= 1 (the window is centred on the UAV)."
            )
        put("local_size", ls)
        put("kinematics", check_kinematics(self.kinematics))
        put_optional_int(
            "initial_heading", 0, "give a direction index k >= 0 or None (toward the target)"
        )
        if self.threat_speed is not None:
            put(
                "threat_speed",
                check_probability(
                    "threat_speed",
                    self.threat_speed,
                    "give the probability in [0, 1] that a threat moves per step",
                    error=e,
                ),
            )
        put_optional_int("report_every", 1, "give the steps between reports or None")
        pd = check_probability("report_p_detect", self.report_p_detect, error=e)
        pf = check_probability("report_p_false_alarm", self.report_p_false_alarm, error=e)
        if self.report_every is not None and not pd > pf:
            raise SimError(
                f"report_p_detect={self.report_p_detect!r} must exceed report_p_false_alarm="
                f"{self.report_p_false_alarm!r}: a report whose detections are no likelier than "
                "its false alarms carries no information."
            )
        put("report_p_detect", pd)
        put("report_p_false_alarm", pf)
        if self.draw_all_threats is not None:
            if not isinstance(self.draw_all_threats, (bool, np.bool_)):
                raise SimError(
                    f"draw_all_threats={self.draw_all_threats!r} is not a bool: give True, False "
                    "or None."
                )
            put("draw_all_threats", bool(self.draw_all_threats))
        put_optional_int(
            "launch_interval",
            0,
            "give the steps between take-offs (0: all at once) or None (the scenario's)",
        )
        if self.loss_evidence is not None:
            put("loss_evidence", check_bool("loss_evidence", self.loss_evidence, error=e))
        radius = check_int(
            "sensor_radius",
            self.sensor_radius,
            0,
            MAX_SENSOR_RADIUS,
            hint=f"give the sensor's reach in cells, in [0, {MAX_SENSOR_RADIUS}] (0: no sensor)",
            error=e,
        )
        put("sensor_radius", radius)
        sd = check_probability("sensor_p_detect", self.sensor_p_detect, error=e)
        sf = check_probability("sensor_p_false_alarm", self.sensor_p_false_alarm, error=e)
        if radius > 0 and not sd > sf:
            raise SimError(
                f"sensor_p_detect={self.sensor_p_detect!r} must exceed sensor_p_false_alarm="
                f"{self.sensor_p_false_alarm!r}: a sensor whose detections are no likelier than "
                "its false alarms carries no information (give P(D|E) > P(D|~E), or "
                "sensor_radius=0)."
            )
        put("sensor_p_detect", sd)
        put("sensor_p_false_alarm", sf)

    def __hash__(self) -> int:  # reward_weights is a RewardWeights, hashable
        return hash(tuple(getattr(self, f.name) for f in dataclasses.fields(self)))

    # ------------------------------------------------------------------ reading
    @property
    def shaped(self) -> bool:
        """True when a term computed outside the step kernel (progress, exposure) is weighted."""
        return self.reward_weights["progress"] > 0.0 or self.reward_weights["exposure"] > 0.0

    # ------------------------------------------------------------------ building
    @classmethod
    def build(cls, config: SimConfig | None = None, **options: Any) -> SimConfig:
        """``config`` (default ``SimConfig()``) with ``options`` overriding its fields.

        ``options`` are field names; an unknown name raises :class:`UnknownOptionError`.
        ``reward_weights`` given here updates the config's weights term by term.
        """
        if config is not None and not isinstance(config, SimConfig):
            raise SimError(
                f"config={config!r} is not a SimConfig: give uavthreat_env.SimConfig(...) or None."
            )
        base = config if config is not None else cls()
        if not options:
            return base
        check_options(options, option_names(), "SimConfig")
        if "reward_weights" in options:
            weights = options["reward_weights"]
            if isinstance(weights, Mapping):  # term by term; a non-mapping is refused later
                options = {**options, "reward_weights": {**base.reward_weights, **weights}}
        return dataclasses.replace(base, **options)

    def replace(self, **options: Any) -> SimConfig:
        """A copy with ``options`` (fields) changed, validated again."""
        return SimConfig.build(self, **options)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``from_dict`` reads it back)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["reward_weights"] = dict(self.reward_weights)
        for name in SENSOR_FIELDS:  # only where set: the configs written before them read alike
            if d[name] == _SENSOR_DEFAULTS[name]:
                del d[name]
        return {"format": FORMAT, "version": VERSION, **d}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """The config of :meth:`to_dict` (``format`` and ``version`` may be left out)."""
        if not isinstance(data, Mapping):
            raise SimError(f"data={data!r} is not a mapping: give the dict of SimConfig.to_dict().")
        fmt = data.get("format", FORMAT)
        if not isinstance(fmt, str) or fmt != FORMAT:  # an array: no ==-test
            raise SimError(f"data has format {data.get('format')!r}: expected {FORMAT!r}.")
        version = data.get("version", VERSION)
        if type(version) is not int or version != VERSION:
            raise SimError(
                f"data has version {version!r}: this release reads SimConfig version {VERSION}."
            )
        options = {k: v for k, v in data.items() if k not in ("format", "version")}
        if not all(isinstance(k, str) for k in options):
            raise SimError(f"data has keys {sorted(map(repr, options))}: give option names.")
        if "reward_weights" in options and not isinstance(options["reward_weights"], Mapping):
            raise SimError(
                f"reward_weights={options['reward_weights']!r} is not a mapping: give "
                f"{{term: weight}} for terms of {REWARD_TERMS}."
            )
        return cls.build(None, **options)


_SENSOR_DEFAULTS = {
    f.name: f.default for f in dataclasses.fields(SimConfig) if f.name in SENSOR_FIELDS
}


def _init_naming_unknown_options(init: Any) -> Any:
    """The dataclass ``__init__`` of :class:`SimConfig`, with an unknown keyword an
    :class:`UnknownOptionError` that lists the options (not only Python's TypeError)."""

    @functools.wraps(init)
    def __init__(self: SimConfig, *args: Any, **kwargs: Any) -> None:
        check_options(kwargs, _FIELD_NAMES, "SimConfig")
        init(self, *args, **kwargs)

    return __init__


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(SimConfig))
SimConfig.__init__ = _init_naming_unknown_options(SimConfig.__init__)  # type: ignore[method-assign]


def option_names() -> frozenset[str]:
    """Every keyword :meth:`SimConfig.build` accepts: the fields of :class:`SimConfig`."""
    return frozenset(f.name for f in dataclasses.fields(SimConfig))


def check_options(options: Mapping[str, Any], known: frozenset[str] | set[str], owner: str) -> None:
    """:class:`UnknownOptionError` for the options of ``options`` not in ``known``."""
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise UnknownOptionError(
            f"{owner}() got an unexpected keyword argument {unknown[0]!r}"
            + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
            + f": the options are {sorted(known)}."
        )


def _check_weights(weights: object) -> RewardWeights:
    if not isinstance(weights, Mapping):
        raise SimError(
            f"reward_weights={weights!r} is not a mapping: give {{term: weight}} for terms of "
            f"{REWARD_TERMS}."
        )
    unknown = sorted(map(repr, set(weights) - set(REWARD_TERMS)))
    if unknown:
        raise SimError(f"reward_weights has unknown terms {unknown}: use terms of {REWARD_TERMS}.")
    out = dict(DEFAULT_REWARD_WEIGHTS)
    for term, w in weights.items():
        out[term] = check_real(
            f"reward_weights[{term!r}]",
            w,
            0.0,
            MAX_REWARD_WEIGHT,
            hint=f"give a finite weight in [0, {MAX_REWARD_WEIGHT:g}] (0: the term is off)",
            error=SimError,
        )
    return RewardWeights(out)
