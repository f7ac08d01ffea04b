"""Bad input to the native TorchRL environment's constructor (needs the ``torchrl`` extra, so
it lives beside the other TorchRL tests, which the RLlib venv does not run)."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.uavthreat_env.bad_inputs_cases import BAD, outcome
from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arg=st.sampled_from(
        ["num_envs", "with_state", "seed", "scenario_kwargs", "n_uavs", "scenario"]
    ),
    bad=BAD,
)
def test_bad_inputs__torchrl_constructor(arg, bad):
    category, value = bad
    kwargs = {"scenario": "tiny", "num_envs": 2, arg: value}

    def check(e):
        assert e.batch_size[0] >= 1

    outcome(
        "UAVThreatTorchRLEnv",
        category,
        lambda: UAVThreatTorchRLEnv(**kwargs),
        arg,
        check,
    )
