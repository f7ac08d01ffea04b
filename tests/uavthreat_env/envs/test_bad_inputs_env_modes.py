"""Property-based bad-input suite of the environments in every observation and mask mode:
``observation`` x ``action_mask`` x ``finished_agents`` x ``masked_turns`` x ``kinematics``, for
the ParallelEnv, the AEC env, the Gymnasium env and the vector env. Constructors get one bad
option over a valid mode; ``step`` gets bad actions and the vector env's ``reset`` bad seeds
and options (``bad_inputs_cases.BAD``). Each call returns a correct result or raises a
``ValueError`` (subclasses allowed) naming the argument."""

from __future__ import annotations

import functools
import itertools
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import env as aec_env
from uavthreat_env.envs.pettingzoo_env import parallel_env

from ..bad_inputs_cases import BAD, outcome

FAST = settings(
    max_examples=examples(300), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
MODE_KEYS = ("observation", "action_mask", "finished_agents", "masked_turns", "kinematics")
MODES = [
    dict(zip(MODE_KEYS, m, strict=True))
    for m in itertools.product(
        ("grid", "local", "egocentric"),
        ("obs", "info"),
        ("remove", "pad"),
        ("crash", "replace"),
        ("free", "turn-limited"),
    )
]
MAKERS = {
    "parallel_env": parallel_env,
    "env": aec_env,
    "UAVThreatEnv": UAVThreatEnv,
    "UAVThreatVectorEnv": functools.partial(UAVThreatVectorEnv, 2),
}
ONE_UAV = ("UAVThreatEnv", "UAVThreatVectorEnv")  # no finished_agents: one UAV per episode


def options(maker: str, mode: dict) -> dict:
    kw = {"scenario": "tiny", **mode}
    if maker in ONE_UAV:
        kw.pop("finished_agents")
    else:
        kw["n_uavs"] = 2
    return kw


@FAST
@given(
    maker=st.sampled_from(sorted(MAKERS)),
    mode=st.sampled_from(MODES),
    arg=st.sampled_from(
        [
            "observation",
            "local_size",
            "action_mask",
            "finished_agents",
            "masked_turns",
            "kinematics",
            "initial_heading",
        ]
    ),  # fmt: skip
    bad=BAD,
)
def test_bad_inputs__constructors_in_every_mode(maker, mode, arg, bad):
    category, value = bad
    if maker in ONE_UAV and arg == "finished_agents":
        arg = "masked_turns"
    kw = {**options(maker, mode), arg: value}

    def check(e):
        e.reset(seed=0)
        e.close()

    outcome(f"{maker}(modes)", category, lambda: MAKERS[maker](**kw), arg, check)


@functools.cache
def made(maker: str, mode_index: int):
    e = MAKERS[maker](**options(maker, MODES[mode_index]))
    e.reset(seed=0)
    return e


def fresh(maker: str, mode_index: int):
    e = made(maker, mode_index)
    e.reset(seed=0)
    return e


@FAST
@given(
    maker=st.sampled_from(sorted(MAKERS)),
    mode_index=st.integers(0, len(MODES) - 1),
    bad=BAD,
    where=st.sampled_from(["every", "first"]),
)
def test_bad_inputs__step_in_every_mode(maker, mode_index, bad, where):
    category, value = bad
    e = fresh(maker, mode_index)
    if maker == "parallel_env":
        actions = {a: value if where == "every" or a == "uav_0" else 0 for a in e.agents}
        fn, names = (lambda: e.step(actions)), ["action"]
    elif maker == "env":

        def fn():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                e.step(value)

        names = ["action"]
    elif maker == "UAVThreatEnv":
        fn, names = (lambda: e.step(value)), ["action"]
    else:
        actions = value if where == "every" else np.array([0, 0], dtype=object)
        if where == "first":
            actions[0] = value
        fn, names = (lambda: e.step(actions)), ["actions"]
    outcome(f"{maker}.step(modes)", category, fn, names)


@FAST
@given(
    mode_index=st.integers(0, len(MODES) - 1),
    arg=st.sampled_from(["seed", "options", "reset_mask", "seed list"]),
    bad=BAD,
)
def test_bad_inputs__vector_reset(mode_index, arg, bad):
    category, value = bad
    e = made("UAVThreatVectorEnv", mode_index)
    if arg == "reset_mask":
        kwargs, names = {"options": {"reset_mask": value}}, "reset_mask"
    elif arg == "seed list":
        kwargs, names = {"seed": [0, value]}, "seed"
    else:
        kwargs, names = {arg: value}, arg

    def check(out):
        obs, info = out
        assert e.observation_space.contains(obs) and info["_reached"].any()

    outcome("UAVThreatVectorEnv.reset", category, lambda: e.reset(**kwargs), names, check)
