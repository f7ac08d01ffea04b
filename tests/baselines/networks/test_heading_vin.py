"""Tests of baselines.networks.heading_vin: the learned planner on the (cell, heading) states,
and the Q-only action head of PlannerPolicy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from baselines.imitation.heading_expert import heading_expert_table
from baselines.networks.heading_vin import (
    HeadingPlannerVIN,
    HeadingValue,
    heading_policy_kwargs,
)
from baselines.networks.planner_vin import (
    BIG,
    SQUARE8_OFFSETS,
    PlannerPolicy,
    QHead,
    planner_policy_kwargs,
)
from tests.baselines.vin_weights import eq7_cost
from uavthreat_env.config import SimConfig
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenarios import random_areas
from uavthreat_env.sim import BatchSim

C = 0.05
TURN_LIMITED = SimConfig(kinematics="turn-limited")


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _unrolled(cost: torch.Tensor, target: torch.Tensor, rounds: int) -> torch.Tensor:
    """The state-graph Bellman rounds written in torch (autograd through every round)."""
    U, H, W = cost.shape
    n = H * W
    r, c = np.divmod(np.arange(n), W)
    nb = np.full((n, 8), n)
    for k, (dr, dc) in enumerate(SQUARE8_OFFSETS):
        rr, cc = r + dr, c + dc
        ok = (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
        nb[:, k] = np.where(ok, rr * W + cc, n)
    nb = torch.as_tensor(nb)
    tmask = (target.reshape(U, n) > 0.5)[..., None]
    wp = torch.cat([cost.reshape(U, n), torch.full((U, 1), BIG)], 1)
    v = torch.where(tmask, 0.0, torch.full((U, n, 8), BIG))
    for _ in range(rounds):
        vp = torch.cat([v, torch.full((U, 1, 8), BIG)], 1)
        cands = []
        for a in range(3):
            k = torch.as_tensor((np.arange(8) + 1 - a) % 8)  # the direction after heading h
            j = nb[:, k]
            cands.append(wp[:, j] + vp[:, j, k[None, :].expand(n, 8)])
        v = torch.where(tmask, 0.0, torch.stack(cands, -1).amin(-1).clamp(max=BIG))
    return v


def test_heading_value__forward_and_gradient_are_those_of_the_unrolled_rounds():
    torch.manual_seed(0)
    cost = (torch.rand(2, 5, 6) * 0.5 + 0.05).requires_grad_(True)
    target = torch.zeros(2, 5, 6)
    target[0, 0, 0] = 1.0
    target[1, 2, 3] = 1.0
    v1 = HeadingValue.apply(cost, target)
    v2 = _unrolled(cost, target, 80)
    torch.testing.assert_close(v1, v2, rtol=1e-5, atol=1e-5)
    g = torch.rand_like(v1) * (v1 < BIG)
    (g1,) = torch.autograd.grad((v1 * g).sum(), cost)
    (g2,) = torch.autograd.grad((v2 * g).sum(), cost)
    torch.testing.assert_close(g1, g2, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("seed", [0, 1])
def test_heading_vin__hand_set_weights_read_out_the_heading_expert(seed):
    sc = random_areas(9, 11, k=4, seed=seed, walls=seed == 1)
    sim = BatchSim(sc, n_envs=16, seed=seed, config=TURN_LIMITED)
    rng = np.random.default_rng(seed)
    for _ in range(3):  # random legal turns: many (cell, heading) states
        mask = sim.action_mask()
        sim.step((rng.random(mask.shape) * mask).argmax(-1))
    eps = np.flatnonzero(sim.active[:, 0])
    obs, _ = observations(sim, eps, np.zeros(len(eps), np.int64), "grid")
    net = HeadingPlannerVIN(observation_box("grid", sc.grid, kinematics="turn-limited"))
    eq7_cost(net, C)
    with torch.no_grad():
        q, v_own = net.q_values(torch.as_tensor(obs))
    tab = heading_expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=C)
    pos, head = sim.position[eps, 0], sim.heading[eps, 0]
    want = tab.q[pos, head]
    fin = np.isfinite(want)
    np.testing.assert_allclose(q.numpy()[fin], want[fin], rtol=1e-4, atol=1e-4)
    assert (q.numpy()[~fin] >= BIG).all()
    d = tab.distance[pos, head]
    np.testing.assert_allclose(v_own.numpy()[np.isfinite(d)], d[np.isfinite(d)], rtol=1e-4)
    assert net.forward(torch.as_tensor(obs)).shape == (len(eps), 4)


def test_heading_vin__policy_takes_three_turns_and_refuses_other_inputs():
    sc = random_areas(8, 8, k=2, seed=0)
    box = observation_box("grid", sc.grid, kinematics="turn-limited")
    policy = PlannerPolicy(box, spaces.Discrete(3), lambda _: 1e-3, **heading_policy_kwargs())
    assert isinstance(policy.features_extractor, HeadingPlannerVIN)
    assert isinstance(policy.action_net, QHead)
    with pytest.raises(ValueError, match="PlannerPolicy reads 3 moves"):
        PlannerPolicy(box, spaces.Discrete(8), lambda _: 1e-3, **heading_policy_kwargs())
    with pytest.raises(ValueError, match="heading planes"):
        HeadingPlannerVIN(observation_box("grid", sc.grid))  # free kinematics: no headings


def test_q_head__logits_are_minus_relative_q_over_a_learned_temperature():
    sc = random_areas(8, 8, k=2, seed=0)
    box = observation_box("grid", sc.grid)
    policy = PlannerPolicy(box, spaces.Discrete(8), lambda _: 1e-3, **planner_policy_kwargs())
    head = policy.action_net
    assert isinstance(head, QHead)
    # the optimizer holds the temperature (built again after the head was replaced)
    held = {id(p) for g in policy.optimizer.param_groups for p in g["params"]}
    assert id(head.log_temperature) in held
    feats = torch.rand(5, 9)
    torch.testing.assert_close(head(feats), -feats[:, :8] / 0.05)
    # the value feature (the last) does not move the logits: no size-dependent input
    more = feats.clone()
    more[:, -1] += 100.0
    torch.testing.assert_close(head(more), head(feats))
    # the constructor's default stays the linear head of models saved before the choice
    old = planner_policy_kwargs()
    del old["head"]
    lin = PlannerPolicy(box, spaces.Discrete(8), lambda _: 1e-3, **old)
    assert isinstance(lin.action_net, torch.nn.Linear)
