"""TorchRL's stock ``GymWrapper`` over the batched Gymnasium vector env: it takes SAME_STEP and
DISABLED autoreset (and refuses NEXT_STEP); flat reward terms keep its info reader working."""

from __future__ import annotations

import pytest
import torch
from gymnasium.vector import AutoresetMode
from torchrl.envs import GymWrapper
from torchrl.envs.utils import check_env_specs

from uavthreat_env.envs.gym_env import UAVThreatVectorEnv
from uavthreat_env.observations import N_IDENTITY  # the agent-identity value


def vector(mode: AutoresetMode) -> UAVThreatVectorEnv:
    return UAVThreatVectorEnv(
        4,
        scenario="tiny",
        observation="local",
        action_mask="info",
        reward_terms_info="flat",
        autoreset_mode=mode,
    )


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_torchrl_gym_wrapper__specs_and_rollout(mode):
    env = GymWrapper(vector(mode), categorical_action_encoding=True)
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(80, break_when_any_done=False)
    assert td.batch_size == (4, 80)
    assert td["next", "done"].any()  # episodes ended and went on (reset by TorchRL or in place)
    assert td["observation"].shape == (4, 80, 7 * 7 + 2 + N_IDENTITY)
    if mode == AutoresetMode.SAME_STEP:  # the info reader found the flat entries
        assert "reward_arrival" in td.keys() and "reached" in td.keys()


def test_torchrl_gym_wrapper__refuses_next_step_autoreset():
    with pytest.raises(Exception, match="autoreset_mode"):
        GymWrapper(vector(AutoresetMode.NEXT_STEP))
