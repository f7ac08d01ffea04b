"""``uavthreat train``: train an agent: batched PPO / IPPO / MAPPO, stable-baselines3, or RLlib PPO.

Engines (``--engine``): ``batched`` (:mod:`baselines.training.batched_ppo`: PPO on B = 1024
in-process episodes of the batched simulator, 10x and more the speed of the SB3 engine, with
the reward recipe that learns ``tiny`` and 8x8 random maps; ``--algo ppo|ippo|mappo``, the last
with a centralised critic on the global state), ``sb3`` (stable-baselines3 on the SB3 vector env:
every ``--algo`` but ``ippo``/``mappo``, checkpoints, ``--resume``, ``--init-from``, the VIN
policies) and ``rllib``. The default, ``auto``, is ``batched`` for ``--algo ppo``, ``ippo`` and
``mappo`` unless an option only the SB3 engine has is given (``--resume``,
``--checkpoint-every``, ``--init-from``, ``--policy`` other than ``mlp``/``cnn``), and ``sb3``
otherwise; ``--engine batched --policy planner-vin`` (and ``--algo ippo|mappo --policy
planner-vin``) trains the planner-structured network with batched PPO. ``--log-dir DIR`` (batched engine) writes a TensorBoard event file and ``train.csv``
per run under ``DIR/<algo>-<scenario>-seed<S>/``. The batched engine's run directory holds
``config.json`` and ``model.pt`` (a ``state_dict``; ``uavthreat evaluate --model DIR`` reads it),
its hyperparameters are ``--hp`` keys named as :class:`~baselines.training.ppo_config.PPOConfig`'s
fields (``n_steps``, ``batch_size``, ``n_epochs``, ``learning_rate``, ``ent_coef``, ...), and its
reward defaults are :data:`~baselines.training.ppo_config.PPO_SIM` (arrival 1, step cost 0.01,
progress 1 on the ``risk`` potential, exposure cost 0.2).

The command: its arguments (:func:`add_arguments`), the :class:`~baselines.training.train_config.TrainConfig`
they make (:func:`config_from_args`) and :func:`run`. The library is :mod:`baselines.training.trainer`
(what the run writes, the default hyperparameters and shaping: see its module doc).

Algorithms: ``ppo``, ``maskable-ppo``, ``dqn`` (reinforcement learning), ``bc`` (behaviour
cloning of the planner's flights), ``dagger`` (DAgger: the policy flies, the planner labels every
visited state) and ``bc+ppo`` (cloning on ``imitation_fraction`` of the budget, then PPO on the
rest). The expert is :class:`baselines.imitation.expert.PlannerExpert`; every UAV-step flown, imitation
included, counts against ``--timesteps``. Imitation stops after its rounds (``--hp rounds=4
--hp maps_per_round=50``: about 30k transitions on 30x30 maps) or at the budget, whichever
comes first. ``--policy`` picks the network: ``mlp``, ``cnn``, ``planner-vin`` (a learned
Bellman-Ford, :class:`baselines.networks.planner_vin.PlannerPolicy`), ``vin`` (a Value Iteration Network);
the last three read the whole map and so use ``--observation grid`` (chosen for them when
``--observation`` is not given) or ``egocentric`` (the map re-centred on the UAV);
``--observation local`` with them is refused.
``--init-from RUN`` starts PPO from the weights of the run ``RUN`` (same policy and observation).

Teams: with ``--n-uavs m`` (m > 1) and no ``--reward``, the reward is ``at_least_k`` with ``--k``
(default k = 1: the mission succeeds when one UAV arrives); with no ``--policy`` the imitation
recipe trains ``team-planner-vin`` (:class:`baselines.networks.team_vin.TeamPlannerVIN`): one policy
shared by every UAV (parameter sharing), told apart by the identity value ``(i + 1) / m`` of the
observation, imitating the team expert (:class:`baselines.imitation.expert.PlannerExpert`, strategy
``sequential-penalty``): UAV i's labels are the cost-to-go on the link weights penalised by the
§7 sequential plans of UAVs 0..i-1 (``--hp expert_penalty=1.0``; 0 labels every UAV with one
route), so the team spreads out as :class:`baselines.reference.ReferencePolicy` does. So
``uavthreat train --scenario random-areas --n-uavs 3 --timesteps 300000 --seed S --out DIR``
is the team recipe.

Turn-limited kinematics (``--sim kinematics=turn-limited``: left / straight / right relative to
the heading, no hovering): the imitation recipe labels from the heading-aware planner
(:class:`baselines.imitation.heading_expert.HeadingPlannerExpert`: the argmin over the three
turns of link weight plus the cost-to-go of (next cell, new heading), on the (cell, heading)
state graph) and ``planner-vin`` is the heading-aware network
(:class:`baselines.networks.heading_vin.HeadingPlannerVIN`, reading the heading planes of the
``grid`` observation); teams fly it too, every UAV on its own route. So ``uavthreat train
--scenario random-areas --sim kinematics=turn-limited --timesteps 300000 --seed S --out DIR``
is the turn-limited recipe.

Defaults: with no ``--algo``, ``--policy`` and ``--observation`` every scenario trains
``--algo dagger --policy planner-vin --observation grid`` (``team-planner-vin`` with ``--n-uavs`` > 1; ``--init-from`` alone implies
``--algo ppo``). For random-map scenarios (``random-areas``) with no seed ranges,
``uavthreat train --scenario random-areas --timesteps N --seed S --out DIR`` also adds
``--train-seeds 0:100000 --eval-seeds 1000000:1000200`` (a fresh training map per flown map,
drawn from the training seed; 200 disjoint held-out maps): the recipe that generalises to unseen
maps. Why imitation by default: under PPO the agent has to find the arrival reward by
exploration, which a random walk does not (0 of 256 episodes arrive on ``tiny``); hovering
costs nothing while moving costs exposure, so the former default (PPO, 20k steps) loitered on
``tiny`` on all of seeds 0..9 (benchmarks/bench_learning.py), while the planner's labels show
the way from the first round. The PPO reward defaults (``--progress-reward 0.5`` on the hop
potential (``--progress-potential hops``), ``--exposure-cost 1``, arrival +1, the scenario's time limit or ``--max-cycles``)
are those of :mod:`baselines.training.trainer`; they apply to ``ppo``, ``maskable-ppo``, ``dqn`` and
the PPO phase of ``bc+ppo``; imitation ignores the reward.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path as FilePath
from typing import Any

from baselines.training.train_config import (
    ALGOS,
    DEFAULT_EVAL_SEEDS,
    DEFAULT_TRAIN_SEEDS,
    GRID_POLICIES,
    MODEL_NAME,
    POLICIES,
    RANDOM_MAP_SCENARIOS,
    TRAIN_SIM,
    TrainConfig,
)
from uavthreat.cli.args import (
    AppendEachKeyOnce,
    add_seeds_argument,
    add_set_argument,
    add_sim_argument,
    non_negative_float,
    positive_int,
    sim_options,
)
from uavthreat.cli.train_settings import build_config, parse_hyperparameter
from uavthreat_env.config import PROGRESS_POTENTIALS, REWARD_MODES, SimConfig
from uavthreat_env.sim import resolve_scenario

__all__ = ["add_arguments", "run"]

#: The algorithms of the batched engine.
BATCHED_ALGOS = ("ppo", "ippo", "mappo")
ENGINES = ("auto", "batched", "sb3", "rllib")


HELP = "train an agent (DAgger/BC imitation of the planner, PPO, MaskablePPO, DQN) on a scenario"
DESCRIPTION = (
    "Train one shared policy for every UAV on the batched simulator; evaluate it against "
    "the Bellman-Ford reference every --eval-every steps; write config.json, model.zip, "
    "checkpoints/, progress.csv and learning_curve.png to --out. Defaults: DAgger imitation "
    "of the planner with the planner-vin network on the grid observation (every UAV-step "
    "flown counts against --timesteps); on random-map scenarios (random-areas) also "
    "--train-seeds 0:100000 --eval-seeds 1000000:1000200, the recipe that generalises to "
    "held-out maps. --algo ppo restores reinforcement learning. Teams (--n-uavs > 1): "
    "reward at_least_k with --k 1 unless --reward is given, and the team-planner-vin "
    "network imitating the team expert (UAV i avoids the §7 sequential plans of UAVs "
    "0..i-1; one shared policy, the UAV's identity in the observation)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--algo",
        choices=tuple(dict.fromkeys((*ALGOS, *BATCHED_ALGOS))),
        default=None,
        help="default: dagger (imitation of the planner; ppo with --init-from); ippo and mappo "
        "train on the batched engine",
    )
    p.add_argument(
        "--policy",
        choices=POLICIES,
        default=None,
        help="network (default: planner-vin for imitation, team-planner-vin for imitation with "
        "--n-uavs > 1, else mlp for the local observation and cnn for grid); cnn, planner-vin "
        "and vin need --observation grid or egocentric, team-planner-vin needs grid",
    )
    p.add_argument(
        "--init-from",
        default=None,
        metavar="RUN",
        help="start PPO from the weights of a run (its directory or model.zip)",
    )
    p.add_argument("--scenario", default="paper", help="registered scenario name (default: paper)")
    add_set_argument(p, "scenario parameter, repeatable (e.g. --set rows=20)")
    p.add_argument("--n-uavs", type=positive_int, default=1)
    p.add_argument("--timesteps", type=positive_int, default=300_000)
    p.add_argument("--seed", type=int, default=0, help="training seed (model and environment)")
    p.add_argument("--out", required=True, help="output directory")
    add_simulation_options(p)
    p.add_argument(
        "--n-episodes",
        type=positive_int,
        default=None,
        help="episodes stepped together (sub-envs = episodes x UAVs; default 16 for sb3, 1024 "
        "for batched)",
    )
    add_seeds_argument(
        p,
        "--train-seeds",
        "a fresh map per episode from these seeds (default for random-areas: 0:100000)",
    )
    add_seeds_argument(
        p,
        "--eval-seeds",
        "held-out evaluation maps, disjoint from --train-seeds (default for random-areas: "
        "1000000:1000200)",
    )
    p.add_argument(
        "--eval-every",
        type=positive_int,
        default=None,
        help="agent-steps between evaluations (default 50000 for sb3, 250000 for batched)",
    )
    p.add_argument(
        "--eval-episodes",
        type=positive_int,
        default=None,
        help="episodes per evaluation (default 100 for sb3, 200 for batched)",
    )
    p.add_argument("--checkpoint-every", type=positive_int, default=None)
    p.add_argument(
        "--stochastic-eval",
        action="store_true",
        help="evaluate by sampling the policy's actions (default: most probable action)",
    )
    p.add_argument(
        "--hp",
        dest="hyperparameters",
        action=AppendEachKeyOnce,
        type=parse_hyperparameter,
        default=[],
        metavar="KEY=VALUE",
        help="hyperparameter override, repeatable (e.g. --hp gamma=0.99)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its newest complete checkpoint (same arguments; "
        "checkpoints without a valid record are skipped, named); a finished run is left as it "
        "is (exit 0)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="auto",
        help="batched: PPO/IPPO/MAPPO on B=1024 in-process episodes (the default for --algo "
        "ppo, ippo, mappo); sb3: stable-baselines3 (every other --algo, checkpoints, --resume, "
        "--init-from); rllib: Ray RLlib PPO",
    )
    p.add_argument(
        "--log-dir",
        default=None,
        metavar="DIR",
        help="--engine batched: TensorBoard events and train.csv per run under DIR",
    )
    p.add_argument(
        "--num-env-runners",
        type=int,
        default=1,
        metavar="N",
        help="--engine rllib: sampling actors (0 = sample in the driver; default 1)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="auto|HOST:PORT",
        help="--engine rllib: join this Ray cluster (default: a new local Ray instance)",
    )


def add_simulation_options(p: argparse.ArgumentParser) -> None:
    """The options of the run's SimConfig (one name per setting; ``--sim`` for the rest)."""
    p.add_argument(
        "--observation",
        choices=("local", "grid", "egocentric"),
        default=None,
        help="default: grid for the map-wide policies, local otherwise (egocentric: the whole "
        "map re-centred on the UAV, for cnn, planner-vin, vin)",
    )
    p.add_argument("--local-size", type=positive_int, default=7)
    p.add_argument(
        "--reward",
        choices=REWARD_MODES,
        default=None,
        help="default: individual; at_least_k (with --k, default 1) for --n-uavs > 1",
    )
    p.add_argument("--k", type=positive_int, default=1, help="arrivals needed by at_least_k")
    p.add_argument(
        "--step-cost",
        type=non_negative_float,
        default=None,
        help="weight of the step-cost term, reward_weights['step_cost'] (default: the engine's, "
        "0 for sb3, 0.01 for batched and rllib)",
    )
    p.add_argument(
        "--progress-reward",
        type=non_negative_float,
        default=None,
        help="weight of the potential-based shaping term, reward_weights['progress'] (0: none; "
        "default: the engine's, 0.5 for sb3, 1 for batched, 0 for rllib)",
    )
    p.add_argument(
        "--progress-potential",
        choices=PROGRESS_POTENTIALS,
        default=None,
        help="kind of the shaping term's potential: planner cost-to-go (risk, the batched "
        "engine's default; survival, that of the most probable arrival, never negative) or "
        "moves (hops, the other engines')",
    )
    p.add_argument(
        "--exposure-cost",
        type=non_negative_float,
        default=None,
        help="weight of the dense Eq. 6 risk cost -log(1 - P(S)) per entered cell, "
        "reward_weights['exposure'] (0: none; default: the engine's, 1 for sb3, 0.2 for batched, "
        "0 for rllib)",
    )
    p.add_argument("--max-cycles", type=positive_int, default=None)
    add_sim_argument(p)


