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

WRAPPER_OPTIONS = [
    {},  # bare defaults
    {"use_mask": True},
    {"use_mask": True, "categorical_actions": True},  # the README row
]


@pytest.mark.parametrize("options", WRAPPER_OPTIONS)
@pytest.mark.parametrize("finished", ["remove", "pad"])
def test_torchrl_pettingzoo_wrapper__bare_defaults_and_the_readme_row(finished, options):
    env = PettingZooWrapper(
        parallel_env(scenario="tiny", n_uavs=3, finished_agents=finished), **options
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
    gen = torch.Generator().manual_seed(0)
    seen_finished = False
    for _ in range(200):
        mask = td["uav", "action_mask"]
        td["uav", "action"] = torch.multinomial(mask.float(), 1, generator=gen)[:, 0]  # legal
        td = env.step(td)["next"]
        info = td["uav", "info"]
        ended = info["reached"].bool() | info["neutralised"].bool() | info["crashed"].bool()
        if not td["done"].any():  # (at the time limit every UAV stops flying)
            assert (info["active"].bool() == ~ended).all()
            # pad mode: every agent stays in env.agents (mask True) and no UAV is done until
            # the episode ends; "active" says which still fly
            assert td["uav", "mask"].all() and not td["uav", "done"].any()
            seen_finished |= bool(ended.any())
        else:
            td = env.reset()
    assert seen_finished


def test_torchrl_pettingzoo_wrapper__aec_env_in_pad_mode():
    """TorchRL's AEC path (one agent per step) over the AEC env with a fixed agent set. (In
    "remove" mode it reads ``infos`` of every possible agent, but PettingZoo's dead step takes a
    finished agent out of them: a KeyError in TorchRL.)"""
    from uavthreat_env import env as aec_env

    env = PettingZooWrapper(
        aec_env(scenario="tiny", n_uavs=3, finished_agents="pad"), use_mask=True
    )
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(240, break_when_any_done=False)  # 3 agents a cycle, 35 cycles an episode
    assert td.shape == (240,) and td["next", "done"].any()
