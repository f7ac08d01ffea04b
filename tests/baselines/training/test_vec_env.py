"""Conformance of the SB3 VecEnv adapter (baselines.training.vec_env) with stable-baselines3's expectations."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from baselines.training.vec_env import UAVVecEnv, UAVVecMonitor, hop_distance
from uavthreat_env.grid import SquareGrid
from uavthreat_env.sim import SimError, paths_to_actions
from uavthreat_env.validation import check_map_seeds

torch.set_num_threads(1)


def _random_actions(env: UAVVecEnv, rng: np.random.Generator) -> np.ndarray:
    masks = env.env_method("action_masks")
    return np.array([rng.choice(np.flatnonzero(m)) for m in masks], dtype=np.int64)


def test_sb3_vec__reset_and_step_shapes():
    env = UAVVecEnv("tiny", n_episodes=3, n_uavs=2, seed=0)
    assert isinstance(env, VecEnv) and env.num_envs == 6
    obs = env.reset()
    assert obs.shape == (6, *env.observation_space.shape) and obs.dtype == np.float32
    assert env.observation_space.contains(obs[0])
    obs, rew, done, infos = env.step(np.zeros(6, dtype=np.int64))
    assert obs.shape == (6, *env.observation_space.shape)
    assert rew.shape == (6,) and rew.dtype == np.float32
    assert done.shape == (6,) and done.dtype == np.bool_
    assert isinstance(infos, list) and len(infos) == 6 and all(isinstance(i, dict) for i in infos)
    assert env.get_attr("render_mode") == [None] * 6


def test_sb3_vec__grid_observation_matches_space():
    env = UAVVecEnv("tiny", n_episodes=2, observation="grid", seed=0)
    obs = env.reset()
    assert obs.shape == (2, 5, 5, 7)  # 4 channels + agent identity
    assert env.observation_space.contains(obs[1])


def test_sb3_vec__terminal_observation_and_autoreset():
    """Flying the safe detour: the UAV's done step carries its true last observation and the
    returned observation is the fresh episode's first one (SB3's same-step autoreset)."""
    env = UAVVecEnv("tiny", n_episodes=2, n_uavs=1, seed=0)
    g = env.grid
    first = env.reset()
    cells = [g.index(r, 0) for r in range(5)] + [g.index(4, c) for c in range(1, 7)]
    cells += [g.index(r, 6) for r in range(3, -1, -1)]
    table = paths_to_actions(g, [cells])
    for s in range(table.shape[0]):
        obs, rew, done, infos = env.step(np.repeat(table[s], 2))
        if s < table.shape[0] - 1:
            assert not done.any() and np.all(rew == 0.0)
    assert done.all()
    for j in range(2):
        assert infos[j]["is_success"] and infos[j]["reached"]
        assert infos[j]["TimeLimit.truncated"] is False
        term = infos[j]["terminal_observation"]
        assert term.shape == env.observation_space.shape
        assert np.allclose(term[-3:-1], 0.0)  # in the target: relative target vector 0
    np.testing.assert_array_equal(obs, first)  # fresh episodes start in the origin again
    np.testing.assert_array_equal(rew, [1.0, 1.0])  # no shaping by default


def test_sb3_vec__time_limit_sets_truncated():
    env = UAVVecEnv("tiny", n_episodes=1, max_cycles=3, seed=0)
    env.reset()
    for _ in range(3):
        _, _, done, infos = env.step(np.array([4]))  # west, off the grid: stays in the origin
    assert done[0] and infos[0]["TimeLimit.truncated"] is True
    assert not infos[0]["is_success"]


def test_sb3_vec__padding_until_team_episode_ends():
    """UAV 0 arrives first; its slot is padded (zero obs, done, reward 0, 'padding') until
    UAV 1 ends, then both slots restart in the origin."""
    env = UAVVecEnv("tiny", n_episodes=1, n_uavs=2, seed=0)
    g = env.grid
    obs0 = env.reset()
    safe = [g.index(r, 0) for r in range(5)] + [g.index(4, c) for c in range(1, 7)]
    safe += [g.index(r, 6) for r in range(3, -1, -1)]
    t_safe = paths_to_actions(g, [safe])[:, 0]
    pad_steps = 3
    seen_done = False
    for s in range(len(t_safe) + pad_steps):
        a0 = t_safe[s] if s < len(t_safe) else 0
        # UAV 1 idles in the origin (west is off the grid: it stays), then flies the same
        # path pad_steps later
        a1 = t_safe[s - pad_steps] if s >= pad_steps else 4
        obs, rew, done, infos = env.step(np.array([a0, a1]))
        if s == len(t_safe) - 1:
            assert done[0] and infos[0]["is_success"] and rew[0] == 1.0
            assert not done[1]
            assert np.all(obs[0] == 0.0)  # padding observation
            seen_done = True
        elif s > len(t_safe) - 1 and s < len(t_safe) + pad_steps - 1:
            assert done[0] and infos[0]["padding"] and rew[0] == 0.0
            assert np.all(obs[0] == 0.0) and np.all(infos[0]["terminal_observation"] == 0.0)
            assert env.action_masks()[0].all()
    assert seen_done
    assert done.all() and infos[1]["is_success"] and infos[0]["padding"]
    np.testing.assert_array_equal(obs, obs0)  # the team's new episode


def test_sb3_vec__monitor_reports_true_per_uav_returns_and_lengths():
    rng = np.random.default_rng(1)
    venv = UAVVecEnv("tiny", n_episodes=4, n_uavs=3, seed=3)
    mon = UAVVecMonitor(venv)
    plain = VecMonitor(UAVVecEnv("tiny", n_episodes=4, n_uavs=3, seed=3))
    mon.reset()
    plain.reset()
    steps = np.zeros(12, dtype=int)
    ret = np.zeros(12)
    episodes, n_pad = [], 0
    for _ in range(300):
        a = _random_actions(venv, rng)
        _, r, d, infos = mon.step(a)
        _, _, _, infos_plain = plain.step(a)
        for j in range(12):
            if infos[j].get("padding"):
                n_pad += 1
                assert "episode" not in infos[j]
                assert "episode" in infos_plain[j]  # SB3's monitor counts padding as episodes
                continue
            steps[j] += 1
            ret[j] += r[j]
            if d[j]:
                ep = infos[j]["episode"]
                assert ep["l"] == steps[j] and ep["r"] == pytest.approx(ret[j])
                episodes.append(ep["l"])
                steps[j] = 0
                ret[j] = 0.0
    assert n_pad > 0 and len(episodes) > 20


def test_sb3_vec__action_masks_for_maskable_ppo():
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    env = UAVVecMonitor(UAVVecEnv("tiny", n_episodes=2, n_uavs=2, seed=0))
    env.reset()
    assert is_masking_supported(env)
    masks = get_action_masks(env)
    assert masks.shape == (4, 8) and masks.dtype == np.bool_
    # in the origin (0, 0) of tiny only the three moves that stay on the grid are legal
    nb = env.venv.grid.neighbors[0]
    np.testing.assert_array_equal(np.flatnonzero(masks[0]), np.flatnonzero(nb >= 0))
    assert masks[0].sum() == 3
    assert env.env_method("action_masks", indices=[1])[0].shape == (8,)
    with pytest.raises(AttributeError, match="action_masks"):
        env.env_method("render")


def test_sb3_vec__seed_gives_same_episodes():
    def rollout(seed):
        env = UAVVecEnv("tiny", n_episodes=3, n_uavs=2)
        env.seed(seed)
        out = [env.reset()]
        rng = np.random.default_rng(0)
        for _ in range(40):
            o, r, d, _ = env.step(_random_actions(env, rng))
            out += [o, r, d]
        return out

    a, b, c = rollout(5), rollout(5), rollout(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_sb3_vec__ppo_seed_is_reproducible():
    def learn(seed):
        env = UAVVecMonitor(UAVVecEnv("tiny", n_episodes=2))
        model = PPO(
            "MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=seed, device="cpu"
        )
        model.learn(64)
        return torch.cat([p.detach().flatten() for p in model.policy.parameters()])

    assert torch.equal(learn(3), learn(3))
    assert not torch.equal(learn(3), learn(4))


def test_sb3_vec__random_maps_fresh_map_per_episode():
    env = UAVVecEnv(
        "random-areas",
        n_episodes=2,
        map_seeds=(10, 20),
        scenario_kwargs={"rows": 8, "cols": 8},
        max_cycles=2,
        seed=0,
    )
    env.reset()
    seen = set()
    for _ in range(12):
        seen.update(sim.scenario.risk.p_kill.tobytes() for sim in env.sims)
        env.step(np.zeros(2, dtype=np.int64))
    assert len(seen) >= 3  # episodes of 2 steps: new maps drawn at every end
    assert all(sim.n_envs == 1 for sim in env.sims)


def test_sb3_vec__progress_reward_is_potential_based():
    """With shaping, the undiscounted sum over the detour is 1 + sum (gamma - 1) Phi(s')."""
    env = UAVVecEnv("tiny", n_episodes=1, reward_weights={"progress": 0.5}, gamma=1.0, seed=0)
    g = env.grid
    env.reset()
    cells = [g.index(r, 0) for r in range(5)] + [g.index(4, c) for c in range(1, 7)]
    cells += [g.index(r, 6) for r in range(3, -1, -1)]
    total = 0.0
    for a in paths_to_actions(g, [cells])[:, 0]:
        _, r, d, _ = env.step(np.array([a]))
        total += float(r[0])
    # gamma = 1: the shaping telescopes to Phi(terminal) - Phi(origin) = 0 - 0
    assert d[0] and total == pytest.approx(1.0)


def test_sb3_vec__hop_distance_on_square8():
    g = SquareGrid(3, 4, connectivity=8)
    d = hop_distance(g.neighbors, g.index(0, 0))
    assert d.reshape(3, 4).tolist() == [[0, 1, 2, 3], [1, 1, 2, 3], [2, 2, 2, 3]]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_episodes": 0}, "n_episodes"),
        ({"observation": "pixels"}, "observation"),
        ({"map_seeds": (5, 5)}, "map_seeds"),
        ({"reward_weights": {"progress": -1.0}}, "progress"),
        ({"progress_reward": 0.5}, "unexpected keyword argument 'progress_reward'"),
        ({"gamma": 0.0}, "gamma"),
        ({"seed": -1}, "seed"),
    ],
)
def test_sb3_vec__bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        UAVVecEnv("tiny", **kwargs)


