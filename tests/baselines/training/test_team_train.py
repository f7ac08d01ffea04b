"""Team imitation: the team network (baselines.networks.team_vin) and the ``--n-uavs 3`` recipe."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.imitation.dagger import policy_actions
from baselines.imitation.expert import team_expert_tables
from baselines.networks.planner_vin import PlannerPolicy
from baselines.networks.team_vin import TeamPlannerVIN
from baselines.training.trainer import train
from tests.baselines.vin_weights import eq7_cost
from uavthreat.cli.parser import build_parser
from uavthreat.cli.train import config_from_args
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import tiny
from uavthreat_env.sim import BatchSim


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _rough_map(seed: int) -> Scenario:
    """Every cell its own P(S): no two routes cost the same (no ties to break differently)."""
    grid = SquareGrid(7, 9, connectivity=8)
    p = np.random.default_rng(seed).uniform(0.02, 0.5, grid.n_cells)
    p[[grid.index(6, 8), grid.index(0, 0)]] = 0.0
    risk = RiskMap.from_kill_probability(grid, p)
    return Scenario(grid, risk, (6, 8), (0, 0), n_uavs=3, time_limit=grid.n_cells)


def _team_obs(sim: BatchSim) -> torch.Tensor:
    eps, uavs = np.nonzero(sim.active)
    return torch.as_tensor(observations(sim, eps, uavs, "grid")[0]), eps, uavs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_team_network__hand_set_weights_are_the_team_expert(seed):
    sc = _rough_map(seed)
    c, m = 0.05, 3
    net = TeamPlannerVIN(
        observation_box("grid", sc.grid), sc.origin, m, 1.0, n_rounds=sc.grid.n_cells
    )
    eq7_cost(net, c)
    tabs = team_expert_tables(sc.grid, sc.risk.p_kill, sc.origin_cell, sc.target_cell, m, c, 1.0)
    sim = BatchSim(sc, n_envs=4, n_uavs=m, seed=seed)
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(4):  # the origin and a few random cells of every UAV
        obs, eps, uavs = _team_obs(sim)
        with torch.no_grad():
            q, v = net.q_values(obs)
        for row, (b, i) in enumerate(zip(eps, uavs, strict=True)):
            cell = sim.position[b, i]
            qe = tabs[i].q[cell]
            ok = np.isfinite(qe)
            np.testing.assert_allclose(q[row].numpy()[ok], qe[ok], rtol=1e-4, atol=1e-4)
            assert v[row].item() == pytest.approx(tabs[i].distance[cell], rel=1e-4, abs=1e-4)
            checked += 1
        mask = sim.action_mask()
        sim.step((rng.random(mask.shape) * mask).argmax(-1))
    assert checked >= 24
    # the three UAVs' tables differ at the origin on this map: the network's do too
    obs, _, uavs = _team_obs(BatchSim(sc, n_envs=1, n_uavs=m, seed=0))
    with torch.no_grad():
        q, _ = net.q_values(obs)
    assert not torch.allclose(q[0], q[1]) and not torch.allclose(q[1], q[2])


def _args(*argv: str):
    return build_parser().parse_args(["train", *argv, "--out", "unused"])


def test_team_recipe__defaults_for_n_uavs_3():
    cfg = config_from_args(_args("--scenario", "random-areas", "--n-uavs", "3"))
    assert (cfg.algo, cfg.policy, cfg.sim.observation) == ("dagger", "team-planner-vin", "grid")
    assert (cfg.sim.reward, cfg.sim.k, cfg.sim.n_uavs) == ("at_least_k", 1, 3)
    assert cfg.train_seeds is not None and cfg.eval_seeds is not None
    team = config_from_args(_args("--scenario", "tiny", "--n-uavs", "3", "--reward", "team"))
    assert team.sim.reward == "team"  # a given --reward is kept
    one = config_from_args(_args("--scenario", "random-areas"))
    assert (one.policy, one.sim.reward) == ("planner-vin", "individual")


def test_team_recipe__tiny_team_policy_flies_more_than_one_route(tmp_path):
    args = build_parser().parse_args(
        ["train", "--scenario", "tiny", "--n-uavs", "3", "--timesteps", "20000", "--seed", "0"]
        + ["--out", str(tmp_path / "run"), "--no-progress", "--eval-episodes", "20"]
    )
    res = train(config_from_args(args), args.out)
    policy = res.model.policy
    assert isinstance(policy, PlannerPolicy)
    assert isinstance(policy.features_extractor, TeamPlannerVIN)
    sim = BatchSim(tiny(), n_envs=1, n_uavs=3, seed=0)
    moves: list[list[int]] = [[], [], []]
    for _ in range(sim.max_cycles):
        if not sim.active.any():
            break
        obs, eps, uavs = _team_obs(sim)
        a = policy_actions(policy, obs.numpy())  # deterministic: the most probable move
        full = np.zeros((1, 3), np.int64)
        full[eps, uavs] = a
        for i, ai in zip(uavs, a, strict=True):
            moves[i].append(int(ai))
        sim.step(full)
    assert len({tuple(s) for s in moves}) > 1  # not one move sequence for the whole team
    assert res.log[-1]["agent_p_at_least_k"] >= 0.9  # and the team still arrives


def test_team_recipe__egocentric_view_picks_planner_vin_and_team_net_needs_grid():
    from baselines.training.train_config import TrainConfig

    cfg = config_from_args(
        _args("--scenario", "tiny", "--n-uavs", "3", "--observation", "egocentric")
    )
    assert (cfg.policy, cfg.sim.observation, cfg.sim.reward) == (
        "planner-vin",
        "egocentric",
        "at_least_k",
    )
    with pytest.raises(ValueError, match="team-planner-vin.*needs observation='grid'"):
        TrainConfig(
            algo="dagger",
            policy="team-planner-vin",
            scenario="tiny",
            n_uavs=3,
            observation="egocentric",
        )


@pytest.mark.parametrize(
    "policy, strategy",
    [
        ("planner-vin", "same"),
        ("team-planner-vin", "sequential-penalty"),
        ("mlp", "sequential-penalty"),
    ],
)
def test_team_recipe__expert_strategy_follows_what_the_network_can_read(
    monkeypatch, policy, strategy
):
    """planner-vin cannot read the identity, so its team labels are one route per UAV's own plan;
    networks that read the identity imitate the §7 team expert."""
    import types

    import baselines.imitation.dagger as imitation
    from baselines.training.learners import imitate
    from baselines.training.train_config import TrainConfig

    seen = {}

    class Stop(Exception):
        pass

    def fake_dagger(policy_, make_sim, expert, **kw):
        seen["strategy"] = expert.strategy
        raise Stop

    monkeypatch.setattr(imitation, "dagger", fake_dagger)
    obs = "local" if policy == "mlp" else "grid"
    cfg = TrainConfig(
        algo="dagger",
        policy=policy,
        scenario="tiny",
        n_uavs=3,
        observation=obs,
        reward="at_least_k",
    )
    with pytest.raises(Stop):
        imitate(types.SimpleNamespace(policy=None), cfg, 1000)
    assert seen["strategy"] == strategy
