"""One run of the benchmark: an (agent, task, seed), trained if need be and flown on the test maps.

:func:`evaluate_on_task` flies a policy on every test map of a task through
:func:`uavthreat_env.evaluation.evaluate_policy`, test map i with the episode seed
``EPISODE_SEED_BASE + i`` whatever the agent (so the reference and every agent fly the same
episodes), and pools the reports. :func:`fly_episode` records one episode of the first test map
(cells of every UAV per step) for the animations. :func:`run_one` is the unit of work of the
protocol (a Ray task with ``--address``); :func:`run_path`, :func:`write_run` and
:func:`read_run` keep one JSON file per run, written atomically with the sha256 of its
content (:func:`check_run` refuses a record edited or damaged since), so that an interrupted
benchmark resumes from runs that are what they were.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.files import read_regular_file
from uavthreat.rlbench.recipes import BASELINE_AGENTS, GreedyPolicy, agent_observation, train_config
from uavthreat.rlbench.suites import EPISODE_SEED_BASE, Suite, Task, test_maps
from uavthreat_env.atomic import write_json
from uavthreat_env.batch_evaluation import evaluate_policy_batched, has_batch_actions
from uavthreat_env.config import SimConfig
from uavthreat_env.evaluation import combine_reports, evaluate_policy
from uavthreat_env.scenario import Scenario

__all__ = [
    "RUN_FORMAT",
    "run_header",
    "eval_sim",
    "evaluate_on_task",
    "fly_episode",
    "baseline_factory",
    "run_one",
    "run_path",
    "reference_path",
    "write_run",
    "read_run",
    "check_run",
    "record_digest",
    "failed_record",
    "unsupported_record",
    "run_matches",
    "RECORD_HASH",
]

RUN_FORMAT = "uavthreat-rlbench-run"
#: The field of a run record holding the sha256 of the rest (:func:`record_digest`).
RECORD_HASH = "record_sha256"
#: Largest run record read [bytes] (one holds a trajectory of the first test map: < 1 MB).
MAX_RECORD_BYTES = 64 << 20


def eval_sim(task: Task, observation: str, local_size: int | None = None) -> SimConfig:
    """The SimConfig of the test episodes: the task's mission reward (no shaping terms), and
    the observation the agent was trained on (``local_size``: its window, default 7)."""
    window = {} if local_size is None else {"local_size": local_size}
    return SimConfig(**task.sim_options(), observation=observation, **window)


def _predict(policy: Any, observation: Any) -> Any:
    try:
        out = policy.predict(observation, deterministic=True)
    except TypeError:  # a predict(observation) without keywords
        out = policy.predict(observation)
    return out[0] if isinstance(out, tuple) else out


def fly_episode(scenario: Scenario, policy: Any, sim: SimConfig, seed: int) -> dict[str, Any]:
    """One episode: per step the cell of every UAV (-1 once out), arrivals, and the belief P(S)
    at the start and whenever it changed (a report or event)."""
    from uavthreat_env import parallel_env

    env = parallel_env(scenario=scenario, config=sim)
    obs, _ = env.reset(seed=int(seed))
    if hasattr(policy, "reset"):
        policy.reset()
    team = bool(getattr(policy, "team_policy", False))
    names = list(env.possible_agents)
    belief = np.asarray(env.sim.belief_p_kill_of(0), dtype=np.float64)
    beliefs = [[0, np.round(belief, 3).tolist()]]
    frames = [env.sim.position[0].tolist()]
    reached: dict[str, bool] = {a: False for a in names}
    lost: dict[str, bool] = {a: False for a in names}
    while env.agents:
        if team:
            actions = _predict(policy, {a: obs[a] for a in env.agents})
        else:
            actions = {a: _predict(policy, obs[a]) for a in env.agents}
        obs, _, _, _, infos = env.step(actions)
        for a, info in infos.items():
            reached[a] = reached[a] or bool(info["reached"])
            lost[a] = lost[a] or bool(info["neutralised"])
        pos = env.sim.position[0].tolist()
        frames.append([p if not lost[a] else -1 for a, p in zip(names, pos, strict=True)])
        now = np.asarray(env.sim.belief_p_kill_of(0), dtype=np.float64)
        if not np.array_equal(now, belief):
            belief = now
            beliefs.append([len(frames) - 1, np.round(belief, 3).tolist()])
    env.close()
    return {
        "seed": int(seed),
        "shape": list(scenario.grid.shape),
        "origin": list(scenario.origin),
        "target": list(scenario.target),
        "cells": frames,
        "reached": [reached[a] for a in names],
        "beliefs": beliefs,
    }


def evaluate_on_task(
    task: Task,
    make_policy: Callable[[int, Scenario], Any],
    observation: str,
    trajectory: bool = True,
    batched: bool = False,
    local_size: int | None = None,
) -> dict[str, Any]:
    """Scores of a policy on the test maps of ``task``.

    ``make_policy(i, scenario)`` gives the policy of test map i; with ``batched`` a policy
    with ``act_batch`` flies the episodes of a map together on the batched simulator
    (:func:`~uavthreat_env.batch_evaluation.evaluate_policy_batched`: the same maps, episode
    seed and distribution, other draws than episode by episode); ``local_size`` is the window
    of a ``local`` observation (default 7). Returns ``p_success``
    (P(>= k)), ``p_all``, ``mean_steps`` (per UAV), ``exposure`` (mean per UAV, nats),
    ``episodes``, ``counts`` and, with ``trajectory``, one episode of the first test map.
    """
    sim = eval_sim(task, observation, local_size)
    reports = []
    traj = None
    for i, (_, sc) in enumerate(test_maps(task)):
        policy = make_policy(i, sc)
        if hasattr(policy, "reset"):
            policy.reset()
        play = evaluate_policy_batched if batched and has_batch_actions(policy) else evaluate_policy
        reports.append(
            play(sc, policy, task.episodes_per_map, seed=EPISODE_SEED_BASE + i, config=sim)
        )
        if trajectory and i == 0:
            traj = fly_episode(sc, make_policy(i, sc), sim, EPISODE_SEED_BASE)
    rep = combine_reports(reports) if len(reports) > 1 else reports[0]
    k = task.success_k
    return {
        "k": k,
        "p_success": rep.p_at_least(k),
        "p_all": rep.p_all,
        "mean_steps": rep.mean_flight_time,
        "exposure": rep.mean_exposure,
        "episodes": rep.episodes,
        "counts": [int(c) for c in rep.counts],
        "trajectory": traj,
    }


def baseline_factory(agent: str, seed: int, k: int = 1) -> Callable[[int, Scenario], Any]:
    """``make_policy`` of a baseline agent (:data:`~uavthreat.rlbench.recipes.BASELINE_AGENTS`);
    ``k``: the task's success k (``reference-optimize`` maximises P(>= k) at the start, §9)."""
    if agent == "random":
        from baselines.agents import RandomPolicy

        return lambda i, sc: RandomPolicy([seed, i])
    if agent == "greedy":
        return lambda i, sc: GreedyPolicy(sc.grid)
    if agent == "reference":
        from baselines.agents import reference_policy

        return lambda i, sc: reference_policy()
    if agent == "reference-optimize":
        from baselines.reference import ReferencePolicy

        return lambda i, sc: ReferencePolicy(strategy="optimize", k=k)
    raise ValueError(f"agent {agent!r} is not a baseline: use one of {BASELINE_AGENTS}.")


