"""Training stable-baselines3 agents on the environment (the library of ``uavthreat train``).

One policy flies every UAV (parameter sharing) through :class:`baselines.training.vec_env.UAVVecEnv`, the
SB3 vector environment over the batched simulator. During training the agent is evaluated every
``eval_every`` steps through :func:`uavthreat_env.evaluation.evaluate_policy` (the same code that
evaluates the reference planner and the random policy), and the run writes to ``--out DIR``:

``config.json``      the :class:`TrainConfig` (``uavthreat evaluate`` rebuilds the env from it)
``model.zip``        the final model (``PPO.load`` / ``MaskablePPO.load`` / ``DQN.load``)
``checkpoints/``     ``model_<steps>_steps.zip`` every ``checkpoint_every`` steps
``progress.csv``     one row per evaluation: steps, wall time, steps/s, P(>= k) of the agent with
                     its 95 % Wilson interval, P(all), mean steps, the reference's P(>= k)
``learning_curve.png`` agent vs reference success against training steps

Default hyperparameters (:func:`default_hyperparameters`; chosen on ``tiny`` and the §8 map)
----------------------------------------------------------------------------------------------
PPO / MaskablePPO: ``n_steps=32`` per slot (16 episodes x m UAVs -> 512 m transitions per
rollout: frequent updates matter more than long rollouts on these sparse-reward missions),
``batch_size=256``, ``n_epochs=10``, ``learning_rate=1e-3``, ``gamma=0.99`` (the mission reward
is +1 on arrival; a discount close to 1 keeps the agent from trading survival for a shorter
path: with gamma = 0.99 a path 10 moves shorter is worth 10 % of risk), ``gae_lambda=0.95``,
``ent_coef=0.01``, ``clip_range=0.2``. DQN: ``learning_rate=5e-4``, ``buffer_size=100_000``,
``learning_starts=5_000``, ``batch_size=128``, ``train_freq=1`` (vector step),
``gradient_steps=1``, ``target_update_interval=2_000``, ``exploration_fraction=0.3``,
``exploration_final_eps=0.05``, same gamma.
Networks: ``observation="local"`` (default; a 7x7 belief window + target vector, the same size
on every map) -> an MLP ``[64, 64]``; ``observation="grid"`` (the (4, rows, cols) image) ->
:class:`GridCNN` (two 3x3 convolutions, the second with stride 2, then a 128-unit layer) and
the same heads. Reward shaping: ``progress_reward=0.5``, a potential-based term (Ng et al.
1999, Phi = 0.5 (1 - moves-to-target / moves-from-origin), Phi = 0 once terminated) that
leaves the optimal policies of the mission reward unchanged and lets the agent find the target
at all (a random walk reaches it in 0.2 % of the episodes on ``tiny``).
Risk cost: ``exposure_cost=1.0``, a dense reward ``-log(1 - P(S_j))`` per entered cell j (the
Eq. 6 link weight on the belief). Without it the agent maximises the *discounted* success
gamma^L P(arrive) and takes risk for shorter paths (measured on the §8 map: a 30-move path with
P = 0.86 instead of the 58-move zero-risk detour of the reference, with gamma = 0.99; 37 moves
and P = 0.92 with gamma = 0.995), while larger discounts (0.999) did not learn at all within
300k steps (no time pressure: the agent loiters). With the risk cost the return is the
planner's objective (Eq. 5) plus the arrival bonus, and gamma = 0.99 learns fast.

Evaluation: by default the agent's most probable action (SB3's ``deterministic=True``);
``--stochastic-eval`` samples its distribution instead (seeded, reproducible). Measured on the
§8 map with 3 UAVs and ``at_least_k``: team policies that reach the target in nearly every
training rollout can cycle forever when made deterministic (the UAVs share one observation
and so one argmax), while their sampled versions arrive (benchmarks/bench_rl.py).

Crash safety: ``model.zip`` and every checkpoint are written to a temporary file in the same
directory and renamed over the target (:func:`save_model`), so a full disk or a killed run
leaves the previous complete file, never a truncated zip. ``train(..., resume=True)``
(``uavthreat train ... --resume``) continues a run killed mid-way from its newest checkpoint
that loads (:func:`latest_checkpoint`), for the remaining timesteps, with the same
``config.json`` (a different config is refused, naming the fields that differ).

Random maps: ``--scenario random-areas --train-seeds 0:10000 --eval-seeds 100000:100100`` flies
a fresh map per training episode and evaluates on held-out maps (the ranges must not overlap).

Imitation (``algo`` ``bc``, ``dagger``, ``bc+ppo``; :mod:`baselines.training.learners`): the model is a
PPO whose policy is trained by behaviour cloning / DAgger of :class:`baselines.imitation.expert.
PlannerExpert` before (``bc+ppo``) or instead of PPO; the UAV-steps flown for imitation count
against ``timesteps`` and are the ``timesteps`` of the log rows. ``config.policy`` names the
network (:func:`baselines.training.learners.policy_spec`), ``config.init_from`` a run whose weights the
policy starts from. Teams (``n_uavs > 1``): the expert labels UAV i with the §7 sequential plan
(strategy ``sequential-penalty``, ``hp["expert_penalty"]``), and the default network of
``uavthreat train`` is ``team-planner-vin`` (:mod:`baselines.networks.team_vin`), so one shared
policy sends the UAVs different ways.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import SB3Policy, reference_policy
from baselines.training.learners import grid_cnn_class, imitate, policy_spec
from baselines.training.train_config import (
    CONFIG_NAME,
    IMITATION_DEFAULTS,
    MODEL_NAME,
    TrainConfig,
    algo_class,
    read_config_json,
)
from baselines.training.vec_env import UAVVecEnv, UAVVecMonitor
from uavthreat_env.atomic import atomic_write, prepare_out_dir, write_csv, write_json
from uavthreat_env.evaluation import MissionReport

#: Algorithms that imitate the planner (no checkpoints during imitation, so no --resume).
IMITATION_ALGOS = ("bc", "dagger", "bc+ppo")

__all__ = [
    "TrainResult",
    "make_vec_env",
    "make_model",
    "algo_class",
    "grid_cnn_class",
    "latest_checkpoint",
    "save_model",
    "train",
]

CHECKPOINT_DIR = "checkpoints"


def save_model(model: Any, path: str | os.PathLike) -> None:
    """``model.save`` atomically: into a temporary file of the same directory, then renamed
    over ``path``; on any error (a full disk) the old file is kept and the temporary removed."""
    with atomic_write(path, "wb") as f:
        model.save(f)


def _checkpoint_steps(path: FilePath) -> int | None:
    stem = path.name
    if not (stem.startswith("model_") and stem.endswith("_steps.zip")):
        return None
    digits = stem[len("model_") : -len("_steps.zip")]
    return int(digits) if digits.isdigit() else None


def latest_checkpoint(out: str | os.PathLike, algo: str) -> tuple[FilePath, int, Any] | None:
    """The newest checkpoint of run ``out`` that loads: ``(path, steps, model)``, or None.

    Checkpoints are tried newest first; one that does not load (a foreign or damaged file) is
    skipped, so a run killed at any moment resumes from its last complete checkpoint.
    """
    ck = FilePath(out) / CHECKPOINT_DIR
    found = sorted(
        ((n, p) for p in ck.glob("model_*_steps.zip") if (n := _checkpoint_steps(p)) is not None),
        reverse=True,
    )
    for n, path in found:
        try:
            model = algo_class(algo).load(path, device="cpu")
        except Exception:  # a damaged file: the previous checkpoint is complete
            continue
        return path, n, model
    return None


def _read_log(path: FilePath) -> list[dict[str, Any]]:
    """The rows of a run's ``progress.csv`` (numbers parsed), up to a resumed checkpoint."""
    if not path.is_file():
        return []
    rows = []
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            parsed: dict[str, Any] = {}
            for k, v in row.items():
                try:
                    parsed[k] = json.loads(v)
                except (json.JSONDecodeError, TypeError):
                    parsed[k] = float("nan") if v == "nan" else v
            rows.append(parsed)
    return rows


