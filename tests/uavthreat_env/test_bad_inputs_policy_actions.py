"""What ``evaluate_policy`` does with the actions a policy's ``predict`` returns: an int (or an
integer array of one element, as SB3 returns) flies; a float, bool, complex or NaN action is
refused naming the agent and the value, never truncated to an int (1.7 is not 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from tests.fuzzing import examples
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.evaluation import evaluate_policy

from .bad_inputs_cases import BAD, outcome

GRID = SquareGrid(3, 3)
SCENARIO = Scenario(GRID, RiskMap.from_kill_probability(GRID, 0.0), (0, 0), (2, 2), time_limit=6)


class Constant:
    """A policy that always returns ``action`` (whatever the observation)."""

    def __init__(self, action):
        self.action = action

    def predict(self, observation, deterministic=True):
        return self.action, None


@pytest.mark.parametrize(
    "action, shown",
    [
        (np.array([1.7]), "1.7"),
        (7.9, "7.9"),
        (np.array([-0.5]), "-0.5"),
        (True, "True"),
        (np.array([True]), "True"),
        (np.array([math.nan]), "nan"),
        (np.float32(2.0), "2.0"),
        (np.array([1 + 0j]), "(1+0j)"),
    ],
)
def test_evaluate_policy__refuses_non_integer_actions_naming_agent_and_value(action, shown):
    with pytest.raises(ValueError, match="uav_0") as err:
        evaluate_policy(SCENARIO, Constant(action), 1, seed=0)
    assert shown in str(err.value)
    assert "-9223372036854775808" not in str(err.value)


@pytest.mark.parametrize("action", [0, np.int64(0), np.array([0]), np.array(0, dtype=np.uint8)])
def test_evaluate_policy__integer_actions_fly(action):
    rep = evaluate_policy(SCENARIO, Constant(action), 2, seed=0)  # east, east: then stuck
    assert rep.episodes == 2


@settings(max_examples=examples(150), deadline=None)
@given(bad=BAD)
def test_bad_inputs__policy_actions(bad):
    category, value = bad

    def check(rep):  # accepted: only an int, or an integer array of one element
        v = value.reshape(()).item() if isinstance(value, (np.ndarray, np.generic)) else value
        assert isinstance(v, int) and not isinstance(v, bool), value
        assert rep.episodes == 1

    outcome(
        "evaluate_policy(action)",
        category,
        lambda: evaluate_policy(SCENARIO, Constant(value), 1, seed=0),
        ["uav_0"],
        check,
    )