def test_sb3_vec__map_seeds_need_a_name():
    from uavthreat_env.scenarios import make_scenario

    with pytest.raises(ValueError, match="registered scenario name"):
        UAVVecEnv(make_scenario("tiny"), map_seeds=(0, 3))
    with pytest.raises(ValueError, match="step 1"):
        check_map_seeds(range(0, 10, 2))


def test_sb3_vec__bad_actions():
    env = UAVVecEnv("tiny", n_episodes=2, seed=0)
    env.reset()
    with pytest.raises(SimError, match="shape"):
        env.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(SimError, match="outside Discrete"):
        env.step(np.array([0, 8]))
    with pytest.raises(SimError, match="dtype"):
        env.step(np.zeros(2))


def test_sb3_vec__exposure_cost_is_the_eq6_weight():
    """Entering a P(S) = 0.6 cell of tiny costs exposure_cost x -log(1 - 0.6) (if survived)."""
    env = UAVVecEnv("tiny", n_episodes=200, reward_weights={"exposure": 2.0}, seed=0)
    env.reset()
    east = 0  # (0, 0) -> (0, 1): zero risk
    _, r, d, _ = env.step(np.full(200, east))
    np.testing.assert_allclose(r, 0.0)
    _, r, d, infos = env.step(np.full(200, east))  # into (0, 2), P(S) = 0.6
    np.testing.assert_allclose(r, -2.0 * -np.log(0.4), rtol=1e-6)
    assert 0.4 < d.mean() < 0.8  # about 60 % neutralised there


