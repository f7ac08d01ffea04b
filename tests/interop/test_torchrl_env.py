"""The native TorchRL environment (uavthreat_env.envs.torchrl_env): specs, per-agent flags, partial
resets, the centralised state, determinism and errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv, batched_state
from uavthreat_env.observations import global_state
from uavthreat_env.sim import SimError


def small(n_uavs: int = 3, risky: float = 0.3, time_limit: int = 12) -> Scenario:
    g = SquareGrid(4, 5)
    p = np.zeros((4, 5))
    p[1:3, 2:4] = risky
    return Scenario(
        g, RiskMap.from_kill_probability(g, p), (3, 0), (0, 4), n_uavs=n_uavs, time_limit=time_limit
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"observation": "local"},
        {"observation": "grid"},
        {"observation": "local", "kinematics": "turn-limited"},
        {"observation": "grid", "with_state": False},
        {"observation": "egocentric"},
        {"observation": "egocentric", "kinematics": "turn-limited"},
    ],
)
def test_torchrl_env__check_env_specs(kwargs):
    env = UAVThreatTorchRLEnv(small(), 4, seed=0, **kwargs)
    check_env_specs(env)
    td = env.reset()
    assert td["uav", "observation"].shape[:2] == (4, 3)
    assert ("state" in td.keys()) == kwargs.get("with_state", True)


def rollout(seed: int, steps: int = 80, B: int = 6):
    env = UAVThreatTorchRLEnv(small(), B, observation="local", seed=seed)
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    out = []
    for _ in range(steps):
        legal = td["uav", "action_mask"].float()
        td["uav", "action"] = torch.multinomial(
            legal.reshape(-1, legal.shape[-1]), 1, generator=gen
        ).reshape(B, 3)
        full, td = env.step_and_maybe_reset(td)
        out.append(full.clone())
    return env, out


def test_torchrl_env__per_agent_flags_and_partial_resets():
    env, steps = rollout(seed=1)
    ended = 0
    for full in steps:
        nxt = full["next"]
        agent_done = nxt["uav", "done"][..., 0]
        before = full["uav", "done"][..., 0]
        # a UAV's done is sticky within the episode and set for the rest of it
        assert (agent_done | ~before).all()
        # a UAV that had finished gets no reward, observes zeros and may take only action 0
        assert (nxt["uav", "reward"][..., 0][before] == 0).all()
        assert (nxt["uav", "observation"][before] == 0).all()
        assert (nxt["uav", "action_mask"][before].long().sum(-1) == 1).all()
        assert nxt["uav", "action_mask"][before][:, 0].all()
        # the episode is done exactly when every UAV is
        np.testing.assert_array_equal(nxt["done"][:, 0], agent_done.all(-1))
        np.testing.assert_array_equal(nxt["done"], nxt["terminated"] | nxt["truncated"])
        assert not (nxt["terminated"] & nxt["truncated"]).any()
        # the still-flying mask is the complement of done
        np.testing.assert_array_equal(nxt["uav", "mask"], ~agent_done)
        ended += int(nxt["done"].sum())
    assert ended >= 6
    # after step_and_maybe_reset the finished episodes start again, the others go on
    last = steps[-1]
    done = last["next", "done"][:, 0]
    assert not env.sim.done.any()
    t = torch.as_tensor(env.sim.t)
    assert (t[done] == 0).all()


def test_torchrl_env__reset_keeps_the_running_episodes():
    env = UAVThreatTorchRLEnv(small(), 4, observation="local", seed=0)
    td = env.reset()
    td["uav", "action"] = torch.zeros(4, 3, dtype=torch.int64)  # east
    td = env.step(td)["next"]
    before = td["uav", "observation"].clone()
    t_before = env.sim.t.copy()
    td["_reset"] = torch.tensor([[True], [False], [False], [True]])
    out = env.reset(td)
    assert env.sim.t.tolist() == [0, int(t_before[1]), int(t_before[2]), 0]
    torch.testing.assert_close(out["uav", "observation"][1:3], before[1:3])
    fresh = env.reset()  # a full reset: every episode at its origin
    torch.testing.assert_close(out["uav", "observation"][0], fresh["uav", "observation"][0])


def test_torchrl_env__batched_state_is_the_observations_module_one():
    """One implementation of the global state: the TorchRL module re-exports it."""
    from uavthreat_env import observations

    assert batched_state is observations.batched_state


def test_torchrl_env__state_is_the_global_state_of_each_episode():
    env, _ = rollout(seed=2, steps=7)
    st = batched_state(env.sim)
    for b in range(env.sim.n_envs):
        np.testing.assert_array_equal(st[b], global_state(env.sim, b))
    td = env.reset()
    np.testing.assert_array_equal(td["state"].numpy(), batched_state(env.sim))


def test_torchrl_env__arrival_terminates_one_uav_and_pays_it():
    env = UAVThreatTorchRLEnv(small(n_uavs=2, risky=0.0, time_limit=30), 1, observation="local")
    td = env.reset()
    ne, west = 7, 4  # direction 7: up a row, right a column (uav 0); west is off the grid (uav 1)
    for k in range(4):
        a = ne if k < 3 else 0
        td["uav", "action"] = torch.tensor([[a, west]])
        td = env.step(td)["next"]
    # (3, 0) -> (0, 3) in three moves, then east into the target (0, 4)
    assert td["uav", "terminated"][0, :, 0].tolist() == [True, False]
    assert td["uav", "reward"][0, :, 0].tolist() == [1.0, 0.0]
    assert not td["done"].any()


def test_torchrl_env__same_seed_same_rollout():
    _, a = rollout(seed=5, steps=30)
    _, b = rollout(seed=5, steps=30)
    for x, y in zip(a, b, strict=True):
        torch.testing.assert_close(x, y)
    _, c = rollout(seed=6, steps=30)
    assert any(
        not torch.equal(x["next", "uav", "observation"], y["next", "uav", "observation"])
        for x, y in zip(a, c, strict=True)
    )


def test_torchrl_env__bad_actions_and_arguments_raise():
    env = UAVThreatTorchRLEnv(small(), 2, observation="local", seed=0)
    td = env.reset()
    td["uav", "action"] = torch.tensor([[0, 0, 0], [0, 9, 0]])
    with pytest.raises(SimError, match="action 9 for UAV 1 of episode 1"):
        env.step(td)
    with pytest.raises(ValueError, match="num_envs=0"):
        UAVThreatTorchRLEnv(small(), 0)
    with pytest.raises(ValueError, match="with_state=1"):
        UAVThreatTorchRLEnv(small(), 1, with_state=1)


# ------------------------------------------------------------------ bad actions, resets, devices
@pytest.mark.parametrize(
    "action, shown",
    [
        (torch.full((2, 3), 1.7), "1.7"),
        (torch.full((2, 3), float("nan")), "nan"),
        (torch.ones(2, 3, dtype=torch.bool), "True"),
        (torch.ones(2, 3, dtype=torch.complex64), "(1+0j)"),
        (torch.ones(2, 3, dtype=torch.float64), "1.0"),
    ],
)
def test_torchrl_env__non_integer_actions_are_refused_not_truncated(action, shown):
    env = UAVThreatTorchRLEnv(small(), 2, observation="local", seed=0)
    td = env.reset()
    td["uav", "action"] = action
    with pytest.raises(SimError, match="UAV 0 of episode 0") as err:
        env.step(td)
    assert shown in str(err.value) and "dtype" in str(err.value)
    assert "-9223372036854775808" not in str(err.value)


@pytest.mark.parametrize(
    "action, match",
    [
        (torch.zeros(2, 3, 8, dtype=torch.long), "one-hot"),  # no 1 in a row
        (torch.ones(2, 3, 8, dtype=torch.long), "one-hot"),  # eight of them
        (torch.zeros(2, 3, 2, dtype=torch.long), r"shape \(2, 3, 2\)"),
    ],
)
def test_torchrl_env__bad_one_hot_and_shapes_are_refused(action, match):
    env = UAVThreatTorchRLEnv(small(), 2, observation="local", seed=0)
    td = env.reset()
    td["uav", "action"] = action
    with pytest.raises(SimError, match=match):
        env.step(td)


def test_torchrl_env__one_hot_and_trailing_one_actions_fly_as_indices():
    runs = []
    for form in ("index", "one-hot", "trailing"):
        env = UAVThreatTorchRLEnv(small(), 2, observation="local", seed=0)
        td = env.reset()
        a = torch.tensor([[0, 7, 4], [1, 0, 6]])
        if form == "one-hot":
            a = torch.nn.functional.one_hot(a, 8).bool()
        elif form == "trailing":
            a = a[..., None]
        td["uav", "action"] = a
        runs.append(env.step(td)["next", "uav", "observation"])
    torch.testing.assert_close(runs[0], runs[1])
    torch.testing.assert_close(runs[0], runs[2])


def test_torchrl_env__step_without_an_action_names_the_key():
    env = UAVThreatTorchRLEnv(small(), 2, observation="local", seed=0)
    td = env.reset()
    with pytest.raises(SimError, match=r"\('uav', 'action'\)"):
        env.step(td.exclude(("uav", "action")))


def test_torchrl_env__all_false_reset_resets_nothing():
    env = UAVThreatTorchRLEnv(small(), 3, observation="local", seed=0)
    td = env.reset()
    td["uav", "action"] = torch.zeros(3, 3, dtype=torch.int64)
    td = env.step(td)["next"]
    t = env.sim.t.copy()
    td["_reset"] = torch.zeros(3, 1, dtype=torch.bool)
    out = env.reset(td)
    assert env.sim.t.tolist() == t.tolist()
    torch.testing.assert_close(out["uav", "observation"], td["uav", "observation"])


@pytest.mark.parametrize(
    "reset",
    [torch.zeros(3, 2, dtype=torch.bool), torch.ones(3, 1), torch.ones(3, 1, dtype=torch.long)],
)
def test_torchrl_env__bad_reset_masks_are_refused(reset):
    env = UAVThreatTorchRLEnv(small(n_uavs=2), 3, observation="local", seed=0)
    td = env.reset()
    td["_reset"] = reset
    with pytest.raises(SimError, match="_reset has shape"):
        env.reset(td)


@pytest.mark.parametrize("device", ["cuda", "meta", "no-such-device", 5, 2**63])
def test_torchrl_env__unusable_devices_are_refused(device):
    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(SimError, match="device="):
        UAVThreatTorchRLEnv(small(), 1, device=device)


def test_torchrl_env__reward_terms_are_the_pettingzoo_envs_infos():
    # the same map, seed and moves: each ("uav", "info", "reward_<term>") is the PettingZoo
    # env's info["reward_<term>"], and the terms sum to the reward
    import uavthreat_env
    from uavthreat_env.envs.torchrl_env import TERM_KEYS

    weights = {"arrival": 1.0, "step_cost": 0.05, "progress": 0.5, "exposure": 1.0}
    kw = {"observation": "local", "reward_weights": weights}
    native = UAVThreatTorchRLEnv(small(n_uavs=2, time_limit=30), 1, seed=3, **kw)
    pz = uavthreat_env.parallel_env(scenario=small(n_uavs=2, time_limit=30), **kw)
    td = native.reset()
    assert all(not td["uav", "info", k].any() for k in TERM_KEYS)
    obs, _ = pz.reset(seed=3)
    gen = np.random.default_rng(0)
    moved = np.zeros(len(TERM_KEYS))
    while pz.agents:
        acts = {a: int(gen.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in pz.agents}
        td["uav", "action"] = torch.tensor([[acts.get(f"uav_{i}", 0) for i in range(2)]])
        td = native.step(td)["next"]
        obs, rewards, _, _, infos = pz.step(acts)
        total = sum(td["uav", "info", k] for k in TERM_KEYS)
        torch.testing.assert_close(total, td["uav", "reward"], atol=1e-6, rtol=0)
        for a, info in infos.items():
            i = int(a.removeprefix("uav_"))
            got = [float(td["uav", "info", k][0, i, 0]) for k in TERM_KEYS]
            np.testing.assert_allclose(got, [info[k] for k in TERM_KEYS], atol=1e-6)
            assert float(td["uav", "reward"][0, i, 0]) == pytest.approx(rewards[a], abs=1e-6)
            moved += np.abs(got)
    assert (moved[1:] > 0).all(), moved  # step cost, progress and exposure were all paid


def test_torchrl_env__reward_terms_false_leaves_them_out():
    env = UAVThreatTorchRLEnv(small(), 2, seed=0, observation="local", reward_terms=False)
    check_env_specs(env)
    td = env.rollout(5, break_when_any_done=False)
    assert ("uav", "info") not in td.keys(include_nested=True)
    assert ("next", "uav", "reward") in td.keys(include_nested=True)


def test_torchrl_env__copies_of_an_unseeded_env_fly_their_own_episodes():
    # the simulator was seeded at construction, so deep copies of a new env replayed one stream;
    # unseeded, its first reset draws fresh entropy (a seed or set_seed still fixes everything)
    import copy

    def rewards(env):
        torch.manual_seed(0)  # the same random actions in every copy
        out = env.rollout(100, break_when_any_done=False)["next", "uav"]
        return torch.cat([out["reward"].flatten(), out["done"].flatten().float()])

    new = UAVThreatTorchRLEnv(small(risky=0.5), 16, observation="local")
    assert not torch.equal(rewards(copy.deepcopy(new)), rewards(copy.deepcopy(new)))
    seeded = UAVThreatTorchRLEnv(small(risky=0.5), 16, observation="local", seed=2)
    torch.testing.assert_close(rewards(copy.deepcopy(seeded)), rewards(copy.deepcopy(seeded)))
    a, b = copy.deepcopy(new), copy.deepcopy(new)
    a.set_seed(9)
    b.set_seed(9)
    torch.testing.assert_close(rewards(a), rewards(b))
