"""``uavthreat train``: train a stable-baselines3 agent (or, ``--engine rllib``, RLlib PPO).

The command: its arguments (:func:`add_parser`), the :class:`~baselines.train_config.TrainConfig`
they make (:func:`config_from_args`) and :func:`run`. The library is :mod:`baselines.training`
(what the run writes, the default hyperparameters and shaping: see its module doc).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path as FilePath
from typing import Any

from uavthreat_env.config import REWARD_MODES
from uavthreat_env.sim import resolve_scenario

from ..cli_common import add_set_argument, parse_set, positive_int, seed_range
from ..train_config import ALGOS, MODEL_NAME, TrainConfig
from ..training import train

__all__ = ["add_parser", "run"]

#: Hyperparameters of the SB3 algorithms that are numbers (what ``--hp`` checks early; others
#: such as ``policy_kwargs`` are passed on as given).
NUMERIC_HYPERPARAMETERS = frozenset(
    {
        "gamma", "learning_rate", "n_steps", "batch_size", "n_epochs", "gae_lambda",
        "ent_coef", "vf_coef", "clip_range", "max_grad_norm", "buffer_size",
        "learning_starts", "train_freq", "gradient_steps", "target_update_interval",
        "exploration_fraction", "exploration_initial_eps", "exploration_final_eps", "tau",
    }
)  # fmt: skip


def parse_hyperparameter(text: str) -> tuple[str, object]:
    """argparse type of ``--hp KEY=VALUE``: VALUE read as JSON; a numeric hyperparameter
    (:data:`NUMERIC_HYPERPARAMETERS`) must be a number, named with the value in the error."""
    key, value = parse_set(text)
    if key in NUMERIC_HYPERPARAMETERS and (
        isinstance(value, bool) or not isinstance(value, (int, float))
    ):
        raw = text.partition("=")[2]
        raise argparse.ArgumentTypeError(
            f"--hp {key}={raw!r}: hyperparameter {key!r} is a number, got {raw!r}; give e.g. "
            f"--hp {key}={_HP_EXAMPLES.get(key, 0.5)}"
        )
    return key, value


_HP_EXAMPLES = {"gamma": 0.99, "learning_rate": 0.001, "n_steps": 32, "batch_size": 256}


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a stable-baselines3 agent (PPO, MaskablePPO, DQN) on a scenario",
        description=(
            "Train one shared policy for every UAV on the batched simulator; evaluate it against "
            "the Bellman-Ford reference every --eval-every steps; write config.json, model.zip, "
            "checkpoints/, progress.csv and learning_curve.png to --out."
        ),
    )
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--scenario", default="paper", help="registered scenario name (default: paper)")
    add_set_argument(p, "scenario parameter, repeatable (e.g. --set rows=20)")
    p.add_argument("--n-uavs", type=positive_int, default=1)
    p.add_argument("--timesteps", type=positive_int, default=300_000)
    p.add_argument("--seed", type=int, default=0, help="training seed (model and environment)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--observation", choices=("local", "grid"), default="local")
    p.add_argument("--local-size", type=positive_int, default=7)
    p.add_argument(
        "--reward",
        choices=REWARD_MODES,
        default=None,
        help="default: individual, at_least_k for teams",
    )
    p.add_argument("--k", type=positive_int, default=1, help="arrivals needed by at_least_k")
    p.add_argument("--step-cost", type=float, default=0.0)
    p.add_argument(
        "--progress-reward",
        type=float,
        default=0.5,
        help="weight of the potential-based shaping term (0: none)",
    )
    p.add_argument(
        "--progress",
        choices=("hops", "risk"),
        default="hops",
        help="potential of the shaping term: planner cost-to-go (risk) or moves (hops)",
    )
    p.add_argument(
        "--exposure-cost",
        type=float,
        default=1.0,
        help="weight of the dense Eq. 6 risk cost -log(1 - P(S)) per entered cell (0: none)",
    )
    p.add_argument("--max-cycles", type=positive_int, default=None)
    p.add_argument(
        "--n-episodes",
        type=positive_int,
        default=16,
        help="episodes stepped together (sub-envs = episodes x UAVs)",
    )
    p.add_argument(
        "--train-seeds",
        type=seed_range,
        default=None,
        metavar="LO:HI",
        help="a fresh map per episode from these seeds (random-areas)",
    )
    p.add_argument(
        "--eval-seeds",
        type=seed_range,
        default=None,
        metavar="LO:HI",
        help="held-out evaluation maps (disjoint from --train-seeds)",
    )
    p.add_argument("--eval-every", type=positive_int, default=50_000)
    p.add_argument("--eval-episodes", type=positive_int, default=100)
    p.add_argument("--checkpoint-every", type=positive_int, default=None)
    p.add_argument(
        "--stochastic-eval",
        action="store_true",
        help="evaluate by sampling the policy's actions (default: most probable action)",
    )
    p.add_argument(
        "--hp",
        dest="hyperparameters",
        action="append",
        type=parse_hyperparameter,
        default=[],
        metavar="KEY=VALUE",
        help="hyperparameter override, repeatable (e.g. --hp gamma=0.99)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its newest complete checkpoint (same arguments)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--engine",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3: stable-baselines3 here (default); rllib: Ray RLlib PPO (baselines.rllib_train)",
    )
    from .. import rllib_train  # imports no Ray: it is needed only by rllib_train.run

    rllib_train.add_arguments(p)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    reward = args.reward or ("at_least_k" if args.n_uavs > 1 else "individual")
    return TrainConfig(
        algo=args.algo,
        scenario=args.scenario,
        scenario_kwargs=dict(args.scenario_params),
        n_uavs=args.n_uavs,
        observation=args.observation,
        local_size=args.local_size,
        reward=reward,
        k=args.k,
        step_cost=args.step_cost,
        progress_reward=args.progress_reward,
        progress=args.progress,
        exposure_cost=args.exposure_cost,
        max_cycles=args.max_cycles,
        timesteps=args.timesteps,
        seed=args.seed,
        n_episodes=args.n_episodes,
        train_seeds=args.train_seeds,
        eval_seeds=args.eval_seeds,
        eval_every=min(args.eval_every, args.timesteps),
        eval_episodes=args.eval_episodes,
        checkpoint_every=args.checkpoint_every,
        eval_deterministic=not args.stochastic_eval,
        hyperparameters=dict(args.hyperparameters),
    )


def run(args: argparse.Namespace) -> int:
    if getattr(args, "engine", "sb3") == "rllib":
        from ..rllib_train import run as run_rllib

        return run_rllib(args)
    config = config_from_args(args)
    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    resolve_scenario(config.scenario, **params)  # a bad name or parameter fails before training
    try:
        result = train(config, args.out, progress=not args.no_progress, resume=args.resume)
    except ValueError as exc:
        if not str(exc).startswith("--resume"):
            raise
        print(f"uavthreat train: error: {exc}", file=sys.stderr)
        return 2
    last = result.log[-1]
    print(
        f"trained {config.algo} for {config.timesteps} steps ({result.steps_per_second:.0f} steps/s): "
        f"P(>= {last['k']}) agent {last['agent_p_at_least_k']:.3f} "
        f"[{last['agent_ci_low']:.3f}, {last['agent_ci_high']:.3f}], "
        f"reference {last['reference_p_at_least_k']:.3f}; model in "
        f"{os.fspath(FilePath(args.out) / MODEL_NAME)}"
    )
    return 0