def test_sb3_vec__risk_potential_follows_the_planner():
    """progress='risk': Phi rises along the Bellman-Ford path and is 0 in the origin."""
    from planners.api import plan_path

    env = UAVVecEnv(
        "tiny", n_episodes=1, reward_weights={"progress": 0.5}, progress_potential="risk", seed=0
    )
    sim = env.sims[0]
    phi = sim.potential
    assert phi[sim.origin] == 0.0
    path = plan_path(sim.scenario.risk, sim.origin, sim.target, c=0.05)
    along = phi[np.asarray(path.cells)]
    assert np.all(np.diff(along) > 0) and along[-1] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="progress"):
        UAVVecEnv("tiny", progress_potential="distance")


def test_sb3_vec__survival_potential_follows_the_reference_and_never_pays_a_loss():
    """progress='survival' on the paper map: Phi rises along the reference's zero-risk route
    (c = 0), not the shorter risky one that the c = 0.05 cost-to-go of 'risk' follows, and lies
    in [0, w] (a loss, where Phi becomes 0, is never a shaped gain), where 'risk' goes negative."""
    from planners.api import plan_path

    w = 0.5

    def potential(kind):
        env = UAVVecEnv(
            "paper", n_episodes=1, reward_weights={"progress": w}, progress_potential=kind, seed=0
        )
        return env.sims[0], env.sims[0].potential

    sim, phi = potential("survival")
    safe = plan_path(sim.scenario.risk, sim.origin, sim.target, c=0.0)
    risky = plan_path(sim.scenario.risk, sim.origin, sim.target, c=0.05)
    assert safe.survival == pytest.approx(1.0) and risky.survival < 0.95
    assert len(risky.cells) < len(safe.cells)
    along = phi[np.asarray(safe.cells)]
    assert phi[sim.origin] == 0.0 and along[-1] == pytest.approx(w)
    assert np.all(np.diff(along) > 0)
    assert phi.min() >= 0.0 and phi.max() == pytest.approx(w)
    # off the reference's route, the risky route's cells are worth less than the safe route's
    # cell the same number of moves from the origin
    n = len(risky.cells) // 2
    assert phi[risky.cells[n]] < phi[safe.cells[n]]
    _, risk_phi = potential("risk")
    assert risk_phi.min() < 0.0  # why 'survival' is capped (uavthreat_env.rewards)


