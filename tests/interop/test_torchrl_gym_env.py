"""TorchRL's ``GymEnv`` on the registered Gymnasium ids, in this process: it passes
``frameskip=``, the env refuses it as Python does an unknown keyword, and TorchRL retries without
it; the ``ActionMask`` transform masks the actions. ``GymEnv(num_envs=N)``, whose workers are
spawned processes, runs in ``examples/torchrl_gym_env.py`` (tests/examples)."""

from __future__ import annotations

import torch
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.envs.transforms import ActionMask
from torchrl.envs.utils import check_env_specs

import uavthreat_env  # noqa: F401  (registers the ids)


def test_torchrl_gym_env__retries_without_frameskip_and_passes_the_spec_check():
    env = GymEnv("uavthreat/UAVThreat-Tiny-v0", frame_skip=1)
    check_env_specs(env)
    assert env.wrapper_frame_skip == 1  # TorchRL took the frame skip over itself


def test_torchrl_gym_env__action_mask_transform_gives_legal_moves():
    env = TransformedEnv(GymEnv("uavthreat/UAVThreat-Tiny-v0"), ActionMask())
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(60, break_when_any_done=False)
    assert (td["action"].bool() & td["action_mask"].bool()).any(-1).all()


def test_torchrl_gym_env__batched_with_the_module_id_form():
    """``GymEnv(num_envs=N)`` spawns its workers; from a session whose main module does not
    import uavthreat_env (here pytest's), the ``"uavthreat_env:<id>"`` form registers the ids
    in them (Gymnasium imports the module before making the env)."""
    env = GymEnv("uavthreat_env:uavthreat/UAVThreat-Tiny-v0", num_envs=2)
    try:
        check_env_specs(env, seed=0)
        assert env.batch_size == (2,)
    finally:
        env.close()
