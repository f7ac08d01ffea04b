"""Parity: batched PPO against stable-baselines3 PPO at the same hyperparameters.

Both trainers fly the same task with the same reward (``PPO_SIM``), the same B (episodes),
n_steps, minibatch, epochs, learning rate, clip, GAE lambda, gamma, entropy and value
coefficients, gradient clip and network (MLP 64-64 tanh, separate actor and critic, SB3's
initialisation), and no action masking (SB3 PPO has none); random maps are fresh per episode in
both (``episodes_per_map=1, map_steps=1``, as ``UAVVecEnv``). Every ``--eval-every`` agent-steps
each policy is evaluated through :func:`baselines.agent_evaluation.evaluate_agent` (deterministic,
held-out maps for the random-map task). Prints, per task and checkpoint, the mean success over
seeds with its 95 % t-interval for both, and whether the intervals overlap.

    python benchmarks/bench_ppo_parity.py --tasks tiny random8 --seeds 0:5
"""

from __future__ import annotations

import argparse
import json

import torch
from bench_ppo_learning import TASKS, mean_ci

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import SB3Policy
from baselines.training.batched_ppo import BatchedPPO
from baselines.training.ppo_config import PPOConfig
from baselines.training.train_config import TrainConfig
from baselines.training.trainer import make_model, make_vec_env

HP = dict(
    n_steps=16,
    batch_size=256,
    n_epochs=4,
    learning_rate=1e-3,
    gamma=0.99,
    gae_lambda=0.95,
    clip_range=0.2,
    ent_coef=0.01,
    vf_coef=0.5,
    max_grad_norm=0.5,
)


def curve_batched(task: str, seed: int, n_episodes: int, budget: int, every: int, episodes: int):
    cfg = PPOConfig(**TASKS[task], **HP, n_episodes=n_episodes, seed=seed, timesteps=budget,
                    mask_actions=False, episodes_per_map=1, map_steps=1)  # fmt: skip
    tr = BatchedPPO(cfg)
    out = []
    for target in range(every, budget + 1, every):
        tr.learn(target)
        rep = evaluate_agent(tr.policy(True), cfg, episodes, seed=0)
        out.append(rep.p_at_least(1))
    return out


def curve_sb3(task: str, seed: int, n_episodes: int, budget: int, every: int, episodes: int):
    t = TASKS[task]
    cfg = TrainConfig(algo="ppo", scenario=t["scenario"], scenario_kwargs=t.get("scenario_kwargs", {}),
                      train_seeds=t.get("train_seeds"), eval_seeds=t.get("eval_seeds"),
                      sim=PPOConfig().sim, n_episodes=n_episodes, seed=seed,
                      hyperparameters=HP)  # fmt: skip
    model = make_model(cfg, make_vec_env(cfg))
    out = []
    for target in range(every, budget + 1, every):
        model.learn(target - model.num_timesteps, reset_num_timesteps=False)
        rep = evaluate_agent(SB3Policy(model, deterministic=True), cfg, episodes, seed=0)
        out.append(rep.p_at_least(1))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=["tiny", "random8"], choices=sorted(TASKS))
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--n-episodes", type=int, default=64)
    p.add_argument("--timesteps", type=int, default=150_000)
    p.add_argument("--eval-every", type=int, default=50_000)
    p.add_argument("--episodes", type=int, default=200)
    a = p.parse_args()
    torch.set_num_threads(1)
    lo, hi = (int(x) for x in a.seeds.split(":"))
    lines = [
        "| task | agent-steps | batched PPO [95 % CI] | SB3 PPO [95 % CI] | overlap |",
        "|---|---|---|---|---|",
    ]
    for task in a.tasks:
        curves = {"batched": [], "sb3": []}
        for seed in range(lo, hi):
            for name, fn in (("batched", curve_batched), ("sb3", curve_sb3)):
                c = fn(task, seed, a.n_episodes, a.timesteps, a.eval_every, a.episodes)
                curves[name].append(c)
                print(
                    json.dumps({"task": task, "trainer": name, "seed": seed, "curve": c}),
                    flush=True,
                )
        for i, steps in enumerate(range(a.eval_every, a.timesteps + 1, a.eval_every)):
            m1, l1, h1 = mean_ci([c[i] for c in curves["batched"]])
            m2, l2, h2 = mean_ci([c[i] for c in curves["sb3"]])
            ok = "yes" if l1 <= h2 and l2 <= h1 else "no"
            lines.append(f"| {task} | {steps} | {m1:.3f} [{l1:.3f}, {h1:.3f}] | "
                         f"{m2:.3f} [{l2:.3f}, {h2:.3f}] | {ok} |")  # fmt: skip
    print(f"\nB={a.n_episodes}, {HP}, seeds {a.seeds}, {a.episodes} evaluation episodes")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