def make_vec_env(config: TrainConfig, seed: int | None = None) -> UAVVecMonitor:
    """The training env: :class:`UAVVecMonitor` over :class:`UAVVecEnv` for ``config``
    (its SimConfig with the learner's discount, :meth:`TrainConfig.train_sim`)."""
    venv = UAVVecEnv(
        config.scenario,
        n_episodes=config.n_episodes,
        config=config.train_sim(),
        map_seeds=config.train_seeds,
        scenario_kwargs=config.scenario_kwargs,
        seed=config.seed if seed is None else seed,
    )
    return UAVVecMonitor(venv)


def make_model(config: TrainConfig, env: Any):
    """A fresh SB3 model of ``config.algo`` on ``env`` with the configured hyperparameters and
    the network of ``config.policy`` (:func:`baselines.training.learners.policy_spec`); the imitation
    algorithms get a PPO model. With ``config.init_from`` the policy starts from that run's
    weights (the same network is required)."""
    hp = {k: v for k, v in config.hp.items() if k not in IMITATION_DEFAULTS}
    hp.pop("net_arch", None)
    hp.pop("features_dim", None)
    policy, policy_kwargs = policy_spec(config)
    cls = algo_class(config.algo)
    model = cls(
        policy,
        env,
        seed=config.seed,
        device="cpu",
        verbose=0,
        policy_kwargs=policy_kwargs,
        **hp,
    )
    if config.init_from is not None:
        from baselines.agents import load_agent

        src, _ = load_agent(config.init_from)
        if not hasattr(src, "policy"):
            raise ValueError(
                f"init_from={config.init_from!r} is a batched-PPO run: --init-from starts an SB3 "
                "model from an SB3 run (uavthreat train --engine sb3)."
            )
        try:
            model.policy.load_state_dict(src.policy.state_dict())
        except RuntimeError as exc:
            raise ValueError(
                f"init_from={config.init_from!r} has another network than policy="
                f"{config.policy!r}: give the run's --policy and --observation ({exc})"
            ) from None
    return model