def resolve_defaults(args: argparse.Namespace) -> dict[str, Any]:
    """``algo``, ``policy``, ``observation``, ``train_seeds``, ``eval_seeds`` of the command
    line with the defaults of the module doc filled in (imitation; seed ranges on random maps)."""
    random_maps = args.scenario in RANDOM_MAP_SCENARIOS and "seed" not in dict(args.scenario_params)
    algo = args.algo or ("ppo" if getattr(args, "init_from", None) else "dagger")
    policy = args.policy
    if policy is None:
        imitation = algo in ("bc", "dagger", "bc+ppo")
        turn_limited = dict(getattr(args, "sim_params", []) or []).get("kinematics") == (
            "turn-limited"
        )
        team = getattr(args, "n_uavs", 1) > 1 and args.observation in (None, "grid")
        # team-planner-vin reads grid only, and plans free moves: turn-limited UAVs each fly
        # the heading-aware planner-vin
        vin = "team-planner-vin" if team and not turn_limited else "planner-vin"
        policy = vin if imitation and args.observation != "local" else "auto"
    observation = args.observation or ("grid" if policy in GRID_POLICIES else "local")
    train_seeds, eval_seeds = args.train_seeds, args.eval_seeds
    if random_maps and train_seeds is None and eval_seeds is None:
        train_seeds, eval_seeds = DEFAULT_TRAIN_SEEDS, DEFAULT_EVAL_SEEDS
    return dict(
        algo=algo,
        policy=policy,
        observation=observation,
        train_seeds=train_seeds,
        eval_seeds=eval_seeds,
    )


