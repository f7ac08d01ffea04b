"""TorchRL's stock ``GymWrapper`` over the batched Gymnasium vector env, as the README's row
gives it: ``GymWrapper(UAVThreatVectorEnv(...), categorical_action_encoding=True)`` with
``autoreset_mode=DISABLED`` (the mask in the Dict observation: TorchRL reads no infos in that
mode), or ``SAME_STEP`` with ``action_mask="info"`` (TorchRL's reader of ``final_obs`` takes Box
observations only; it reads the mask and the other infos); it refuses NEXT_STEP."""

from __future__ import annotations

import pytest
import torch
from gymnasium.vector import AutoresetMode
from torchrl.envs import GymWrapper
from torchrl.envs.utils import check_env_specs

from uavthreat_env.envs.gym_env import UAVThreatVectorEnv
from uavthreat_env.observations import N_IDENTITY  # the agent-identity value

ROWS = {  # the README row's options, exactly
    "disabled": {"autoreset_mode": AutoresetMode.DISABLED},
    "same-step, mask in info": {"autoreset_mode": AutoresetMode.SAME_STEP, "action_mask": "info"},
}


@pytest.mark.parametrize("row", sorted(ROWS))
def test_torchrl_gym_wrapper__the_readme_row(row):
    env = GymWrapper(
        UAVThreatVectorEnv(4, scenario="tiny", observation="local", **ROWS[row]),
        categorical_action_encoding=True,
    )
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(80, break_when_any_done=False)
    assert td.batch_size == (4, 80)
    assert td["next", "done"].any()  # episodes ended and went on (reset by TorchRL or in place)
    assert td["observation"].shape == (4, 80, 7 * 7 + 2 + N_IDENTITY)
    assert ("action_mask" in td.keys()) and td["action_mask"].shape == (4, 80, 8)
    if ROWS[row]["autoreset_mode"] == AutoresetMode.SAME_STEP:
        # the info reader found the flat reward terms (no option needed)
        assert "reward_arrival" in td.keys() and "reached" in td.keys()


def test_torchrl_gym_wrapper__refuses_next_step_autoreset():
    with pytest.raises(Exception, match="autoreset_mode"):
        GymWrapper(UAVThreatVectorEnv(4, scenario="tiny"))
