"""Bad input to the native TorchRL environment (needs the ``torchrl`` extra, so it lives beside
the other TorchRL tests, which the RLlib venv does not run): its constructor's arguments and
options, ``step`` with action tensors of every dtype and shape and bad values, a missing or
non-tensor action, ``reset`` with bad ``_reset`` masks. Each call returns a correct result or
raises a ``ValueError`` naming the argument."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from tests.uavthreat_env.bad_inputs_cases import BAD, outcome
from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

SETTINGS = settings(
    max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
B, M, A = 2, 2, 8  # the env below: 2 episodes x 2 UAVs, 8 directions


@SETTINGS
@given(
    arg=st.sampled_from(
        [
            "num_envs",
            "with_state",
            "reward_terms",
            "seed",
            "scenario_kwargs",
            "n_uavs",
            "scenario",
            "device",
            "masked_turns",
            "observation",
            "local_size",
            "kinematics",
            "config",
            "reward_weights",
        ]
    ),  # fmt: skip
    bad=BAD,
)
def test_bad_inputs__torchrl_constructor(arg, bad):
    category, value = bad
    kwargs = {"scenario": "tiny", "num_envs": 2, arg: value}

    def check(e):
        assert e.batch_size[0] >= 1
        e.reset()

    outcome("UAVThreatTorchRLEnv", category, lambda: UAVThreatTorchRLEnv(**kwargs), arg, check)


@pytest.fixture(scope="module")
def env():
    e = UAVThreatTorchRLEnv("tiny", B, n_uavs=M, observation="local", seed=0)
    td = e.reset()
    td["uav", "action"] = torch.zeros(B, M, dtype=torch.int64)
    e.step(td)  # compile the kernels once
    return e


DTYPES = [torch.int64, torch.int32, torch.uint8, torch.int8, torch.bool, torch.float32,
          torch.float64, torch.complex64]  # fmt: skip
SHAPES = [(B, M), (B, M, 1), (B, M, A), (B, M, 2), (B, M, A, 1)]
VALUES = st.sampled_from([0, 1, 7, 8, -1, 255, 2**31, 2**62, 0.5, 1.7, -0.5, math.nan, math.inf])


@SETTINGS
@given(dtype=st.sampled_from(DTYPES), shape=st.sampled_from(SHAPES), fill=VALUES, hot=st.booleans())
def test_bad_inputs__torchrl_step_actions(env, dtype, shape, fill, hot):
    td = env.reset()
    if hot and shape == (B, M, A):  # a one-hot row for UAV 0 of episode 0, the rest zero
        a = torch.zeros(shape, dtype=torch.int64)
        a[0, 0, 1] = 1
        a = a.to(dtype)
    else:
        try:
            a = torch.full(shape, fill).to(dtype)
        except (RuntimeError, OverflowError):  # a value the dtype cannot hold: not an input
            return
    td["uav", "action"] = a

    def check(out):
        assert out["next", "uav", "observation"].shape[:2] == (B, M)

    outcome("UAVThreatTorchRLEnv.step", "action tensor", lambda: env.step(td), "action", check)


@SETTINGS
@given(bad=BAD)
def test_bad_inputs__torchrl_step_non_tensor_action(env, bad):
    category, value = bad
    td = env.reset().exclude(("uav", "action"))
    if value is not None:
        td.set_non_tensor(("uav", "action"), value)
    outcome("UAVThreatTorchRLEnv.step", category, lambda: env.step(td), "action")


@SETTINGS
@given(
    dtype=st.sampled_from(DTYPES),
    shape=st.sampled_from([(B,), (B, 1), (B, 2), (B, 1, 1)]),
    fill=st.sampled_from([0, 1, 0.5]),
)
def test_bad_inputs__torchrl_reset_masks(env, dtype, shape, fill):
    td = env.reset()
    td["_reset"] = torch.full(shape, fill).to(dtype)

    def check(out):
        assert out["uav", "observation"].shape[:2] == (B, M)

    outcome("UAVThreatTorchRLEnv.reset", "_reset tensor", lambda: env.reset(td), "_reset", check)
