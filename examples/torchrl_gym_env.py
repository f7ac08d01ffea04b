"""TorchRL: the Gymnasium ids through TorchRL's own ``GymEnv``, with the ``ActionMask`` transform.

    python examples/torchrl_gym_env.py [--smoke]

``GymEnv("uavthreat/UAVThreat-Tiny-v0")`` makes the single-UAV Gymnasium env (``import
uavthreat_env`` registers the id). TorchRL first passes ``frameskip=``; the env refuses an
unknown keyword with Python's own ``TypeError`` wording, on which TorchRL retries without it.
``ActionMask`` reads the observation's ``action_mask`` and masks the action spec, so the random
actions of ``rollout`` are legal moves.

``GymEnv(id, num_envs=N)`` runs N copies in Gymnasium's ``AsyncVectorEnv``, whose worker
processes TorchRL spawns. Each imports this script first, so its ``import uavthreat_env``
registers the id there too (from a notebook or an interactive session, give the id as
``"uavthreat_env:uavthreat/UAVThreat-Tiny-v0"``: Gymnasium imports the module first); torch and
TorchRL are imported in ``main`` so that the workers do not load them. TorchRL 0.15 reports
zeros as the last observation of every episode that ends there (CartPole's too: it reads
``final_obs``, which the next-step autoreset of that ``AsyncVectorEnv`` does not give), mask
included, so ``ActionMask`` (whose random actions come from the last mask) then allows nothing;
the policy below reads the mask of the observation it acts on, which after
``step_and_maybe_reset`` is the reset one.
"""

from __future__ import annotations

import argparse

import uavthreat_env  # noqa: F401  (registers the ids, here and in the spawned workers)

ENV_ID = "uavthreat/UAVThreat-Tiny-v0"


def masked_random_steps(env, steps: int, gen) -> int:
    """Episodes ended in ``steps`` steps of uniformly random legal (one-hot) moves."""
    import torch

    td = env.reset()
    ended = 0
    for _ in range(steps):
        mask = td["action_mask"].bool()
        pick = torch.multinomial(mask.reshape(-1, mask.shape[-1]).float(), 1, generator=gen)
        td["action"] = torch.nn.functional.one_hot(pick[:, 0], mask.shape[-1]).bool()
        full, td = env.step_and_maybe_reset(td)
        ended += int(full["next", "done"].sum())
    return ended


def main() -> None:
    import torch
    from torchrl.envs import GymEnv, TransformedEnv
    from torchrl.envs.transforms import ActionMask
    from torchrl.envs.utils import check_env_specs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="a few steps only (the test suite)")
    args = ap.parse_args()
    steps = 40 if args.smoke else 1000
    torch.manual_seed(0)

    check_env_specs(GymEnv(ENV_ID), seed=0)
    env = TransformedEnv(GymEnv(ENV_ID), ActionMask())
    check_env_specs(env, seed=0)
    td = env.rollout(steps, break_when_any_done=False)  # TorchRL's random actions, masked
    assert (td["action"].bool() & td["action_mask"].bool()).any(-1).all()
    print(f"GymEnv + ActionMask  batch ()  episodes ended {int(td['next', 'done'].sum())}")

    env = GymEnv(ENV_ID, num_envs=2)
    check_env_specs(env, seed=0)
    ended = masked_random_steps(env, steps, torch.Generator().manual_seed(0))
    print(f"GymEnv(num_envs=2)   batch {tuple(env.batch_size)}  episodes ended {ended}")
    env.close()


if __name__ == "__main__":
    main()
