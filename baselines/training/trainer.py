"""Training stable-baselines3 agents on the environment (the library of ``uavthreat train``).

One policy flies every UAV (parameter sharing) through :class:`baselines.training.vec_env.UAVVecEnv`, the
SB3 vector environment over the batched simulator. During training the agent is evaluated every
``eval_every`` steps through :func:`uavthreat_env.evaluation.evaluate_policy` (the same code that
evaluates the reference planner and the random policy), and the run writes to ``--out DIR``:

``config.json``      the :class:`TrainConfig` (``uavthreat evaluate`` rebuilds the env from it)
``model.zip``        the final model, an SB3 zip (read back by :func:`baselines.agents.load_agent`,
                     weights only: ``PPO.load`` would unpickle what the file holds)
``model.json``       its record: steps, sha256 of the zip and of the config, ``finished``
``checkpoints/``     ``model_<steps>_steps.zip`` every ``checkpoint_every`` steps, each with its
                     record ``model_<steps>_steps.json`` (:mod:`baselines.training.model_io`)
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

Crash safety: nothing is written to ``--out`` before the config is checked (the ranges of
:data:`baselines.training.hyperparameters.HP_RANGES`) and the env and the model are built, so a
setting refused there leaves ``--out`` as it was. ``model.zip`` and every checkpoint are written to a temporary file in the same
directory and renamed over the target (:func:`save_model`), so a full disk or a killed run
leaves the previous complete file, never a truncated zip; each one's record is written just
before it. ``train(..., resume=True)`` (``uavthreat train ... --resume``) continues a run
killed mid-way from its newest checkpoint that loads (:func:`latest_checkpoint`), for the
remaining timesteps, with the same ``config.json`` (a different config, or one that is not a
config, is refused, naming the fields that differ). The step count of a checkpoint comes from
its record, which names the sha256 of its zip, never from its file name; a checkpoint without
a valid record, not a regular file, or of another network is skipped with a line naming it.
Nothing is unpickled: the model is rebuilt from ``config.json`` and only the weights and the
optimizer's state are read (``torch.load(weights_only=True)``). A finished run (``model.zip``
with its final record) is not trained again and its files are left byte for byte as they are
(``uavthreat train --resume`` says so and exits 0); a ``model.zip`` without that record is
refused rather than overwritten.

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
import io
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import SB3Policy, reference_policy
from baselines.training.learners import grid_cnn_class, imitate
from baselines.training.model_io import (
    MAX_MODEL_BYTES,
    ModelFileError,
    config_digest,
    load_model,
    make_model,
    make_vec_env,
    read_record,
    read_regular_file,
    record_path,
    save_model,
)
from baselines.training.ppo_config import FORMAT as PPO_FORMAT
from baselines.training.ppo_config import WEIGHTS_NAME
from baselines.training.sim_options import short
from baselines.training.train_config import (
    CONFIG_NAME,
    MODEL_NAME,
    TrainConfig,
    algo_class,
    read_config_json,
)
from uavthreat_env.atomic import (
    check_out,
    check_out_files,
    prepare_out_dir,
    write_csv,
    write_json,
)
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
#: Largest ``progress.csv`` read back on ``--resume`` [bytes] (a row is about 200 bytes).
MAX_LOG_BYTES = 64 << 20


def _say_nothing(line: str) -> None:
    pass


def latest_checkpoint(
    out: str | os.PathLike,
    config: TrainConfig,
    env: Any = None,
    say: Callable[[str], None] = _say_nothing,
) -> tuple[FilePath, int, Any] | None:
    """The newest checkpoint of run ``out`` that loads: ``(path, steps, model)``, or None.

    A checkpoint's steps come from its record (:func:`baselines.training.model_io.read_record`:
    the sha256 of the zip and of ``config``), never from its name. Checkpoints are tried by
    recorded steps, newest first; one without a valid record, one that is not a regular file,
    or one whose weights do not fit ``config``'s network (another observation) is skipped
    with a line to ``say`` naming it, so a run killed at any moment resumes from its last
    complete checkpoint. The model is rebuilt on ``env`` with the optimizer's state and its
    ``num_timesteps``.
    """
    ck = FilePath(out) / CHECKPOINT_DIR
    claims = []
    for path in sorted(ck.glob("model_*_steps.zip")):
        try:
            claims.append((read_record(path, None, config)["num_timesteps"], path))
        except (ModelFileError, OSError) as exc:
            say(f"--resume: skipped {os.fspath(path)!r}: {_reason(exc)}")
    for steps, path in sorted(claims, key=lambda c: c[0], reverse=True):
        try:
            data = read_regular_file(path, MAX_MODEL_BYTES, "the checkpoint")
            read_record(path, data, config)  # these bytes are the ones recorded
            model = load_model(path, config, env, data=data, optimizer=True)
        except (ModelFileError, OSError) as exc:
            say(f"--resume: skipped {os.fspath(path)!r}: {_reason(exc)}")
            continue
        model.num_timesteps = steps
        if hasattr(model, "_n_calls"):  # DQN's count of vector steps (target updates)
            model._n_calls = steps // max(int(model.n_envs), 1)
        return path, steps, model
    return None


def _reason(exc: BaseException) -> str:
    return str(exc).rstrip(".") or type(exc).__name__


def _read_log(path: FilePath) -> list[dict[str, Any]]:
    """The rows of a run's ``progress.csv`` (numbers parsed), to continue its log.

    ``ValueError`` naming the file (and row) for one that is not a regular file, not UTF-8,
    not CSV, or has a row without a whole-number ``timesteps``.
    """
    if not os.path.lexists(path):
        return []
    name = os.fspath(path)
    hint = "mend or delete it to resume (its evaluations are then left out of the log)."
    try:
        text = read_regular_file(path, MAX_LOG_BYTES, "--resume: the log").decode("utf-8")
    except ModelFileError as exc:  # not a regular file, or too large
        raise ValueError(f"{str(exc).rstrip('.')}: {hint}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"--resume: {name!r} is not UTF-8 text ({exc.reason} at byte {exc.start}): {hint}"
        ) from None
    rows = []
    try:
        for i, row in enumerate(csv.DictReader(io.StringIO(text, newline="")), start=2):
            parsed: dict[str, Any] = {}
            for k, v in row.items():
                try:
                    parsed[k] = json.loads(v)
                except (ValueError, TypeError, RecursionError):
                    parsed[k] = float("nan") if v == "nan" else v
            steps = parsed.get("timesteps")
            if type(steps) is not int or steps < 0:
                raise ValueError(
                    f"--resume: {name!r} line {i} has timesteps={short(row.get('timesteps'))}, "
                    f"not a whole number >= 0: {hint}"
                )
            rows.append(parsed)
    except csv.Error as exc:
        raise ValueError(f"--resume: {name!r} is not CSV ({exc}): {hint}") from None
    return rows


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
    #: ``resume=True`` found the run finished: nothing was trained or written
    already_finished: bool = False


def _callback(
    config: TrainConfig,
    out: FilePath | None,
    progress: bool,
    log: list,
    t0: list,
    start: int = 0,
    offset: int = 0,
    train_time: float = 0.0,
    say: Callable[[str], None] = _say_nothing,
):
    from stable_baselines3.common.callbacks import BaseCallback

    digest = config_digest(config)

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
                record = {"num_timesteps": n, "config_sha256": digest, "finished": False}
                path = out / CHECKPOINT_DIR / f"model_{n}_steps.zip"
                try:
                    save_model(self.model, path, record)
                except ValueError as exc:  # a directory in its place: the run goes on
                    say(f"checkpoint {os.fspath(path)!r} not written: {exc}")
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
    path = out / CONFIG_NAME
    old = read_config_json(
        path,
        "give the --out directory of a run started by 'uavthreat train' (or drop --resume to "
        "start one).",
        context="--resume: ",
    )
    if isinstance(old, dict) and old.get("format") == PPO_FORMAT:
        raise ValueError(
            f"--resume: the run in {os.fspath(out)!r} was trained by the batched engine "
            "(--engine batched, the default of --algo ppo, ippo and mappo), which keeps no "
            "checkpoints to resume from: train again into a new --out directory, or give "
            "--engine sb3 to a new --algo ppo run that --resume can continue."
        )
    if not isinstance(old, dict) or old.get("format") != "uavthreat-train-config":
        raise ValueError(
            f"--resume: {os.fspath(path)!r} holds {type(old).__name__} {short(old)}, not the "
            "config of a training run: give the --out directory of a run started by "
            "'uavthreat train', or train into a new --out directory."
        )
    new = json.loads(json.dumps(config.to_dict()))  # the JSON form, as written
    if old != new:
        keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        diff = ", ".join(f"{k}: {short(old.get(k))} -> {short(new.get(k))}" for k in keys)
        raise ValueError(
            f"--resume: the run in {os.fspath(out)!r} was started with another config ({diff}): "
            "resume with the same arguments, or train into a new --out directory."
        )


def _finished_run(config: TrainConfig, out: FilePath) -> TrainResult | None:
    """The run in ``out`` if its ``model.zip`` is the recorded final model of ``config``.

    None when there is no ``model.zip`` (the run did not finish). A ``model.zip`` without a
    valid final record (a run of an earlier version, a foreign or replaced file) is refused:
    resuming would overwrite it.
    """
    path = out / MODEL_NAME
    if not os.path.lexists(path):
        return None
    try:
        data = read_regular_file(path, MAX_MODEL_BYTES, "--resume: the final model")
        record = read_record(path, data, config)
        if not record.get("finished"):
            raise ModelFileError(f"its record {os.fspath(record_path(path))!r} is not final")
        model = load_model(path, config, data=data)
    except ModelFileError as exc:
        raise ValueError(
            f"--resume: {os.fspath(path)!r} exists, but {_reason(exc).removeprefix('--resume: ')}"
            ": it is not this run's recorded final model, and resuming would replace it; "
            "evaluate it with 'uavthreat evaluate', or move it away to continue the run from "
            "its checkpoints."
        ) from None
    model.num_timesteps = record["num_timesteps"]
    flown = record.get("transitions")
    flown = flown if type(flown) is int and flown >= 0 else record["num_timesteps"]
    log = _read_log(out / "progress.csv")
    return TrainResult(model, log, float("nan"), out, flown, already_finished=True)


def _check_outputs(out: FilePath) -> None:
    """Refuse a run directory where a file of the run cannot be written (a directory in the
    place of ``model.zip``, ``model.json``, ..., or a file in the place of ``checkpoints/``)."""
    names = (CONFIG_NAME, MODEL_NAME, record_path(MODEL_NAME).name, "progress.csv")
    check_out_files(out, (*names, "learning_curve.png"))
    if (out / WEIGHTS_NAME).exists():  # load_agent(out) would read that run, not this one
        raise ValueError(
            f"--out {os.fspath(out)!r} holds a batched-PPO run ({WEIGHTS_NAME}): an SB3 run "
            "beside it would leave one directory of two runs; train into a new --out directory "
            f"or remove {WEIGHTS_NAME} and its config.json."
        )
    ck = out / CHECKPOINT_DIR
    if os.path.lexists(ck) and not ck.is_dir():
        raise ValueError(
            f"--out: {os.fspath(ck)!r} is not a directory, where the run writes its "
            "checkpoints: move it away, or train into a new --out directory."
        )


def _evaluate_once(config, out_dir, log, t0, model, used, train_time) -> None:
    """One evaluation of ``model`` as it is (imitation alone, or a resume with nothing left)."""
    cb = _callback(config, out_dir, False, log, t0, offset=used, train_time=train_time)
    cb.init_callback(model)
    cb.num_timesteps = int(model.num_timesteps)
    cb.t_last = time.perf_counter()
    cb._evaluate()
    t0[0] = train_time


def train(
    config: TrainConfig,
    out: str | os.PathLike | None = None,
    progress: bool = False,
    resume: bool = False,
    say: Callable[[str], None] = _say_nothing,
) -> TrainResult:
    """Train ``config.algo`` on ``config``'s mission; write the run to ``out`` (module doc).

    ``resume=True`` continues the run in ``out`` (same config) from its newest complete
    checkpoint (:func:`latest_checkpoint`) for the remaining ``config.timesteps - steps``
    (from scratch if it has none), telling ``say`` which checkpoint it took and which it
    skipped. A finished run (its ``model.zip`` with a valid final record) is left as it is:
    the result has ``already_finished`` and its recorded model and log. Returns the model,
    the evaluation log (one dict per evaluation, as ``progress.csv``) and the training speed
    [env steps/s] (wall time of ``learn`` without the evaluations).
    """
    import torch

    torch.set_num_threads(1)  # small networks: threads cost more than they give on 2 cores
    if resume and out is None:
        raise ValueError("resume=True needs out: give the directory of the run to continue.")
    if resume and config.algo in IMITATION_ALGOS:
        raise ValueError(
            f"--resume continues PPO, MaskablePPO and DQN runs from their checkpoints; algo="
            f"{config.algo!r} imitates the planner in one pass (minutes): train it again into --out."
        )
    # created once the model is built; "" is refused, not read as the working directory
    out_dir = check_out(out) if out is not None else None
    old_log: list[dict[str, Any]] = []
    if resume:
        _check_resume(config, out_dir)
        finished = _finished_run(config, out_dir)
        if finished is not None:
            return finished
        old_log = _read_log(out_dir / "progress.csv")  # a damaged log fails before training
    if out_dir is not None:
        _check_outputs(out_dir)  # before training, not after it
    # The env and the model are built before anything is written: a setting that SB3, torch or
    # the network refuses leaves --out as it was.
    env = make_vec_env(config)
    try:
        found = latest_checkpoint(out_dir, config, env, say) if resume else None
        model = make_model(config, env) if found is None else found[2]
    except BaseException:
        env.close()
        raise
    if out_dir is not None:
        prepare_out_dir(out_dir)
        write_json(out_dir / CONFIG_NAME, config.to_dict())
        (out_dir / CHECKPOINT_DIR).mkdir(exist_ok=True)
    log: list[dict[str, Any]] = []
    start = 0
    if found is None:
        if resume:
            say(
                f"--resume: no usable checkpoint in {os.fspath(out_dir)!r}: training from the start"
            )
    else:
        path, start, model = found
        say(f"--resume: continuing from {os.fspath(path)!r} ({start} of {config.timesteps} steps)")
        # the evaluations up to the checkpoint; later ones are made again
        log = [r for r in old_log if r["timesteps"] <= start]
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
                config,
                out_dir,
                progress,
                log,
                t0,
                start,
                offset=used,
                train_time=imitation_time,
                say=say,
            )
            model.learn(remaining, callback=cb, reset_num_timesteps=found is None)
        elif not log:  # a checkpoint at the budget, killed before its evaluation
            _evaluate_once(config, out_dir, log, t0, model, used, imitation_time)
        else:
            t0[0] = imitation_time
        flown = used + remaining
    else:  # imitation only: one evaluation of the cloned policy
        _evaluate_once(config, out_dir, log, t0, model, used, imitation_time)
        flown = used
    speed = flown / max(t0[0], 1e-9)
    if out_dir is not None:
        record = {
            "num_timesteps": int(model.num_timesteps),
            "transitions": used + int(model.num_timesteps),  # of the whole run
            "config_sha256": config_digest(config),
            "finished": True,
        }
        save_model(model, out_dir / MODEL_NAME, record)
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