def run_one(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    """Train (if a recipe) and evaluate ``agent`` on ``task`` with ``seed``: the run record."""
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    curve: list[list[float]] = []
    if agent in BASELINE_AGENTS:
        make = baseline_factory(agent, seed, task.success_k)
        train_seconds = 0.0
    else:
        from baselines.agents import SB3Policy
        from baselines.training.trainer import train

        try:
            result = train(train_config(agent, task, seed))
        except ValueError as exc:  # the recipe cannot train on this task (e.g. its expert)
            return unsupported_record(suite, task, agent, seed, str(exc))
        train_seconds = time.perf_counter() - t0
        model = result.model
        make = lambda i, sc: SB3Policy(model, deterministic=True)  # noqa: E731
        for row in result.log:
            ref = row["reference_p_at_least_k"]
            curve.append(
                [
                    int(row["timesteps"]),
                    float(row["agent_p_at_least_k"]),
                    float(ref) if ref == ref else float("nan"),
                ]
            )
    t1 = time.perf_counter()
    scores = evaluate_on_task(task, make, agent_observation(agent))
    return {
        **run_header(suite, task, agent, seed),
        "budget": 0 if agent in BASELINE_AGENTS else task.budget,
        **scores,
        "train_seconds": round(train_seconds, 3),
        "eval_seconds": round(time.perf_counter() - t1, 3),
        # [timesteps, P(>= k) on the validation maps, the reference's there]
        "learning_curve": curve,
    }


def run_header(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    """The fields that name a run record: format, suite, version, task and its checksum and
    fingerprint, agent, seed (what resuming matches on); from v2, the sha256 of the agent's
    pinned config (a run of another config is not reused; agents the file does not pin, the
    ceiling and brought agents, have none)."""
    extra = {}
    if suite.configs is not None:
        extra["config_sha256"] = _config_sha256(suite, agent, task)
    return {
        "format": RUN_FORMAT,
        "suite": suite.name,
        "version": suite.version,
        "task": task.name,
        "checksum": task.checksum,
        "task_fingerprint": task.fingerprint(),
        "agent": agent,
        "seed": int(seed),
        **extra,
    }


def unsupported_record(suite: Suite, task: Task, agent: str, seed: int, why: str) -> dict[str, Any]:
    """The record of a recipe that cannot fly ``task``: it scores 0 (it does not arrive)."""
    return {
        **run_header(suite, task, agent, seed),
        "budget": task.budget,
        "unsupported": why,
        "k": task.success_k,
        "p_success": 0.0,
        "p_all": 0.0,
        "mean_steps": None,
        "exposure": None,
        "episodes": 0,
        "counts": [],
        "trajectory": None,
        "train_seconds": 0.0,
        "eval_seconds": 0.0,
        "learning_curve": [],
    }


def failed_record(
    suite: Suite, task: Task, agent: str, seed: int, policy: str, why: str
) -> dict[str, Any]:
    """The record of a user policy's run that failed (``why``): kept, reported, never scored,
    and run again by the next benchmark."""
    return {
        **run_header(suite, task, agent, seed),
        "budget": None,
        "policy": policy,
        "failed": why,
        "k": task.success_k,
        "p_success": None,
        "p_all": None,
        "trajectory": None,
        "train_seconds": 0.0,
        "eval_seconds": 0.0,
        "learning_curve": [],
    }


def run_path(out: str | os.PathLike, agent: str, task: str, seed: int) -> FilePath:
    """``OUT/runs/AGENT/TASK/seed_S.json``: the result file of one run."""
    return FilePath(out) / "runs" / agent / task / f"seed_{int(seed)}.json"


def reference_path(out: str | os.PathLike, task: str) -> FilePath:
    """``OUT/reference/TASK.json``: the normaliser of a task (the reference on its test maps)."""
    return FilePath(out) / "reference" / f"{task}.json"


def _clean(value: Any) -> Any:
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def record_digest(record: dict[str, Any]) -> str:
    """sha256 of a run record's canonical JSON, without its :data:`RECORD_HASH` field."""
    body = {k: v for k, v in record.items() if k != RECORD_HASH}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def write_run(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Write a run record atomically (complete or absent), NaN as null, with the sha256 of
    its content (:data:`RECORD_HASH`), checked when it is read back."""
    FilePath(path).parent.mkdir(parents=True, exist_ok=True)
    clean = _clean({k: v for k, v in record.items() if k != RECORD_HASH})
    write_json(path, {**clean, RECORD_HASH: record_digest(clean)})


def check_run(path: str | os.PathLike) -> tuple[dict[str, Any] | None, str]:
    """``(record, "")`` of the run file ``path``, or ``(None, why it cannot be used)``.

    ``why`` is ``""`` for a missing file; otherwise it says what is wrong: not a regular file
    (a FIFO is not waited for), not a JSON run record, or content that does not match its
    :data:`RECORD_HASH` (edited by hand, or damaged): such a run is run again. The record
    returned is without its hash.
    """
    if not os.path.lexists(path):
        return None, ""
    try:
        raw = read_regular_file(path, MAX_RECORD_BYTES)
        data = json.loads(raw.decode("utf-8"))
    except ValueError as exc:  # not regular, too large, not UTF-8, not JSON
        why = " ".join(str(exc).split()).removeprefix(f"{os.fspath(path)!r} ")
        return None, f"not a run record ({why[:160].rstrip('.')})"
    except (OSError, RecursionError) as exc:
        return None, f"not readable ({type(exc).__name__})"
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        return None, "not a run record of the benchmark"
    stored = data.pop(RECORD_HASH, None)
    if stored is None:
        return None, f"it has no {RECORD_HASH} (written by an earlier version, or edited)"
    try:
        digest = record_digest(data)
    except (ValueError, RecursionError):  # NaN or infinity, which write_run never writes
        digest = None
    if stored != digest:
        return None, f"its content does not match its {RECORD_HASH} (edited, or damaged)"
    return data, ""


def read_run(path: str | os.PathLike) -> dict[str, Any] | None:
    """The record in ``path``, or None when it is missing, not a run record or does not
    match its hash (:func:`check_run`)."""
    return check_run(path)[0]


def run_matches(record: dict[str, Any] | None, suite: Suite, task: Task) -> bool:
    """Whether ``record`` is a run of this suite version on these test maps."""
    return (
        record is not None
        and record.get("suite") == suite.name
        and record.get("version") == suite.version
        and record.get("task") == task.name
        and record.get("checksum") == task.checksum
        and record.get("task_fingerprint") == task.fingerprint()
        and record.get("config_sha256") == _config_sha256(suite, record.get("agent"), task)
    )


def _config_sha256(suite: Suite, agent: object, task: Task) -> str | None:
    """The digest of ``agent``'s pinned config on ``task``'s tier
    (:meth:`PinnedConfigs.agent_sha256`), None for a suite without configs or an agent the
    file does not pin."""
    if suite.configs is None:
        return None
    from uavthreat.rlbench.pinned import suite_configs

    pinned = suite_configs(suite)
    return pinned.agent_sha256(agent, task) if agent in pinned.agents else None
