"""The sweep that picked the configs of ``uavthreat/rlbench/configs/v2.json``.

    python benchmarks/sweep_v2.py [--steps 300000] [--seeds 0,1] [--episodes 20]
                                  [--agents ppo,mappo,dagger-vin,ppo-easy,ppo-random15,dagger-local,ppo-vin]
                                  [--vin-settings 0,5] [--vin-tasks tiny,paper-1uav,random15-1uav,random30-1uav,random15-3uav-k2,closed-loop]

A small grid on the **validation maps only** (seeds 500000-500009 of each task; the test maps
are never flown). PPO on ``random15-1uav`` (easy) and MAPPO on ``random15-3uav-k2`` (the team
task of the medium tier): the weight of the Eq. 6 exposure cost in the training reward x the
entropy coefficient, 2 seeds each at ``--steps``. DAgger-VIN on ``paper-1uav`` and
``random15-3uav-k2``: the UAV-steps it flies at most (``max_timesteps``: 25k, 100k, 400k).
``ppo-easy``: PPO on the three easy tasks, the potential of the progress term (``risk``, the
c = 0.05 cost-to-go, against ``survival``, the capped cost-to-go of the most probable arrival) x
the rollout (1024 episodes and minibatches of 4096, against 256 and 1024: four times the
updates per agent-step). ``ppo-random15``: PPO on ``random15-1uav`` at its 1M budget, 15
settings over the file's entry (:data:`RANDOM15_SETTINGS`: epochs, discount, learning rate, maps
per rollout, width, entropy, exposure weight, window, a critic that reads the global state),
scored on the validation maps and on 100 maps of the *training* range (:data:`TUNING_MAPS`; the
10 validation maps do not separate these settings), never the test maps; the reference's exact
P beside them. ``dagger-local``: DAgger into the 7x7-window MLP that PPO flies, on the same 100
maps (what that window allows with the planner as teacher). ``ppo-vin``: PPO over the
planner-structured network on the ``grid`` observation (:data:`VIN_SETTINGS`, over the ``ppo``
entry with that network), on ``random15-1uav`` as ``ppo-random15`` scores it and on the
validation maps of ``tiny``, ``paper-1uav``, ``random30-1uav``, ``random15-3uav-k2`` and
``closed-loop`` (``--vin-settings``, ``--vin-tasks`` pick rows and tasks; a team task is scored
against the §7 reference's P(>= k)). ``--agents`` picks some of them; every other field is the
file's. The score is P(>= k) under the task's mission reward (no shaping), ``--episodes`` per validation map, with the most
probable action (what picks the best setting) and with sampled actions (reported beside it: a
shared team policy can score far more sampled). Prints markdown tables (means and the seeds)
and the best PPO / MAPPO setting.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time

import numpy as np

from baselines.training.ppo_run import train_ppo
from uavthreat.rlbench.pinned import ppo_config, suite_configs
from uavthreat.rlbench.runs import eval_sim
from uavthreat.rlbench.suites import get_suite
from uavthreat_env.batch_evaluation import evaluate_policy_batched
from uavthreat_env.sim import resolve_scenario

#: (agent, task) pairs swept, and the grid.
PAIRS = (("ppo", "random15-1uav"), ("mappo", "random15-3uav-k2"))
EXPOSURE = (0.1, 0.2)
ENT_COEF = (0.003, 0.01)
#: DAgger-VIN: the UAV-steps it flies at most (``max_timesteps``) on the easy task where it
#: stays farthest below the reference, and on the team task.
IMITATION_PAIRS = (("dagger-vin", "paper-1uav"), ("dagger-vin", "random15-3uav-k2"))
MAX_TIMESTEPS = (25_000, 100_000, 400_000)
#: PPO on the easy tier: the progress potential x (n_episodes, batch_size).
EASY_TASKS = ("tiny", "paper-1uav", "random15-1uav")
POTENTIALS = ("risk", "survival")
ROLLOUTS = ((1024, 4096), (256, 1024))
VAL_SEED_BASE = 8_000_000
#: ``ppo-random15``: PPO on ``random15-1uav`` at its budget (1M agent-steps), each setting over
#: the file's entry: (label, algo or None, hyperparameters, sim). ``mappo`` with one UAV is PPO
#: whose critic reads the global state (an asymmetric actor-critic).
RANDOM15_SETTINGS: tuple[tuple[str, str | None, dict, dict], ...] = (
    ("the file's entry", None, {}, {}),
    ("n_epochs 10", None, {"n_epochs": 10}, {}),
    ("n_epochs 20", None, {"n_epochs": 20}, {}),
    ("n_epochs 10, gamma 0.995", None, {"n_epochs": 10, "gamma": 0.995}, {}),
    ("n_epochs 10, learning_rate 5e-4", None, {"n_epochs": 10, "learning_rate": 5e-4}, {}),
    ("n_epochs 10, episodes_per_map 4", None, {"n_epochs": 10, "episodes_per_map": 4}, {}),
    ("n_epochs 10, net_arch 128x128", None, {"n_epochs": 10, "net_arch": [128, 128]}, {}),
    ("ent_coef 0.003", None, {"ent_coef": 0.003}, {}),
    ("exposure 0.5", None, {}, {"reward_weights": {"exposure": 0.5}}),
    ("local_size 9", None, {}, {"local_size": 9}),
    ("local_size 11", None, {}, {"local_size": 11}),
    ("local_size 15", None, {}, {"local_size": 15}),
    ("state critic", "mappo", {}, {}),
    ("state critic, ent_coef 0.003", "mappo", {"ent_coef": 0.003}, {}),
    ("state critic, local_size 9", "mappo", {}, {"local_size": 9}),
)
#: The tasks ``ppo-vin`` may score on: the easy tier, the medium tier's random 30x30 maps and
#: team task, and the hard tier's closed-loop mission (a team task is scored against the §7
#: reference's P(>= k) on the validation maps).
VIN_TASKS = (*EASY_TASKS, "random30-1uav", "random15-3uav-k2", "closed-loop")
#: ``ppo-vin``: PPO over the planner-structured network (``policy="planner-vin"`` on the
#: ``grid`` observation), each setting over the ``ppo`` entry with that network: (label,
#: hyperparameters, reward weights); T is the actor's starting temperature. Scored on
#: ``random15-1uav`` as ``ppo-random15`` is (the tuning maps and the validation maps) and on the
#: validation maps of the other easy tasks.
VIN_SETTINGS: tuple[tuple[str, dict, dict], ...] = (
    ("ppo's entry, T 0.05", {"temperature": 0.05}, {}),
    ("ent_coef 0.003, T 0.05", {"ent_coef": 0.003, "temperature": 0.05}, {}),
    ("exposure 0.5, T 0.05", {"temperature": 0.05}, {"exposure": 0.5}),
    ("learning_rate 3e-4, T 0.05", {"learning_rate": 3e-4, "temperature": 0.05}, {}),
    ("n_epochs 10, T 0.05", {"n_epochs": 10, "temperature": 0.05}, {}),
    (
        "gamma 0.999, step cost 0.001, T 0.05",
        {"gamma": 0.999, "temperature": 0.05},
        {"step_cost": 0.001},
    ),
    (
        "gamma 0.999, step cost 0.001, n_epochs 10, T 0.05",
        {"gamma": 0.999, "n_epochs": 10, "temperature": 0.05},
        {"step_cost": 0.001},
    ),
    (
        "gamma 0.999, step cost 0.001, T 1 (the pin)",
        {"gamma": 0.999, "temperature": 1.0},
        {"step_cost": 0.001},
    ),
)
#: Maps of the training range (never the test maps) that ``ppo-random15`` flies beside the 10
#: validation maps: on those 10 the settings score alike (PPO 0.89, the reference 0.89) while the
#: test maps showed a gap of 0.1, so they cannot pick a setting. Training draws one map per 16
#: episodes from 100,000, so it has seen about 4 % of these.
TUNING_MAPS = range(99_000, 99_100)


def validation_success(
    task,
    policy,
    episodes: int,
    observation: str = "local",
    local_size: int | None = None,
    maps=None,
) -> float:
    """P(>= k) of ``policy`` pooled over the validation maps of ``task`` (or ``maps``)."""
    sim = eval_sim(task, observation, local_size)
    hits, n = 0.0, 0
    for i, s in enumerate(task.val_map_seeds() if maps is None else maps):
        sc = resolve_scenario(task.scenario, **task.scenario_kwargs, **({"seed": s} if s else {}))
        rep = evaluate_policy_batched(sc, policy, episodes, seed=VAL_SEED_BASE + i, config=sim)
        hits += rep.p_at_least(task.success_k) * episodes
        n += episodes
    return hits / n


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--seeds", default="0,1")
    p.add_argument("--episodes", type=int, default=20)
    names = list(dict.fromkeys(a for a, _ in (*PAIRS, *IMITATION_PAIRS)))
    names += ["ppo-easy", "ppo-random15", "dagger-local", "ppo-vin"]
    p.add_argument("--agents", default=",".join(names), help=f"some of {','.join(names)}")
    p.add_argument(
        "--vin-settings",
        default=None,
        help="ppo-vin: the rows of VIN_SETTINGS to run, by index (default: all), e.g. 0,5",
    )
    p.add_argument(
        "--vin-tasks",
        default=",".join(EASY_TASKS),
        help=f"ppo-vin: some of {','.join(VIN_TASKS)} to score on (default the easy tasks)",
    )
    args = p.parse_args()
    agents = args.agents.split(",")
    unknown = set(agents) - set(names)
    if unknown:
        p.error(f"--agents {args.agents}: {sorted(unknown)} not swept here: use some of {names}")
    seeds = [int(s) for s in args.seeds.split(",")]
    suite = get_suite("v2")
    pinned = suite_configs(suite)
    if any(a in agents for a, _ in PAIRS):
        print(
            "| agent | task | exposure weight | ent_coef | val P(>=k) mean | per seed | "
            "sampled: mean | per seed | train [s] |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
    best: dict[str, tuple[float, tuple]] = {}
    for agent, task_name in PAIRS:
        if agent not in agents:
            continue
        base = pinned.agent(agent)
        task = dataclasses.replace(suite.task(task_name), budget=args.steps)
        for expo, ent in itertools.product(EXPOSURE, ENT_COEF):
            weights = {**base.sim["reward_weights"], "exposure": expo}
            cfg = dataclasses.replace(
                base,
                sim={**base.sim, "reward_weights": weights},
                hyperparameters={**base.hyperparameters, "ent_coef": ent},
            )
            scores, sampled, secs = score_ppo(cfg, task, seeds, args.episodes)
            m = float(np.mean(scores))
            if agent not in best or m > best[agent][0]:
                best[agent] = (m, (expo, ent))
            print(
                f"| {agent} | {task_name} | {expo} | {ent} | {m:.3f} | "
                f"{', '.join(f'{s:.3f}' for s in scores)} | {np.mean(sampled):.3f} | "
                f"{', '.join(f'{s:.3f}' for s in sampled)} | {secs:.0f} |",
                flush=True,
            )
    for agent, (m, (expo, ent)) in best.items():
        print(f"\nbest {agent}: exposure {expo}, ent_coef {ent} (validation P(>=k) {m:.3f})")
    if "dagger-vin" in agents:
        imitation(suite, pinned, seeds, args.episodes)
    if "ppo-easy" in agents:
        easy(suite, pinned, seeds, args.episodes, args.steps)
    if "ppo-random15" in agents:
        random15(suite, pinned, seeds)
    if "dagger-local" in agents:
        dagger_local(suite, pinned, seeds)
    if "ppo-vin" in agents:
        rows = range(len(VIN_SETTINGS))
        if args.vin_settings:
            rows = [int(i) for i in args.vin_settings.split(",")]
        tasks = args.vin_tasks.split(",")
        if not set(tasks) <= set(VIN_TASKS) or not all(0 <= i < len(VIN_SETTINGS) for i in rows):
            p.error(f"--vin-tasks {args.vin_tasks} / --vin-settings {args.vin_settings}: unknown")
        ppo_vin(suite, pinned, seeds, [VIN_SETTINGS[i] for i in rows], tasks)


def score_ppo(cfg, task, seeds: list[int], episodes: int) -> tuple[list, list, float]:
    """Validation P(>= k) per seed, most probable and sampled actions, and the training time."""
    scores, sampled, secs = [], [], 0.0
    for seed in seeds:
        t0 = time.perf_counter()
        result = train_ppo(ppo_config(cfg, task, seed), evaluate=False)
        secs += time.perf_counter() - t0
        for det, out in ((True, scores), (False, sampled)):
            policy = result.trainer.policy(deterministic=det, seed=seed)
            out.append(validation_success(task, policy, episodes, local_size=cfg.local_size))
    return scores, sampled, secs


def easy(suite, pinned, seeds: list[int], episodes: int, steps: int) -> None:
    """The PPO grid of the easy tier: potential x rollout, and the reference's validation score
    beside it (the target: 0.9 of the reference on every seed)."""
    print(
        "\n| task | potential | n_episodes / batch_size | val P(>=k) mean | per seed | worst / "
        "reference | sampled: mean | per seed | train [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    base = pinned.agent("ppo")
    for task_name in EASY_TASKS:
        task = dataclasses.replace(suite.task(task_name), budget=steps)
        config = ppo_config(base, task, 0)
        ref = planner_p(task, config, config.eval_episodes)
        for potential, (n_episodes, batch) in itertools.product(POTENTIALS, ROLLOUTS):
            cfg = dataclasses.replace(
                base,
                sim={**base.sim, "progress_potential": potential},
                hyperparameters={
                    **base.hyperparameters,
                    "n_episodes": n_episodes,
                    "batch_size": batch,
                },
            )
            scores, sampled, secs = score_ppo(cfg, task, seeds, episodes)
            print(
                f"| {task_name} | {potential} | {n_episodes} / {batch} | {np.mean(scores):.3f} | "
                f"{', '.join(f'{s:.3f}' for s in scores)} | {min(scores) / ref:.2f} | "
                f"{np.mean(sampled):.3f} | {', '.join(f'{s:.3f}' for s in sampled)} | "
                f"{secs:.0f} |",
                flush=True,
            )


def random15(suite, pinned, seeds: list[int]) -> None:
    """The ``ppo-random15`` grid: :data:`RANDOM15_SETTINGS` on ``random15-1uav`` at its budget,
    scored on the validation maps (50 episodes each) and on :data:`TUNING_MAPS` (20 each) with
    the most probable action and sampled; the reference's exact P of arrival beside them."""
    task = suite.task("random15-1uav")
    refs = reference_p(task), reference_p(task, TUNING_MAPS)
    print(
        f"\nReference (exact P of its path): validation {refs[0]:.3f}, tuning maps {refs[1]:.3f}\n"
    )
    print(
        "| setting | tuning maps: P mean | per seed | worst / reference | sampled: mean | "
        "validation: P mean | per seed | train [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    base = mlp_entry(pinned, task)
    for label, algo, hp, sim in RANDOM15_SETTINGS:
        weights = {**base.sim["reward_weights"], **sim.get("reward_weights", {})}
        cfg = dataclasses.replace(
            base,
            algo=algo or base.algo,
            hyperparameters={**base.hyperparameters, **hp},
            sim={**base.sim, **sim, "reward_weights": weights},
        )
        tune, tune_s, val, secs = [], [], [], 0.0
        for seed in seeds:
            t0 = time.perf_counter()
            result = train_ppo(ppo_config(cfg, task, seed), evaluate=False)
            secs += time.perf_counter() - t0
            for det, out, maps, eps in (
                (True, tune, TUNING_MAPS, 20),
                (False, tune_s, TUNING_MAPS, 20),
                (True, val, None, 50),
            ):
                policy = result.trainer.policy(deterministic=det, seed=seed)
                out.append(
                    validation_success(
                        task, policy, eps, cfg.flies, local_size=cfg.local_size, maps=maps
                    )
                )
        print(
            f"| {label} | {np.mean(tune):.3f} | {', '.join(f'{x:.3f}' for x in tune)} | "
            f"{min(tune) / refs[1]:.2f} | {np.mean(tune_s):.3f} | {np.mean(val):.3f} | "
            f"{', '.join(f'{x:.3f}' for x in val)} | {secs:.0f} |",
            flush=True,
        )


def mlp_entry(pinned, task):
    """The ``ppo`` entry on the local-window MLP as it reads for ``task``'s tier (without the
    task's own settings: ``per_task`` gives ``random15-1uav`` the planner-structured network)."""
    entry = pinned.agent("ppo")
    return entry.tiers.get(task.tier, entry)


def reference_p(task, maps=None) -> float:
    """The reference's exact P of its path, pooled over the validation maps of ``task`` (or
    ``maps``)."""
    from planners import plan_path

    ps = []
    for s in task.val_map_seeds() if maps is None else maps:
        x = resolve_scenario(task.scenario, **task.scenario_kwargs, **({"seed": s} if s else {}))
        ps.append(plan_path(x.risk, x.origin_cell, x.target_cell).survival)
    return float(np.mean(ps))


def planner_p(task, config, episodes: int) -> float:
    """The reference policy's (the §7 team's on a team) P(>= k) by Monte Carlo, ``episodes`` in
    all on the held-out maps of ``config`` (the task's PPOConfig: its validation maps)."""
    from baselines.agent_evaluation import evaluate_agent
    from baselines.agents import reference_policy

    report = evaluate_agent(reference_policy(), config, episodes, 0, observation="grid")
    return report.p_at_least(task.success_k)


def ppo_vin(suite, pinned, seeds: list[int], settings, tasks: list[str]) -> None:
    """The ``ppo-vin`` grid: :data:`VIN_SETTINGS` over the ``ppo`` entry with the
    planner-structured network, at each task's budget. ``random15-1uav`` is scored on
    :data:`TUNING_MAPS` (20 episodes each, the most probable action and sampled) and on its
    validation maps (50 each), the other tasks on their validation maps (50 each); the
    reference is the exact P of its path on one UAV, the §7 team's P(>= k) on a team."""
    print(
        "\n| setting | task | P per seed | mean | worst / reference | sampled: mean | "
        "validation P per seed | train [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, hp, weights in settings:
        for name in tasks:
            task = suite.task(name)
            base = mlp_entry(pinned, task)
            cfg = dataclasses.replace(
                base,
                hyperparameters={**base.hyperparameters, "policy": "planner-vin", **hp},
                sim={
                    **base.sim,
                    "observation": "grid",
                    "reward_weights": {**base.sim["reward_weights"], **weights},
                },
            )
            random15 = name == "random15-1uav"
            if task.n_uavs > 1:
                maps = task.val_seeds[1] - task.val_seeds[0]
                ref = planner_p(task, ppo_config(cfg, task, 0), 50 * maps)
            else:
                ref = reference_p(task, TUNING_MAPS if random15 else None)
            det, sampled, val, secs = [], [], [], 0.0
            for seed in seeds:
                t0 = time.perf_counter()
                result = train_ppo(ppo_config(cfg, task, seed), evaluate=False)
                secs += time.perf_counter() - t0
                maps, eps = (TUNING_MAPS, 20) if random15 else (None, 50)
                for d, out, m, e in ((True, det, maps, eps), (False, sampled, maps, eps)):
                    policy = result.trainer.policy(deterministic=d, seed=seed)
                    out.append(validation_success(task, policy, e, "grid", maps=m))
                if random15:
                    policy = result.trainer.policy(deterministic=True, seed=seed)
                    val.append(validation_success(task, policy, 50, "grid"))
            print(
                f"| {label} | {name}{' (tuning maps)' if random15 else ''} | "
                f"{', '.join(f'{x:.3f}' for x in det)} | {np.mean(det):.3f} | "
                f"{min(det) / ref:.2f} | {np.mean(sampled):.3f} | "
                f"{', '.join(f'{x:.3f}' for x in val) or '(these)'} | {secs:.0f} |",
                flush=True,
            )


#: ``dagger-local``: DAgger into the 7x7-window MLP on ``random15-1uav`` (the observation PPO
#: flies, the planner as teacher): what that window allows when the target is given.
DAGGER_LOCAL = {"rounds": 6, "maps_per_round": 500, "bc_epochs": 5, "expert_c": 0.001}


def dagger_local(suite, pinned, seeds: list[int]) -> None:
    """The ``dagger-local`` row: :data:`DAGGER_LOCAL` over DAgger-VIN's entry with the ``mlp``
    on the ``local`` window, scored on :data:`TUNING_MAPS` (20 episodes each)."""
    from baselines.agents import SB3Policy
    from baselines.training.trainer import train
    from uavthreat.rlbench.pinned import imitation_config

    task = suite.task("random15-1uav")
    base = pinned.agent("dagger-vin")
    cfg = dataclasses.replace(
        base,
        policy="mlp",
        observation="local",
        max_timesteps=task.budget,
        hyperparameters={**base.hyperparameters, **DAGGER_LOCAL},
    )
    det, sampled = [], []
    for seed in seeds:
        model = train(imitation_config(cfg, task, seed)).model
        for d, out in ((True, det), (False, sampled)):
            policy = SB3Policy(model, deterministic=d)
            out.append(validation_success(task, policy, 20, maps=TUNING_MAPS))
    print(
        f"\n| DAgger, 7x7-window MLP | tuning maps: P per seed {', '.join(f'{x:.3f}' for x in det)} "
        f"| sampled {', '.join(f'{x:.3f}' for x in sampled)} |"
    )


def imitation(suite, pinned, seeds: list[int], episodes: int) -> None:
    """The DAgger-VIN grid: ``max_timesteps`` per task, scored as the PPO grid is."""
    from baselines.agents import SB3Policy
    from baselines.training.trainer import train
    from uavthreat.rlbench.pinned import imitation_config

    print(
        "\n| agent | task | max_timesteps | val P(>=k) mean | per seed | sampled: mean | "
        "per seed | train [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for agent, task_name in IMITATION_PAIRS:
        base = pinned.agent(agent)
        task = suite.task(task_name)
        for most in MAX_TIMESTEPS:
            cfg = dataclasses.replace(base, max_timesteps=most)
            scores, sampled, secs = [], [], 0.0
            for seed in seeds:
                t0 = time.perf_counter()
                model = train(imitation_config(cfg, task, seed)).model
                secs += time.perf_counter() - t0
                for det, out in ((True, scores), (False, sampled)):
                    policy = SB3Policy(model, deterministic=det)
                    out.append(validation_success(task, policy, episodes, base.flies))
            print(
                f"| {agent} | {task_name} | {most:,} | {np.mean(scores):.3f} | "
                f"{', '.join(f'{s:.3f}' for s in scores)} | {np.mean(sampled):.3f} | "
                f"{', '.join(f'{s:.3f}' for s in sampled)} | {secs:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
