"""One run of a suite with pinned configs (v2 on): train by the agent's config, fly batched.

:func:`run_pinned` is :func:`uavthreat.rlbench.runs.run_one` for a suite whose ``configs``
names a pinned-configs file (:mod:`uavthreat.rlbench.pinned`): a ``batched-ppo`` agent trains
on the batched simulator (:func:`baselines.training.ppo_run.train_ppo`), an ``imitation``
agent through :func:`baselines.training.trainer.train`, a baseline not at all; every policy
with ``act_batch`` then flies the test episodes on the batched simulator
(:func:`uavthreat_env.batch_evaluation.evaluate_policy_batched`), the reference (a planner
with ``predict`` only) episode by episode. The learning curve is the trainer's evaluations on
the validation maps ([agent-steps, P(>= k), the reference's P(>= k) there]). A learned agent
flies the test episodes twice, with its deterministic (the score) and its sampled actions
(``sampled``: P(>= k), P(all), episodes), reported apart.
"""

from __future__ import annotations

import math
import time
from typing import Any

from uavthreat.rlbench.pinned import (
    imitation_budget,
    imitation_config,
    ppo_config,
    suite_configs,
)
from uavthreat.rlbench.runs import (
    baseline_factory,
    evaluate_on_task,
    run_header,
    run_one,
    unsupported_record,
)
from uavthreat.rlbench.suites import Suite, Task

__all__ = ["run_pinned", "run_budget", "run_job"]


def run_job(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    """The unit of work of the protocol: :func:`run_pinned` for a suite with pinned configs,
    else :func:`~uavthreat.rlbench.runs.run_one` (the built-in recipes of v1 and smoke)."""
    if suite.configs is not None:
        return run_pinned(suite, task, agent, seed)
    return run_one(suite, task, agent, seed)


def run_budget(suite: Suite, task: Task, agent: str) -> int:
    """The agent-steps ``agent`` trains for on ``task`` (0 for a baseline)."""
    cfg = suite_configs(suite).agent(agent, task)
    if cfg.kind == "baseline":
        return 0
    if cfg.kind == "imitation":
        return imitation_budget(cfg, task)
    return task.budget


def _value(x: Any) -> float:
    return float(x) if x is not None and x == x else math.nan


def run_pinned(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    """Train (by its pinned config) and evaluate ``agent`` on ``task`` with ``seed``."""
    import torch

    torch.set_num_threads(1)
    cfg = suite_configs(suite).agent(agent, task)
    t0 = time.perf_counter()
    curve: list[list[float]] = []
    if cfg.kind == "baseline":
        make = baseline_factory(agent, seed, task.success_k)
    elif cfg.kind == "batched-ppo":
        from baselines.training.ppo_run import train_ppo

        result = train_ppo(ppo_config(cfg, task, seed))
        policy = result.trainer.policy(deterministic=True, seed=seed)
        make = lambda i, sc: policy  # noqa: E731
        sampler = result.trainer.policy(deterministic=False, seed=seed)
        make_sampled = lambda i, sc: sampler  # noqa: E731
        curve = [
            [int(r["agent_steps"]), _value(r["eval_success"]), _value(r["reference_success"])]
            for r in result.log
        ]
    else:
        from baselines.agents import SB3Policy
        from baselines.training.trainer import train

        try:
            result = train(imitation_config(cfg, task, seed))
        except ValueError as exc:  # the recipe cannot train on this task (e.g. its expert)
            return unsupported_record(suite, task, agent, seed, str(exc))
        model = result.model
        make = lambda i, sc: SB3Policy(model, deterministic=True)  # noqa: E731
        make_sampled = lambda i, sc: SB3Policy(model, deterministic=False)  # noqa: E731
        curve = [
            [
                int(r["timesteps"]),
                _value(r["agent_p_at_least_k"]),
                _value(r["reference_p_at_least_k"]),
            ]
            for r in result.log
        ]
    train_seconds = 0.0 if cfg.kind == "baseline" else time.perf_counter() - t0
    t1 = time.perf_counter()
    flies = {"batched": suite.batched_evaluation, "local_size": cfg.local_size}
    scores = evaluate_on_task(task, make, cfg.flies, **flies)
    sampled = {}
    if cfg.kind != "baseline":  # a learned policy also sampling its actions, reported apart
        s = evaluate_on_task(task, make_sampled, cfg.flies, trajectory=False, **flies)
        sampled = {"sampled": {k: s[k] for k in ("p_success", "p_all", "episodes")}}
    return {
        **run_header(suite, task, agent, seed),
        "budget": run_budget(suite, task, agent),
        **scores,
        **sampled,
        "train_seconds": round(train_seconds, 3),
        "eval_seconds": round(time.perf_counter() - t1, 3),
        "learning_curve": curve,
    }
