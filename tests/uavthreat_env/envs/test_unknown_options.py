"""An unknown keyword to any constructor raises ``TypeError`` worded as Python's own ("got an
unexpected keyword argument 'x'"), which is also a ``ValueError``: wrappers that retry without
an option they pass (TorchRL's ``GymEnv`` with ``frameskip``) recognise it."""

from __future__ import annotations

import gymnasium
import pettingzoo
import pytest

import uavthreat_env
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import UAVThreatParallelEnv, env, parallel_env
from uavthreat_env.sim import BatchSim

MAKERS = {
    "parallel_env": lambda **kw: parallel_env(scenario="tiny", **kw),
    "env (AEC)": lambda **kw: env(scenario="tiny", **kw),
    "UAVThreatParallelEnv": lambda **kw: UAVThreatParallelEnv("tiny", **kw),
    "uavthreat_env.parallel_env": lambda **kw: uavthreat_env.parallel_env(scenario="tiny", **kw),
    "UAVThreatEnv": lambda **kw: UAVThreatEnv("tiny", **kw),
    "UAVThreatVectorEnv": lambda **kw: UAVThreatVectorEnv(2, "tiny", **kw),
    "gymnasium.make": lambda **kw: gymnasium.make("uavthreat/UAVThreat-Tiny-v0", **kw),
    "gymnasium.make_vec": lambda **kw: gymnasium.make_vec(
        "uavthreat/UAVThreat-Tiny-v0", num_envs=2, vectorization_mode="vector_entry_point", **kw
    ),
    "gymnasium.make_vec sync": lambda **kw: gymnasium.make_vec(
        "uavthreat/UAVThreat-Tiny-v0", num_envs=2, vectorization_mode="sync", **kw
    ),
    "pettingzoo.make parallel": lambda **kw: pettingzoo.make("parallel", "uavthreat/Tiny-v0", **kw),
    "pettingzoo.make aec": lambda **kw: pettingzoo.make("aec", "uavthreat/Tiny-v0", **kw),
    "BatchSim": lambda **kw: BatchSim("tiny", 2, **kw),
}


def torchrl_env(**kw):
    pytest.importorskip("torchrl")
    from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

    return UAVThreatTorchRLEnv("tiny", 2, **kw)


MAKERS["UAVThreatTorchRLEnv"] = torchrl_env


@pytest.mark.parametrize("maker", sorted(MAKERS))
@pytest.mark.parametrize("option", ["frameskip", "reward_terms_info"])
def test_unknown_options__a_type_error_in_pythons_words_and_a_value_error(maker, option):
    with pytest.raises(TypeError, match=f"got an unexpected keyword argument '{option}'") as err:
        MAKERS[maker](**{option: 1})
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize("cls", [UAVThreatParallelEnv, UAVThreatEnv])
def test_unknown_options__the_documented_keywords_are_options(cls):
    # the docstrings listed step_cost=, which the envs refuse (it is reward_weights["step_cost"])
    import dataclasses
    import re

    from uavthreat_env.config import SimConfig

    doc = re.split(r"any field of\s+``SimConfig``", cls.__doc__, maxsplit=1)[1]
    named = set(re.findall(r"``([a-z_]+)``(?!'s)", doc))  # not "overriding ``config``'s"
    assert {"max_cycles", "reward_weights"} <= named
    assert named <= {f.name for f in dataclasses.fields(SimConfig)}, named