#: SimConfig fields that have an option of their own (``--sim`` refuses them).
SIM_FLAGS = {
    "n_uavs": "--n-uavs",
    "observation": "--observation",
    "local_size": "--local-size",
    "reward": "--reward",
    "k": "--k",
    "max_cycles": "--max-cycles",
    "progress_potential": "--progress-potential",
    # the shaping's discount is the learner's (RunConfig.train_sim): one name
    "gamma": "--hp gamma=VALUE",
}
#: Reward terms whose weights have an option of their own.
WEIGHT_FLAGS = {
    "step_cost": "step_cost",
    "progress": "progress_reward",
    "exposure": "exposure_cost",
}


def sim_from_args(args: argparse.Namespace, base: SimConfig, observation: str) -> SimConfig:
    """The SimConfig of a run: ``base`` (the engine's defaults) with the command line's options.

    One mapping from options to fields for both engines; an option left out keeps ``base``'s
    value, except the team reward (``at_least_k`` for ``--n-uavs`` > 1) and the time limit
    (the scenario's, or ``--max-cycles``).
    """
    extra = sim_options(args, SIM_FLAGS)
    weights = dict(base.reward_weights)
    given = extra.pop("reward_weights", None)
    if given is not None:
        if not isinstance(given, dict):
            raise ValueError(
                f"--sim reward_weights={given!r}: give a JSON object {{term: weight}}."
            )
        for term in set(given) & set(WEIGHT_FLAGS):
            flag = "--" + WEIGHT_FLAGS[term].replace("_", "-")
            raise ValueError(f"--sim reward_weights: give the {term!r} weight as {flag} instead.")
        weights.update(given)
    for term, dest in WEIGHT_FLAGS.items():
        if getattr(args, dest, None) is not None:
            weights[term] = getattr(args, dest)
    n_uavs = args.n_uavs
    return SimConfig.build(
        base,
        n_uavs=n_uavs,
        observation=observation,
        local_size=args.local_size,
        reward=args.reward or ("at_least_k" if n_uavs > 1 else "individual"),
        k=args.k,
        max_cycles=args.max_cycles,
        progress_potential=args.progress_potential or base.progress_potential,
        reward_weights=weights,
        **extra,
    )


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    d = resolve_defaults(args)
    return build_config(
        TrainConfig,
        algo=d["algo"],
        policy=d["policy"],
        init_from=getattr(args, "init_from", None),
        scenario=args.scenario,
        scenario_kwargs=dict(args.scenario_params),
        sim=sim_from_args(args, TRAIN_SIM, d["observation"]),
        timesteps=args.timesteps,
        seed=args.seed,
        n_episodes=args.n_episodes or 16,
        train_seeds=d["train_seeds"],
        eval_seeds=d["eval_seeds"],
        eval_every=min(args.eval_every or 50_000, args.timesteps),
        eval_episodes=args.eval_episodes or 100,
        checkpoint_every=args.checkpoint_every,
        eval_deterministic=not args.stochastic_eval,
        hyperparameters=dict(args.hyperparameters),
    )


