"""Tests of baselines.imitation.dagger: behaviour cloning and DAgger of the planner on SB3 policies."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from baselines.imitation.dagger import (
    Dataset,
    behaviour_cloning,
    dagger,
    load_into_ppo,
    policy_actions,
    rollout,
)
from baselines.imitation.expert import PlannerExpert
from baselines.networks.planner_vin import PlannerPolicy, planner_policy_kwargs, vin_policy_kwargs
from uavthreat_env.observations import observation_box
from uavthreat_env.scenarios import random_areas, tiny
from uavthreat_env.sim import BatchSim

EXPERT = PlannerExpert()


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small networks on a shared 2-core machine: threads cost more than they give."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _policy(kind: str, grid, net: str = "mlp"):
    torch.manual_seed(0)
    box = observation_box(kind, grid)
    space = gymnasium.spaces.Discrete(grid.max_degree)
    if net == "planner":
        return PlannerPolicy(box, space, lambda _: 1e-3, **planner_policy_kwargs(n_rounds=24))
    if net == "vin":
        return ActorCriticPolicy(box, space, lambda _: 1e-3, **vin_policy_kwargs(n_rounds=24))
    return ActorCriticPolicy(box, space, lambda _: 1e-3, net_arch=[64, 64])


def _noisy_expert_data(sc, kind, seed, n_envs=64):
    box = observation_box(kind, sc.grid)
    data = Dataset(box.shape, sc.grid.max_degree)
    sim = BatchSim(sc, n_envs, seed=seed)
    rollout(sim, None, EXPERT, kind=kind, dataset=data, beta=1.0, noise=0.3, seed=seed)
    return data


def _held_out_accuracy(policy, data):
    a = policy_actions(policy, data.observations(np.arange(len(data))))
    return float(data.optimal[np.arange(len(data)), a].mean())


@pytest.mark.parametrize(("kind", "net"), [("local", "mlp"), ("grid", "planner")])
def test_bc__tiny_matches_the_expert_on_held_out_states(kind, net):
    sc = tiny()
    policy = _policy(kind, sc.grid, net)
    train, test = _noisy_expert_data(sc, kind, 1), _noisy_expert_data(sc, kind, 2)
    before = _held_out_accuracy(policy, test)
    res = behaviour_cloning(policy, train, epochs=20)
    assert res.losses[-1] < res.losses[0]
    after = _held_out_accuracy(policy, test)
    assert after >= 0.95
    # the MLP starts far from the expert; the planner-structured net starts close (its
    # structure is the planner's) and cloning makes it exact
    assert before < 0.9 if net == "mlp" else after >= max(before, 0.99)
    # and it flies the mission: every UAV arrives by the zero-risk detour
    stats = rollout(
        BatchSim(sc, 16, seed=3),
        lambda o, m: policy_actions(policy, o),
        EXPERT,
        kind=kind,
        guard_cycles=False,
    )
    assert stats.success == 1.0


def test_bc__cross_entropy_on_single_actions_from_arrays():
    sc = tiny()
    data = _noisy_expert_data(sc, "local", 4)
    obs = data.observations(np.arange(len(data)))
    acts = data.optimal.argmax(axis=1)  # one optimal move each
    policy = _policy("local", sc.grid)
    res = behaviour_cloning(policy, obs, acts, epochs=25)
    assert res.accuracy >= 0.95
    with pytest.raises(ValueError, match="expert_actions"):
        behaviour_cloning(policy, obs)
    with pytest.raises(ValueError, match="expert_actions has"):
        behaviour_cloning(policy, obs, acts[:-1])


def test_bc__a_standard_vin_policy_trains():
    sc = tiny()
    policy = _policy("grid", sc.grid, "vin")
    train, test = _noisy_expert_data(sc, "grid", 1), _noisy_expert_data(sc, "grid", 2)
    before = _held_out_accuracy(policy, test)
    behaviour_cloning(policy, train, epochs=20)
    after = _held_out_accuracy(policy, test)
    assert after >= 0.9 and after > before + 0.2


def _held_out_success(policy, R, maps=40):
    out = []
    for j in range(maps):
        sim = BatchSim(random_areas(R, R, k=4, seed=1000 + j), 8, seed=j)
        act = lambda o, m: policy_actions(policy, o, m)  # noqa: E731
        out.append(rollout(sim, act, EXPERT, kind="local", guard_cycles=False, seed=j).success)
    return float(np.mean(out))


def test_dagger__improves_on_behaviour_cloning():
    R = 10

    def make_sim(i):
        return BatchSim(random_areas(R, R, k=4, seed=i), 16, seed=i)

    grid = random_areas(R, R).grid
    kw = dict(kind="local", sims_per_round=10, epochs=8, use_masks=True)
    bc = _policy("local", grid)
    res_bc = dagger(bc, make_sim, EXPERT, rounds=1, **kw)  # round 0 only: plain BC
    dg = _policy("local", grid)
    res_dg = dagger(dg, make_sim, EXPERT, rounds=4, **kw)
    assert res_bc.history[0]["agreement_visited"] != res_bc.history[0]["agreement_visited"]
    assert res_dg.transitions > res_bc.transitions
    assert len(res_dg.dataset) == res_dg.transitions  # every visited state is labelled
    s_bc, s_dg = _held_out_success(bc, R), _held_out_success(dg, R)
    assert s_dg > s_bc + 0.1 or s_dg == 1.0


def test_rollout__the_cycle_guard_breaks_2_cycles():
    sc = random_areas(1, 8, k=0, seed=0)  # a corridor: origin (0, 7), target (0, 0)
    # a policy that flips east/west forever: a 2-cycle between two cells
    flip = {"k": 0}

    def act(obs, mask):
        flip["k"] ^= 1
        return np.full(len(obs), 0 if flip["k"] else 4)

    stuck = rollout(BatchSim(sc, 4, seed=0), act, EXPERT, kind="local", guard_cycles=False)
    assert stuck.success == 0.0
    data = Dataset(observation_box("local", sc.grid).shape, 8)
    guarded = rollout(BatchSim(sc, 4, seed=0), act, EXPERT, kind="local", dataset=data)
    assert guarded.success == 1.0 and guarded.cycles > 0
    assert data.weights.max() == 4.0  # cycling states are up-weighted


def test_dataset__stores_differences_and_reconstructs_exactly():
    sc = random_areas(12, 12, k=4, seed=1)
    data = Dataset(observation_box("grid", sc.grid).shape, 8)
    from uavthreat_env.observations import observations

    sim = BatchSim(sc, 8, n_uavs=2, seed=0)
    sim.reset(0)
    eps, uavs = np.nonzero(sim.active)
    o0, _ = observations(sim, eps, uavs, "grid")
    ids = data.add_bases(o0)
    dense = []
    rng = np.random.default_rng(0)
    for _ in range(5):
        eps, uavs = np.nonzero(sim.active)
        o, mk = observations(sim, eps, uavs, "grid")
        data.add(o, ids[eps * 2 + uavs], np.ones_like(mk, bool), mk.astype(bool))
        dense.append(o)
        sim.step(rng.integers(0, 8, (8, 2)))
    dense = np.concatenate(dense)
    np.testing.assert_array_equal(data.observations(np.arange(len(data))), dense)
    assert data.nbytes < dense.nbytes / 3


def test_load_into_ppo__keeps_the_cloned_policy():
    from baselines.training.vec_env import UAVVecEnv

    sc = tiny()
    policy = _policy("grid", sc.grid, "planner")
    behaviour_cloning(policy, _noisy_expert_data(sc, "grid", 1), epochs=5)
    env = UAVVecEnv("tiny", n_episodes=4, observation="grid", seed=0)
    model = load_into_ppo(
        policy, env, policy_kwargs=planner_policy_kwargs(n_rounds=24), n_steps=16, batch_size=32
    )
    obs = _noisy_expert_data(sc, "grid", 2).observations(np.arange(20))
    np.testing.assert_array_equal(policy_actions(model.policy, obs), policy_actions(policy, obs))
    model.learn(64)  # and PPO fine-tunes it
    with pytest.raises(ValueError, match="algo"):
        load_into_ppo(policy, env, algo="a2c")


def test_dagger__beats_behaviour_cloning_at_the_same_budget():
    # the expert flown without noise: cloning sees only the expert's own states, so a policy
    # that strays meets states it was never shown (distribution shift); DAgger labels those
    R = 10

    def make_sim(i):
        return BatchSim(random_areas(R, R, k=4, seed=i), 16, seed=i)

    grid = random_areas(R, R).grid
    kw = dict(kind="local", epochs=8, use_masks=True, expert_noise=0.0)
    dg = _policy("local", grid)
    res_dg = dagger(dg, make_sim, EXPERT, rounds=4, sims_per_round=8, **kw)
    bc = _policy("local", grid)  # the same budget of transitions, all flown by the expert
    res_bc = dagger(
        bc, make_sim, EXPERT, rounds=1, sims_per_round=200, budget=res_dg.transitions, **kw
    )
    assert res_dg.transitions <= res_bc.transitions <= res_dg.transitions + 16 * 4 * R
    s_bc, s_dg = _held_out_success(bc, R), _held_out_success(dg, R)
    assert s_dg >= s_bc
    # agreement with the expert on the states each policy visits itself (held-out maps)
    agree = {}
    for name, pol in (("bc", bc), ("dagger", dg)):
        st = [
            rollout(
                BatchSim(random_areas(R, R, k=4, seed=2000 + j), 8, seed=j),
                lambda o, m, p=pol: policy_actions(p, o, m),
                EXPERT,
                kind="local",
                guard_cycles=False,
                seed=j,
            )
            for j in range(20)
        ]
        agree[name] = sum(s.agree for s in st) / sum(s.decisions for s in st)
    assert agree["dagger"] >= agree["bc"]
