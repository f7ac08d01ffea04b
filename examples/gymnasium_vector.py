"""Gymnasium: the batched vector env in each autoreset mode, with Gymnasium's standard wrappers.

    python examples/gymnasium_vector.py [--smoke]

``gymnasium.make_vec("uavthreat/UAVThreat-Tiny-v0", num_envs=N, autoreset_mode=...)`` returns the
batched :class:`~uavthreat_env.envs.gym_env.UAVThreatVectorEnv` (one simulator for all N episodes).
``action_mask="info"`` gives the plain Box observation that ``FlattenObservation``,
``NormalizeObservation`` and MLP policies take, and puts the mask in ``info["action_mask"]``
(Gymnasium's observation wrappers accept NEXT_STEP and DISABLED autoreset only,
``NormalizeObservation`` NEXT_STEP only).
A random legal policy flies; the episodes that end are counted here, and their returns come from
``RecordEpisodeStatistics`` (whose ``return_queue`` keeps the last 100 only).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import uavthreat_env  # noqa: F401  (registers the environments)


def run(mode: AutoresetMode, num_envs: int, steps: int, seed: int = 0) -> tuple[int, list[float]]:
    """``(episodes ended, the returns of the last 100 of them)``."""
    env = gym.make_vec(
        "uavthreat/UAVThreat-Tiny-v0",
        num_envs=num_envs,
        observation="grid",  # a (C, rows, cols) image: FlattenObservation makes it a vector
        action_mask="info",
        autoreset_mode=mode,
    )
    n_features = int(np.prod(env.single_observation_space.shape))  # C x 5 x 7 on tiny
    env = stats = gym.wrappers.vector.RecordEpisodeStatistics(env)
    if mode != AutoresetMode.SAME_STEP:
        # Gymnasium's observation wrappers refuse same-step autoreset (they would have to
        # transform info["final_obs"] too): with SAME_STEP, flatten in the policy instead
        env = gym.wrappers.vector.FlattenObservation(env)
    if mode == AutoresetMode.NEXT_STEP:  # its running statistics assume next-step autoreset
        env = gym.wrappers.vector.NormalizeObservation(env)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    assert obs.reshape(num_envs, -1).shape == (num_envs, n_features)
    episodes = 0
    for _ in range(steps):
        legal = info["action_mask"].astype(bool)
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in legal])
        obs, reward, terminated, truncated, info = env.step(actions)
        done = terminated | truncated
        episodes += int(done.sum())
        if mode == AutoresetMode.DISABLED and done.any():
            obs, reset_info = env.reset(options={"reset_mask": done})
            info["action_mask"][done] = reset_info["action_mask"][done]
    returns = [float(r) for r in stats.return_queue]
    env.close()
    return episodes, returns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="a few steps only (the test suite)")
    ap.add_argument("--num-envs", type=int, help="sub-environments (default 64; smoke 4)")
    ap.add_argument("--steps", type=int, help="vector steps (default 2000; smoke 60)")
    args = ap.parse_args()
    num_envs, steps = (4, 60) if args.smoke else (64, 2000)
    num_envs, steps = args.num_envs or num_envs, args.steps or steps
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
        episodes, returns = run(mode, num_envs, steps)
        assert episodes and returns, f"no episode ended in {mode}"
        print(
            f"{mode.name:10s} episodes {episodes:5d}  mean return of the last {len(returns)} "
            f"{np.mean(returns):.3f}"
        )


if __name__ == "__main__":
    main()
