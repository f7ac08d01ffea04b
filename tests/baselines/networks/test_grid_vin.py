"""Tests of baselines.networks.grid_vin: a square-8 planner-vin flown on hex and square-4 grids."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from baselines.imitation.expert import expert_table
from baselines.networks.grid_vin import GridPlannerVIN, regrid_policy
from baselines.networks.planner_vin import BIG, PlannerPolicy, planner_policy_kwargs
from tests.baselines.vin_weights import eq7_cost
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenarios import random_areas
from uavthreat_env.sim import BatchSim

C = 0.05


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _square_model(head: str = "q"):
    sc = random_areas(8, 9, k=2, seed=0)
    kwargs = planner_policy_kwargs(head=head)
    box = observation_box("grid", sc.grid)
    policy = PlannerPolicy(box, spaces.Discrete(8), lambda _: 1e-3, **kwargs)
    eq7_cost(policy.features_extractor, C)
    return SimpleNamespace(
        policy=policy, policy_kwargs=kwargs, observation_space=box, action_space=spaces.Discrete(8)
    )


@pytest.mark.parametrize("kind", ["hex", "square4"])
def test_regrid__the_learned_cost_plans_on_the_other_grid_as_the_expert_does(kind):
    model = _square_model()
    cost_before = model.policy.features_extractor.cost_net.state_dict()
    sc = random_areas(11, 10, k=3, seed=1, grid=kind)
    box = observation_box("grid", sc.grid)
    regrid_policy(model, box, spaces.Discrete(sc.grid.max_degree), kind)
    fx = model.policy.features_extractor
    assert isinstance(fx, GridPlannerVIN) and fx.n_moves == sc.grid.max_degree
    for k, v in fx.cost_net.state_dict().items():
        torch.testing.assert_close(v, cost_before[k])
    sim = BatchSim(sc, n_envs=1, seed=0)
    obs, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "grid")
    with torch.no_grad():
        q, _ = fx.q_values(torch.as_tensor(obs))
    want = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=C).q[sc.origin_cell]
    fin = np.isfinite(want)
    np.testing.assert_allclose(q[0].numpy()[fin], want[fin], rtol=1e-4, atol=1e-4)
    assert (q[0].numpy()[~fin] >= BIG).all()
    with torch.no_grad():  # the actor flies the 6 (or 4) moves: the expert's first move wins
        logits = model.policy.action_net(fx(torch.as_tensor(obs)))
    assert logits.shape == (1, sc.grid.max_degree)
    assert fin[int(logits.argmax())] and want[int(logits.argmax())] == pytest.approx(want.min())


def test_regrid__refuses_the_linear_head_and_training():
    sc = random_areas(8, 8, k=2, seed=0, grid="hex")
    box = observation_box("grid", sc.grid)
    with pytest.raises(ValueError, match="linear action head"):
        regrid_policy(_square_model("linear"), box, spaces.Discrete(6), "hex")
    fx = GridPlannerVIN(box, grid="hex")
    cost = torch.ones(1, 8, 8, requires_grad=True)
    with pytest.raises(ValueError, match="flown, not trained"):
        fx.value(cost, torch.zeros(1, 8, 8))