@dataclass
class TrainResult:
    """What :func:`train` returns: the model, the log rows and the measured speed."""

    model: Any
    log: list[dict[str, Any]]
    steps_per_second: float
    out: FilePath | None
    #: environment transitions flown (UAV-steps, imitation included; an imitation run stops
    #: when its DAgger rounds are done, often well within ``config.timesteps``)
    transitions: int = 0


def _callback(
    config: TrainConfig,
    out: FilePath | None,
    progress: bool,
    log: list,
    t0: list,
    start: int = 0,
    offset: int = 0,
    train_time: float = 0.0,
):
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainCallback(BaseCallback):
        """Progress bar, periodic evaluation against the reference, checkpoints, CSV log."""

        def __init__(self) -> None:
            super().__init__()
            self.bar = None
            # a resumed run continues the schedules from its checkpoint's step count
            self.next_eval = (start // config.eval_every + 1) * config.eval_every
            ck = config.checkpoint_every or config.eval_every
            self.ck_every = ck
            self.next_ck = (start // ck + 1) * ck
            self.reference: MissionReport | None = None
            self.train_time = train_time  # seconds of training so far (imitation before PPO)
            self.t_last = 0.0

        def _on_training_start(self) -> None:
            if progress:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=config.timesteps, desc=f"train {config.algo}", unit="step")
            self.t_last = time.perf_counter()

        def _evaluate(self) -> None:
            self.train_time += time.perf_counter() - self.t_last
            steps = int(self.num_timesteps) + offset  # + the transitions of imitation
            k = config.sim.k if config.sim.reward == "at_least_k" else 1
            policy = SB3Policy(self.model, deterministic=config.eval_deterministic, seed=12345)
            rep = evaluate_agent(policy, config, config.eval_episodes, seed=12345)
            if self.reference is None:
                self.reference = evaluate_agent(
                    reference_policy(), config, config.eval_episodes, seed=12345, observation="grid"
                )
            lo, hi = rep.interval(k)
            log.append(
                {
                    "timesteps": steps,
                    "train_seconds": round(self.train_time, 3),
                    "steps_per_second": round(steps / max(self.train_time, 1e-9), 1),
                    "k": k,
                    "agent_p_at_least_k": rep.p_at_least(k),
                    "agent_ci_low": lo,
                    "agent_ci_high": hi,
                    "agent_p_all": rep.p_all,
                    "agent_mean_steps": rep.mean_flight_time,
                    "reference_p_at_least_k": self.reference.p_at_least(k),
                    "reference_p_all": self.reference.p_all,
                    "episodes": rep.episodes,
                    # success of the UAV episodes of the last rollouts (stochastic policy)
                    "train_success": (
                        float(np.mean(self.model.ep_success_buffer))
                        if getattr(self.model, "ep_success_buffer", None)
                        else float("nan")
                    ),
                }
            )
            if out is not None:
                write_csv(out / "progress.csv", log)
            if self.bar is not None:
                self.bar.set_postfix(
                    agent=f"{rep.p_at_least(k):.2f}", ref=f"{self.reference.p_at_least(k):.2f}"
                )
            self.t_last = time.perf_counter()

        def _on_step(self) -> bool:
            n = int(self.num_timesteps)
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if out is not None and n >= self.next_ck:
                save_model(self.model, out / CHECKPOINT_DIR / f"model_{n}_steps.zip")
                self.next_ck += self.ck_every
            if n >= self.next_eval:
                self._evaluate()
                self.next_eval += config.eval_every
            return True

        def _on_training_end(self) -> None:
            # learn() overshoots to a whole rollout: evaluate again only if none was that recent
            rollout = self.training_env.num_envs * int(getattr(self.model, "n_steps", 1))
            if not log or int(self.num_timesteps) + offset - log[-1]["timesteps"] >= rollout:
                self._evaluate()
            else:
                self.train_time += time.perf_counter() - self.t_last
            t0[0] = self.train_time
            if self.bar is not None:
                self.bar.close()

    return TrainCallback()


def _check_resume(config: TrainConfig, out: FilePath) -> None:
    """Refuse to resume ``out`` with a config other than the one its run was started with."""
    old = read_config_json(
        out / CONFIG_NAME,
        "give the --out directory of a run started by 'uavthreat train' (or drop --resume to "
        "start one).",
        context="--resume: ",
    )
    new = json.loads(json.dumps(config.to_dict()))  # the JSON form, as written
    if old != new:
        keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        diff = ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in keys)
        raise ValueError(
            f"--resume: the run in {os.fspath(out)!r} was started with another config ({diff}): "
            "resume with the same arguments, or train into a new --out directory."
        )


