"""Tests of baselines.resize: a trained map-wide policy rebuilt for maps of another size."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from baselines.imitation.expert import expert_table
from baselines.networks.planner_vin import PlannerPolicy, planner_policy_kwargs
from baselines.resize import check_rounds, resize_policy, value_rounds_of
from baselines.training.learners import grid_cnn_class
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenarios import random_areas
from uavthreat_env.sim import BatchSim


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _model(box, policy_class=PlannerPolicy, **kwargs):
    """What resize_policy reads of an SB3 model: policy, policy_kwargs, observation_space."""
    kwargs = kwargs or planner_policy_kwargs()
    policy = policy_class(box, spaces.Discrete(8), lambda _: 1e-3, **kwargs)
    return SimpleNamespace(policy=policy, policy_kwargs=kwargs, observation_space=box)


def test_resize__planner_vin_keeps_its_weights_and_plans_the_larger_map():
    small = random_areas(8, 9, k=2, seed=0)
    model = _model(observation_box("grid", small.grid))
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(0.01 * torch.randn_like(p))
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    big = random_areas(20, 23, k=5, seed=1)
    box = observation_box("grid", big.grid)
    out = resize_policy(model, box, rounds="fixed-point")
    assert out is model and model.observation_space is box
    for k, v in model.policy.state_dict().items():
        torch.testing.assert_close(v, before[k])
    assert value_rounds_of(model) == 20 * 23
    # the rebuilt network flies the new map: its read-out has one Q per direction there
    sim = BatchSim(big, n_envs=1, seed=0)
    obs, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "grid")
    with torch.no_grad():
        q, _ = model.policy.features_extractor.q_values(torch.as_tensor(obs))
    assert q.shape == (1, 8)
    legal = np.isfinite(expert_table(big.grid, big.risk.p_kill, big.target_cell).q[big.origin_cell])
    assert (q[0].numpy()[legal] < 1e4).all()


def test_resize__rounds_choices():
    small = random_areas(8, 9, k=2, seed=0)
    big = observation_box("grid", random_areas(16, 16, k=2, seed=0).grid)
    assert value_rounds_of(resize_policy(_model(observation_box("grid", small.grid)), big)) == 64
    trained = resize_policy(_model(observation_box("grid", small.grid)), big, rounds="train")
    assert value_rounds_of(trained) == 2 * (8 + 9)
    assert value_rounds_of(resize_policy(_model(observation_box("grid", small.grid)), big, 7)) == 7
    same = _model(observation_box("grid", small.grid))
    assert resize_policy(same, same.observation_space) is same  # nothing to change
    for bad in (0, -1, "many", 2.5, True):
        with pytest.raises(ValueError, match="rounds"):
            check_rounds(bad)


def test_resize__a_cnn_of_one_size_is_refused_by_name():
    small = random_areas(8, 9, k=2, seed=0)
    kwargs = dict(
        features_extractor_class=grid_cnn_class(),
        features_extractor_kwargs={"features_dim": 16},
        normalize_images=False,
    )
    from stable_baselines3.common.policies import ActorCriticPolicy

    model = _model(observation_box("grid", small.grid), ActorCriticPolicy, **kwargs)
    big = observation_box("grid", random_areas(16, 16, k=2, seed=0).grid)
    with pytest.raises(ValueError, match="GridCNN has weights of one image size"):
        resize_policy(model, big)
    with pytest.raises(ValueError, match="observation channels"):
        resize_policy(
            _model(observation_box("grid", small.grid)),
            observation_box("grid", small.grid, kinematics="turn-limited"),
        )
