"""Does the default ``uavthreat train`` recipe learn, over training seeds? (held-out maps)

``python benchmarks/bench_learning.py random-areas --seeds 0:5 --timesteps 300000`` trains the
default random-map recipe (``uavthreat train --scenario random-areas --n-uavs 1 --timesteps N
--seed S``: DAgger + planner-vin, see :mod:`uavthreat.cli.train`) for each seed and
evaluates it on the run's held-out maps (``eval_seeds``, disjoint from ``train_seeds``, one
episode per map), with the most probable action (deterministic) and with sampled actions,
against the Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, c = 0) on the
same maps and episode seeds. ``tiny`` does the same for ``uavthreat train --scenario tiny
--timesteps N`` (one map). Seeds run one after another with one torch thread. Writes
``OUT/<scenario>.json`` (after every seed) and ``OUT/<scenario>.md`` (per seed, mean with a 95 %
t interval over seeds, worst seed). Every row also gives the training throughput: environment
transitions (UAV-steps flown, imitation included) per second of training (the flights, the
expert's labels and the gradient steps), and per second of the whole ``train`` call with its
end-of-run evaluation (100 episodes of the agent and of the reference), with the load average.
A short untimed run first warms the process up (imports, compiled kernels, torch's lazy set-up;
about 5-10 s that a single ``uavthreat train`` pays once at start); ``--no-warmup`` skips it.

``team`` trains the team recipe (``uavthreat train --scenario random-areas --n-uavs 3
--timesteps N --seed S``: DAgger of the team expert with ``team-planner-vin``, reward
``at_least_k`` with k = 1) and evaluates it on the same 200 held-out maps against
:class:`baselines.reference.ReferencePolicy` (``sequential-penalty``, penalty 1, c = 0) on the
same maps and episode seeds: P(>= 1 arrives) deterministic and sampled, the ratio to the
reference, and the spread of the team: the mean number of cells (origin and target excepted)
on the flown paths of two or more UAVs, and P(none arrives), for the learned team and for
ReferencePolicy ``same`` (one route for the team) and ``sequential-penalty``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from baselines.agent_evaluation import evaluate_agent, evaluation_maps
from baselines.agents import SB3Policy, reference_policy
from baselines.reference import ReferencePolicy
from baselines.training.trainer import train
from uavthreat.cli.parser import build_parser
from uavthreat.cli.train import config_from_args
from uavthreat_env import parallel_env
from uavthreat_env.sim import resolve_scenario

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def mean_ci(xs: list[float]) -> tuple[float, float, float]:
    """Mean and 95 % Student-t interval over seeds."""
    a = np.asarray(xs, float)
    m = float(a.mean())
    if len(a) < 2:
        return m, float("nan"), float("nan")
    h = T975.get(len(a) - 1, 1.96) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return m, m - h, m + h


def _train(
    scenario: str, n_uavs: int, seed: int, timesteps: int, out: Path, algo: str | None = None
):
    sc_name = "random-areas" if scenario == "team" else scenario
    argv = ["train", "--scenario", sc_name, "--n-uavs", str(n_uavs), "--timesteps", str(timesteps)]
    argv += ["--algo", algo] if algo else []
    argv += ["--seed", str(seed), "--out", str(out / f"{scenario}-{seed}"), "--no-progress"]
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    t = time.perf_counter()
    res = train(config, args.out)
    train_s = time.perf_counter() - t
    flown = res.transitions
    row = {"seed": seed, "transitions": flown, "train_seconds": round(train_s, 1)}
    # the whole call (with its end-of-run evaluation of 100 episodes, agent and reference) and
    # training alone (imitation's flights, labels and gradient steps; PPO's learn())
    row["transitions_per_second"] = round(flown / train_s, 1)
    row["training_transitions_per_second"] = round(res.steps_per_second, 1)
    row["load_average"] = round(os.getloadavg()[0], 2)
    row["algo"], row["policy"], row["observation"] = (
        config.algo,
        config.policy,
        config.sim.observation,
    )
    row["reward"], row["k"] = config.sim.reward, config.sim.k
    row["train_seeds"], row["eval_seeds"] = config.train_seeds, config.eval_seeds
    return res, config, row


def run_seed(
    scenario: str, seed: int, timesteps: int, episodes: int, out: Path, algo: str | None = None
) -> dict:
    res, config, row = _train(scenario, 1, seed, timesteps, out, algo)
    ref = evaluate_agent(reference_policy(), config, episodes, seed=0, observation="grid")
    row["reference"] = ref.p_at_least(1)
    for name, det in (("deterministic", True), ("sampled", False)):
        rep = evaluate_agent(SB3Policy(res.model, deterministic=det, seed=0), config, episodes, 0)
        row[name] = rep.p_at_least(1)
        row[name + "_ratio"] = rep.p_at_least(1) / max(ref.p_at_least(1), 1e-12)
    return row


def play(env, policy, episode_seed: int) -> tuple[int, list[set[int]]]:
    """One episode as :func:`uavthreat_env.evaluation.evaluate_policy` plays it: the arrivals
    and the set of cells each UAV flew through."""
    team = bool(getattr(policy, "team_policy", False))
    obs, infos = env.reset(seed=episode_seed)
    last = dict(infos)
    cells = [{int(c)} for c in env.sim.position[0]]
    while env.agents:
        if team:
            actions = policy.predict({a: obs[a] for a in env.agents})[0]
        else:
            actions = {a: policy.predict(obs[a])[0] for a in env.agents}
        obs, _, _, _, infos = env.step(actions)
        last.update(infos)
        for i, c in enumerate(env.sim.position[0]):
            cells[i].add(int(c))
    return sum(bool(last[a]["reached"]) for a in env.possible_agents), cells


def spread(policy, config, episodes: int, seed: int = 0, observation: str | None = None) -> dict:
    """Mean cells shared by >= 2 UAVs' flown paths (origin, target excepted), P(none), P(>= 1)
    on the maps and episode seeds of :func:`evaluate_agent` (``episodes`` maps, one each)."""
    shared, none, some, n = 0.0, 0, 0, 0
    for i, (map_seed, k) in enumerate(evaluation_maps(config, episodes)):
        params = dict(config.scenario_kwargs)
        if map_seed is not None:
            params["seed"] = map_seed
        sc = resolve_scenario(config.scenario, **params)
        env = parallel_env(scenario=sc, **config.env_kwargs(observation))
        if hasattr(policy, "reset"):
            policy.reset()
        ends = {sc.origin_cell, sc.target_cell}
        for ep_seed in np.random.SeedSequence(seed + i).generate_state(k, dtype=np.uint32):
            arrived, cells = play(env, policy, int(ep_seed))
            count: dict[int, int] = {}
            for cs in cells:
                for c in cs - ends:
                    count[c] = count.get(c, 0) + 1
            shared += sum(1 for v in count.values() if v >= 2)
            none += arrived == 0
            some += arrived >= 1
            n += 1
    return {"shared_cells": shared / n, "p_none": none / n, "p_at_least_1": some / n}


def run_team_seed(seed: int, timesteps: int, episodes: int, out: Path, refs: dict) -> dict:
    """One training seed of the team recipe; P(>= 1), P(none) and the shared cells all come
    from :func:`spread` (the maps and episode seeds of :func:`evaluate_agent`, whose
    P(>= 1) it reproduces: its episode loop is evaluate_policy's)."""
    res, config, row = _train("team", 3, seed, timesteps, out)
    if not refs:  # the references fly the same maps for every seed: measured once
        for name in ("sequential-penalty", "same"):
            refs[name] = spread(ReferencePolicy(strategy=name), config, episodes, 0, "grid")
    ref = refs["sequential-penalty"]["p_at_least_1"]
    row["reference"] = ref
    for name, det in (("deterministic", True), ("sampled", False)):
        sp = spread(SB3Policy(res.model, deterministic=det, seed=0), config, episodes)
        row[name] = sp["p_at_least_1"]
        row[name + "_ratio"] = sp["p_at_least_1"] / max(ref, 1e-12)
        row[name + "_spread"] = sp
    return row


def table(scenario: str, rows: list[dict], cmd: str) -> str:
    lines = [
        f"### {scenario}: `{cmd}`",
        "",
        "| seed | transitions | train s | P(arrive) det | ratio det | P(arrive) sampled "
        "| ratio sampled | reference |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {r['transitions']} | {r['train_seconds']} | {r['deterministic']:.3f} "
            f"| {r['deterministic_ratio']:.3f} | {r['sampled']:.3f} | {r['sampled_ratio']:.3f} "
            f"| {r['reference']:.3f} |"
        )
    for label, agg in (("mean [95% t CI]", mean_ci), ("worst seed", None)):
        if not rows:
            break
        cells = []
        for key in ("deterministic", "deterministic_ratio", "sampled", "sampled_ratio"):
            xs = [r[key] for r in rows]
            if agg is None:
                cells.append(f"{min(xs):.3f}")
            else:
                m, lo, hi = agg(xs)
                cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
        lines.append(f"| {label} | | | " + " | ".join(cells) + " | |")
    speed = [r["transitions_per_second"] for r in rows if "transitions_per_second" in r]
    fast = [
        r["training_transitions_per_second"] for r in rows if "training_transitions_per_second" in r
    ]
    if fast:
        m, lo, hi = mean_ci(fast)
        loads = [r["load_average"] for r in rows if "load_average" in r]
        lines += [
            "",
            f"Training throughput: {m:.0f} [{lo:.0f}, {hi:.0f}] transitions/s (worst seed "
            f"{min(fast):.0f}; UAV-steps flown, imitation included, per second of training: "
            "flights, expert labels and gradient steps)"
            + (f"; 1-minute load average {min(loads):.1f}-{max(loads):.1f}." if loads else "."),
        ]
    if speed:
        m, lo, hi = mean_ci(speed)
        lines += [
            "",
            f"Whole `train` call, its end-of-run evaluation included: {m:.0f} [{lo:.0f}, {hi:.0f}] "
            f"transitions/s (worst seed {min(speed):.0f}).",
        ]
    return "\n".join(lines) + "\n"


def team_table(rows: list[dict], refs: dict, cmd: str) -> str:
    lines = [table("team (3 UAVs, at_least_k, k = 1)", rows, cmd).rstrip("\n"), ""]
    lines += [
        "Spread of the team (held-out maps, one episode each): cells on the flown paths of >= 2 "
        "UAVs (origin and target excepted) and P(none arrives).",
        "",
        "| team | shared cells | P(none) | P(>= 1) |",
        "|---|---|---|---|",
    ]
    for name in ("same", "sequential-penalty"):
        if name in refs:
            sp = refs[name]
            lines.append(
                f"| ReferencePolicy({name}) | {sp['shared_cells']:.2f} | {sp['p_none']:.3f} "
                f"| {sp['p_at_least_1']:.3f} |"
            )
    for det in ("deterministic", "sampled"):
        xs = [r[det + "_spread"] for r in rows]
        if xs:
            cells = []
            for key in ("shared_cells", "p_none", "p_at_least_1"):
                m, lo, hi = mean_ci([x[key] for x in xs])
                cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
            lines.append(
                f"| learned, {det} (mean over seeds [95% t CI]) | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    import torch

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=("random-areas", "tiny", "team"))
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--timesteps", type=int, default=None)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--out", default="/tmp/learn")
    p.add_argument(
        "--algo",
        default=None,
        help="another --algo of uavthreat train for the 1-UAV runs (e.g. bc+ppo: PPO fine-tuning "
        "of the cloned policy); default: the default recipe",
    )
    p.add_argument(
        "--no-warmup",
        dest="warmup",
        action="store_false",
        help="time the first seed cold (with the process's one-time imports and compiled-kernel loads)",
    )
    a = p.parse_args()
    lo, hi = (int(x) for x in a.seeds.split(":"))
    steps = a.timesteps or (20_000 if a.scenario == "tiny" else 300_000)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.scenario == "team":
        cmd = f"uavthreat train --scenario random-areas --n-uavs 3 --timesteps {steps} --seed S"
    else:
        cmd = f"uavthreat train --scenario {a.scenario} --n-uavs 1 --timesteps {steps} --seed S"
        cmd += f" --algo {a.algo}" if a.algo else ""
    rows: list[dict] = []
    refs: dict = {}
    if a.warmup:  # one short untimed run: imports, numba caches and torch's lazy set-up
        n_uavs = 3 if a.scenario == "team" else 1
        _train(a.scenario, n_uavs, 999, 2000, out / "warmup", None if n_uavs > 1 else a.algo)
    for seed in range(lo, hi):
        if a.scenario == "team":
            rows.append(run_team_seed(seed, steps, a.episodes, out, refs))
            text = team_table(rows, refs, cmd)
        else:
            rows.append(run_seed(a.scenario, seed, steps, a.episodes, out, a.algo))
            text = table(a.scenario, rows, cmd)
        print(json.dumps(rows[-1]), flush=True)
        (out / f"{a.scenario}.json").write_text(
            json.dumps({"command": cmd, "rows": rows, "references": refs}, indent=1)
        )
        (out / f"{a.scenario}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
