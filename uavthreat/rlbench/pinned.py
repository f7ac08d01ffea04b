"""The pinned agent configs of a suite version: one versioned JSON file per suite.

As BenchMARL pins its algorithm configs per release, every agent's hyperparameters for a suite
from v2 live in ``uavthreat/rlbench/configs/NAME.json`` (package data), named by the suite's
``configs`` field. :func:`load_configs` reads and validates the file (a bad file is a
``ValueError`` that names the file and the key: ``configs/v2.json: agents.ppo.hyperparameters.
learning_rate: ...``); ``benchmark-rl`` trains each agent with it (:func:`ppo_config`,
:func:`imitation_config`) and the leaderboard prints it (:func:`configs_markdown`).

The file (format ``uavthreat-rlbench-configs``)::

    {"format": "uavthreat-rlbench-configs", "suite": "v2", "sweep": "how the values were picked",
     "agents": {NAME: {"kind": "baseline" | "batched-ppo" | "imitation", ...}}}

``baseline``     ``random``, ``greedy``, ``reference`` or ``reference-optimize`` (no training;
                 ``tasks`` only).
``batched-ppo``  the batched PPO / IPPO / MAPPO trainer (:mod:`baselines.training.batched_ppo`):
                 ``algo`` (``ppo``, ``ippo``, ``mappo``), ``tasks``, ``hyperparameters`` (fields of
                 :class:`~baselines.training.ppo_config.PPOConfig`) and ``sim`` (the training
                 reward: ``reward_weights``, ``progress_potential``; ``observation``,
                 ``local_size``). Training may use the shaping terms; the score is the test
                 success under the task's mission reward.
``imitation``    DAgger / BC on stable-baselines3 (:func:`baselines.training.trainer.train`):
                 ``algo`` (``bc``, ``dagger``), ``policy``, ``observation``, ``tasks``,
                 ``hyperparameters`` and ``max_timesteps`` (UAV-steps flown at most, below the
                 task's budget: imitation needs far fewer samples than RL).

``tasks`` says which of the suite's tasks an agent flies: ``all`` (the default), ``team`` (the
tasks with m > 1), or a tier's name (``easy``, ``medium``, ``hard``: that tier's tasks).

A trained agent may carry ``tiers``: settings of one tier of the suite (``easy``, ``medium``,
``hard``) over the entry's own, e.g. ``"tiers": {"easy": {"hyperparameters": {"n_epochs":
10}}}``, as RL benchmarks tune per budget; and ``per_task``: settings of one task, over its
tier's (e.g. ``"per_task": {"random15-1uav": {"hyperparameters": {"policy": "planner-vin"},
"sim": {"observation": "grid"}}}``), as rl-baselines3-zoo pins hyperparameters and network
per environment. A tier's ``hyperparameters`` and ``sim`` are merged
key by key into the entry's (a given ``reward_weights`` replaces the entry's whole), its
``max_timesteps`` replaces the entry's (a task's settings likewise, over its tier's).
:meth:`PinnedConfigs.agent` with a task gives the config of that task, and a run record
names that config alone
(:meth:`PinnedConfigs.agent_sha256`): a tier's settings re-run that tier's runs only.

The task fixes what a config may not: the scenario, the team, its options, the map seeds, the
budget, the seed, and the validation episodes of the learning curve.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from baselines.training.ppo_config import PPO_SIM, PPOConfig
from baselines.training.train_config import TrainConfig
from uavthreat.rlbench.suites import TIERS, Suite, Task, get_suite

__all__ = [
    "CONFIGS_FORMAT",
    "AgentConfig",
    "PinnedConfigs",
    "load_configs",
    "parse_configs",
    "suite_configs",
    "ppo_config",
    "imitation_config",
    "imitation_budget",
    "configs_markdown",
]

CONFIGS_FORMAT = "uavthreat-rlbench-configs"
_KINDS = ("baseline", "batched-ppo", "imitation")
_BASELINES = ("random", "greedy", "reference", "reference-optimize")
_TOP_KEYS = {"format", "suite", "sweep", "agents"}
_AGENT_KEYS = {
    "baseline": {"kind", "tasks"},
    "batched-ppo": {"kind", "tasks", "algo", "hyperparameters", "sim", "tiers", "per_task"},
    "imitation": {
        "kind",
        "tasks",
        "algo",
        "policy",
        "observation",
        "max_timesteps",
        "hyperparameters",
        "tiers",
        "per_task",
    },
}
#: What a tier of an agent's ``tiers`` may set (module doc), by kind.
_TIER_KEYS = {
    "batched-ppo": {"hyperparameters", "sim"},
    "imitation": {"hyperparameters", "max_timesteps"},
}
#: PPOConfig fields the task sets, not the config file.
_TASK_FIELDS = {
    "algo",
    "scenario",
    "scenario_kwargs",
    "sim",
    "timesteps",
    "seed",
    "train_seeds",
    "eval_seeds",
    "eval_every",
    "eval_episodes",
}
#: What an entry's ``tasks`` may say: every task, the team tasks, or one tier's.
TASK_SELECTIONS = ("all", "team", *TIERS)
#: The hyperparameters a batched-ppo config may set: PPOConfig's own fields but the task's.
_PPO_KEYS = {f.name for f in dataclasses.fields(PPOConfig)} - _TASK_FIELDS
#: The sim keys of a batched-ppo entry (the discount is the hyperparameter ``gamma``: one name).
_SIM_KEYS = {"reward_weights", "progress_potential", "observation", "local_size"}


@dataclass(frozen=True)
class AgentConfig:
    """One agent of a pinned-configs file (module doc)."""

    name: str
    kind: str
    tasks: str = "all"
    algo: str | None = None
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] = field(default_factory=dict)
    policy: str | None = None
    observation: str | None = None
    max_timesteps: int | None = None
    #: The config of each tier that the entry's ``tiers`` sets (module doc).
    tiers: dict[str, AgentConfig] = field(default_factory=dict)
    #: The config of each task that the entry's ``per_task`` sets (module doc).
    per_task: dict[str, AgentConfig] = field(default_factory=dict)

    def for_task(self, task: Task) -> AgentConfig:
        """The config the agent trains with on ``task``: the task's own (``per_task``), else
        its tier's, else the entry's."""
        if task.name in self.per_task:
            return self.per_task[task.name]
        return self.tiers.get(task.tier, self)

    def applies_to(self, task: Task) -> bool:
        """Whether the agent flies ``task`` (``tasks``: ``all``, ``team`` or a tier; module doc)."""
        if self.tasks == "team":
            return task.team
        return self.tasks in ("all", task.tier)

    @property
    def flies(self) -> str:
        """The observation the agent flies with (``grid`` for the baselines)."""
        if self.kind == "baseline":
            return "grid"
        if self.kind == "batched-ppo":
            return str(self.sim.get("observation", PPO_SIM.observation))
        return self.observation or "local"

    @property
    def local_size(self) -> int | None:
        """The window of a ``local`` observation the agent trains and flies with (None: 7)."""
        size = self.sim.get("local_size") if self.kind == "batched-ppo" else None
        return None if size is None else int(size)


@dataclass(frozen=True)
class PinnedConfigs:
    """A validated configs file: its suite, agents in file order, text and sha256.

    A run record names the config it was trained with by :meth:`agent_sha256`, the digest of
    its agent's entry alone: editing one agent's entry re-runs that agent's runs, and the
    records of the others still match."""

    suite: str
    sweep: str
    agents: dict[str, AgentConfig]
    document: dict[str, Any]
    sha256: str

    def agent(self, name: str, task: Task | None = None) -> AgentConfig:
        """``name``'s config; with ``task``, the config of the task's tier (module doc)."""
        if name not in self.agents:
            raise ValueError(
                f"--agents: {name!r} has no pinned config for suite {self.suite!r}: use some "
                f"of {list(self.agents)}."
            )
        cfg = self.agents[name]
        return cfg if task is None else cfg.for_task(task)

    def agent_sha256(self, name: str, task: Task | None = None) -> str:
        """sha256 of the suite name and ``name``'s entry, as canonical JSON; with ``task``,
        of the entry as it reads for the task (its tier's and its own settings merged in,
        :func:`_resolve`), so that a tier's or a task's settings change the digest of those
        runs only."""
        entry = self.document["agents"][self.agent(name).name]
        if task is not None:
            entry = _resolve(entry, task.tier, task.name)
        text = json.dumps(
            {"suite": self.suite, "agent": name, "config": entry},
            sort_keys=True,
            separators=(",", ":"),
        )
        return hashlib.sha256(text.encode()).hexdigest()


def _fail(source: str, key: str, why: str) -> ValueError:
    return ValueError(f"{source}: {key}: {why}")


def _check_keys(source: str, where: str, got: dict, allowed: set[str], required: set[str]):
    for k in got:
        if k not in allowed:
            raise _fail(source, f"{where}{k}", f"unknown key: use some of {sorted(allowed)}.")
    for k in sorted(required - set(got)):
        raise _fail(source, f"{where}{k}", "missing: give it.")


def _resolve(entry: dict[str, Any], tier: str, task: str | None = None) -> dict[str, Any]:
    """``entry`` as it reads for ``tier`` (and the task named ``task``): without ``tiers`` and
    ``per_task``, the tier's settings merged in, then the task's (module doc). An entry without
    either is returned as it is (its digest is unchanged)."""
    if "tiers" not in entry and "per_task" not in entry:
        return entry
    out = {k: v for k, v in entry.items() if k not in ("tiers", "per_task")}
    overrides = (entry.get("tiers", {}).get(tier, {}), entry.get("per_task", {}).get(task, {}))
    for over in overrides:
        for k, v in over.items():
            out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) else v
    return out


def _overrides(
    source: str, name: str, d: dict[str, Any], key: str, tasks: dict[str, str]
) -> dict[str, AgentConfig]:
    """The configs that an entry's ``tiers`` (``key="tiers"``) or ``per_task`` sets, each
    validated as a whole entry; ``tasks`` maps the suite's task names to their tiers."""
    where = f"agents.{name}.{key}"
    given = d[key]
    example = "easy" if key == "tiers" else "random15-1uav"
    if not isinstance(given, dict):
        raise _fail(source, where, f"{given!r} is not an object: give {{'{example}': {{...}}}}.")
    names = list(TIERS) if key == "tiers" else list(tasks)
    out = {}
    for label, over in given.items():
        if label not in names:
            what = "tier" if key == "tiers" else "task of the suite"
            raise _fail(source, f"{where}.{label}", f"unknown {what}: use some of {names}.")
        if not isinstance(over, dict):
            raise _fail(source, f"{where}.{label}", f"{over!r} is not an object.")
        _check_keys(source, f"{where}.{label}.", over, _TIER_KEYS[d["kind"]], set())
        for k in ("hyperparameters", "sim"):
            if k in over and not isinstance(over[k], dict):
                raise _fail(source, f"{where}.{label}.{k}", f"{over[k]!r} is not an object.")
        if key == "tiers":
            resolved = _resolve({k: v for k, v in d.items() if k != "per_task"}, label)
        else:
            resolved = _resolve(d, tasks[label], label)
        out[label] = _agent(source, name, resolved, f"{where}.{label}", tasks)
    return out