def test_sb3_vec__agent_identity_differs_between_teammates():
    """Slot j = b * m + i is UAV i: its observation ends with (i + 1) / m, so one shared
    policy can tell teammates in the same cell apart; the size does not depend on m."""
    env = UAVVecEnv("tiny", n_episodes=2, n_uavs=3, seed=0)
    obs = env.reset()
    assert obs.shape == (6, 7 * 7 + 2 + 1)
    for j in range(6):
        assert obs[j, -1] == np.float32((j % 3 + 1) / 3)
        assert env.observation_space.contains(obs[j])
    np.testing.assert_array_equal(obs[0, :-1], obs[1, :-1])  # same state otherwise
    assert not np.array_equal(obs[0], obs[1])
    grid = UAVVecEnv("tiny", n_episodes=1, n_uavs=2, observation="grid", seed=0).reset()
    np.testing.assert_array_equal(grid[0, -1], 0.5)
    np.testing.assert_array_equal(grid[1, -1], 1.0)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_sb3_vec__map_cache_is_a_count_of_maps(bad):
    """max(int(x), 1) had made -1 and 0 a cache of one map and truncated 1.5."""
    with pytest.raises(SimError, match=rf"map_cache={bad!r}"):
        UAVVecEnv("random-areas", map_cache=bad)