def train(
    config: TrainConfig,
    out: str | os.PathLike | None = None,
    progress: bool = False,
    resume: bool = False,
) -> TrainResult:
    """Train ``config.algo`` on ``config``'s mission; write the run to ``out`` (module doc).

    ``resume=True`` continues the run in ``out`` (same config) from its newest complete
    checkpoint for the remaining ``config.timesteps - steps`` (from scratch if it has none).
    Returns the model, the evaluation log (one dict per evaluation, as ``progress.csv``) and the
    training speed [env steps/s] (wall time of ``learn`` without the evaluations).
    """
    import torch

    torch.set_num_threads(1)  # small networks: threads cost more than they give on 2 cores
    if resume and out is None:
        raise ValueError("resume=True needs out: give the directory of the run to continue.")
    out_dir = prepare_out_dir(out) if out is not None else None
    if resume and config.algo in IMITATION_ALGOS:
        raise ValueError(
            f"--resume continues PPO, MaskablePPO and DQN runs from their checkpoints; algo="
            f"{config.algo!r} imitates the planner in one pass (minutes): train it again into --out."
        )
    if resume:
        _check_resume(config, out_dir)
    if out_dir is not None:
        write_json(out_dir / CONFIG_NAME, config.to_dict())
        (out_dir / CHECKPOINT_DIR).mkdir(exist_ok=True)
    env = make_vec_env(config)
    found = latest_checkpoint(out_dir, config.algo) if resume else None
    log: list[dict[str, Any]] = []
    start = 0
    if found is None:
        model = make_model(config, env)
    else:
        _, start, model = found
        model.set_env(env)
        # the evaluations up to the checkpoint; later ones are made again
        log = [r for r in _read_log(out_dir / "progress.csv") if r["timesteps"] <= start]
    t0 = [0.0]
    used, imitation_time = 0, 0.0
    if config.algo in IMITATION_ALGOS:
        frac = float(config.hp["imitation_fraction"]) if config.algo == "bc+ppo" else 1.0
        t_im = time.perf_counter()
        used = imitate(model, config, max(1, int(frac * config.timesteps)))["transitions"]
        imitation_time = time.perf_counter() - t_im
    ppo_steps = config.timesteps - used if config.algo == "bc+ppo" else 0
    if config.algo not in ("bc", "dagger") and (config.algo != "bc+ppo" or ppo_steps > 0):
        # a resumed (PPO) run trains only what its checkpoint has not flown yet
        remaining = max((ppo_steps or config.timesteps) - start, 0)
        if remaining > 0:
            cb = _callback(
                config, out_dir, progress, log, t0, start, offset=used, train_time=imitation_time
            )
            model.learn(remaining, callback=cb, reset_num_timesteps=found is None)
        else:
            t0[0] = imitation_time
        flown = used + remaining
    else:  # imitation only: one evaluation of the cloned policy
        cb = _callback(config, out_dir, False, log, t0, offset=used, train_time=imitation_time)
        cb.init_callback(model)
        cb.num_timesteps = 0
        cb.t_last = time.perf_counter()
        cb._evaluate()
        t0[0] = imitation_time
        flown = used
    speed = flown / max(t0[0], 1e-9)
    if out_dir is not None:
        save_model(model, out_dir / MODEL_NAME)
        write_csv(out_dir / "progress.csv", log)
        from baselines.training.curves import learning_curve  # lazy: matplotlib

        learning_curve(log, out_dir / "learning_curve.png", title=_title(config))
    env.close()
    return TrainResult(model, log, speed, out_dir, int(flown))


def _title(config: TrainConfig) -> str:
    sim = config.sim
    maps = (
        f"random maps {config.train_seeds[0]}:{config.train_seeds[1]}"
        if config.train_seeds
        else config.scenario
    )
    return f"{config.algo} on {maps}, {sim.n_uavs} UAV(s), {sim.observation} obs"
