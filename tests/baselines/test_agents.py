"""Bad input to the policies users build by hand: refused with the argument named."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import RandomPolicy, SB3Policy, TrainConfig, evaluate_agent, load_agent


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: RandomPolicy(seed=1.5), r"seed=1.5 is not an integer"),
        (lambda: RandomPolicy(seed=-1), r"seed=-1 is out of range"),
        (lambda: RandomPolicy(seed=True), r"seed=True is not an integer"),
        (lambda: RandomPolicy(seed=[0, -2]), r"seed\[1\]=-2"),
        (lambda: RandomPolicy().predict({"uav_0": {}}), "has no 'action_mask'"),
        (lambda: RandomPolicy().predict(None), "NoneType has no 'action_mask'"),
        (lambda: SB3Policy(None), "model=None is not a stable-baselines3 model"),
        (lambda: load_agent(None), "model_path=None is not a file path"),
        (lambda: load_agent(3), "model_path=3 is not a file path"),
    ],
)
def test_policies__bad_arguments_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_policies__seeds_numpy_takes_still_work():
    mask = {"observation": np.zeros(2), "action_mask": np.array([0, 1, 1], dtype=np.int8)}
    for seed in (None, 3, [3, 1], np.random.default_rng(3), np.random.SeedSequence(3)):
        assert RandomPolicy(seed).predict(mask)[0] in (1, 2)
    a, b = RandomPolicy([3, 1]), RandomPolicy([3, 1])
    assert [a.predict(mask)[0] for _ in range(20)] == [b.predict(mask)[0] for _ in range(20)]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"maps": []}, r"maps=\[\] is not a list of map pairs"),
        ({"maps": "x"}, r"maps='x' is not a list"),
        ({"maps": [(0, 0)]}, r"maps\[0\]\[1\]=0"),
        ({"maps": [(-1, 2)]}, r"maps\[0\]\[0\]=-1"),
        ({"config": None}, "config=None is not a TrainConfig"),
        ({"episodes": 0}, "episodes=0"),
        ({"seed": -1}, "seed=-1"),
    ],
)
def test_evaluate_agent__bad_arguments_are_named(kwargs, match):
    args = {"config": TrainConfig(scenario="tiny"), "episodes": 4, **kwargs}
    with pytest.raises(ValueError, match=match):
        evaluate_agent(RandomPolicy(), **args)