def rllib_config_from_args(args: argparse.Namespace):
    """The :class:`~baselines.training.rllib_engine.RLlibTrainConfig` of ``--engine rllib``."""
    from baselines.training.rllib_engine import RLLIB_SIM, RLlibTrainConfig

    return RLlibTrainConfig(
        scenario=args.scenario,
        scenario_kwargs=dict(args.scenario_params),
        sim=sim_from_args(args, RLLIB_SIM, args.observation or RLLIB_SIM.observation),
        timesteps=args.timesteps,
        num_env_runners=args.num_env_runners,
        seed=args.seed,
    )


def run_rllib(args: argparse.Namespace) -> int:
    """``uavthreat train --engine rllib ...``: train, checkpoint, evaluate; print the result."""
    from baselines.training.rllib_engine import train_and_evaluate

    algo = args.algo or "ppo"  # the imitation default is an SB3 recipe; RLlib trains PPO
    if algo != "ppo":
        raise ValueError(
            f"--algo {algo} with --engine rllib: the RLlib engine trains PPO; give --algo ppo."
        )
    cfg = rllib_config_from_args(args)
    quiet = bool(args.no_progress)

    def say(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)

    summary, report = train_and_evaluate(
        cfg, args.out, eval_episodes=args.eval_episodes or 100, address=args.address, progress=say
    )
    lo, hi = report.interval(1)
    print(
        f"RLlib PPO on {cfg.scenario} ({cfg.sim.n_uavs} UAVs): {summary['agent_steps']:.0f} "
        f"agent steps in {summary['train_seconds']:.1f} s; P(>=1) = {report.p_at_least(1):.3f} "
        f"[{lo:.3f}, {hi:.3f}], P(all) = {report.p_all:.3f} over {report.episodes} episodes; "
        f"checkpoint {summary['checkpoint']}"
    )
    return 0