def _agent(
    source: str, name: str, d: Any, where: str = "", tasks: dict[str, str] | None = None
) -> AgentConfig:
    where = where or f"agents.{name}"
    if not isinstance(d, dict):
        raise _fail(source, where, f"{d!r} is not an object: give {{'kind': ...}}.")
    kind = d.get("kind")
    if kind not in _KINDS:
        raise _fail(source, f"{where}.kind", f"{kind!r} is not one of {list(_KINDS)}.")
    if kind == "baseline" and name not in _BASELINES:
        raise _fail(source, where, f"a baseline is one of {list(_BASELINES)}, not {name!r}.")
    required = {"kind"} if kind == "baseline" else {"kind", "algo", "hyperparameters"}
    _check_keys(source, f"{where}.", d, _AGENT_KEYS[kind], required)
    if d.get("tasks", "all") not in TASK_SELECTIONS:
        raise _fail(source, f"{where}.tasks", f"{d['tasks']!r} is not one of {TASK_SELECTIONS}.")
    hp = d.get("hyperparameters", {})
    if not isinstance(hp, dict):
        raise _fail(source, f"{where}.hyperparameters", f"{hp!r} is not an object.")
    cfg = AgentConfig(
        name,
        kind,
        tasks=d.get("tasks", "all"),
        algo=d.get("algo"),
        hyperparameters=dict(hp),
        sim=dict(d.get("sim", {})),
        policy=d.get("policy"),
        observation=d.get("observation"),
        max_timesteps=d.get("max_timesteps"),
    )
    if kind == "batched-ppo":
        for k in hp:
            if k in _TASK_FIELDS:
                raise _fail(source, f"{where}.hyperparameters.{k}", "is set by the task, not here.")
            if k not in _PPO_KEYS:
                raise _fail(
                    source,
                    f"{where}.hyperparameters.{k}",
                    f"unknown hyperparameter: use some of {sorted(_PPO_KEYS)}.",
                )
        if not isinstance(d.get("sim", {}), dict):
            raise _fail(source, f"{where}.sim", f"{d['sim']!r} is not an object.")
        for k in cfg.sim:
            if k not in _SIM_KEYS:
                raise _fail(
                    source, f"{where}.sim.{k}", f"unknown key: use some of {sorted(_SIM_KEYS)}."
                )
    if kind == "imitation":
        m = cfg.max_timesteps
        if m is not None and (type(m) is not int or m < 1):
            raise _fail(source, f"{where}.max_timesteps", f"{m!r} is not an int >= 1.")
    probe = Task("probe", "tiny", n_uavs=3, reward="at_least_k", k=2, budget=1_000)
    try:  # the trainer's own checks, on a probe task: each error names its field
        if kind == "batched-ppo":
            ppo_config(cfg, probe, 0)
        elif kind == "imitation":
            imitation_config(cfg, probe, 0)
    except (ValueError, TypeError) as exc:
        raise _fail(source, f"{where}.hyperparameters", str(exc)) from None
    for key in ("tiers", "per_task"):  # after the entry's own checks: errors name where
        if key in d:
            cfg = dataclasses.replace(cfg, **{key: _overrides(source, name, d, key, tasks or {})})
    return cfg


