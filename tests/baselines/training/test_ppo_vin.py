"""Tests of the batched trainer's ``policy="planner-vin"``: PPO over the planner-structured network."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from baselines.imitation.expert import expert_table  # noqa: E402
from baselines.training.batched_ppo import BatchedPPO  # noqa: E402
from baselines.training.ppo_config import VIN_TEMPERATURE, PPOConfig  # noqa: E402
from baselines.training.ppo_networks import ActorCritic  # noqa: E402
from baselines.training.ppo_policy import load_run, save_run  # noqa: E402
from tests.baselines.vin_weights import eq7_cost  # noqa: E402
from uavthreat_env.observations import observation_box, observations  # noqa: E402
from uavthreat_env.scenarios import random_areas  # noqa: E402
from uavthreat_env.sim import BatchSim  # noqa: E402

SMALL = dict(scenario="tiny", n_episodes=32, n_steps=8, batch_size=128, n_epochs=2)
OWN = 1  # the own-cell channel of the grid observation


@pytest.mark.parametrize("seed", [0, 1])
def test_vin_actor__with_eq7_costs_takes_an_optimal_move_from_every_cell(seed):
    """The actor's read-out is in the env's action order: with the cost network set to Eq. 7,
    the most probable action from every free cell is one of the planner's optimal moves."""
    sc = random_areas(9, 11, k=4, seed=seed)
    box = observation_box("grid", sc.grid)
    net = ActorCritic(box.shape, 8, policy="planner-vin")
    c = 0.05
    eq7_cost(net.pi_body, c)
    sim = BatchSim(sc, n_envs=1, seed=0)
    obs0, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "grid")
    tab = expert_table(sc.grid, sc.risk.p_kill, sc.target_cell, c=c)
    cells = [
        j
        for j in range(sc.grid.n_cells)
        if j != sc.target_cell and sc.risk.p_kill[j] < 1.0 and tab.optimal[j].any()
    ]
    obs = np.repeat(obs0, len(cells), axis=0)
    obs[:, OWN] = 0.0
    r, col = np.divmod(np.array(cells), sc.grid.cols)
    obs[np.arange(len(cells)), OWN, r, col] = 1.0
    with torch.no_grad():
        logits = net.logits(torch.from_numpy(obs)).numpy()
    best = logits.argmax(axis=1)
    assert tab.optimal[np.array(cells), best].all()
    # the temperature is the only parameter of the head: logits are -(Q - min Q) / T
    assert net.pi_head.log_temperature.exp().item() == pytest.approx(VIN_TEMPERATURE)


def test_ppo_config__vin_reads_the_grid_of_a_square_grid():
    assert (
        PPOConfig(scenario="tiny", observation="grid", policy="planner-vin").policy == "planner-vin"
    )
    with pytest.raises(ValueError, match="policy='planner-vin' does not read observation='local'"):
        PPOConfig(scenario="tiny", policy="planner-vin")
    with pytest.raises(ValueError, match="policy='planner-vin'.*'grid'"):
        PPOConfig(scenario="tiny", observation="egocentric", policy="planner-vin")
    box = observation_box("grid", random_areas(5, 5, k=1, grid="hex", seed=0).grid)
    with pytest.raises(
        ValueError, match="policy='planner-vin' reads the moves of a square grid.*6"
    ):
        ActorCritic(box.shape, 6, policy="planner-vin")


@pytest.mark.parametrize("algo, n_uavs", [("ppo", 1), ("ppo", 2), ("mappo", 2)])
def test_batched_ppo__vin_trains_its_cost_and_reloads(tmp_path, algo, n_uavs):
    """One UAV, a team under one shared actor (IPPO: the pinned config of v2's team tasks) and
    MAPPO's state critic."""
    team = {"n_uavs": n_uavs, "reward": "at_least_k"} if n_uavs > 1 else {}
    cfg = PPOConfig(
        **SMALL, **team, algo=algo, observation="grid", policy="planner-vin", timesteps=300
    )
    tr = BatchedPPO(cfg)
    before = [p.detach().clone() for p in tr.model.pi_body.cost_net.parameters()]
    tr.learn(cfg.timesteps)
    after = list(tr.model.pi_body.cost_net.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))
    save_run(tmp_path, cfg, tr.model)
    model, loaded = load_run(tmp_path)
    assert loaded == cfg and loaded.policy == "planner-vin"
    obs = torch.from_numpy(tr.env.obs[:4])
    assert torch.equal(model.logits(obs), tr.model.logits(obs))


def test_batched_ppo__vin_learns_the_detour_of_tiny():
    """From the reward alone (random cost weights at the start), a short run flies ``tiny``'s
    zero-risk detour, the map's only safe route (the direct one arrives 0.4^3 of the time)."""
    cfg = PPOConfig(
        scenario="tiny",
        observation="grid",
        policy="planner-vin",
        n_episodes=64,
        batch_size=256,
        seed=0,
    )
    tr = BatchedPPO(cfg).learn(30_000)
    from uavthreat_env.batch_evaluation import evaluate_policy_batched
    from uavthreat_env.sim import resolve_scenario

    rep = evaluate_policy_batched(
        resolve_scenario("tiny"), tr.policy(), 200, seed=1, config=cfg.eval_sim()
    )
    assert rep.p_at_least(1) >= 0.95
