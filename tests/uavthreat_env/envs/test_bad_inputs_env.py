"""Property-based bad-input suite of the environments: ``parallel_env``, ``env``,
``gymnasium.make("uavthreat/UAVThreat-v0")``, ``gymnasium.make_vec`` and the TorchRL env get
bad constructor keywords, ``reset`` bad seeds and options, ``step`` bad actions
(``bad_inputs_cases.BAD``, one argument at a time). Each call returns a correct result or
raises a ``ValueError`` (subclasses allowed) naming the argument, within the deadline."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavthreat_env  # noqa: F401 - registers the ids
from tests.fuzzing import examples
from uavthreat_env import env as aec_env
from uavthreat_env import parallel_env

from ..bad_inputs_cases import BAD, COUNTS, outcome, summary

FAST = settings(
    max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
GYM_ID = "uavthreat/UAVThreat-v0"
CTOR_ARGS = [
    "scenario", "n_uavs", "max_cycles", "observation", "local_size", "reward", "k",
    "step_cost", "threat_speed", "render_mode", "show_truth", "finished_agents",
    "action_mask", "strict_actions", "masked_turns", "scenario_kwargs", "config",
    "kinematics", "initial_heading", "gamma", "report_every",
]  # fmt: skip


def _is_env(e) -> None:
    assert e is not None


def _close(e) -> None:
    e.close()


@FAST
@given(
    maker=st.sampled_from(["parallel_env", "env", "gymnasium.make"]),
    arg=st.sampled_from(CTOR_ARGS),
    bad=BAD,
)
def test_bad_inputs__env_constructors(maker, arg, bad):
    category, value = bad
    kwargs = {"scenario": "tiny", arg: value}
    if maker == "gymnasium.make":
        # ParallelEnv-only options; and gymnasium.make itself calls render_mode.endswith(...)
        # before the env exists (an AttributeError inside gymnasium, not ours)
        if arg in ("finished_agents", "strict_actions", "render_mode"):
            arg = "n_uavs"
            kwargs = {"scenario": "tiny", arg: value}
        fn = lambda: gymnasium.make(GYM_ID, **kwargs)  # noqa: E731
    else:
        fn = lambda: (parallel_env if maker == "parallel_env" else aec_env)(**kwargs)  # noqa: E731

    def check(e):
        e.reset(seed=0)
        e.close()

    # a dict of unknown scenario parameters is refused by the scenario registry, which names
    # the parameter(s) ("takes no parameter(s) [...]"), not the keyword that carried them
    names = [arg, "parameter"] if arg == "scenario_kwargs" else arg
    outcome(maker, category, fn, names, check)


@FAST
@given(arg=st.sampled_from(["num_envs", "n_uavs", "max_cycles", "observation"]), bad=BAD)
def test_bad_inputs__make_vec(arg, bad):
    category, value = bad
    kwargs = {"num_envs": 2, "vectorization_mode": "vector_entry_point", "scenario": "tiny"}
    kwargs[arg] = value

    def check(v):
        v.reset(seed=0)
        v.close()

    outcome(
        "gymnasium.make_vec", category, lambda: gymnasium.make_vec(GYM_ID, **kwargs), arg, check
    )


@pytest.fixture(scope="module")
def envs():
    p = parallel_env(scenario="tiny")
    g = gymnasium.make(GYM_ID, scenario="tiny")
    # compile the kernels once, so the deadline measures calls
    p.reset(seed=0)
    p.step({a: 0 for a in p.agents})
    g.reset(seed=0)
    g.step(0)
    yield p, g
    p.close()
    g.close()


@FAST
@given(
    which=st.sampled_from(["parallel", "gym"]), arg=st.sampled_from(["seed", "options"]), bad=BAD
)
def test_bad_inputs__reset(envs, which, arg, bad):
    category, value = bad
    e = envs[0] if which == "parallel" else envs[1]
    kwargs = {arg: value}
    outcome(f"{which}.reset", category, lambda: e.reset(**kwargs), arg)


ACTION_KEYS = st.sampled_from(["uav_0", "uav_9", "bob", 0, None])


@FAST
@given(
    kind=st.sampled_from(["value", "key", "container"]),
    key=ACTION_KEYS,
    bad=BAD,
)
def test_bad_inputs__parallel_step(envs, kind, key, bad):
    category, value = bad
    e = envs[0]
    e.reset(seed=0)
    if kind == "value":
        actions = {a: value for a in e.agents}
    elif kind == "key":
        actions = {key: 1}
        category = "wrong_key"
    else:
        actions = value
    outcome("parallel.step", category, lambda: e.step(actions), ["action", "actions"])


@FAST
@given(bad=BAD)
def test_bad_inputs__gym_step(envs, bad):
    category, value = bad
    e = envs[1]
    e.reset(seed=0)
    outcome("gym.step", category, lambda: e.step(value), "action")


@pytest.mark.parametrize("method", ["observation_space", "action_space"])
def test_bad_inputs__unknown_agent_is_a_value_and_key_error(method):
    e = parallel_env(scenario="tiny")
    with pytest.raises(ValueError, match="bob") as info:
        getattr(e, method)("bob")
    assert isinstance(info.value, KeyError)


def test_bad_inputs__env_summary():
    print("\n" + summary())
    assert sum(COUNTS.values()) > 0


def test_bad_inputs__kinematics_array_is_refused_naming_it():
    """``kinematics in KINEMATICS`` with an array raised numpy's truth-value error."""
    with pytest.raises(ValueError, match="kinematics="):
        parallel_env(scenario="tiny", kinematics=np.zeros((2, 2)))