def parse_configs(doc: Any, source: str = "configs") -> PinnedConfigs:
    """Validate a configs document (module doc); ``source`` names it in the errors."""
    if not isinstance(doc, dict):
        raise ValueError(f"{source}: {type(doc).__name__} is not a configs object.")
    _check_keys(source, "", doc, _TOP_KEYS, {"format", "suite", "agents"})
    if doc["format"] != CONFIGS_FORMAT:
        raise _fail(source, "format", f"{doc['format']!r} is not {CONFIGS_FORMAT!r}.")
    if not isinstance(doc["agents"], dict) or not doc["agents"]:
        raise _fail(source, "agents", "give an object of at least one agent.")
    try:
        tasks = {t.name: t.tier for t in get_suite(str(doc["suite"])).tasks}
    except ValueError:  # an unknown suite: no task to name (per_task is refused)
        tasks = {}
    agents = {name: _agent(source, name, d, tasks=tasks) for name, d in doc["agents"].items()}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return PinnedConfigs(
        suite=str(doc["suite"]),
        sweep=str(doc.get("sweep", "")),
        agents=agents,
        document=doc,
        sha256=hashlib.sha256(text.encode()).hexdigest(),
    )


@functools.lru_cache(maxsize=8)
def load_configs(name: str) -> PinnedConfigs:
    """The validated ``uavthreat/rlbench/configs/NAME.json`` (module doc)."""
    source = f"configs/{name}.json"
    try:
        raw = resources.files("uavthreat.rlbench").joinpath("configs", f"{name}.json").read_text()
    except FileNotFoundError:
        raise ValueError(f"{source}: no such pinned-configs file in uavthreat/rlbench.") from None
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: not JSON ({exc}).") from None
    return parse_configs(doc, source)