def resolve_engine(args: argparse.Namespace) -> str:
    """The engine of the command line: ``--engine``, or for ``auto`` the rule of the module doc."""
    algo = args.algo or ("ppo" if getattr(args, "init_from", None) else "dagger")
    if args.engine != "auto":
        if args.engine != "batched" and algo in ("ippo", "mappo"):
            raise ValueError(f"--algo {algo} trains on the batched engine: give --engine batched.")
        if args.engine == "batched" and algo not in BATCHED_ALGOS:
            raise ValueError(
                f"--algo {algo} with --engine batched: the batched engine trains ppo, ippo and "
                "mappo; give --engine sb3 for the others."
            )
        return args.engine
    sb3_options = (
        args.resume
        or args.checkpoint_every is not None
        or getattr(args, "init_from", None) is not None
    )
    sb3_only = sb3_options or args.policy not in (None, "mlp", "cnn")
    if algo in ("ippo", "mappo") and args.policy == "planner-vin" and not sb3_options:
        return "batched"  # the planner-structured network is the batched engine's too
    if algo in ("ippo", "mappo") and sb3_only:
        raise ValueError(
            f"--algo {algo}: --resume, --checkpoint-every, --init-from and the policies "
            "vin and team-planner-vin are options of the sb3 engine; drop them."
        )
    return "batched" if algo in BATCHED_ALGOS and not sb3_only else "sb3"


