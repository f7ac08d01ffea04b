"""TorchRL's stock ``PettingZooWrapper`` over ``parallel_env`` as the README's row gives it:
bare defaults work (every info value is a number: no option needed for TorchRL to make specs
of them), and in ``finished_agents="pad"`` mode, where ``("uav", "mask")`` is always True (the
agent set is fixed), ``("uav", "info", "active")`` says which UAVs still fly."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

from uavthreat_env import parallel_env
from uavthreat_env.config import REWARD_TERMS


@pytest.mark.parametrize("use_mask", [False, True])
@pytest.mark.parametrize("finished", ["remove", "pad"])
def test_torchrl_pettingzoo_wrapper__bare_defaults(finished, use_mask):
    env = PettingZooWrapper(
        parallel_env(scenario="tiny", n_uavs=3, finished_agents=finished), use_mask=use_mask
    )
    check_env_specs(env)
    td = env.rollout(30, break_when_any_done=False)
    for t in REWARD_TERMS:
        assert td["next", "uav", "info", "reward_" + t].shape == (30, 3)


def test_torchrl_pettingzoo_wrapper__pad_mode_active_is_the_flying_mask():
    env = PettingZooWrapper(
        parallel_env(scenario="tiny", n_uavs=3, finished_agents="pad"),
        use_mask=True,
        categorical_actions=True,
        done_on_any=False,
    )
    td = env.reset(seed=0)
    seen_finished = False
    for _ in range(200):
        mask = td["uav", "action_mask"]
        td["uav", "action"] = torch.multinomial(mask.float(), 1)[:, 0]  # legal moves
        td = env.step(td)["next"]
        info = td["uav", "info"]
        ended = info["reached"].bool() | info["neutralised"].bool() | info["crashed"].bool()
        assert (info["active"].bool() == ~ended).all()
        if not td["done"].any():
            # pad mode: every agent stays in env.agents (mask True) and no UAV is done until
            # the episode ends; "active" says which still fly
            assert td["uav", "mask"].all() and not td["uav", "done"].any()
            seen_finished |= bool(ended.any())
        else:
            td = env.reset()
    assert seen_finished