def suite_configs(suite: Suite) -> PinnedConfigs | None:
    """The pinned configs of ``suite`` (None: a suite of the built-in recipes, v1 and smoke),
    checked to be the suite's own."""
    if suite.configs is None:
        return None
    pinned = load_configs(suite.configs)
    if pinned.suite != suite.name:
        raise ValueError(
            f"configs/{suite.configs}.json: suite: {pinned.suite!r} is not {suite.name!r}."
        )
    return pinned


def _validation(task: Task) -> tuple[int, int]:
    """(validation episodes, evaluations) of a learning curve: ``val_episodes_per_map`` on every
    validation map, four times in a run."""
    per_map = task.val_episodes_per_map or 10
    return per_map * len(task.val_map_seeds()), 4


def ppo_config(cfg: AgentConfig, task: Task, seed: int) -> PPOConfig:
    """The :class:`PPOConfig` of a ``batched-ppo`` agent on ``task`` with ``seed``."""
    sim = PPO_SIM.replace(**task.sim_options(), **cfg.sim)
    episodes, n_evals = _validation(task)
    return PPOConfig(
        algo=cfg.algo,
        scenario=task.scenario,
        scenario_kwargs=dict(task.scenario_kwargs),
        sim=sim,
        timesteps=task.budget,
        seed=seed,
        train_seeds=task.train_seeds,
        eval_seeds=task.val_seeds,
        eval_every=max(1, task.budget // n_evals),
        eval_episodes=episodes,
        **cfg.hyperparameters,
    )


def imitation_budget(cfg: AgentConfig, task: Task) -> int:
    """UAV-steps an ``imitation`` agent flies on ``task``: the budget, at most ``max_timesteps``."""
    return min(task.budget, cfg.max_timesteps or task.budget)


def imitation_config(cfg: AgentConfig, task: Task, seed: int) -> TrainConfig:
    """The :class:`TrainConfig` of an ``imitation`` agent on ``task`` with ``seed``."""
    budget = imitation_budget(cfg, task)
    episodes, n_evals = _validation(task)
    extra = {k: v for k, v in (("policy", cfg.policy), ("observation", cfg.observation)) if v}
    return TrainConfig(
        algo=cfg.algo,
        **extra,
        **task.sim_options(),
        scenario=task.scenario,
        scenario_kwargs=dict(task.scenario_kwargs),
        timesteps=budget,
        seed=seed,
        train_seeds=task.train_seeds,
        eval_seeds=task.val_seeds,
        eval_every=max(1, budget // n_evals),
        eval_episodes=episodes,
        hyperparameters=dict(cfg.hyperparameters),
    )


def configs_markdown(pinned: PinnedConfigs) -> list[str]:
    """The leaderboard's section of the pinned configs: one row per agent, and the file."""
    lines = [
        f"## Pinned agent configs (`configs/{pinned.suite}.json`, sha256 `{pinned.sha256[:16]}`)",
        "",
        f"Picked by: {pinned.sweep or '(not said)'}",
        "",
        "| agent | kind | tasks | settings |",
        "|---|---|---|---|",
    ]
    for name, d in pinned.document["agents"].items():
        rest = {k: v for k, v in d.items() if k not in ("kind", "tasks")}
        text = json.dumps(rest, sort_keys=True) if rest else "-"
        lines.append(f"| {name} | {d['kind']} | {d.get('tasks', 'all')} | `{text}` |")
    return lines