def ppo_config_from_args(args: argparse.Namespace):
    """The :class:`~baselines.training.ppo_config.PPOConfig` of ``--engine batched``."""
    from baselines.training.ppo_config import PPO_SIM, PPOConfig

    d = resolve_defaults(args)
    observation = args.observation or ("grid" if args.policy in ("cnn", "planner-vin") else "local")
    hp = dict(args.hyperparameters)
    fields = set(PPOConfig.__dataclass_fields__) - {"algo", "scenario", "scenario_kwargs", "sim"}
    unknown = sorted(set(hp) - fields)
    if unknown:
        raise ValueError(
            f"--hp {unknown[0]}: not a hyperparameter of the batched engine; use one of "
            f"{sorted(fields - {'timesteps', 'seed', 'train_seeds', 'eval_seeds'})}."
        )
    if "net_arch" in hp and isinstance(hp["net_arch"], list):
        hp["net_arch"] = tuple(hp["net_arch"])
    options: dict[str, Any] = {
        "n_episodes": args.n_episodes,
        "eval_every": args.eval_every,
        "eval_episodes": args.eval_episodes,
    }
    return build_config(
        PPOConfig,
        algo=args.algo or "ppo",
        scenario=args.scenario,
        scenario_kwargs=dict(args.scenario_params),
        sim=sim_from_args(args, PPO_SIM, observation),
        timesteps=args.timesteps,
        seed=args.seed,
        train_seeds=d["train_seeds"],
        eval_seeds=d["eval_seeds"],
        policy=args.policy or "auto",
        eval_deterministic=not args.stochastic_eval,
        **{k: v for k, v in options.items() if v is not None},
        **hp,
    )


def run_batched(args: argparse.Namespace) -> int:
    """``uavthreat train --engine batched ...``: train, evaluate, save; print the result."""
    config = ppo_config_from_args(args)
    from baselines.training.ppo_run import train_ppo  # torch: the 'rl' extra

    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    resolve_scenario(config.scenario, **params)  # a bad name or parameter fails before training
    result = train_ppo(config, args.out, log_dir=args.log_dir, progress=not args.no_progress)
    last = result.log[-1]
    print(
        f"trained {config.algo} (batched): {result.agent_steps} agent-steps of a "
        f"{config.timesteps} budget ({result.steps_per_second:.0f} agent-steps/s): "
        f"P(>= {last['k']}) agent {last['eval_success']:.3f} "
        f"[{last['eval_ci_low']:.3f}, {last['eval_ci_high']:.3f}], reference "
        f"{last['reference_success']:.3f}; model in {os.fspath(FilePath(args.out) / 'model.pt')}"
        + (f"; logs in {os.fspath(result.log_dir)}" if result.log_dir else "")
    )
    return 0


def run(args: argparse.Namespace) -> int:
    engine = resolve_engine(args)
    if args.log_dir is not None and engine != "batched":
        raise ValueError(f"--log-dir is an option of the batched engine, not of {engine}.")
    if engine == "rllib":
        return run_rllib(args)
    if engine == "batched":
        return run_batched(args)
    config = config_from_args(args)
    from baselines.training.trainer import train  # stable-baselines3 and torch: the 'rl' extra

    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    resolve_scenario(config.scenario, **params)  # a bad name or parameter fails before training

    def say(line: str) -> None:  # --resume: the checkpoint taken, those skipped and why
        print(f"uavthreat train: {line}", file=sys.stderr, flush=True)

    result = train(config, args.out, progress=not args.no_progress, resume=args.resume, say=say)
    if result.already_finished:  # exit 0: the run is done, as a resume until done wants
        print(
            f"uavthreat train: --resume: the run in {os.fspath(args.out)!r} is finished "
            f"({result.transitions} transitions of a {config.timesteps} budget): "
            f"{MODEL_NAME} is left as it is; train into a new --out to train again."
        )
        return 0
    last = result.log[-1]
    print(
        f"trained {config.algo}: {result.transitions} transitions of a {config.timesteps} budget "
        f"({result.steps_per_second:.0f} transitions/s): "
        f"P(>= {last['k']}) agent {last['agent_p_at_least_k']:.3f} "
        f"[{last['agent_ci_low']:.3f}, {last['agent_ci_high']:.3f}], "
        f"reference {last['reference_p_at_least_k']:.3f}; model in "
        f"{os.fspath(FilePath(args.out) / MODEL_NAME)}"
    )
    return 0
