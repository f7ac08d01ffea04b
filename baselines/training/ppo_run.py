"""A batched PPO / IPPO / MAPPO run: train, evaluate, log, save (``uavthreat train --engine batched``).

:func:`train_ppo` trains :class:`~baselines.training.batched_ppo.BatchedPPO` on ``config``,
evaluates the policy every ``eval_every`` agent-steps through the project's evaluation
(:func:`baselines.agent_evaluation.evaluate_agent`: the PettingZoo env, on the fixed map or the
held-out maps of ``eval_seeds``, the same episodes as the reference planner's) and writes:

``OUT/config.json``    the validated :class:`~baselines.training.ppo_config.PPOConfig`
``OUT/model.pt``       the network's ``state_dict`` (tensors only; :func:`~baselines.training.
                       ppo_policy.load_run` rebuilds the network from the config)
``OUT/progress.csv``   one row per evaluation: agent-steps, seconds, success of the policy
                       (deterministic or sampled, ``eval_deterministic``) with its 95 % Wilson
                       interval, and the reference's

With ``log_dir`` every run also gets ``LOG_DIR/<algo>-<scenario>-seed<S>[-N]/`` holding a
TensorBoard event file (``torch.utils.tensorboard``) and ``train.csv``, one row per update: the
losses, entropy, approximate KL, clip fraction, explained variance, the training success,
reward per step, speed, and the evaluations' success when one ran.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import reference_policy
from baselines.training.batched_ppo import BatchedPPO
from baselines.training.ppo_config import PPOConfig
from baselines.training.ppo_policy import save_run
from baselines.training.train_config import MODEL_NAME
from uavthreat_env.atomic import check_out, prepare_out_dir, write_csv

__all__ = ["PPORunResult", "train_ppo", "run_log_dir", "RunLogger"]


@dataclass
class PPORunResult:
    """What :func:`train_ppo` returns."""

    trainer: BatchedPPO
    log: list[dict[str, Any]] = field(default_factory=list)
    agent_steps: int = 0
    steps_per_second: float = 0.0
    log_dir: FilePath | None = None


def run_log_dir(log_dir: str | os.PathLike, config: PPOConfig) -> FilePath:
    """A fresh directory ``<algo>-<scenario>-seed<S>`` under ``log_dir`` (``-2``, ``-3``, ...
    when taken)."""
    root = FilePath(log_dir)
    base = f"{config.algo}-{config.scenario}-seed{config.seed}"
    path, n = root / base, 1
    while path.exists():
        n += 1
        path = root / f"{base}-{n}"
    path.mkdir(parents=True)
    return path


class RunLogger:
    """TensorBoard scalars and a CSV row per update, under one run directory."""

    def __init__(self, path: FilePath) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.path = path
        self.writer = SummaryWriter(log_dir=os.fspath(path))
        self._file = open(path / "train.csv", "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv: csv.DictWriter | None = None
        self._columns: list[str] = []

    def write(self, step: int, row: dict[str, Any]) -> None:
        for key, value in row.items():
            if isinstance(value, (int, float)) and math.isfinite(float(value)):
                self.writer.add_scalar(key, float(value), step)
        if self._csv is None:
            self._columns = list(row)
            self._csv = csv.DictWriter(self._file, self._columns, extrasaction="ignore")
            self._csv.writeheader()
        self._csv.writerow({k: row.get(k, "") for k in self._columns})
        self._file.flush()

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
        self._file.close()


def _eval_row(trainer: BatchedPPO, config: PPOConfig, reference: float | None) -> dict[str, Any]:
    policy = trainer.policy(deterministic=config.eval_deterministic, seed=config.seed)
    report = evaluate_agent(policy, config, config.eval_episodes, seed=0)
    k = config.sim.k if config.sim.reward == "at_least_k" else 1
    lo, hi = report.interval(k)
    return {
        "agent_steps": trainer.agent_steps,
        "k": k,
        "eval_success": report.p_at_least(k),
        "eval_ci_low": lo,
        "eval_ci_high": hi,
        "eval_p_all": report.p_all,
        "reference_success": reference,
    }


def train_ppo(
    config: PPOConfig,
    out: str | os.PathLike | None = None,
    *,
    log_dir: str | os.PathLike | None = None,
    progress: bool = False,
    evaluate: bool = True,
) -> PPORunResult:
    """Train ``config`` (module doc); ``out`` (optional) gets the run's files."""
    if out is not None and (check_out(out) / MODEL_NAME).exists():
        raise ValueError(
            f"--out {os.fspath(out)!r} holds an SB3 run ({MODEL_NAME}): a batched-PPO run beside "
            "it would leave one directory of two runs; train into a new --out directory or "
            f"remove {MODEL_NAME} and its config.json."
        )
    out_path = prepare_out_dir(out) if out is not None else None
    trainer = BatchedPPO(config)
    result = PPORunResult(trainer)
    logger = None
    if log_dir is not None:
        result.log_dir = run_log_dir(log_dir, config)
        logger = RunLogger(result.log_dir)
    reference = None
    if evaluate:
        k = config.sim.k if config.sim.reward == "at_least_k" else 1
        ref = evaluate_agent(
            reference_policy(), config, config.eval_episodes, 0, observation="grid"
        )
        reference = ref.p_at_least(k)
    next_eval = min(config.eval_every, config.timesteps)
    t0 = time.perf_counter()
    train_seconds = 0.0
    t_last = t0

    def on_update(tr: BatchedPPO) -> None:
        nonlocal next_eval, train_seconds, t_last
        now = time.perf_counter()
        train_seconds += now - t_last
        row: dict[str, Any] = {
            "agent_steps": tr.agent_steps,
            "updates": tr.updates,
            "seconds": round(now - t0, 3),
            **{k: float(v) for k, v in tr.stats.items()},
        }
        if evaluate:  # the same columns in every row; NaN where no evaluation ran
            row.update(eval_success=math.nan, eval_ci_low=math.nan, eval_ci_high=math.nan)
        if evaluate and (tr.agent_steps >= next_eval or tr.agent_steps >= config.timesteps):
            ev = _eval_row(tr, config, reference)
            ev["seconds"] = round(now - t0, 3)
            result.log.append(ev)
            row.update({k: v for k, v in ev.items() if k.startswith("eval_")})
            while next_eval <= tr.agent_steps:
                next_eval += config.eval_every
            if progress:
                print(
                    f"{tr.agent_steps} agent-steps: success {ev['eval_success']:.3f} "
                    f"(reference {reference:.3f})",
                    flush=True,
                )
        if logger is not None:
            logger.write(tr.agent_steps, row)
        t_last = time.perf_counter()

    try:
        trainer.learn(config.timesteps, on_update)
    finally:
        if logger is not None:
            logger.close()
    result.agent_steps = trainer.agent_steps
    result.steps_per_second = trainer.agent_steps / max(train_seconds, 1e-9)
    if out_path is not None:
        save_run(out_path, config, trainer.model)
        if result.log:
            write_csv(out_path / "progress.csv", result.log)
    return result
